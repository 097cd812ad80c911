// An HDF5 file written whole or not at all: the one way apb creates its result, checkpoint and
// policy files.
#pragma once

#include <string>

#include "common/atomic_file.h"
#include "storage/hdf5.h"

namespace apb::h5 {

// Creates `path` with WriteAtomically (common/atomic_file.h): fill(f) writes the content of
// the new file f, which is then closed (a full disk fails there), synced and renamed onto
// `path`. An exception from fill or from the close leaves any previous `path` intact.
template <class FillFn>
void CreateAtomically(const std::string& path, FillFn&& fill) {
  WriteAtomically(path, [&](const std::string& tmp) {
    File f = File::Create(tmp);
    fill(f);
    f.Close();
  });
}

}  // namespace apb::h5
