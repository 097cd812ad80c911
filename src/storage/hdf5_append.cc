#include "storage/hdf5_append.h"

#include <algorithm>

#include "common/error.h"

namespace apb::h5 {
namespace {

// A fresh memory/file type id for `t` (bool: the h5py-compatible enum).
Id MakeType(DType t) {
  switch (t) {
    case DType::kFloat32: return Id(H5Tcopy(H5T_NATIVE_FLOAT), H5Tclose);
    case DType::kInt32: return Id(H5Tcopy(H5T_NATIVE_INT32), H5Tclose);
    case DType::kInt64: return Id(H5Tcopy(H5T_NATIVE_INT64), H5Tclose);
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
  if (H5Tget_class(type) != H5T_ENUM || H5Tget_size(type) != 1 || H5Tget_nmembers(type) != 2)
    return false;
  int8_t v0 = -1, v1 = -1;
  H5Tget_member_value(type, 0, &v0);
  H5Tget_member_value(type, 1, &v1);
  return v0 == 0 && v1 == 1;
}

DType Classify(hid_t type) {
  const H5T_class_t c = H5Tget_class(type);
  const size_t size = H5Tget_size(type);
  if (c == H5T_FLOAT && size == 4) return DType::kFloat32;
  if (c == H5T_INTEGER && H5Tget_sign(type) == H5T_SGN_2 && size == 4) return DType::kInt32;
  if (c == H5T_INTEGER && H5Tget_sign(type) == H5T_SGN_2 && size == 8) return DType::kInt64;
  if (IsBoolEnum(type)) return DType::kBool;
  return DType::kOther;
}

Id OpenDs(const File& file, const std::string& name) {
  if (!file.Exists(name)) file.Fail(name, "dataset missing");
  Id ds(H5Dopen2(file.id(), name.c_str(), H5P_DEFAULT), H5Dclose);
  if (!ds.valid()) file.Fail(name, "not a dataset, or corrupt");
  return ds;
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
  d.ds_ = Id(H5Dcreate2(file.id(), name.c_str(), d.mem_type_.get(), space.get(), H5P_DEFAULT,
                        plist.get(), H5P_DEFAULT),
             H5Dclose);
  if (!d.ds_.valid()) file.Fail(name, "cannot create appendable dataset (exists already?)");
  return d;
}

AppendableDataset AppendableDataset::Open(File& file, const std::string& name, DType type,
                                          int64_t cols) {
  if (DatasetDType(file, name) != type)
    file.Fail(name, std::string("dtype is not ") + DTypeName(type));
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
    file_->Fail(name_, "append write failed");
}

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
  Id ds = OpenDs(file, name);
  Id mem = MakeType(type);
  const Shape shape = file.DatasetShape(name);
  hsize_t n = 1;
  for (hsize_t d : shape) n *= d;
  if (n > 0 && H5Dread(ds.get(), mem.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, out) < 0)
    file.Fail(name, "read failed (checksum mismatch or corrupt data)");
}

void WriteDoubleAttribute(File& file, const std::string& object, const std::string& attr,
                          double value) {
  if (H5Aexists_by_name(file.id(), object.c_str(), attr.c_str(), H5P_DEFAULT) > 0)
    H5Adelete_by_name(file.id(), object.c_str(), attr.c_str(), H5P_DEFAULT);
  Id space(H5Screate(H5S_SCALAR), H5Sclose);
  Id a(H5Acreate_by_name(file.id(), object.c_str(), attr.c_str(), H5T_IEEE_F64LE, space.get(),
                         H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
       H5Aclose);
  if (!a.valid() || H5Awrite(a.get(), H5T_NATIVE_DOUBLE, &value) < 0)
    file.Fail(object, "cannot write attribute '" + attr + "'");
}

double ReadDoubleAttribute(const File& file, const std::string& object,
                           const std::string& attr) {
  if (H5Aexists_by_name(file.id(), object.c_str(), attr.c_str(), H5P_DEFAULT) <= 0)
    file.Fail(object, "attribute '" + attr + "' missing");
  Id a(H5Aopen_by_name(file.id(), object.c_str(), attr.c_str(), H5P_DEFAULT, H5P_DEFAULT),
       H5Aclose);
  Id type(H5Aget_type(a.get()), H5Tclose);
  if (!type.valid() || H5Tget_class(type.get()) != H5T_FLOAT)
    file.Fail(object, "attribute '" + attr + "' is not a float");
  double value = 0.0;
  if (H5Aread(a.get(), H5T_NATIVE_DOUBLE, &value) < 0)
    file.Fail(object, "cannot read attribute '" + attr + "'");
  return value;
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
  if (H5Fflush(file.id(), H5F_SCOPE_GLOBAL) < 0) file.Fail("/", "flush failed");
}

}  // namespace apb::h5
