// Whole-file writes that never leave a half-written file under the final name.
#pragma once

#include <exception>
#include <filesystem>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <system_error>

#include "common/error.h"
#include "common/file_checks.h"

namespace apb {

// A file whose last close could only happen in a destructor (which must not throw) reports a
// failure of it here; WriteAtomically then refuses to rename that file into place.
class CloseFailures {
 public:
  static void Report(const std::string& path, const std::string& what) {
    std::lock_guard<std::mutex> lock(mutex());
    failures().emplace(path, what);
  }
  // The failure reported for `path` since the last call, if any.
  static std::optional<std::string> Take(const std::string& path) {
    std::lock_guard<std::mutex> lock(mutex());
    auto it = failures().find(path);
    if (it == failures().end()) return std::nullopt;
    std::string what = std::move(it->second);
    failures().erase(it);
    return what;
  }

 private:
  static std::mutex& mutex() {
    static std::mutex m;
    return m;
  }
  static std::map<std::string, std::string>& failures() {
    static std::map<std::string, std::string> f;
    return f;
  }
};

// Calls write(tmp) to create and close the file `path` + ".tmp" (the same directory, so the
// rename stays atomic), syncs it to disk, renames it onto `path` and syncs the directory.
// A crash or a failed write (a full disk: any exception from `write`, or a close failure
// reported to CloseFailures) leaves any previous `path` intact and removes the temporary
// file. Refuses a `path` that is a symbolic link, device, FIFO or directory.
template <class WriteFn>
void WriteAtomically(const std::string& path, WriteFn&& write) {
  const std::string tmp = path + ".tmp";
  RequireReplaceable(path, "output");
  if (RequireReplaceable(tmp, "temporary file")) std::filesystem::remove(tmp);
  CloseFailures::Take(tmp);  // a stale report of an earlier attempt
  try {
    write(tmp);
    if (std::optional<std::string> failure = CloseFailures::Take(tmp))
      throw Error("writing " + tmp + " failed when it was closed: " + *failure);
    SyncFile(tmp);
  } catch (...) {
    std::error_code ignored;
    std::filesystem::remove(tmp, ignored);
    throw;
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    const std::string why = ec.message();
    std::filesystem::remove(tmp, ec);
    throw Error("cannot rename " + tmp + " to " + path + ": " + why);
  }
  SyncParentDirectory(path);
}

}  // namespace apb
