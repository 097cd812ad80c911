// Scalar attributes of File (see hdf5.h): int64 and strings (written fixed-length; read either
// way, h5py writes variable-length ones). Readers check the
// class, that the attribute holds one value, and bound string lengths before allocating.
#include <algorithm>

#include "storage/hdf5.h"

namespace apb::h5 {
namespace {

constexpr size_t kMaxStringBytes = size_t{1} << 24;  // 16 MiB: far above any config text

}  // namespace

bool File::HasAttribute(const std::string& object, const std::string& attr) const {
  if (object != "/" && !Exists(object)) return false;
  return H5Aexists_by_name(id(), object.c_str(), attr.c_str(), H5P_DEFAULT) > 0;
}

Id File::OpenAttribute(const std::string& object, const std::string& attr) const {
  if (object != "/" && !Exists(object)) Fail(object, "object missing");
  const htri_t exists = H5Aexists_by_name(id(), object.c_str(), attr.c_str(), H5P_DEFAULT);
  if (exists <= 0) Fail(object, "attribute '" + attr + "' missing");
  Id a(H5Aopen_by_name(id(), object.c_str(), attr.c_str(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
  if (!a.valid()) Fail(object, "cannot open attribute '" + attr + "'");
  Id space(H5Aget_space(a.get()), H5Sclose);
  if (!space.valid() || H5Sget_simple_extent_npoints(space.get()) != 1)
    Fail(object, "attribute '" + attr + "' is not a single value");
  return a;
}

void File::WriteAttribute(const std::string& object, const std::string& attr, int64_t value) {
  Id space(H5Screate(H5S_SCALAR), H5Sclose);
  Id a(H5Acreate_by_name(id(), object.c_str(), attr.c_str(), H5T_STD_I64LE, space.get(),
                         H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
       H5Aclose);
  if (!a.valid() || H5Awrite(a.get(), H5T_NATIVE_INT64, &value) < 0 || !a.Close()) {
    Fail(object, "cannot write attribute '" + attr + "'");
  }
}

void File::WriteAttribute(const std::string& object, const std::string& attr,
                          const std::string& value) {
  Id type(H5Tcopy(H5T_C_S1), H5Tclose);
  H5Tset_size(type.get(), std::max<size_t>(1, value.size()));
  H5Tset_strpad(type.get(), H5T_STR_NULLPAD);
  Id space(H5Screate(H5S_SCALAR), H5Sclose);
  Id a(H5Acreate_by_name(id(), object.c_str(), attr.c_str(), type.get(), space.get(),
                         H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
       H5Aclose);
  std::string padded = value.empty() ? std::string(1, '\0') : value;
  if (!a.valid() || H5Awrite(a.get(), type.get(), padded.data()) < 0 || !a.Close()) {
    Fail(object, "cannot write attribute '" + attr + "'");
  }
}

int64_t File::ReadIntAttribute(const std::string& object, const std::string& attr) const {
  Id a = OpenAttribute(object, attr);
  Id type(H5Aget_type(a.get()), H5Tclose);
  if (H5Tget_class(type.get()) != H5T_INTEGER || H5Tget_size(type.get()) > 8)
    Fail(object, "attribute '" + attr + "' is not an integer of at most 64 bits");
  int64_t value = 0;
  if (H5Aread(a.get(), H5T_NATIVE_INT64, &value) < 0) {
    Fail(object, "cannot read attribute '" + attr + "' (out of the int64 range?)");
  }
  return value;
}

std::string File::ReadStringAttribute(const std::string& object,
                                      const std::string& attr) const {
  Id a = OpenAttribute(object, attr);
  Id type(H5Aget_type(a.get()), H5Tclose);
  if (H5Tget_class(type.get()) != H5T_STRING) Fail(object, "attribute '" + attr + "' is not a string");
  if (H5Tis_variable_str(type.get()) > 0) {  // h5py's str attributes
    Id mem(H5Tcopy(H5T_C_S1), H5Tclose);
    H5Tset_size(mem.get(), H5T_VARIABLE);
    H5Tset_cset(mem.get(), H5Tget_cset(type.get()));
    char* text = nullptr;
    if (H5Aread(a.get(), mem.get(), &text) < 0) Fail(object, "cannot read attribute '" + attr + "'");
    std::string value = text != nullptr ? text : "";
    H5free_memory(text);
    if (value.size() > kMaxStringBytes) Fail(object, "attribute '" + attr + "' is too long");
    return value;
  }
  const size_t size = H5Tget_size(type.get());
  if (size == 0 || size > kMaxStringBytes)
    Fail(object, "attribute '" + attr + "' declares " + std::to_string(size) +
                     " bytes (corrupt)");
  std::string value(size, '\0');
  if (H5Aread(a.get(), type.get(), value.data()) < 0) {
    Fail(object, "cannot read attribute '" + attr + "'");
  }
  value.resize(value.find('\0') == std::string::npos ? size : value.find('\0'));
  return value;
}

}  // namespace apb::h5
