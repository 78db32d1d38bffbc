// Hostile numbers and overwrites on the command line (issue 16): a representative flag of
// each command is refused with exit code 2 and a message naming the flag, the value and
// the accepted range (README "Accepted ranges of numbers"); the boundary values pass;
// `path` never replaces its input and overwrites an output only with --force; the
// uneven-rods warning of the robot reaches fk and run.
#include <gtest/gtest.h>
#include <stdlib.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "cli_test_support.hpp"

namespace {

namespace fs = std::filesystem;
using vcmap::cli_testing::Result;
using vcmap::cli_testing::slurp;

Result run(const std::string& args) { return vcmap::cli_testing::run_combined(VCMAP_EXE, args); }

/// A fresh folder under the system temp directory, removed at the end of the test.
struct Scratch {
  fs::path dir;
  Scratch() {
    std::string tmpl = (fs::temp_directory_path() / "vcmap_ranges_XXXXXX").string();
    dir = mkdtemp(tmpl.data());
  }
  ~Scratch() {
    std::error_code ec;
    fs::remove_all(dir, ec);
  }
  std::string operator/(const std::string& name) const { return (dir / name).string(); }
};

struct Refusal {
  std::string args;
  std::vector<std::string> parts;  ///< each must be in the output
};

TEST(CliInputRanges, BadNumbersExitTwoNamingFlagValueAndRange) {
  const std::vector<Refusal> cases = {
      {"fk --tolerance nan", {"--tolerance", "\"nan\" is not a finite number", "from 1e-15 to 0.01"}},
      {"fk --tolerance 0", {"--tolerance", "\"0\" is out of range", "from 1e-15 to 0.01"}},
      {"fk --tolerance inf", {"--tolerance", "not a finite number"}},
      {"fk --steps 10000000", {"--steps", "\"10000000\" is out of range", "integer from 1 to 100000"}},
      {"fk --steps 2.5", {"--steps", "\"2.5\" is not an integer"}},
      {"fk --feed -1mm", {"--feed", "-1mm"}},
      {"stiffness --steps 0", {"--steps", "from 1 to 100000"}},
      {"convergence --max-euler-steps 10000000", {"--max-euler-steps", "from 100 to 100000"}},
      {"ik --target-position 0,0,90mm --position-tolerance 0",
       {"--position-tolerance", "\"0\" = 0 m is out of range", "from 1e-15 to 1 m"}},
      {"ik --target-position 0,0,90mm --rotation-tolerance 4rad", {"--rotation-tolerance", "4rad", "to 3.14159 rad"}},
      {"ik --target-position 0,0,90mm --max-feed -1mm", {"--max-feed", "-1mm", ">= 0 m"}},
      {"ik --target-position 0,0,90mm --max-iterations 0", {"--max-iterations", "\"0\"", "from 1 to 100000"}},
      {"path --generate-paper-path x.csv --check-steps 100001", {"--check-steps", "from 1 to 100000"}},
      {"run --flush-interval nan", {"--flush-interval", "\"nan\" is not a finite number", "from 0 to 3600"}},
      {"run --flush-interval -1", {"--flush-interval", "out of range", "from 0 to 3600"}},
      {"run --progress-interval 1e9", {"--progress-interval", "out of range"}},
      {"run --threads 0", {"--threads", "from 1 to 1024"}},
      {"run --deflate 10", {"--deflate", "from 0 to 9"}},
      {"disks --disk-tolerance 0", {"--disk-tolerance", "from 1e-15 to 0.01"}},
      {"disks --max-step 1nm", {"--max-step", "\"1nm\" = 1e-09 m is out of range", "from 1e-06 to 1 m"}},
      {"disks --disks 0", {"--disks", "\"0\"", "from 1 to 1000"}},
      {"disks --samples 1", {"--samples", "from 2 to 100000"}},
      {"info x.h5 --config-lines -1", {"--config-lines", "\"-1\" is out of range", "from 0 to 100000"}},
  };
  for (const Refusal& c : cases) {
    SCOPED_TRACE(c.args);
    const Result r = run(c.args);
    EXPECT_EQ(r.code, 2) << r.out;
    for (const std::string& p : c.parts) EXPECT_NE(r.out.find(p), std::string::npos) << "missing '" << p << "' in: " << r.out;
    EXPECT_LT(r.out.size(), 600u) << "no 300-digit DBL_MAX in messages: " << r.out;
  }
}

TEST(CliInputRanges, BoundaryValuesAreAccepted) {
  // Exit 0 (converged) or 1 (not converged at a strict tolerance), never 2.
  for (const char* args : {"fk --theta 30deg,0 --steps 1", "fk --theta 30deg,0 --tolerance 1e-15",
                           "fk --theta 30deg,0 --tolerance 0.01", "fk --theta 30deg,0 --steps 100000",
                           "ik --target-position 20mm,-10mm,90mm --position-only --position-tolerance 1nm "
                           "--rotation-tolerance 1e-15"}) {
    SCOPED_TRACE(args);
    const Result r = run(args);
    EXPECT_TRUE(r.code == 0 || r.code == 1) << r.code << ": " << r.out;
    EXPECT_EQ(r.out.find("out of range"), std::string::npos) << r.out;
  }
  const Result ok = run("fk --theta 30deg,0 --tolerance 0.01");
  EXPECT_EQ(ok.code, 0) << ok.out;
}

TEST(CliInputRanges, PathNeverReplacesItsInputAndOverwritesOnlyWithForce) {
  const Scratch s;
  const std::string targets = s / "t.csv";
  const std::string text = "x,y,z\n0.01,0,0.09\n0.011,0,0.09\n";
  std::ofstream(targets) << text;
  fs::create_symlink(targets, s / "link.csv");
  const std::string base = "path --position-only --targets " + targets;
  for (const std::string& out : {targets, s / "link.csv", s.dir.string() + "/./t.csv"}) {
    for (const char* force : {"", " --force"}) {
      SCOPED_TRACE(out + force);
      const Result r = run(base + " -o " + out + force);
      EXPECT_EQ(r.code, 2) << r.out;
      EXPECT_NE(r.out.find("is the same file as --targets"), std::string::npos) << r.out;
      EXPECT_EQ(slurp(targets), text);
    }
  }
  // Relative spelling of the same file, from its folder.
  const Result rel = vcmap::cli_testing::run_combined(
      "cd " + s.dir.string() + " && " + VCMAP_EXE,
      "path --position-only --targets t.csv -o ../" + s.dir.filename().string() + "/t.csv");
  EXPECT_EQ(rel.code, 2) << rel.out;
  EXPECT_NE(rel.out.find("is the same file as --targets"), std::string::npos) << rel.out;
  EXPECT_EQ(slurp(targets), text);

  const std::string out = s / "solved.csv";
  std::ofstream(out) << "keep\n";
  Result r = run(base + " -o " + out);
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("-o " + out + ": the file exists; pass --force"), std::string::npos) << r.out;
  EXPECT_EQ(slurp(out), "keep\n");
  r = run(base + " -o " + out + " --force");
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_EQ(slurp(out).rfind("index,x,y,z,status", 0), 0u) << slurp(out);
  // --generate-paper-path follows the same rule.
  r = run("path --generate-paper-path " + out);
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("--generate-paper-path " + out + ": the file exists"), std::string::npos) << r.out;
  r = run("path --targets " + targets + " -o " + (s / "no/such/folder.csv"));
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("does not exist: expected an existing folder"), std::string::npos) << r.out;
}

