// HDF5 pieces that hdf5.h does not wrap: extendible (chunked, unlimited) datasets that grow
// by appending rows and keep a running CRC-32C of their values, optional shuffle + deflate
// compression and Fletcher-32 checksum, a bool type that h5py reads as numpy bool, double and
// variable-length text attributes, overwriting attributes, and dtype and filter inspection.
// Errors throw apb::Error through File::Fail, naming the file and dataset.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "storage/hdf5.h"

namespace apb::h5 {

// Element types of the dataset files. kBool is an HDF5 enum {FALSE=0, TRUE=1} over int8,
// which is how h5py stores numpy bool (D4RL's terminals/timeouts); in memory one uint8 0/1.
enum class DType { kFloat32, kInt32, kInt64, kBool, kOther };

const char* DTypeName(DType t);
size_t DTypeBytes(DType t);

struct AppendOptions {
  int64_t chunk_rows = 16384;  // rows per chunk (and per buffered write)
  int deflate_level = 0;       // 0: no compression; 1..9: gzip level
  bool shuffle = false;        // byte shuffle before deflate (helps floats)
  bool fletcher32 = false;     // per-chunk checksum: flipped bytes fail on read (~130 MiB/s)
};

// A dataset of shape (rows) or (rows x cols) whose first dimension grows without limit.
class AppendableDataset {
 public:
  AppendableDataset() = default;
  // cols == 0: one-dimensional.
  static AppendableDataset Create(File& file, const std::string& name, DType type, int64_t cols,
                                  const AppendOptions& options);
  // Opens an existing one, checking its type and column count.
  static AppendableDataset Open(File& file, const std::string& name, DType type, int64_t cols);

  // Writes `rows` rows from data ((rows x cols) of the element type) at the end.
  void Append(const void* data, int64_t rows);
  // Stores the CRC of all rows written (the previous ones' included, see set_crc) as the
  // dataset's `crc32c` attribute.
  void WriteChecksum();
  // The CRC of the rows already in an opened dataset (its reader verified them).
  void set_crc(uint32_t crc) { crc_ = crc; }
  // Closes the dataset, flushing its cached chunks; throws naming it on failure.
  void Close();
  // Shrinks or grows the first dimension (used to drop rows past the last committed count).
  void Resize(int64_t rows);
  int64_t rows() const { return rows_; }
  bool valid() const { return ds_.valid(); }

 private:
  // What Create and Open share: the identity and the in-memory element type.
  AppendableDataset(const File& file, const std::string& name, DType type, int64_t cols);

  const File* file_ = nullptr;
  std::string name_;
  Id ds_, mem_type_;
  DType type_ = DType::kFloat32;
  int64_t cols_ = 0, rows_ = 0;
  uint32_t crc_ = 0;
};

// The element type of dataset `name` (kOther for anything else); throws if it is missing.
DType DatasetDType(const File& file, const std::string& name);
// The filters of dataset `name` as AppendOptions (chunk_rows: its chunk's first dimension, 0 if
// not chunked); throws naming the dataset for a filter other than shuffle, deflate, Fletcher-32.
AppendOptions DatasetFilters(const File& file, const std::string& name);
// Throws unless dataset `name` is stored exactly as `type` (little-endian; bool: the enum
// above), naming what it is instead.
void RequireDType(const File& file, const std::string& name, DType type);
// Reads dataset `name`, of exactly `type` and `shape`, into `out` (resized only after its
// storage has been checked against the shape) and verifies its checksum and, for bool, that
// every value is 0 or 1. T: float (kFloat32), int64_t (kInt64), uint8_t (kBool).
template <class T>
void ReadTyped(const File& file, const std::string& name, DType type, const Shape& shape,
               std::vector<T>* out);
// Reads a whole dataset of the given type into out (prod(shape) elements of DTypeBytes),
// with the checks of ReadTyped.
void ReadRaw(const File& file, const std::string& name, DType type, void* out);

void WriteDoubleAttribute(File& file, const std::string& object, const std::string& attr,
                          double value);
double ReadDoubleAttribute(const File& file, const std::string& object,
                           const std::string& attr);
// A variable-length UTF-8 string attribute (h5py reads it as str, a fixed-length one as bytes).
void WriteTextAttribute(File& file, const std::string& object, const std::string& attr,
                        const std::string& value);
// Like File::WriteAttribute, but replaces an existing attribute of that name.
void SetIntAttribute(File& file, const std::string& object, const std::string& attr,
                     int64_t value);
void SetStringAttribute(File& file, const std::string& object, const std::string& attr,
                        const std::string& value);
// Writes every cached object of the file to disk.
void Flush(const File& file);

}  // namespace apb::h5
