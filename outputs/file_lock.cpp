#include "outputs/file_lock.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <utility>

#include "grids/schema.hpp"

namespace vcmap::out {

namespace {

/// 0 on success, errno if locking failed, -errno if the file cannot be opened; `fd` is
/// the open descriptor on success, -1 otherwise.
int lock_file(const std::filesystem::path& file, int* fd) {
  *fd = ::open(file.c_str(), O_RDWR | O_CLOEXEC);
  if (*fd < 0) return -(errno ? errno : EIO);
  struct flock fl {};
  fl.l_type = F_WRLCK;
  fl.l_whence = SEEK_SET;
#ifdef F_OFD_SETLK
  const int cmd = F_OFD_SETLK;
#else
  const int cmd = F_SETLK;
#endif
  if (::fcntl(*fd, cmd, &fl) != 0) {
    const int err = errno;
    ::close(*fd);
    *fd = -1;
    return err;
  }
  return 0;
}

}  // namespace

FileLock::FileLock(const std::filesystem::path& file) {
  const int err = lock_file(file, &fd_);
  if (err == 0) return;
  if (err < 0) throw grid::OutputError("cannot open '" + file.string() + "': " + std::strerror(-err));
  if (err == EAGAIN || err == EACCES)
    throw FileBusy("'" + file.string() + "' is being written by another process; wait for it to end or stop it");
  throw grid::OutputError("cannot lock '" + file.string() + "': " + std::strerror(err));
}

std::optional<FileLock> FileLock::try_lock(const std::filesystem::path& file) {
  FileLock lock;
  if (lock_file(file, &lock.fd_) != 0) return std::nullopt;
  return lock;
}

bool FileLock::held_elsewhere(const std::filesystem::path& file) {
  int fd = -1;
  const int err = lock_file(file, &fd);
  if (fd >= 0) ::close(fd);
  return err == EAGAIN || err == EACCES;
}

FileLock::FileLock(FileLock&& o) noexcept : fd_(std::exchange(o.fd_, -1)) {}

FileLock& FileLock::operator=(FileLock&& o) noexcept {
  if (this != &o) {
    release();
    fd_ = std::exchange(o.fd_, -1);
  }
  return *this;
}

void FileLock::release() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
}

}  // namespace vcmap::out
