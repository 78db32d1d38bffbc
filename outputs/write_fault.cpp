#include "outputs/write_fault.hpp"

#include <fcntl.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/statvfs.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstddef>
#include <cstring>
#include <algorithm>
#include <limits>
#include <utility>
#include <vector>

namespace vcmap::out::fault {

// A POSIX file driver for the writers (HDF5's sec2 in essence) that can be detached from
// the disk: once detached, writes go to an in-memory overlay (reads see them), the file
// on disk is never written or truncated again, and so HDF5's close, which always
// flushes, succeeds without touching it. HDF5 offers no other way to give up a file.
struct DriverFile {
  H5FD_t pub;  // first: HDF5 casts between H5FD_t* and DriverFile*
  int fd = -1;
  haddr_t eoa = 0, eof = 0;
  dev_t dev = 0;
  ino_t ino = 0;
  bool detached = false;
  std::vector<std::pair<haddr_t, std::vector<unsigned char>>> overlay;  ///< writes after detaching
};

namespace {

herr_t push_errno(const char* func, const char* what, int err) {
  H5Epush2(H5E_DEFAULT, __FILE__, func, __LINE__, H5E_ERR_CLS, H5E_VFL, H5E_WRITEERROR,
           "%s, errno = %d, error message = '%s'", what, err, std::strerror(err));
  return -1;
}

H5FD_t* posix_open(const char* name, unsigned flags, hid_t, haddr_t maxaddr) {
  int o = O_CLOEXEC | ((flags & H5F_ACC_RDWR) ? O_RDWR : O_RDONLY);
  if (flags & H5F_ACC_TRUNC) o |= O_TRUNC;
  if (flags & H5F_ACC_CREAT) o |= O_CREAT;
  if (flags & H5F_ACC_EXCL) o |= O_EXCL;
  const int fd = ::open(name, o, 0666);
  if (fd < 0) {
    push_errno("posix_open", "unable to open file", errno);
    return nullptr;
  }
  struct stat st {};
  if (::fstat(fd, &st) != 0) {
    push_errno("posix_open", "unable to stat file", errno);
    ::close(fd);
    return nullptr;
  }
  auto* f = new DriverFile();
  f->fd = fd;
  f->eof = static_cast<haddr_t>(st.st_size);
  f->dev = st.st_dev;
  f->ino = st.st_ino;
  (void)maxaddr;
  return &f->pub;
}

herr_t posix_close(H5FD_t* file) {
  auto* f = reinterpret_cast<DriverFile*>(file);
  const int rc = f->fd >= 0 ? ::close(f->fd) : 0;
  const int err = errno;
  delete f;
  return rc == 0 ? 0 : push_errno("posix_close", "unable to close file", err);
}

int posix_cmp(const H5FD_t* a, const H5FD_t* b) {
  const auto* x = reinterpret_cast<const DriverFile*>(a);
  const auto* y = reinterpret_cast<const DriverFile*>(b);
  if (x->dev != y->dev) return x->dev < y->dev ? -1 : 1;
  if (x->ino != y->ino) return x->ino < y->ino ? -1 : 1;
  return 0;
}

herr_t posix_query(const H5FD_t*, unsigned long* flags) {
  *flags = H5FD_FEAT_AGGREGATE_METADATA | H5FD_FEAT_ACCUMULATE_METADATA | H5FD_FEAT_DATA_SIEVE |
           H5FD_FEAT_AGGREGATE_SMALLDATA | H5FD_FEAT_POSIX_COMPAT_HANDLE;
  return 0;
}

haddr_t posix_get_eoa(const H5FD_t* file, H5FD_mem_t) { return reinterpret_cast<const DriverFile*>(file)->eoa; }
herr_t posix_set_eoa(H5FD_t* file, H5FD_mem_t, haddr_t addr) {
  reinterpret_cast<DriverFile*>(file)->eoa = addr;
  return 0;
}
haddr_t posix_get_eof(const H5FD_t* file, H5FD_mem_t) { return reinterpret_cast<const DriverFile*>(file)->eof; }

herr_t posix_get_handle(H5FD_t* file, hid_t, void** handle) {
  *handle = &reinterpret_cast<DriverFile*>(file)->fd;
  return 0;
}

herr_t posix_read(H5FD_t* file, H5FD_mem_t, hid_t, haddr_t addr, size_t size, void* buf) {
  auto* f = reinterpret_cast<DriverFile*>(file);
  auto* out = static_cast<unsigned char*>(buf);
  std::size_t done = 0;
  while (done < size) {
    const ssize_t n = ::pread(f->fd, out + done, size - done, static_cast<off_t>(addr + done));
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) return push_errno("posix_read", "file read failed", errno);
    if (n == 0) break;  // past the end of the file: zeros, as sec2 gives
    done += static_cast<std::size_t>(n);
  }
  std::memset(out + done, 0, size - done);
  for (const auto& [at, bytes] : f->overlay) {  // in write order: later writes win
    const haddr_t lo = std::max(at, addr), hi = std::min<haddr_t>(at + bytes.size(), addr + size);
    if (lo < hi) std::memcpy(out + (lo - addr), bytes.data() + (lo - at), hi - lo);
  }
  return 0;
}

herr_t posix_write(H5FD_t* file, H5FD_mem_t, hid_t, haddr_t addr, size_t size, const void* buf) {
  auto* f = reinterpret_cast<DriverFile*>(file);
  const auto* in = static_cast<const unsigned char*>(buf);
  if (f->detached) {
    f->overlay.emplace_back(addr, std::vector<unsigned char>(in, in + size));
  } else {
    std::size_t done = 0;
    while (done < size) {
      const ssize_t n = ::pwrite(f->fd, in + done, size - done, static_cast<off_t>(addr + done));
      if (n < 0 && errno == EINTR) continue;
      if (n < 0) return push_errno("posix_write", "file write failed", errno);
      done += static_cast<std::size_t>(n);
    }
  }
  f->eof = std::max<haddr_t>(f->eof, addr + size);
  return 0;
}

herr_t posix_truncate(H5FD_t* file, hid_t, hbool_t) {
  auto* f = reinterpret_cast<DriverFile*>(file);
  if (f->eoa == f->eof) return 0;
  if (!f->detached && ::ftruncate(f->fd, static_cast<off_t>(f->eoa)) != 0)
    return push_errno("posix_truncate", "unable to extend file properly", errno);
  f->eof = f->eoa;
  return 0;
}

H5FD_class_t make_class() {
  H5FD_class_t c{};
  c.name = "vcmap_posix";
  c.maxaddr = static_cast<haddr_t>(std::numeric_limits<off_t>::max());
  c.fc_degree = H5F_CLOSE_WEAK;
  c.open = posix_open;
  c.close = posix_close;
  c.cmp = posix_cmp;
  c.query = posix_query;
  c.get_eoa = posix_get_eoa;
  c.set_eoa = posix_set_eoa;
  c.get_eof = posix_get_eof;
  c.get_handle = posix_get_handle;
  c.read = posix_read;
  c.write = posix_write;
  c.truncate = posix_truncate;
  for (auto& m : c.fl_map) m = H5FD_MEM_DEFAULT;  // one free list for everything, like sec2
  return c;
}

hid_t driver_id() {
  static const H5FD_class_t cls = make_class();
  static const hid_t id = H5FDregister(&cls);
  return id;
}

/// The driver's file behind HDF5 `file`, nullptr if `file` does not use it.
DriverFile* posix_file(hid_t file) {
  void* handle = nullptr;
  hid_t fapl = H5Fget_access_plist(file);
  const bool ours = fapl >= 0 && H5Pget_driver(fapl) == driver_id();
  if (fapl >= 0) H5Pclose(fapl);
  if (!ours || H5Fget_vfd_handle(file, H5P_DEFAULT, &handle) < 0 || handle == nullptr) {
    H5Eclear2(H5E_DEFAULT);
    return nullptr;
  }
  return reinterpret_cast<DriverFile*>(static_cast<char*>(handle) - offsetof(DriverFile, fd));
}

}  // namespace