TEST(CliInputRanges, PathWritesItsCsvInFullOrNotAtAll) {
  // A write error (here a file-size limit of 2 KiB with SIGXFSZ ignored: EFBIG, as a full
  // disk gives ENOSPC) ends with exit 3 and a message naming the file and the errno; the
  // file it was to replace is untouched and no partial file is left behind.
  const Scratch s;
  const std::string targets = s / "t.csv";
  std::ofstream t(targets);
  t << "x,y,z\n";
  for (int k = 0; k < 40; ++k) t << 0.01 + 1e-4 * k << ",0,0.09\n";
  t.close();
  const std::string out = s / "solved.csv";
  std::ofstream(out) << "keep\n";
  const std::string limited = "ulimit -f 4 && trap '' XFSZ && exec " + std::string(VCMAP_EXE);
  Result r = vcmap::cli_testing::run_combined(limited, "path --position-only --targets " + targets + " -o " + out +
                                                           " --force");
  EXPECT_EQ(r.code, 3) << r.out;
  EXPECT_NE(r.out.find("-o " + out + ": writing failed"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("File too large"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("nothing was written to " + out), std::string::npos) << r.out;
  EXPECT_EQ(slurp(out), "keep\n");
  EXPECT_FALSE(fs::exists(out + ".partial"));
  // Without the limit the same command replaces the file with the whole CSV.
  r = run("path --position-only --targets " + targets + " -o " + out + " --force");
  EXPECT_EQ(r.code, 0) << r.out;
  std::ifstream in(out);
  std::string line;
  int lines = 0;
  while (std::getline(in, line)) ++lines;
  EXPECT_EQ(lines, 41);
  EXPECT_FALSE(fs::exists(out + ".partial"));
}

TEST(CliInputRanges, UnevenRodsWarningReachesFkAndRun) {
  const Scratch s;
  // Three rods at 0, 90 and 180 deg: their positions do not sum to zero.
  const std::string robot =
      "name: uneven\nrod: {diameter: 0.4mm, E: 50GPa}\nsegments:\n"
      "  - length: 40mm\n    rod_total_length: 500mm\n    rods: {pitch_radius: 1mm, angles: [0deg, 90deg, 180deg]}\n";
  std::ofstream(s / "uneven.yaml") << robot;
  std::ofstream(s / "study.yaml") << "robot: uneven.yaml\naxes:\n  - {param: theta1, values: [0, 10deg]}\n";
  const Result fk = run("fk --robot " + (s / "uneven.yaml") + " --theta 10deg");
  EXPECT_EQ(fk.code, 0) << fk.out;
  EXPECT_NE(fk.out.find("vcmap: warning: "), std::string::npos) << fk.out;
  EXPECT_NE(fk.out.find("do not sum to zero"), std::string::npos) << fk.out;
  const Result even = run("fk --theta 10deg,0");
  EXPECT_EQ(even.out.find("warning"), std::string::npos) << even.out;
  const Result r = run("run " + (s / "study.yaml") + " -o " + (s / "out.h5"));
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("vcmap: warning: "), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("do not sum to zero"), std::string::npos) << r.out;
}

}  // namespace
