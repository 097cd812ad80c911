#include "storage/hdf5_append.h"

#include <algorithm>
#include <new>

#include "common/error.h"
#include "storage/crc32c.h"
#include "storage/hdf5_integrity.h"

namespace apb::h5 {
namespace {

// A fresh type id for `t` (bool: the h5py-compatible enum): the little-endian file type, or
// the native memory type (the same on x86-64).
Id MakeType(DType t, bool file = false) {
  switch (t) {
    case DType::kFloat32: return Id(H5Tcopy(file ? H5T_IEEE_F32LE : H5T_NATIVE_FLOAT), H5Tclose);
    case DType::kInt32: return Id(H5Tcopy(file ? H5T_STD_I32LE : H5T_NATIVE_INT32), H5Tclose);
    case DType::kInt64: return Id(H5Tcopy(file ? H5T_STD_I64LE : H5T_NATIVE_INT64), H5Tclose);
    case DType::kBool: {
      Id e(H5Tenum_create(H5T_NATIVE_INT8), H5Tclose);
      const int8_t f = 0, t1 = 1;
      H5Tenum_insert(e.get(), "FALSE", &f);
      H5Tenum_insert(e.get(), "TRUE", &t1);
      return e;
    }
    case DType::kOther: break;
  }
  APB_CHECK(false);
  return Id();
}

bool IsBoolEnum(hid_t type) {
  if (H5Tget_class(type) != H5T_ENUM || H5Tget_size(type) != 1) return false;
  const Id canonical = MakeType(DType::kBool);
  return H5Tequal(type, canonical.get()) > 0;  // base int8, members FALSE=0, TRUE=1
}

// Exact matches only: a big-endian or half-precision float is kOther.
DType Classify(hid_t type) {
  if (H5Tequal(type, H5T_IEEE_F32LE) > 0) return DType::kFloat32;
  if (H5Tequal(type, H5T_STD_I32LE) > 0) return DType::kInt32;
  if (H5Tequal(type, H5T_STD_I64LE) > 0) return DType::kInt64;
  if (IsBoolEnum(type)) return DType::kBool;
  return DType::kOther;
}

Id OpenDs(const File& file, const std::string& name) { return file.OpenDataset(name); }

// Opens `name` after checking its exact type and that its storage holds `shape`.
Id OpenChecked(const File& file, const std::string& name, DType type, const Shape& shape) {
  Id ds = OpenDs(file, name);
  const Id want = MakeType(type, /*file=*/true);
  RequireType(file, name, ds.get(), want.get(), DTypeName(type));
  const Shape got = h5::DatasetShape(file, name, ds.get());
  if (got != shape)
    file.Fail(name, "shape " + ShapeString(got) + ", expected " + ShapeString(shape));
  hsize_t n = 1;
  for (hsize_t d : shape) n *= d;
  RequireStorage(file, name, ds.get(), n, DTypeBytes(type));
  return ds;
}

// Reads `n` values of `type` into out and checks the CRC (and that bools are 0 or 1).
void ReadOpened(const File& file, const std::string& name, DType type, hid_t ds, hsize_t n,
                void* out) {
  const Id mem = MakeType(type);
  ReadVerified(file, name, ds, mem.get(), out, n * DTypeBytes(type));
  if (type != DType::kBool) return;
  const auto* b = static_cast<const uint8_t*>(out);
  for (hsize_t i = 0; i < n; ++i)
    if (b[i] > 1) file.Fail(name, "value " + std::to_string(b[i]) + " at row " +
                                      std::to_string(i) + " is not a bool (0 or 1)");
}

}  // namespace

const char* DTypeName(DType t) {
  switch (t) {
    case DType::kFloat32: return "float32";
    case DType::kInt32: return "int32";
    case DType::kInt64: return "int64";
    case DType::kBool: return "bool";
    case DType::kOther: break;
  }
  return "other";
}

size_t DTypeBytes(DType t) {
  switch (t) {
    case DType::kFloat32: case DType::kInt32: return 4;
    case DType::kInt64: return 8;
    case DType::kBool: return 1;
    case DType::kOther: break;
  }
  return 0;
}

AppendableDataset::AppendableDataset(const File& file, const std::string& name, DType type,
                                     int64_t cols)
    : file_(&file), name_(name), mem_type_(MakeType(type)), type_(type), cols_(cols) {}

AppendableDataset AppendableDataset::Create(File& file, const std::string& name, DType type,
                                            int64_t cols, const AppendOptions& options) {
  if (options.chunk_rows < 1) file.Fail(name, "chunk_rows must be >= 1");
  if (options.deflate_level < 0 || options.deflate_level > 9)
    file.Fail(name, "deflate level must be in 0..9");
  const int rank = cols > 0 ? 2 : 1;
  const hsize_t dims[2] = {0, static_cast<hsize_t>(cols)};
  const hsize_t max_dims[2] = {H5S_UNLIMITED, static_cast<hsize_t>(cols)};
  const hsize_t chunk[2] = {static_cast<hsize_t>(options.chunk_rows),
                            static_cast<hsize_t>(std::max<int64_t>(cols, 1))};
  Id space(H5Screate_simple(rank, dims, max_dims), H5Sclose);
  Id plist(H5Pcreate(H5P_DATASET_CREATE), H5Pclose);
  H5Pset_chunk(plist.get(), rank, chunk);
  if (options.shuffle) H5Pset_shuffle(plist.get());
  if (options.deflate_level > 0) H5Pset_deflate(plist.get(), options.deflate_level);
  if (options.fletcher32) H5Pset_fletcher32(plist.get());
  AppendableDataset d(file, name, type, cols);
  const Id file_type = MakeType(type, /*file=*/true);
  d.ds_ = Id(H5Dcreate2(file.id(), name.c_str(), file_type.get(), space.get(), H5P_DEFAULT,
                        plist.get(), H5P_DEFAULT),
             H5Dclose);
  if (!d.ds_.valid()) file.Fail(name, "cannot create appendable dataset (exists already?)");
  return d;
}

AppendableDataset AppendableDataset::Open(File& file, const std::string& name, DType type,
                                          int64_t cols) {
  RequireDType(file, name, type);
  const Shape shape = file.DatasetShape(name);
  const Shape want_rank = cols > 0 ? Shape{0, 0} : Shape{0};
  if (shape.size() != want_rank.size() || (cols > 0 && shape[1] != static_cast<hsize_t>(cols)))
    file.Fail(name, "shape " + ShapeString(shape) + " does not have " + std::to_string(cols) +
                        " columns");
  AppendableDataset d(file, name, type, cols);
  d.ds_ = OpenDs(file, name);
  d.rows_ = static_cast<int64_t>(shape[0]);
  return d;
}

void AppendableDataset::Resize(int64_t rows) {
  const hsize_t dims[2] = {static_cast<hsize_t>(rows), static_cast<hsize_t>(cols_)};
  if (H5Dset_extent(ds_.get(), dims) < 0)
    file_->Fail(name_, "cannot resize (not an appendable dataset?)");
  rows_ = rows;
}

void AppendableDataset::Append(const void* data, int64_t rows) {
  if (rows <= 0) return;
  const int rank = cols_ > 0 ? 2 : 1;
  const int64_t start_row = rows_;
  Resize(rows_ + rows);
  Id file_space(H5Dget_space(ds_.get()), H5Sclose);
  const hsize_t start[2] = {static_cast<hsize_t>(start_row), 0};
  const hsize_t count[2] = {static_cast<hsize_t>(rows), static_cast<hsize_t>(cols_)};
  H5Sselect_hyperslab(file_space.get(), H5S_SELECT_SET, start, nullptr, count, nullptr);
  Id mem_space(H5Screate_simple(rank, count, nullptr), H5Sclose);
  if (H5Dwrite(ds_.get(), mem_type_.get(), mem_space.get(), file_space.get(), H5P_DEFAULT,
               data) < 0)
    file_->Fail(name_, "append write failed (disk full?)");
  crc_ = storage::Crc32c(crc_, data, rows * std::max<int64_t>(cols_, 1) * DTypeBytes(type_));
}

void AppendableDataset::WriteChecksum() { h5::WriteChecksum(*file_, name_, ds_.get(), crc_); }

void AppendableDataset::Close() {
  if (ds_.valid() && !ds_.Close())
    file_->Fail(name_, "write failed when closing the dataset (disk full?)");
}

void RequireDType(const File& file, const std::string& name, DType type) {
  Id ds = OpenDs(file, name);
  const Id want = MakeType(type, /*file=*/true);
  RequireType(file, name, ds.get(), want.get(), DTypeName(type));
}

template <class T>
void ReadTyped(const File& file, const std::string& name, DType type, const Shape& shape,
               std::vector<T>* out) {
  APB_CHECK(sizeof(T) == DTypeBytes(type));
  Id ds = OpenChecked(file, name, type, shape);
  hsize_t n = 1;
  for (hsize_t d : shape) n *= d;
  try {
    out->resize(n);
  } catch (const std::bad_alloc&) {
    file.Fail(name, "cannot allocate memory for " + ShapeString(shape) + " values");
  }
  ReadOpened(file, name, type, ds.get(), n, out->data());
}
template void ReadTyped<float>(const File&, const std::string&, DType, const Shape&,
                               std::vector<float>*);
template void ReadTyped<int64_t>(const File&, const std::string&, DType, const Shape&,
                                 std::vector<int64_t>*);
template void ReadTyped<uint8_t>(const File&, const std::string&, DType, const Shape&,
                                 std::vector<uint8_t>*);

DType DatasetDType(const File& file, const std::string& name) {
  Id ds = OpenDs(file, name);
  Id type(H5Dget_type(ds.get()), H5Tclose);
  if (!type.valid()) file.Fail(name, "cannot read the dataset's type");
  return Classify(type.get());
}

AppendOptions DatasetFilters(const File& file, const std::string& name) {
  Id ds = OpenDs(file, name);
  Id plist(H5Dget_create_plist(ds.get()), H5Pclose);
  if (!plist.valid()) file.Fail(name, "cannot read the dataset's creation properties");
  AppendOptions o;
  o.chunk_rows = 0;
  hsize_t chunk[H5S_MAX_RANK] = {};
  if (H5Pget_layout(plist.get()) == H5D_CHUNKED &&
      H5Pget_chunk(plist.get(), H5S_MAX_RANK, chunk) > 0)
    o.chunk_rows = static_cast<int64_t>(chunk[0]);
  const int n = H5Pget_nfilters(plist.get());
  for (int i = 0; i < n; ++i) {
    unsigned flags = 0, cd[8] = {};
    size_t cd_count = 8;
    char filter_name[64] = {};
    const H5Z_filter_t id = H5Pget_filter2(plist.get(), static_cast<unsigned>(i), &flags,
                                           &cd_count, cd, sizeof filter_name, filter_name,
                                           nullptr);
    if (id == H5Z_FILTER_SHUFFLE) {
      o.shuffle = true;
    } else if (id == H5Z_FILTER_DEFLATE && cd_count >= 1) {
      o.deflate_level = static_cast<int>(cd[0]);
    } else if (id == H5Z_FILTER_FLETCHER32) {
      o.fletcher32 = true;
    } else {
      file.Fail(name, "unsupported filter " + std::to_string(id) + " '" + filter_name + "'");
    }
  }
  return o;
}

void ReadRaw(const File& file, const std::string& name, DType type, void* out) {
  const Shape shape = file.DatasetShape(name);
  Id ds = OpenChecked(file, name, type, shape);
  hsize_t n = 1;
  for (hsize_t d : shape) n *= d;
  ReadOpened(file, name, type, ds.get(), n, out);
}

void WriteDoubleAttribute(File& file, const std::string& object, const std::string& attr,
                          double value) {
  if (H5Aexists_by_name(file.id(), object.c_str(), attr.c_str(), H5P_DEFAULT) > 0)
    H5Adelete_by_name(file.id(), object.c_str(), attr.c_str(), H5P_DEFAULT);
  Id space(H5Screate(H5S_SCALAR), H5Sclose);
  Id a(H5Acreate_by_name(file.id(), object.c_str(), attr.c_str(), H5T_IEEE_F64LE, space.get(),
                         H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
       H5Aclose);
  if (!a.valid() || H5Awrite(a.get(), H5T_NATIVE_DOUBLE, &value) < 0 || !a.Close())
    file.Fail(object, "cannot write attribute '" + attr + "'");
}

double ReadDoubleAttribute(const File& file, const std::string& object,
                           const std::string& attr) {
  if (H5Aexists_by_name(file.id(), object.c_str(), attr.c_str(), H5P_DEFAULT) <= 0)
    file.Fail(object, "attribute '" + attr + "' missing");
  Id a(H5Aopen_by_name(file.id(), object.c_str(), attr.c_str(), H5P_DEFAULT, H5P_DEFAULT),
       H5Aclose);
  Id type(H5Aget_type(a.get()), H5Tclose), space(H5Aget_space(a.get()), H5Sclose);
  if (!type.valid() || H5Tget_class(type.get()) != H5T_FLOAT || H5Tget_size(type.get()) > 8 ||
      !space.valid() || H5Sget_simple_extent_npoints(space.get()) != 1)
    file.Fail(object, "attribute '" + attr + "' is not one float");
  double value = 0.0;
  if (H5Aread(a.get(), H5T_NATIVE_DOUBLE, &value) < 0)
    file.Fail(object, "cannot read attribute '" + attr + "'");
  return value;
}

void WriteTextAttribute(File& file, const std::string& object, const std::string& attr,
                        const std::string& value) {
  if (H5Aexists_by_name(file.id(), object.c_str(), attr.c_str(), H5P_DEFAULT) > 0)
    H5Adelete_by_name(file.id(), object.c_str(), attr.c_str(), H5P_DEFAULT);
  Id type(H5Tcopy(H5T_C_S1), H5Tclose);
  H5Tset_size(type.get(), H5T_VARIABLE);
  H5Tset_cset(type.get(), H5T_CSET_UTF8);
  Id space(H5Screate(H5S_SCALAR), H5Sclose);
  Id a(H5Acreate_by_name(file.id(), object.c_str(), attr.c_str(), type.get(), space.get(),
                         H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
       H5Aclose);
  const char* text = value.c_str();
  if (!a.valid() || H5Awrite(a.get(), type.get(), &text) < 0 || !a.Close())
    file.Fail(object, "cannot write attribute '" + attr + "'");
}

void SetIntAttribute(File& file, const std::string& object, const std::string& attr,
                     int64_t value) {
  if (H5Aexists_by_name(file.id(), object.c_str(), attr.c_str(), H5P_DEFAULT) > 0)
    H5Adelete_by_name(file.id(), object.c_str(), attr.c_str(), H5P_DEFAULT);
  file.WriteAttribute(object, attr, value);
}

void SetStringAttribute(File& file, const std::string& object, const std::string& attr,
                        const std::string& value) {
  if (H5Aexists_by_name(file.id(), object.c_str(), attr.c_str(), H5P_DEFAULT) > 0)
    H5Adelete_by_name(file.id(), object.c_str(), attr.c_str(), H5P_DEFAULT);
  file.WriteAttribute(object, attr, value);
}

void Flush(const File& file) {
  if (H5Fflush(file.id(), H5F_SCOPE_GLOBAL) < 0) file.Fail("/", "flush failed (disk full?)");
}

}  // namespace apb::h5