std::optional<std::uintmax_t> free_bytes(const std::filesystem::path& dir) {
  struct statvfs s {};
  const std::filesystem::path d = dir.empty() ? std::filesystem::path(".") : dir;
  if (::statvfs(d.c_str(), &s) != 0) return std::nullopt;
  return static_cast<std::uintmax_t>(s.f_bavail) * static_cast<std::uintmax_t>(s.f_frsize);
}

std::string bytes_text(std::uintmax_t b) {
  char buf[48];
  if (b < 1024)
    std::snprintf(buf, sizeof buf, "%ju bytes", b);
  else if (b < (std::uintmax_t{1} << 30))
    std::snprintf(buf, sizeof buf, "%.1f MiB", static_cast<double>(b) / (1024.0 * 1024.0));
  else
    std::snprintf(buf, sizeof buf, "%.2f GiB", static_cast<double>(b) / (1024.0 * 1024.0 * 1024.0));
  return buf;
}

int errno_in(std::string_view msg) {
  const std::string_view key = "errno = ";
  const auto at = msg.find(key);
  if (at == std::string_view::npos) return 0;
  return std::atoi(std::string(msg.substr(at + key.size(), 6)).c_str());
}

std::string errno_text(int err) { return std::string(std::strerror(err)) + " (errno " + std::to_string(err) + ")"; }

bool use_detachable_driver(hid_t fapl) { return driver_id() >= 0 && H5Pset_driver(fapl, driver_id(), nullptr) >= 0; }

DriverFile* driver_file(hid_t file) { return posix_file(file); }

int reserve(DriverFile* f, std::uintmax_t from, std::uintmax_t to) {
  if (!f || f->detached || to <= from) return 0;
  // A file-size limit (ulimit -f) does not stop fallocate on every file system, but it
  // stops any write past it: refuse the room here, as a full disk would.
  struct rlimit lim {};
  if (::getrlimit(RLIMIT_FSIZE, &lim) == 0 && lim.rlim_cur != RLIM_INFINITY &&
      to > static_cast<std::uintmax_t>(lim.rlim_cur))
    return EFBIG;
  if (::fallocate(f->fd, 0, static_cast<off_t>(from), static_cast<off_t>(to - from)) == 0) {
    // The file is that long now: HDF5's truncate (at a flush or close) trims it back to
    // what HDF5 allocated, so that no reserved tail stays in a finished file.
    f->eof = std::max<haddr_t>(f->eof, static_cast<haddr_t>(to));
    return 0;
  }
  const int err = errno;
  return err == EOPNOTSUPP || err == ENOSYS ? 0 : err;
}

std::uintmax_t allocated_end(const DriverFile& f) { return static_cast<std::uintmax_t>(f.eoa); }
std::uintmax_t file_end(const DriverFile& f) { return static_cast<std::uintmax_t>(f.eof); }

bool detach_from_disk(hid_t file) {
  DriverFile* f = posix_file(file);
  if (!f) return false;
  f->detached = true;
  return true;
}

}  // namespace vcmap::out::fault
