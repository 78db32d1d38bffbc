// Shared helpers of the CLI tests (run_cli_test, mpi_run_cli_test): running vcmap as a
// child process with its output in files, waiting for its progress, and comparing two
// HDF5 files dataset by dataset with h5py.
#pragma once

#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>
#include <thread>
#include <utility>
#include <vector>

namespace vcmap::cli_testing {

namespace fs = std::filesystem;

#ifdef VCMAP_SOURCE_DIR
inline const std::string kStudies = VCMAP_SOURCE_DIR "/configs/studies/";        ///< shipped studies
inline const std::string kTestStudies = VCMAP_SOURCE_DIR "/tests/data/studies/";  ///< test studies
#endif

inline std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

/// A child process with stdout/stderr redirected to files.
struct Child {
  pid_t pid = -1;  ///< with new_group, also the process group of everything it starts
  fs::path out, err;
};

/// Starts argv[0] with `argv` in `dir`. new_group: in a process group of its own (so
/// that a test can signal it and everything it starts); env: variables set for it only.
inline Child spawn_process(std::vector<std::string> argv_s, const fs::path& dir, bool new_group = false,
                           const std::vector<std::pair<std::string, std::string>>& env = {}) {
  static int counter = 0;
  Child c;
  const std::string tag = std::to_string(getpid()) + "_" + std::to_string(++counter);
  c.out = dir / ("stdout_" + tag + ".txt");
  c.err = dir / ("stderr_" + tag + ".txt");
  c.pid = fork();
  if (c.pid == 0) {
    if (new_group) setpgid(0, 0);
    if (chdir(dir.c_str()) != 0) _exit(127);
    const int o = open(c.out.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const int e = open(c.err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    dup2(o, 1);
    dup2(e, 2);
    for (const auto& [k, v] : env) setenv(k.c_str(), v.c_str(), 1);
    std::vector<char*> argv;
    for (std::string& a : argv_s) argv.push_back(a.data());
    argv.push_back(nullptr);
    execv(argv[0], argv.data());
    _exit(127);
  }
  if (new_group) setpgid(c.pid, c.pid);
  return c;
}

/// Exit code, or 128 + signal for a killed child.
inline int wait_for(const Child& c) {
  int status = 0;
  waitpid(c.pid, &status, 0);
  if (WIFEXITED(status)) return WEXITSTATUS(status);
  if (WIFSIGNALED(status)) return 128 + WTERMSIG(status);
  return -1;
}

struct Result {
  int code = -1;
  std::string out, err;
};

inline Result finish(const Child& c) {
  Result r;
  r.code = wait_for(c);
  r.out = slurp(c.out);
  r.err = slurp(c.err);
  return r;
}

/// Runs `exe args` through the shell and waits; `out` holds stdout and stderr together.
inline Result run_combined(const std::string& exe, const std::string& args) {
  Result r;
  const std::string cmd = exe + " " + args + " 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return r;
  char buf[4096];
  std::size_t n;
  while ((n = fread(buf, 1, sizeof buf, p)) > 0) r.out.append(buf, n);
  const int status = pclose(p);
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

/// Waits until the child's progress lines report at least `percent`, or it exits.
inline bool wait_progress(const Child& c, double percent, std::chrono::seconds timeout) {
  const std::regex re(R"(progress: ([0-9.]+)%)");
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < deadline) {
    const std::string err = slurp(c.err);
    double best = -1;
    for (auto it = std::sregex_iterator(err.begin(), err.end(), re); it != std::sregex_iterator(); ++it) {
      best = std::max(best, std::stod((*it)[1].str()));
    }
    if (best >= percent) return true;
    int status = 0;
    if (waitpid(c.pid, &status, WNOHANG) == c.pid) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return false;
}

/// Runs /usr/bin/python3 with h5py: every dataset of `a` and `b` equal (same names, shapes,
/// dtypes and bytes). Returns the script's output ("equal N" on success).
inline std::string compare_h5(const fs::path& a, const fs::path& b, const fs::path& dir) {
  const fs::path script = dir / "compare.py";
  std::ofstream(script) << R"(import sys, h5py, numpy as np
a, b = h5py.File(sys.argv[1], "r"), h5py.File(sys.argv[2], "r")
na = [n for n in a if isinstance(a[n], h5py.Dataset)]
nb = [n for n in b if isinstance(b[n], h5py.Dataset)]
if na != nb:
    print("names differ", na, nb); sys.exit(1)
for n in na:
    x, y = a[n][()], b[n][()]
    if a[n].dtype != b[n].dtype or np.shape(x) != np.shape(y):
        print("dtype/shape differ", n); sys.exit(1)
    same = list(x) == list(y) if x.dtype.kind == "O" else x.tobytes() == y.tobytes()
    if not same:
        print("values differ", n); sys.exit(1)
print("equal", len(na))
)";
  const std::string cmd = "/usr/bin/python3 " + script.string() + " " + a.string() + " " + b.string() + " > " +
                          (dir / "compare.txt").string() + " 2>&1";
  const int rc = std::system(cmd.c_str());
  return slurp(dir / "compare.txt") + (rc == 0 ? "" : " (exit " + std::to_string(rc) + ")");
}

}  // namespace vcmap::cli_testing
