// The project's one place for HDF5: RAII handles and typed, shape-checked dataset and attribute
// helpers over the C API. Every failure throws apb::Error naming the file and the dataset.
//
// Integrity (docs/datasets.md): files are written in the HDF5 1.10 format, whose object
// headers, chunk indexes and superblock carry checksums that HDF5 verifies before decoding
// them, and every dataset carries the CRC-32C of its values (attribute `crc32c`; the root
// attribute `integrity` = "crc32c" says that all of them do). Readers require the stored type
// to be exactly the one asked for (no conversion), every chunk to be present and the storage
// to hold the declared extent before they allocate, and the CRC to match after reading.
// Files written by earlier apb versions (1.8 format, no CRCs) are still read; HDF5 decodes
// their unchecked metadata in a child process first, since libhdf5 1.10.8 can crash on it.
#pragma once

#include <hdf5.h>

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace apb::h5 {

using Shape = std::vector<hsize_t>;

std::string ShapeString(const Shape& shape);  // "(3 x 4)", "()" for a scalar

// An owned hid_t, closed by its closer (H5Fclose, H5Dclose, ...). Move-only.
class Id {
 public:
  using Closer = herr_t (*)(hid_t);
  Id() = default;
  Id(hid_t id, Closer closer) : id_(id), closer_(closer) {}
  Id(Id&& o) noexcept : id_(o.id_), closer_(o.closer_) { o.id_ = H5I_INVALID_HID; }
  Id& operator=(Id&& o) noexcept;
  Id(const Id&) = delete;
  Id& operator=(const Id&) = delete;
  ~Id() { Reset(); }
  hid_t get() const { return id_; }
  bool valid() const { return id_ >= 0; }
  // Closes and returns whether the closer succeeded (the id is released either way). A dataset
  // flushes its cached chunks here, so writers must call it and check.
  bool Close();
  // Closes ignoring the result: only for handles that wrote nothing, and destructors.
  void Reset() { Close(); }

 private:
  hid_t id_ = H5I_INVALID_HID;
  Closer closer_ = nullptr;
};

class File {
 public:
  // Refuses a `path` that is a symbolic link or not a regular file; truncates a regular one.
  static File Create(const std::string& path);
  // Both refuse anything but a regular file (a FIFO would block, a device never end).
  static File OpenReadOnly(const std::string& path);
  static File OpenReadWrite(const std::string& path);
  // A writable file that lives in memory only (the part of a checkpoint that one MPI rank sends
  // another); `name` stands for the path in errors. Image() is its bytes so far, and
  // OpenImage reads such bytes back (copied) as a read-only file.
  static File CreateInMemory(const std::string& name);
  static File OpenImage(std::span<const std::byte> image, const std::string& name);
  std::vector<std::byte> Image() const;
  File(File&&) noexcept = default;
  File& operator=(File&& o) noexcept;
  // A writable file not closed with Close() is closed here; a failure is printed and reported
  // to CloseFailures (common/atomic_file.h), so WriteAtomically does not rename the file.
  ~File();

  // Writes everything cached and closes the file, checking both (a full disk fails here,
  // naming the file). Read-only files are just closed. No use afterwards. Syncing the closed
  // file to disk is the caller's (WriteAtomically and DatasetWriter do).
  void Close();
  // Closes a file that is about to be deleted, ignoring any failure.
  void Abandon() noexcept { id_.Reset(); }

  const std::string& path() const { return path_; }
  hid_t id() const { return id_.get(); }
  // Whether every dataset carries a CRC (root attribute integrity = "crc32c").
  bool checksummed() const { return checksummed_; }

  // Whether every link of the slash-separated `name` exists ("a/b/c": a, a/b, a/b/c).
  bool Exists(const std::string& name) const;
  // Shape of dataset `name`; throws if it is missing or not a dataset.
  Shape DatasetShape(const std::string& name) const;

  // The names (no leading slash, in name order) of every dataset and every group in the file.
  void ListObjects(std::vector<std::string>* datasets, std::vector<std::string>* groups) const;
  // The element type of dataset `name` as the typed calls name it: "float32", "float64",
  // "int32", "int64", "uint8" or "uint64"; throws naming the stored type for any other.
  std::string ElementType(const std::string& name) const;

  // Writes dataset `name` (intermediate groups created) of `shape` from data (prod(shape)),
  // with its CRC.
  template <class T>
  void Write(const std::string& name, std::span<const T> data, const Shape& shape);
  // Reads dataset `name` into out, requiring exactly `shape` and the element type of T.
  template <class T>
  void Read(const std::string& name, const Shape& shape, std::span<T> out) const;
  // Reads a dataset of any shape (its storage checked before anything is allocated).
  template <class T>
  std::vector<T> ReadAll(const std::string& name, Shape* shape) const;

  // Attributes on an object (a group or dataset; "/" is the file).
  void WriteAttribute(const std::string& object, const std::string& attr, int64_t value);
  void WriteAttribute(const std::string& object, const std::string& attr,
                      const std::string& value);
  int64_t ReadIntAttribute(const std::string& object, const std::string& attr) const;
  std::string ReadStringAttribute(const std::string& object, const std::string& attr) const;
  bool HasAttribute(const std::string& object, const std::string& attr) const;

  // Throws apb::Error "hdf5: <file>: '<name>': <what>".
  [[noreturn]] void Fail(const std::string& name, const std::string& what) const;

  // For the integrity helpers (hdf5_integrity.h): dataset `name`, opened or failing by name.
  Id OpenDataset(const std::string& name) const;

 private:
  File(std::string path, Id id, bool writable);
  void CloseInDestructor() noexcept;
  void CreateParents(const std::string& name);
  Id OpenAttribute(const std::string& object, const std::string& attr) const;

  std::string path_;
  Id id_;
  bool writable_ = false, checksummed_ = false;
};

}  // namespace apb::h5
