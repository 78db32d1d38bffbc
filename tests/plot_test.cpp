// The plot script (scripts/vcmap-plot -> outputs/python/vcmap_plot.py) renders non-empty
// figures from a synthetic study and names what exists when asked for what does not.
#include "h5_test_support.hpp"

namespace vcmap::out {
namespace {

using namespace testing;

std::string plot_cmd() { return quote(std::string(VCMAP_SOURCE_DIR) + "/scripts/vcmap-plot"); }

/// Runs vcmap_plot.main() for each argument list in one python process (the imports of
/// xarray and matplotlib dominate the cost), printing "rc=<code>" and the captured
/// stderr of each, and checks every PNG written: size, and pixels not all one colour.
const char* kDriver = R"PY(
import sys, io, os, contextlib, shlex
sys.path.insert(0, os.path.join(sys.argv[1], "outputs", "python"))
import vcmap_plot
import matplotlib.image as mpimg
for line in open(sys.argv[2], encoding="utf-8"):
    args = shlex.split(line)
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        rc = vcmap_plot.main(args)
    print("case", args[0], "rc=%d" % rc, err.getvalue().strip().replace("\n", " | "))
    if rc == 0 and "-o" in args and args[args.index("-o") + 1].endswith(".png"):
        png = args[args.index("-o") + 1]
        img = mpimg.imread(png)
        ok = img.shape[0] > 200 and img.shape[1] > 200 and img[..., :3].std() > 0.02
        print("png", os.path.basename(png), "ok" if ok else "BLANK", img.shape)
)PY";

CommandResult run_cases(const TempDir& dir, const std::vector<std::string>& cases) {
  std::ofstream list(dir / "cases.txt");
  for (const auto& c : cases) list << c << "\n";
  list.close();
  return run_python(dir, "driver.py", kDriver, quote(VCMAP_SOURCE_DIR) + " " + quote((dir / "cases.txt").string()));
}

// One python process for all cases: importing xarray and matplotlib is most of the cost.
TEST(PlotScript, RendersFiguresAndNamesWhatExistsOnErrors) {
  TempDir dir;
  const fs::path path = dir / "study.h5";
  write_rows(path, synthetic_schema(), {4, 9}).finalize({}, true);
  const fs::path unfinished = dir / "run.h5";
  write_rows(unfinished, synthetic_schema(), {0, 1, 2, 3, 4, 5}).close();  // only run.h5.partial
  const std::string f = quote(path.string());
  const fs::path tips = dir / "tips.h5";
  write_rows(tips, synthetic_schema(false)).finalize();
  const std::string t = quote(tips.string());
  auto out = [&](const std::string& name) { return " --dpi 72 -o " + quote((dir / name).string()); };
  const std::vector<std::string> cases = {
      "map " + f + " tip_discrepancy --x delta1 --y theta1 --sel tip_force_y=0.4" + out("map.png"),
      "shapes " + f + " --sel tip_force_y=0 --max 12 --color tip_discrepancy" + out("shapes.png"),
      "workspace " + f + " --color status" + out("workspace.png"),
      "stiffness " + f + " --x delta1 --sel theta1=0" + out("stiffness.png"),
      "map " + f + " tip_position --x theta1 --y delta1 --sel xyz=z" + out("map.pdf"),
      "map " + quote(unfinished.string()) + " iterations --x theta1 --y tip_force_y" + out("partial.png"),
      // Errors: exit code 2, a message naming what exists, no traceback.
      "map " + t + " tip_discrepency --x delta1 --y theta1",
      "map " + t + " tip_discrepancy --x delta --y theta1",
      "shapes " + t,  // this study has no shapes
      "map " + t + " tip_position --x delta1 --y theta1",
      "reach " + f + " --x delta1 --y theta1 --var iterations",  // not a status variable
  };
  const CommandResult r = run_cases(dir, cases);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("rc=0 vcmap-plot: note: " + unfinished.string() + " does not exist; plotting the unfinished"),
            std::string::npos)
      << r.output;
  for (const char* png : {"map.png", "shapes.png", "workspace.png", "stiffness.png", "partial.png"}) {
    EXPECT_NE(r.output.find(std::string("png ") + png + " ok"), std::string::npos) << png << "\n" << r.output;
    ASSERT_TRUE(fs::exists(dir / png)) << png;
    EXPECT_GT(fs::file_size(dir / png), 5'000u) << png;
    std::ifstream in(dir / png, std::ios::binary);
    char sig[8] = {};
    in.read(sig, 8);
    EXPECT_EQ(std::string(sig + 1, 3), "PNG") << png;
  }
  for (const std::string& needle : std::vector<std::string>{
           "rc=2 vcmap-plot: error: no variable 'tip_discrepency' in the file; variables: status, iterations, "
           "tip_position",
           "rc=2 vcmap-plot: error: no axis 'delta' in the file; axes: delta1, tip_force_y, theta1",
           "rc=2 vcmap-plot: error: no variable 'shape' in the file",
           "rc=2 vcmap-plot: error: 'tip_position' still has dimensions xyz after selection: add --sel xyz=... or "
           "--reduce",
           "rc=2 vcmap-plot: error: 'iterations' has no flag_meanings attribute: not a status variable"})
    EXPECT_NE(r.output.find(needle), std::string::npos) << needle << "\n" << r.output;
  EXPECT_EQ(r.output.find("Traceback"), std::string::npos) << r.output;
  std::ifstream pdf(dir / "map.pdf", std::ios::binary);
  char sig[5] = {};
  pdf.read(sig, 4);
  EXPECT_EQ(std::string(sig), "%PDF");
}

// Hostile arguments (issue 16): each ends with exit code 2 and one "vcmap-plot: error:"
// line naming the argument, never a traceback, and writes no figure.
TEST(PlotScript, RefusesBadOutputsCountsAndAnFkFileForReach) {
  TempDir dir;
  const fs::path path = dir / "study.h5";
  write_rows(path, synthetic_schema(), {}).finalize({}, true);
  const std::string f = quote(path.string());
  const std::vector<std::string> cases = {
      "map " + f + " tip_discrepancy --x delta1 --y theta1 -o /nonexistent/x.png",
      "map " + f + " tip_discrepancy --x delta1 --y theta1 -o " + quote((dir / "x.jpgg").string()),
      "map " + f + " tip_discrepancy --x delta1 --y theta1 -o " + quote((dir / "noext").string()),
      "reach " + f + " --x delta1 --y theta1 -o " + quote((dir / "reach.png").string()),
  };
  const CommandResult r = run_cases(dir, cases);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  for (const std::string& needle : std::vector<std::string>{
           "rc=2 vcmap-plot: error: -o /nonexistent/x.png: folder '/nonexistent' does not exist",
           "x.jpgg: unknown figure format '.jpgg': expected a figure file ending in .png or .pdf",
           "noext: no file extension",
           "rc=2 vcmap-plot: error: reach maps an IK study"})
    EXPECT_NE(r.output.find(needle), std::string::npos) << needle << "\n" << r.output;
  EXPECT_EQ(r.output.find("rc=0"), std::string::npos) << r.output;
  EXPECT_EQ(r.output.find("Traceback"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(dir / "x.jpgg"));
  EXPECT_FALSE(fs::exists(dir / "reach.png"));
  // Argument-level errors stop in argparse (usage error, exit 2) before the file is read.
  const std::vector<std::pair<std::string, std::string>> bad_args = {
      {"shapes " + f + " --max -3", "argument --max: -3 is out of range: expected an integer >= 0"},
      {"workspace " + f + " --max x", "argument --max: 'x' is not an integer"},
      {"map " + f + " status --x delta1 --y theta1 --dpi 0", "argument --dpi: 0 is out of range"}};
  for (const auto& [args, needle] : bad_args) {
    const CommandResult e = run_command(std::string(kPython) + " " +
                                        quote(std::string(VCMAP_SOURCE_DIR) + "/outputs/python/vcmap_plot.py") +
                                        " " + args);
    EXPECT_EQ(e.exit_code, 2) << args << "\n" << e.output;
    EXPECT_NE(e.output.find(needle), std::string::npos) << args << "\n" << e.output;
    EXPECT_EQ(e.output.find("Traceback"), std::string::npos) << args << "\n" << e.output;
  }
}

TEST(PlotScript, LauncherRuns) {
  const CommandResult r = run_command(plot_cmd() + " --help");
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("{list,map,shapes,stiffness,workspace,reach,pareto}"), std::string::npos) << r.output;
}

/// Runs tests/data/plot/NAME (a driver printing "check NAME ok|FAIL ..." and "case rc=..."
/// lines) with `args`; expects every check in `checks` to print ok and none to fail.
CommandResult run_checks(const std::string& name, const std::string& args, const std::vector<std::string>& checks) {
  const std::string driver = std::string(VCMAP_SOURCE_DIR) + "/tests/data/plot/" + name;
  const CommandResult r =
      run_command(std::string(kPython) + " " + quote(driver) + " " + quote(VCMAP_SOURCE_DIR) + " " + args);
  EXPECT_EQ(r.exit_code, 0) << r.output;
  for (const std::string& c : checks) EXPECT_NE(r.output.find("check " + c + " ok"), std::string::npos) << c << "\n" << r.output;
  EXPECT_EQ(r.output.find(" FAIL"), std::string::npos) << r.output;
  EXPECT_EQ(r.output.find("Traceback"), std::string::npos) << r.output;
  return r;
}

// vcmap-plot pareto on a SUMMARY.h5 written with h5py to the summarize contract
// (coordinates as dimension scales, units / long_name / better attributes): the ringed
// points are exactly the non-dominated designs of a brute-force check in the senses of
// `better` (ties and NaN included), connected along x, labelled with their design values
// in mm and deg; better = none, a missing better, a missing variable and --x = --y are
// refused with exit code 2.
TEST(PlotScript, ParetoMarksExactlyTheNonDominatedDesigns) {
  TempDir dir;
  std::vector<std::string> checks = {"pareto_mask_brute_force"};
  for (const char* pair : {"workspace_volume min_stiffness_x", "workspace_volume max_rod_strain",
                           "max_rod_strain feasible_fraction"})
    for (const char* what : {"front", "designs", "line", "labels", "axis_units", "colorbar"})
      checks.push_back(std::string(what) + " " + pair);
  const CommandResult r = run_checks("pareto_check.py", quote(dir.path().string()), checks);
  for (const std::string& needle : std::vector<std::string>{
           "case rc=0",
           "case rc=2 vcmap-plot: error: --y point_count: better = none: a designer wants it neither higher nor "
           "lower; a Pareto front needs better = higher or lower; variables that have one: feasible_fraction, "
           "max_rod_strain, min_stiffness_x, workspace_volume",
           "case rc=2 vcmap-plot: error: --x max_rod_force: no 'better' attribute",
           "case rc=2 vcmap-plot: error: no variable 'workspace_volum' in the file; variables: feasible_fraction",
           "case rc=2 vcmap-plot: error: --x and --y are both 'min_stiffness_x'"})
    EXPECT_NE(r.output.find(needle), std::string::npos) << needle << "\n" << r.output;
  ASSERT_TRUE(fs::exists(dir / "pareto.png"));
  EXPECT_GT(fs::file_size(dir / "pareto.png"), 5'000u);
}

// Every figure shows SI data in deg and mm (N/m as stored), converting only what is drawn:
// the axis label text and the drawn coordinates of map, stiffness, shapes, workspace and
// reach against the file's values times 180/pi or 1000; --sel with a unit suffix selects
// what its SI value selects, a suffix of another dimension is refused.
TEST(PlotScript, FiguresShowDegreesAndMillimetres) {
  TempDir dir;
  const fs::path path = dir / "study.h5";
  write_rows(path, synthetic_schema()).finalize({}, true);
  const CommandResult r = run_checks(
      "units_check.py", quote(path.string()) + " " + quote(dir.path().string()),
      {"map_labels", "map_x_ticks_deg", "map_y_ticks_deg", "map_values_mm", "map_colorbar_mm", "map_sel_in_title",
       "sel_suffix_equals_si", "stiffness_x_deg", "stiffness_N_per_m_kept", "stiffness_title", "shapes_mm",
       "workspace_mm", "workspace_colour_deg", "reach_mm"});
  for (const std::string& needle : std::vector<std::string>{
           "case rc=2 vcmap-plot: error: --sel tip_force_y=20mm: unit 'mm' does not measure N: expected a number "
           "in N or with a unit suffix (N, g, kN, kg, mN, mg, uN)",
           "case rc=2 vcmap-plot: error: --sel tip_force_y=x1: not a number"})
    EXPECT_NE(r.output.find(needle), std::string::npos) << needle << "\n" << r.output;
}

}  // namespace
}  // namespace vcmap::out
