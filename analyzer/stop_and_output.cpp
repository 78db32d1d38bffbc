#include "analyzer/stop_and_output.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <utility>

namespace vcmap::cli {

namespace {

std::atomic<bool> g_stop{false};
volatile std::sig_atomic_t g_signal = 0;

extern "C" void on_stop_signal(int sig) {
  if (g_stop.load()) {
    // Second signal: give up at once.
    std::signal(sig, SIG_DFL);
    std::raise(sig);
    return;
  }
  g_signal = sig;
  g_stop.store(true);
}

void install(int sig, struct sigaction* old, bool* installed) {
  sigaction(sig, nullptr, old);
  if (old->sa_handler == SIG_IGN) return;
  struct sigaction sa {};
  sa.sa_handler = on_stop_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(sig, &sa, nullptr);
  *installed = true;
}

}  // namespace

StopSignals::StopSignals() {
  g_stop = false;
  g_signal = 0;
  install(SIGINT, &old_int_, &int_);
  install(SIGTERM, &old_term_, &term_);
}

StopSignals::~StopSignals() {
  if (int_) sigaction(SIGINT, &old_int_, nullptr);
  if (term_) sigaction(SIGTERM, &old_term_, nullptr);
}

std::atomic<bool>& StopSignals::stop_flag() { return g_stop; }
int StopSignals::signal_number() { return g_signal ? static_cast<int>(g_signal) : SIGINT; }

TextOutput::TextOutput(std::string path, std::string flag)
    : path_(std::move(path)), partial_(path_ + ".partial"), flag_(std::move(flag)) {
  errno = 0;
  out_.open(partial_, std::ios::out | std::ios::trunc);
  if (!out_) fail("cannot create", errno);
}

TextOutput::~TextOutput() {
  if (committed_) return;
  out_.close();
  std::error_code ec;
  std::filesystem::remove(partial_, ec);
}

void TextOutput::fail(const std::string& what, int err) {
  out_.close();
  std::error_code ec;
  std::filesystem::remove(partial_, ec);
  std::string msg = flag_ + " " + path_ + ": " + what + " '" + partial_ + "'";
  if (err) msg += ": " + std::string(std::strerror(err)) + " (errno " + std::to_string(err) + ")";
  throw WriteFailure(msg + "; nothing was written to " + path_);
}

void TextOutput::check() {
  if (!out_) fail("writing failed on", errno);
}

void TextOutput::commit() {
  errno = 0;
  out_.flush();
  check();
  out_.close();
  if (out_.fail()) fail("closing failed on", errno);
  // The data on disk before the rename, so that a crash leaves the old file or the new.
  const int fd = ::open(partial_.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0 || ::fsync(fd) != 0) {
    const int err = errno;
    if (fd >= 0) ::close(fd);
    fail("syncing failed on", err);
  }
  ::close(fd);
  if (std::rename(partial_.c_str(), path_.c_str()) != 0) fail("renaming failed on", errno);
  committed_ = true;
}

}  // namespace vcmap::cli
