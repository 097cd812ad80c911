#include "storage/hdf5.h"

#include <algorithm>
#include <filesystem>

#include "common/error.h"

namespace apb::h5 {
namespace {

// HDF5 prints its error stack to stderr by default; we report through apb::Error instead.
void SilenceHdf5() {
  static const bool silenced = [] {
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
    return true;
  }();
  (void)silenced;
}

template <class T>
hid_t NativeType();
template <> hid_t NativeType<float>() { return H5T_NATIVE_FLOAT; }
template <> hid_t NativeType<double>() { return H5T_NATIVE_DOUBLE; }
template <> hid_t NativeType<int32_t>() { return H5T_NATIVE_INT32; }
template <> hid_t NativeType<int64_t>() { return H5T_NATIVE_INT64; }
template <> hid_t NativeType<uint8_t>() { return H5T_NATIVE_UINT8; }
template <> hid_t NativeType<uint64_t>() { return H5T_NATIVE_UINT64; }

hsize_t Count(const Shape& shape) {
  hsize_t n = 1;
  for (hsize_t d : shape) n *= d;
  return n;
}

// Chunks of whole leading-dimension slices, at most about 1 MiB each.
Shape ChunkShape(const Shape& shape, size_t elem_bytes) {
  Shape chunk = shape;
  if (chunk.empty()) return chunk;
  const hsize_t row = std::max<hsize_t>(1, Count(shape) / std::max<hsize_t>(1, shape[0]));
  const hsize_t rows = std::max<hsize_t>(1, (hsize_t{1} << 20) / (row * elem_bytes));
  chunk[0] = std::max<hsize_t>(1, std::min(shape[0], rows));
  return chunk;
}

}  // namespace

std::string ShapeString(const Shape& shape) {
  std::string s = "(";
  for (size_t i = 0; i < shape.size(); ++i) {
    if (i > 0) s += " x ";
    s += std::to_string(shape[i]);
  }
  return s + ")";
}

Id& Id::operator=(Id&& o) noexcept {
  if (this != &o) {
    Reset();
    id_ = o.id_;
    closer_ = o.closer_;
    o.id_ = H5I_INVALID_HID;
  }
  return *this;
}

void Id::Reset() {
  if (id_ >= 0 && closer_ != nullptr) closer_(id_);
  id_ = H5I_INVALID_HID;
}

File File::Create(const std::string& path) {
  SilenceHdf5();
  hid_t id = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
  if (id < 0) throw Error("hdf5: " + path + ": cannot create file");
  return File(path, Id(id, H5Fclose));
}

File File::OpenReadOnly(const std::string& path) {
  SilenceHdf5();
  if (!std::filesystem::exists(path)) throw Error("hdf5: " + path + ": no such file");
  hid_t id = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  if (id < 0) throw Error("hdf5: " + path + ": cannot open (not an HDF5 file, or corrupt)");
  return File(path, Id(id, H5Fclose));
}

File File::OpenReadWrite(const std::string& path) {
  SilenceHdf5();
  if (!std::filesystem::exists(path)) throw Error("hdf5: " + path + ": no such file");
  hid_t id = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  if (id < 0) throw Error("hdf5: " + path + ": cannot open for writing");
  return File(path, Id(id, H5Fclose));
}

void File::Fail(const std::string& name, const std::string& what) const {
  throw Error("hdf5: " + path_ + ": '" + name + "': " + what);
}

bool File::Exists(const std::string& name) const {
  size_t pos = name[0] == '/' ? 1 : 0;
  while (true) {
    const size_t slash = name.find('/', pos);
    const std::string prefix = name.substr(0, slash);
    if (!prefix.empty() && prefix != "/" &&
        H5Lexists(id(), prefix.c_str(), H5P_DEFAULT) <= 0) {
      return false;
    }
    if (slash == std::string::npos) return true;
    pos = slash + 1;
  }
}

void File::CreateParents(const std::string& name) {
  size_t pos = name[0] == '/' ? 1 : 0;
  for (size_t slash; (slash = name.find('/', pos)) != std::string::npos; pos = slash + 1) {
    const std::string prefix = name.substr(0, slash);
    if (H5Lexists(id(), prefix.c_str(), H5P_DEFAULT) > 0) continue;
    Id group(H5Gcreate2(id(), prefix.c_str(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose);
    if (!group.valid()) Fail(prefix, "cannot create group");
  }
}

Id File::OpenDataset(const std::string& name) const {
  if (!Exists(name)) Fail(name, "dataset missing");
  Id ds(H5Dopen2(id(), name.c_str(), H5P_DEFAULT), H5Dclose);
  if (!ds.valid()) Fail(name, "not a dataset, or corrupt");
  return ds;
}

Shape File::DatasetShape(const std::string& name) const {
  Id ds = OpenDataset(name);
  Id space(H5Dget_space(ds.get()), H5Sclose);
  const int rank = space.valid() ? H5Sget_simple_extent_ndims(space.get()) : -1;
  if (rank < 0) Fail(name, "cannot read the dataset's shape");
  Shape shape(rank);
  H5Sget_simple_extent_dims(space.get(), shape.data(), nullptr);
  return shape;
}

template <class T>
void File::Write(const std::string& name, std::span<const T> data, const Shape& shape) {
  if (data.size() != Count(shape)) {
    Fail(name, "write of " + std::to_string(data.size()) + " values as shape " +
                   ShapeString(shape));
  }
  CreateParents(name);
  Id space(H5Screate_simple(static_cast<int>(shape.size()), shape.data(), nullptr), H5Sclose);
  Id plist(H5Pcreate(H5P_DATASET_CREATE), H5Pclose);
  if (Count(shape) > 0 && !shape.empty()) {
    const Shape chunk = ChunkShape(shape, sizeof(T));
    H5Pset_chunk(plist.get(), static_cast<int>(chunk.size()), chunk.data());
    H5Pset_fletcher32(plist.get());
  }
  Id ds(H5Dcreate2(id(), name.c_str(), NativeType<T>(), space.get(), H5P_DEFAULT, plist.get(),
                   H5P_DEFAULT),
        H5Dclose);
  if (!ds.valid()) Fail(name, "cannot create dataset (exists already?)");
  if (Count(shape) > 0 &&
      H5Dwrite(ds.get(), NativeType<T>(), H5S_ALL, H5S_ALL, H5P_DEFAULT, data.data()) < 0) {
    Fail(name, "write failed");
  }
}

template <class T>
void File::Read(const std::string& name, const Shape& shape, std::span<T> out) const {
  const Shape actual = DatasetShape(name);
  if (actual != shape) {
    Fail(name, "shape " + ShapeString(actual) + ", expected " + ShapeString(shape));
  }
  if (out.size() != Count(shape)) Fail(name, "output buffer size does not match the shape");
  Id ds = OpenDataset(name);
  if (Count(shape) > 0 &&
      H5Dread(ds.get(), NativeType<T>(), H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()) < 0) {
    Fail(name, "read failed (checksum mismatch or corrupt data)");
  }
}

template <class T>
std::vector<T> File::ReadAll(const std::string& name, Shape* shape) const {
  Shape actual = DatasetShape(name);
  std::vector<T> out(Count(actual));
  Read<T>(name, actual, std::span<T>(out));
  if (shape != nullptr) *shape = std::move(actual);
  return out;
}

#define APB_H5_INSTANTIATE(T)                                                              \
  template void File::Write<T>(const std::string&, std::span<const T>, const Shape&);     \
  template void File::Read<T>(const std::string&, const Shape&, std::span<T>) const;      \
  template std::vector<T> File::ReadAll<T>(const std::string&, Shape*) const;
APB_H5_INSTANTIATE(float)
APB_H5_INSTANTIATE(double)
APB_H5_INSTANTIATE(int32_t)
APB_H5_INSTANTIATE(int64_t)
APB_H5_INSTANTIATE(uint8_t)
APB_H5_INSTANTIATE(uint64_t)
#undef APB_H5_INSTANTIATE

}  // namespace apb::h5
