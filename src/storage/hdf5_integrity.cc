#include "storage/hdf5_integrity.h"

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <fstream>

#include "common/error.h"
#include "storage/crc32c.h"

namespace apb::h5 {
namespace {

constexpr const char* kChecksumAttr = "crc32c";
constexpr int kProbeSeconds = 60;

// Opens every attribute of `obj` and its type and dataspace, which decodes them.
bool DecodeAttributes(hid_t obj) {
  H5O_info_t info;
  if (H5Oget_info2(obj, &info, H5O_INFO_NUM_ATTRS) < 0) return false;
  for (hsize_t i = 0; i < info.num_attrs; ++i) {
    Id a(H5Aopen_by_idx(obj, ".", H5_INDEX_NAME, H5_ITER_NATIVE, i, H5P_DEFAULT, H5P_DEFAULT),
         H5Aclose);
    if (!a.valid()) return false;
    Id type(H5Aget_type(a.get()), H5Tclose), space(H5Aget_space(a.get()), H5Sclose);
    if (!type.valid() || !space.valid()) return false;
  }
  return true;
}

herr_t DecodeObject(hid_t root, const char* name, const H5O_info_t* info, void* ok) {
  Id obj(H5Oopen(root, name, H5P_DEFAULT), H5Oclose);
  bool good = obj.valid() && DecodeAttributes(obj.get());
  if (good && info->type == H5O_TYPE_DATASET) {
    Id type(H5Dget_type(obj.get()), H5Tclose), space(H5Dget_space(obj.get()), H5Sclose),
        plist(H5Dget_create_plist(obj.get()), H5Pclose);
    good = type.valid() && space.valid() && plist.valid();
  }
  if (!good) *static_cast<bool*>(ok) = false;
  return good ? 0 : 1;  // stop at the first failure
}

// Everything HDF5 decodes when apb reads the file: object headers, types, spaces, layouts.
bool DecodeEverything(const std::string& path) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  Id f(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
  if (!f.valid()) return false;
  bool ok = true;
  if (H5Ovisit2(f.get(), H5_INDEX_NAME, H5_ITER_NATIVE, DecodeObject, &ok, H5O_INFO_BASIC) < 0)
    return false;
  return ok;
}

// Superblock version 2 and later carry checksums and go with checksummed object headers.
bool HasChecksummedMetadata(const std::string& path) {
  static const char kSignature[8] = {'\211', 'H', 'D', 'F', '\r', '\n', '\032', '\n'};
  char head[9] = {};
  std::ifstream in(path, std::ios::binary);
  in.read(head, sizeof head);
  return in.gcount() == 9 && std::memcmp(head, kSignature, 8) == 0 &&
         static_cast<unsigned char>(head[8]) >= 2;
}

uint32_t ReadChecksum(const File& f, const std::string& name, hid_t ds) {
  Id a(H5Aopen(ds, kChecksumAttr, H5P_DEFAULT), H5Aclose);
  Id type(a.valid() ? H5Aget_type(a.get()) : H5I_INVALID_HID, H5Tclose);
  Id space(a.valid() ? H5Aget_space(a.get()) : H5I_INVALID_HID, H5Sclose);
  uint32_t crc = 0;
  if (!type.valid() || !space.valid() || H5Tget_class(type.get()) != H5T_INTEGER ||
      H5Tget_size(type.get()) != 4 || H5Sget_simple_extent_npoints(space.get()) != 1 ||
      H5Aread(a.get(), H5T_NATIVE_UINT32, &crc) < 0)
    f.Fail(name, std::string("attribute '") + kChecksumAttr + "' is not one uint32 (corrupt)");
  return crc;
}

}  // namespace

void SetUpHdf5() {
  static const bool done = [] {
    H5dont_atexit();  // fails harmlessly if the library is already up
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
    return true;
  }();
  (void)done;
}

void ProbeIfUnchecked(const std::string& path) {
  if (HasChecksummedMetadata(path)) return;
  std::fflush(nullptr);
  const pid_t pid = ::fork();
  if (pid < 0) return;  // cannot probe: read it as before
  if (pid == 0) {
    ::signal(SIGALRM, SIG_DFL);
    ::alarm(kProbeSeconds);
    ::_exit(DecodeEverything(path) ? 0 : 1);  // _exit: no exit handlers, no stdio flush
  }
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  if (!WIFSIGNALED(status)) return;  // a clean failure shows again when the caller opens it
  const int sig = WTERMSIG(status);
  throw Error("hdf5: " + path + ": corrupt: libhdf5 " +
              (sig == SIGALRM ? std::string("hangs")
                              : "crashes (signal " + std::to_string(sig) + ")") +
              " decoding its metadata, which carries no checksums (a file of an earlier apb "
              "or of another tool)");
}

bool ReadsAsChecksummed(const File& f) {
  if (!f.HasAttribute("/", "integrity")) return false;
  const std::string scheme = f.ReadStringAttribute("/", "integrity");
  if (scheme != kIntegrity)
    f.Fail("/", "attribute 'integrity' is '" + scheme + "'; this build knows '" + kIntegrity + "'");
  return true;
}

Shape DatasetShape(const File& f, const std::string& name, hid_t ds) {
  Id space(H5Dget_space(ds), H5Sclose);
  const int rank = space.valid() ? H5Sget_simple_extent_ndims(space.get()) : -1;
  if (rank < 0 || rank > H5S_MAX_RANK) f.Fail(name, "cannot read the dataset's shape");
  Shape shape(rank);
  if (rank > 0 && H5Sget_simple_extent_dims(space.get(), shape.data(), nullptr) < 0)
    f.Fail(name, "cannot read the dataset's shape");
  return shape;
}

std::string TypeDescription(hid_t type) {
  const size_t bits = 8 * H5Tget_size(type);
  const bool big = H5Tget_order(type) == H5T_ORDER_BE;
  switch (H5Tget_class(type)) {
    case H5T_FLOAT:
      return std::string(big ? "big-endian " : "") + "float" + std::to_string(bits);
    case H5T_INTEGER:
      return std::string(big ? "big-endian " : "") +
             (H5Tget_sign(type) == H5T_SGN_NONE ? "uint" : "int") + std::to_string(bits);
    case H5T_ENUM: return "an enum of " + std::to_string(H5Tget_nmembers(type)) + " members";
    case H5T_STRING: return "strings";
    case H5T_COMPOUND: return "a compound type";
    default: return "another type (class " + std::to_string(H5Tget_class(type)) + ")";
  }
}

void RequireType(const File& f, const std::string& name, hid_t ds, hid_t expected,
                 const std::string& expected_name) {
  Id type(H5Dget_type(ds), H5Tclose);
  if (!type.valid()) f.Fail(name, "cannot read the dataset's type");
  if (H5Tequal(type.get(), expected) <= 0)
    f.Fail(name, "stored as " + TypeDescription(type.get()) + ", expected " + expected_name +
                     " (nothing is converted)");
}

void RequireStorage(const File& f, const std::string& name, hid_t ds, hsize_t count,
                    size_t elem_bytes) {
  if (count == 0) return;
  Id plist(H5Dget_create_plist(ds), H5Pclose);
  if (!plist.valid()) f.Fail(name, "cannot read the dataset's creation properties");
  const long double need = static_cast<long double>(count) * elem_bytes;
  const hsize_t stored = H5Dget_storage_size(ds);
  hsize_t file_size = 0;
  if (H5Fget_filesize(f.id(), &file_size) < 0 || stored > file_size)
    f.Fail(name, "claims " + std::to_string(stored) + " bytes of storage in a file of " +
                     std::to_string(file_size) + " (corrupt)");
  long double can_hold = stored;
  const H5D_layout_t layout = H5Pget_layout(plist.get());
  if (layout == H5D_CHUNKED) {
    const Shape shape = DatasetShape(f, name, ds);
    Shape chunk(shape.size());
    if (H5Pget_chunk(plist.get(), static_cast<int>(chunk.size()), chunk.data()) < 0)
      f.Fail(name, "cannot read the chunk shape");
    long double expected = 1;
    for (size_t i = 0; i < shape.size(); ++i)
      expected *= chunk[i] == 0 ? 0 : (shape[i] + chunk[i] - 1) / chunk[i];
    hsize_t present = 0;
    Id space(H5Dget_space(ds), H5Sclose);
    if (H5Dget_num_chunks(ds, space.get(), &present) < 0 || present != expected)
      f.Fail(name, std::to_string(present) + " of " + std::to_string(static_cast<uint64_t>(expected)) +
                       " chunks are stored (a truncated file or a corrupt chunk index)");
    for (int i = 0, n = H5Pget_nfilters(plist.get()); i < n; ++i) {
      unsigned flags = 0, cd[8] = {};
      size_t cd_count = 8;
      const H5Z_filter_t id =
          H5Pget_filter2(plist.get(), i, &flags, &cd_count, cd, 0, nullptr, nullptr);
      if (id != H5Z_FILTER_FLETCHER32 && id != H5Z_FILTER_SHUFFLE) can_hold = stored * kMaxInflation;
    }
  } else if (layout == H5D_CONTIGUOUS && H5Dget_offset(ds) == HADDR_UNDEF) {
    f.Fail(name, "its data was never written (no storage allocated)");
  }
  if (need > can_hold)
    f.Fail(name, "declares " + std::to_string(count) + " values but stores only " +
                     std::to_string(stored) + " bytes (corrupt or truncated)");
}

void ReadVerified(const File& f, const std::string& name, hid_t ds, hid_t mem_type, void* out,
                  size_t bytes) {
  if (bytes > 0 && H5Dread(ds, mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, out) < 0)
    f.Fail(name, "read failed (checksum mismatch or corrupt data)");
  if (H5Aexists(ds, kChecksumAttr) <= 0) {
    if (f.checksummed()) f.Fail(name, std::string("checksum attribute '") + kChecksumAttr + "' missing");
    return;  // a file of an earlier apb
  }
  if (storage::Crc32c(0, out, bytes) != ReadChecksum(f, name, ds))
    f.Fail(name, "values do not match their crc32c checksum (corrupt data)");
}

void WriteChecksum(const File& f, const std::string& name, hid_t ds, uint32_t crc) {
  if (H5Aexists(ds, kChecksumAttr) > 0 && H5Adelete(ds, kChecksumAttr) < 0)
    f.Fail(name, "cannot replace its checksum");
  Id space(H5Screate(H5S_SCALAR), H5Sclose);
  Id a(H5Acreate2(ds, kChecksumAttr, H5T_STD_U32LE, space.get(), H5P_DEFAULT, H5P_DEFAULT),
       H5Aclose);
  if (!a.valid() || H5Awrite(a.get(), H5T_NATIVE_UINT32, &crc) < 0 || !a.Close())
    f.Fail(name, "cannot write its checksum (disk full?)");
}

}  // namespace apb::h5
