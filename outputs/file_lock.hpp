// An exclusive lock on a study's .partial, so that two writers (two resumes of one
// study, or a resume while an MPI job writes it) cannot write one file at once.
#pragma once

#include <filesystem>
#include <optional>

#include "grids/schema.hpp"

namespace vcmap::out {

/// Another process holds the lock of the file (it is writing it).
class FileBusy : public grid::OutputError {
 public:
  using grid::OutputError::OutputError;
};

/// An exclusive open-file-description lock (fcntl F_OFD_SETLK) held while the object
/// lives. HDF5's own flock()-based locking is turned off for the writers so that readers
/// (vcmap info, h5py, plots) can look at a running study as of its last flush; fcntl
/// and flock locks do not interact on Linux.
class FileLock {
 public:
  FileLock() = default;
  /// Locks `file`; throws FileBusy if another process holds it ("is being written by
  /// another process"), OutputError if the file cannot be opened.
  explicit FileLock(const std::filesystem::path& file);
  /// Locks `file` if that is possible; nullopt (no error) otherwise.
  static std::optional<FileLock> try_lock(const std::filesystem::path& file);
  /// True if another process holds the lock of `file` (false if it is free or absent).
  static bool held_elsewhere(const std::filesystem::path& file);
  FileLock(const FileLock&) = delete;
  FileLock& operator=(const FileLock&) = delete;
  FileLock(FileLock&& o) noexcept;
  FileLock& operator=(FileLock&& o) noexcept;
  ~FileLock() { release(); }
  bool held() const { return fd_ >= 0; }
  void release();

 private:
  int fd_ = -1;
};

}  // namespace vcmap::out
