#include "storage/hdf5.h"

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <exception>

#include "common/atomic_file.h"
#include "common/error.h"
#include "common/file_checks.h"
#include "storage/crc32c.h"
#include "storage/hdf5_integrity.h"

namespace apb::h5 {
namespace {

hsize_t Count(const Shape& shape) {
  hsize_t n = 1;
  for (hsize_t d : shape) n *= d;
  return n;
}

// For each element type: its native memory type, what apb stores (the little-endian standard
// type, the native one on x86-64), and its name in errors.
template <class T>
struct Stored;
#define APB_H5_STORED(T, MEM, FILE, NAME)          \
  template <>                                      \
  struct Stored<T> {                               \
    static hid_t Mem() { return MEM; }             \
    static hid_t File() { return FILE; }           \
    static constexpr const char* kName = NAME;     \
  };
APB_H5_STORED(float, H5T_NATIVE_FLOAT, H5T_IEEE_F32LE, "float32")
APB_H5_STORED(double, H5T_NATIVE_DOUBLE, H5T_IEEE_F64LE, "float64")
APB_H5_STORED(int32_t, H5T_NATIVE_INT32, H5T_STD_I32LE, "int32")
APB_H5_STORED(int64_t, H5T_NATIVE_INT64, H5T_STD_I64LE, "int64")
APB_H5_STORED(uint8_t, H5T_NATIVE_UINT8, H5T_STD_U8LE, "uint8")
APB_H5_STORED(uint64_t, H5T_NATIVE_UINT64, H5T_STD_U64LE, "uint64")
#undef APB_H5_STORED

// The 1.10 file format: checksummed object headers, chunk indexes and superblock.
Id CreateAccessList() {
  Id fapl(H5Pcreate(H5P_FILE_ACCESS), H5Pclose);
  if (!fapl.valid() || H5Pset_libver_bounds(fapl.get(), H5F_LIBVER_V110, H5F_LIBVER_LATEST) < 0)
    throw Error("hdf5: cannot set up the file format");
  return fapl;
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

bool Id::Close() {
  const bool ok = id_ < 0 || closer_ == nullptr || closer_(id_) >= 0;
  id_ = H5I_INVALID_HID;
  return ok;
}

File::File(std::string path, Id id, bool writable)
    : path_(std::move(path)), id_(std::move(id)), writable_(writable) {}

File& File::operator=(File&& o) noexcept {
  if (this != &o) {
    CloseInDestructor();
    path_ = std::move(o.path_);
    id_ = std::move(o.id_);
    writable_ = o.writable_;
    checksummed_ = o.checksummed_;
  }
  return *this;
}

File::~File() { CloseInDestructor(); }

void File::CloseInDestructor() noexcept {
  if (!id_.valid()) return;
  if (!writable_) {
    id_.Reset();
    return;
  }
  // while an exception unwinds, that exception is the report; otherwise nobody would know
  if (!id_.Close() && std::uncaught_exceptions() == 0) {
    std::fprintf(stderr, "apb: hdf5: %s: closing the file failed (disk full?)\n", path_.c_str());
    CloseFailures::Report(path_, "H5Fclose failed (disk full?)");
  }
}

void File::Close() {
  if (!id_.valid()) return;
  if (writable_ && H5Fflush(id(), H5F_SCOPE_LOCAL) < 0) {
    id_.Close();  // what it can; the caller removes the file
    Fail("/", "write failed (disk full?)");
  }
  if (!id_.Close()) Fail("/", "closing the file failed (disk full?)");
}

File File::Create(const std::string& path) {
  SetUpHdf5();
  if (RequireReplaceable(path, "hdf5")) std::remove(path.c_str());
  Id fapl = CreateAccessList();
  hid_t id = H5Fcreate(path.c_str(), H5F_ACC_EXCL, H5P_DEFAULT, fapl.get());
  if (id < 0) throw Error("hdf5: " + path + ": cannot create file");
  File f(path, Id(id, H5Fclose), true);
  f.WriteAttribute("/", "integrity", std::string(kIntegrity));
  f.checksummed_ = true;
  return f;
}

File File::OpenReadOnly(const std::string& path) {
  SetUpHdf5();
  RequireRegularFile(path, "hdf5");
  ProbeIfUnchecked(path);
  hid_t id = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  if (id < 0) throw Error("hdf5: " + path + ": cannot open (not an HDF5 file, or corrupt)");
  File f(path, Id(id, H5Fclose), false);
  f.checksummed_ = ReadsAsChecksummed(f);
  return f;
}

File File::OpenReadWrite(const std::string& path) {
  SetUpHdf5();
  RequireRegularFile(path, "hdf5");
  ProbeIfUnchecked(path);
  hid_t id = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  if (id < 0) throw Error("hdf5: " + path + ": cannot open for writing");
  File f(path, Id(id, H5Fclose), true);
  f.checksummed_ = ReadsAsChecksummed(f);
  return f;
}

namespace {

// The library's default format: a 1.10 superblock marks a file open for writing, and the image
// of one (taken while it is open: it has no other life) would not open again. Parts live in
// memory and travel between ranks only; their values keep their CRCs.
Id InMemoryAccessList() {
  Id fapl(H5Pcreate(H5P_FILE_ACCESS), H5Pclose);
  if (!fapl.valid() || H5Pset_fapl_core(fapl.get(), 1 << 20, /*backing_store=*/0) < 0)
    throw Error("hdf5: cannot set up an in-memory file");
  return fapl;
}

// What HDF5 calls an in-memory file: unique among the open ones, and no path (HDF5 looks at
// the directories of a path even with no file behind it).
std::string InMemoryName() {
  static std::atomic<uint64_t> count{0};
  return "apb-in-memory-" + std::to_string(count++);
}

}  // namespace

File File::CreateInMemory(const std::string& name) {
  SetUpHdf5();
  Id fapl = InMemoryAccessList();
  hid_t id = H5Fcreate(InMemoryName().c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, fapl.get());
  if (id < 0) throw Error("hdf5: " + name + ": cannot create an in-memory file");
  File f(name, Id(id, H5Fclose), true);
  f.WriteAttribute("/", "integrity", std::string(kIntegrity));
  f.checksummed_ = true;
  return f;
}

File File::OpenImage(std::span<const std::byte> image, const std::string& name) {
  SetUpHdf5();
  Id fapl = InMemoryAccessList();
  if (H5Pset_file_image(fapl.get(), const_cast<std::byte*>(image.data()), image.size()) < 0)
    throw Error("hdf5: " + name + ": cannot take the file's bytes");
  hid_t id = H5Fopen(InMemoryName().c_str(), H5F_ACC_RDONLY, fapl.get());
  if (id < 0) throw Error("hdf5: " + name + ": cannot open (not an HDF5 file, or corrupt)");
  File f(name, Id(id, H5Fclose), false);
  f.checksummed_ = ReadsAsChecksummed(f);
  return f;
}

std::vector<std::byte> File::Image() const {
  if (H5Fflush(id(), H5F_SCOPE_LOCAL) < 0) Fail("/", "cannot flush the file");
  const ssize_t size = H5Fget_file_image(id(), nullptr, 0);
  if (size < 0) Fail("/", "cannot take the file's image");
  std::vector<std::byte> bytes(static_cast<size_t>(size));
  if (H5Fget_file_image(id(), bytes.data(), bytes.size()) != size)
    Fail("/", "cannot take the file's image");
  return bytes;
}

namespace {

struct Listing {
  hid_t file;
  std::vector<std::string>*datasets, *groups;
  bool failed = false;
};

herr_t ListOne(hid_t, const char* name, const H5L_info_t*, void* data) {
  auto* l = static_cast<Listing*>(data);
  Id obj(H5Oopen(l->file, name, H5P_DEFAULT), H5Oclose);
  if (!obj.valid()) {
    l->failed = true;
    return -1;
  }
  const H5I_type_t type = H5Iget_type(obj.get());
  if (type == H5I_DATASET) l->datasets->push_back(name);
  if (type == H5I_GROUP) l->groups->push_back(name);
  return 0;
}

}  // namespace

void File::ListObjects(std::vector<std::string>* datasets, std::vector<std::string>* groups) const {
  Listing l{id(), datasets, groups};
  if (H5Lvisit(id(), H5_INDEX_NAME, H5_ITER_INC, ListOne, &l) < 0 || l.failed)
    Fail("/", "cannot list the file's objects (corrupt?)");
}

std::string File::ElementType(const std::string& name) const {
  Id ds = OpenDataset(name);
  Id type(H5Dget_type(ds.get()), H5Tclose);
  if (!type.valid()) Fail(name, "cannot read the dataset's type");
  auto is = [&](hid_t t) { return H5Tequal(type.get(), t) > 0; };
  if (is(Stored<float>::File())) return Stored<float>::kName;
  if (is(Stored<double>::File())) return Stored<double>::kName;
  if (is(Stored<int32_t>::File())) return Stored<int32_t>::kName;
  if (is(Stored<int64_t>::File())) return Stored<int64_t>::kName;
  if (is(Stored<uint8_t>::File())) return Stored<uint8_t>::kName;
  if (is(Stored<uint64_t>::File())) return Stored<uint64_t>::kName;
  Fail(name, "stored as " + TypeDescription(type.get()) + ", which apb does not read");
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
    if (!group.valid() || !group.Close()) Fail(prefix, "cannot create group");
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
  return h5::DatasetShape(*this, name, ds.get());
}

template <class T>
void File::Write(const std::string& name, std::span<const T> data, const Shape& shape) {
  if (data.size() != Count(shape)) {
    Fail(name, "write of " + std::to_string(data.size()) + " values as shape " +
                   ShapeString(shape));
  }
  CreateParents(name);
  Id space(H5Screate_simple(static_cast<int>(shape.size()), shape.data(), nullptr), H5Sclose);
  Id ds(H5Dcreate2(id(), name.c_str(), Stored<T>::File(), space.get(), H5P_DEFAULT, H5P_DEFAULT,
                   H5P_DEFAULT),
        H5Dclose);
  if (!ds.valid()) Fail(name, "cannot create dataset (exists already?)");
  if (!data.empty() &&
      H5Dwrite(ds.get(), Stored<T>::Mem(), H5S_ALL, H5S_ALL, H5P_DEFAULT, data.data()) < 0) {
    Fail(name, "write failed (disk full?)");
  }
  WriteChecksum(*this, name, ds.get(), storage::Crc32c(0, data.data(), data.size_bytes()));
  if (!ds.Close()) Fail(name, "write failed when closing the dataset (disk full?)");
}

template <class T>
void File::Read(const std::string& name, const Shape& shape, std::span<T> out) const {
  Id ds = OpenDataset(name);
  const Shape actual = h5::DatasetShape(*this, name, ds.get());
  if (actual != shape) {
    Fail(name, "shape " + ShapeString(actual) + ", expected " + ShapeString(shape));
  }
  if (out.size() != Count(shape)) Fail(name, "output buffer size does not match the shape");
  RequireType(*this, name, ds.get(), Stored<T>::File(), Stored<T>::kName);
  RequireStorage(*this, name, ds.get(), out.size(), sizeof(T));
  ReadVerified(*this, name, ds.get(), Stored<T>::Mem(), out.data(), out.size_bytes());
}

template <class T>
std::vector<T> File::ReadAll(const std::string& name, Shape* shape) const {
  Id ds = OpenDataset(name);
  Shape actual = h5::DatasetShape(*this, name, ds.get());
  const hsize_t n = Count(actual);
  RequireType(*this, name, ds.get(), Stored<T>::File(), Stored<T>::kName);
  RequireStorage(*this, name, ds.get(), n, sizeof(T));  // before allocating
  std::vector<T> out;
  try {
    out.resize(n);
  } catch (const std::bad_alloc&) {
    Fail(name, "cannot allocate memory for " + ShapeString(actual) + " values");
  }
  ReadVerified(*this, name, ds.get(), Stored<T>::Mem(), out.data(), n * sizeof(T));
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
