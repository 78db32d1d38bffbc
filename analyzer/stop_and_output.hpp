// Two things every command that runs long or writes a file needs:
//
// * StopSignals: SIGINT/SIGTERM handlers for the lifetime of the object. The first signal
//   sets stop_flag() (the command finishes what it is doing, keeps what is finished and
//   exits with 128 + signal_number()); a second one kills at once. A signal ignored when
//   the command started (SIGINT of a background job of a non-interactive shell, nohup)
//   stays ignored.
// * TextOutput: a text file written in full or not at all. It is written to FILE.partial
//   next to FILE and renamed onto FILE only by commit(), after its data reached the disk;
//   a write error (full disk, file size limit) is a WriteFailure naming the file and the
//   errno, and the partial file is removed. Without commit() (an error, a signal) the
//   partial file is removed too: FILE is never left half written.
#pragma once

#include <atomic>
#include <csignal>
#include <fstream>
#include <stdexcept>
#include <string>

namespace vcmap::cli {

/// Writing an output failed (exit code kExitWriteError).
class WriteFailure : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class StopSignals {
 public:
  StopSignals();
  ~StopSignals();
  StopSignals(const StopSignals&) = delete;
  StopSignals& operator=(const StopSignals&) = delete;

  /// Set by the first SIGINT/SIGTERM (also outside the lifetime of a StopSignals, until
  /// the next one is made: cleared by the constructor).
  static std::atomic<bool>& stop_flag();
  /// The signal that set the stop flag, SIGINT if none did.
  static int signal_number();

 private:
  struct sigaction old_int_ {}, old_term_ {};
  bool int_ = false, term_ = false;
};

class TextOutput {
 public:
  /// Opens PATH.partial for writing; `flag` names the option in messages ("-o").
  TextOutput(std::string path, std::string flag);
  ~TextOutput();  ///< removes the partial file unless committed
  TextOutput(const TextOutput&) = delete;
  TextOutput& operator=(const TextOutput&) = delete;

  std::ostream& stream() { return out_; }
  /// Throws WriteFailure if a write so far failed.
  void check();
  /// Flushes, syncs and closes the partial file and renames it onto the path.
  void commit();

 private:
  [[noreturn]] void fail(const std::string& what, int err);
  std::string path_, partial_, flag_;
  std::ofstream out_;
  bool committed_ = false;
};

}  // namespace vcmap::cli
