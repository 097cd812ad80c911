// The checks behind every read of hdf5.h and hdf5_append.h (see hdf5.h for the design):
// exact stored types, storage that holds the declared extent, value checksums, and the
// child-process probe of files whose metadata carries no checksums.
#pragma once

#include <cstdint>
#include <string>

#include "storage/hdf5.h"

namespace apb::h5 {

// Value of the root attribute `integrity` of files whose datasets all carry `crc32c`.
inline constexpr const char* kIntegrity = "crc32c";
// Largest deflate inflation a reader accepts when it bounds a compressed dataset's extent by
// its storage (zlib's limit is about 1032:1).
inline constexpr double kMaxInflation = 1100.0;

// Library set-up before any other HDF5 call: no error printing (we throw), and no exit
// handler (libhdf5 1.10.8 crashes at exit on a file whose close failed on a full disk; apb
// closes every file itself).
void SetUpHdf5();

// Decodes all metadata of `path` in a child process when the file's superblock predates
// checksums (version 0/1: files of earlier apb versions, h5py's default), and throws naming
// the file if HDF5 crashes or hangs on it. Returns at once for checksummed files.
void ProbeIfUnchecked(const std::string& path);
// Whether an opened file says all its datasets carry CRCs (root attribute integrity).
bool ReadsAsChecksummed(const File& f);

// Shape of the open dataset `ds` (named `name` in errors).
Shape DatasetShape(const File& f, const std::string& name, hid_t ds);
// A readable name of a stored type: "float32", "big-endian float32", "float16", "int32"...
std::string TypeDescription(hid_t type);

// Throws unless `ds` is stored exactly as `expected` (class, size, byte order, sign,
// precision, enum members): nothing is converted on read, so int32 or float16 weights written
// by another tool are refused by name instead of silently converted.
void RequireType(const File& f, const std::string& name, hid_t ds, hid_t expected,
                 const std::string& expected_name);
// Throws unless `ds` has every chunk and storage for `count` values of `elem_bytes` (at most
// kMaxInflation less when compressed) inside the file; call before allocating for them.
void RequireStorage(const File& f, const std::string& name, hid_t ds, hsize_t count,
                    size_t elem_bytes);
// Reads all of `ds` into `out` (bytes long) as `mem_type` and checks its `crc32c` attribute
// (required in checksummed files).
void ReadVerified(const File& f, const std::string& name, hid_t ds, hid_t mem_type, void* out,
                  size_t bytes);
// Sets (replaces) the `crc32c` attribute of `ds`.
void WriteChecksum(const File& f, const std::string& name, hid_t ds, uint32_t crc);

}  // namespace apb::h5
