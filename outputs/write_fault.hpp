// Write faults of the serial study writer: free space, room reserved before a flush, the
// errno of a failed HDF5 write, and detaching an HDF5 file from the disk after a failure
// so that closing it writes nothing more. Never prints.
#pragma once

#include <hdf5.h>

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>

namespace vcmap::out::fault {

/// Bytes an unprivileged process may still write on the file system holding `dir`
/// (statvfs f_bavail); nullopt if that cannot be told.
std::optional<std::uintmax_t> free_bytes(const std::filesystem::path& dir);

/// "812 bytes", "14.3 MiB", "2.10 GiB".
std::string bytes_text(std::uintmax_t bytes);

/// The errno that HDF5's POSIX driver records in the error stack of a failed write
/// ("errno = 28, error message = ..."), 0 if the message has none.
int errno_in(std::string_view h5_message);

/// "No space left on device (errno 28)".
std::string errno_text(int err);

/// Sets the writers' file driver on file access list `fapl`: HDF5's POSIX I/O (as its
/// default sec2 driver does it, same files) plus detach_from_disk(). False on failure.
bool use_detachable_driver(hid_t fapl);

/// The driver's own state of a file opened with the driver above (opaque); valid while
/// the file is open. nullptr if `file` does not use the driver. Look it up once: the
/// calls below on it cost nothing, a lookup copies the file's access property list.
struct DriverFile;
DriverFile* driver_file(hid_t file);

/// Makes the blocks of the file `f` allocated from `from` up to `to` (fallocate: holes
/// HDF5 allocated but has not written yet, and past the end). Returns 0, or the errno
/// (ENOSPC, EFBIG, ...); 0 as well where the file system cannot preallocate (then a full
/// disk shows at the next write) or when `f` is null or detached. `to` past the process's
/// file-size limit (RLIMIT_FSIZE) is EFBIG without trying. The file is then `to` long
/// until HDF5 truncates it to its allocation (flush, close).
int reserve(DriverFile* f, std::uintmax_t from, std::uintmax_t to);

/// The end of the space HDF5 has allocated in `f` (its end of allocation, EOA), as the
/// driver knows it. (H5Fget_eoa would refuse: it wants a driver that declares SWMR
/// support.)
std::uintmax_t allocated_end(const DriverFile& f);
/// The length of the file `f` as the driver knows it (written, reserved or truncated to).
std::uintmax_t file_end(const DriverFile& f);

/// After a write failure: from now on HDF5's writes of `file` (opened with the driver
/// above) go to memory, never to the disk. HDF5 has no way to close a file without
/// flushing it, and that flush would write a superblock claiming an end of file the disk
/// could not take ("truncated file" on the next open) or fail halfway (and crash HDF5's
/// exit handler); detached, the close succeeds and the file on disk stays as its last
/// successful flush left it. False if `file` does not use the driver.
bool detach_from_disk(hid_t file);

}  // namespace vcmap::out::fault
