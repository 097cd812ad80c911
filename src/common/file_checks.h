// What a path is, before apb reads or replaces it, and durable writes. A FIFO given as an
// input blocks open() forever and a device reads endless bytes, so readers accept only regular
// files (symbolic links to them included). Writers replace their target by rename(), which
// would turn a device node, FIFO or symbolic link into a regular file, so they refuse
// anything under the target name that is not a regular file itself (docs/datasets.md).
#pragma once

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <string>
#include <string_view>

#include "common/error.h"

namespace apb {

// "a directory", "a FIFO", ... for st_mode.
inline const char* FileKindName(mode_t mode) {
  if (S_ISDIR(mode)) return "a directory";
  if (S_ISFIFO(mode)) return "a FIFO";
  if (S_ISCHR(mode)) return "a character device";
  if (S_ISBLK(mode)) return "a block device";
  if (S_ISSOCK(mode)) return "a socket";
  if (S_ISLNK(mode)) return "a symbolic link";
  return "not a regular file";
}

// Throws "<what>: <path>: no such file" / ": is a FIFO, not a regular file" unless `path`
// (followed through symbolic links) is a regular file.
inline void RequireRegularFile(const std::string& path, std::string_view what) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0)
    throw Error(std::string(what) + ": " + path + ": " +
                (errno == ENOENT ? "no such file" : std::strerror(errno)));
  if (!S_ISREG(st.st_mode))
    throw Error(std::string(what) + ": " + path + ": is " + FileKindName(st.st_mode) +
                ", not a regular file");
}

// Throws unless nothing exists under `path` or it is a regular file (not a symbolic link):
// what a writer may replace. Returns whether a regular file exists there.
inline bool RequireReplaceable(const std::string& path, std::string_view what) {
  struct stat st {};
  if (::lstat(path.c_str(), &st) != 0) {
    if (errno == ENOENT) return false;
    throw Error(std::string(what) + ": " + path + ": " + std::strerror(errno));
  }
  if (!S_ISREG(st.st_mode))
    throw Error(std::string(what) + ": " + path + ": is " + FileKindName(st.st_mode) +
                "; refusing to replace it with a regular file (give another path)");
  return true;
}

// fsync of an existing file (`path` is opened read-only; Linux reports writeback errors of
// the file to the first fsync after them, whichever descriptor it uses).
inline void SyncFile(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NOFOLLOW);
  if (fd < 0) throw Error("cannot open " + path + " to sync it: " + std::strerror(errno));
  const bool ok = ::fsync(fd) == 0;
  const int err = errno;
  ::close(fd);
  if (!ok) throw Error("cannot sync " + path + " to disk: " + std::strerror(err));
}

// Starts writing `path`'s dirty pages to disk without waiting, so that the SyncFile of many
// files that follows overlaps their writes (a no-op where unsupported).
inline void StartWriteback(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NOFOLLOW);
  if (fd < 0) return;
  ::sync_file_range(fd, 0, 0, SYNC_FILE_RANGE_WRITE);
  ::close(fd);
}

// fsync of the directory holding `path`, so that a rename into it survives a power cut.
inline void SyncParentDirectory(const std::string& path) {
  const std::filesystem::path parent = std::filesystem::path(path).parent_path();
  const std::string dir = parent.empty() ? std::string(".") : parent.string();
  const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) throw Error("cannot open directory " + dir + ": " + std::strerror(errno));
  const bool ok = ::fsync(fd) == 0 || errno == EINVAL;  // some filesystems cannot sync dirs
  const int err = errno;
  ::close(fd);
  if (!ok) throw Error("cannot sync directory " + dir + ": " + std::strerror(err));
}

// "write failed" with the reason; a full disk (or quota) says so in the words HDF5's errors use.
inline std::string WriteFailure(const std::string& path, int err) {
  const bool full = err == ENOSPC || err == EDQUOT;
  return std::string("write failed") + (full ? " (disk full)" : "") + ": " + path + ": " +
         std::strerror(err);
}

// Writes `bytes` to a new file `path` (created or truncated; never through a symbolic link),
// checking every write and the close, and syncs it to disk.
inline void WriteFileBytes(const std::string& path, std::string_view bytes) {
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC | O_NOFOLLOW, 0644);
  if (fd < 0) throw Error("cannot create " + path + ": " + std::strerror(errno));
  size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const int err = n < 0 ? errno : EIO;
      ::close(fd);
      throw Error(WriteFailure(path, err));
    }
    done += static_cast<size_t>(n);
  }
  const bool synced = ::fsync(fd) == 0;
  const int sync_err = errno;
  if (::close(fd) != 0 || !synced)
    throw Error(WriteFailure(path, synced ? errno : sync_err));
}

}  // namespace apb
