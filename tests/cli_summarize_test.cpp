// `vcmap summarize` as a program: outputs (SUMMARY.h5, CSV, JSON, the Pareto list)
// consistent with each other, and bad input refused with exit code 2 naming the place.
#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>

#include "h5_test_support.hpp"
#include "outputs/study_writer.hpp"

namespace vcmap::out {
namespace {

namespace fs = std::filesystem;
using testing::quote;
using testing::run_command;
using testing::TempDir;

const std::string kExe = VCMAP_EXE;

std::string summarize(const std::string& args) { return kExe + " summarize " + args; }

fs::path small_design(const TempDir& dir) {
  const fs::path out = dir / "design.h5";
  const auto r = run_command(kExe + " run " + quote(std::string(VCMAP_SOURCE_DIR) + "/configs/studies/small_design.yaml") +
                             " -o " + quote(out.string()) + " -q");
  EXPECT_EQ(r.exit_code, 0) << r.output;
  return out;
}

// JSON, CSV and SUMMARY.h5 say the same, and the listed Pareto front is the set of
// non-dominated designs of the JSON values.
TEST(CliSummarize, OutputsAgreeAndTheFrontIsNonDominated) {
  TempDir dir;
  const fs::path study = small_design(dir), sum = dir / "SUMMARY.h5", csv = dir / "s.csv";
  const auto r = run_command(summarize(quote(study.string()) + " -o " + quote(sum.string()) + " --csv " +
                                       quote(csv.string()) + " --json --pareto max_tip_discrepancy,feasible_fraction"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto j = nlohmann::json::parse(r.output);
  EXPECT_EQ(j["summary_kind"], "fk");
  EXPECT_EQ(j["reduced_axes"], nlohmann::json::array({"theta1"}));
  const auto& rows = j["combinations"];
  ASSERT_EQ(rows.size(), 18u);  // 3 x 3 x 2 designs
  auto value = [](const nlohmann::json& v) { return v.is_null() ? NAN : v.get<double>(); };
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const double di = value(rows[i]["max_tip_discrepancy"]), fi = value(rows[i]["feasible_fraction"]);
    bool dominated = std::isnan(di);
    for (std::size_t k = 0; k < rows.size() && !dominated; ++k) {
      const double dk = value(rows[k]["max_tip_discrepancy"]), fk = value(rows[k]["feasible_fraction"]);
      dominated = !std::isnan(dk) && dk <= di && fk >= fi && (dk < di || fk > fi);
    }
    EXPECT_EQ(rows[i]["pareto"].get<int>(), dominated ? 0 : 1) << i;
    // One actuation axis: the tip set is a curve.
    EXPECT_EQ(rows[i]["workspace_volume"].get<double>(), 0.0);
  }
  EXPECT_FALSE(j["volume_note"].is_null());
  // 0.5 mm rods on a 0.6 mm pitch circle overlap: invalid designs have no workspace set.
  EXPECT_EQ(rows[12]["point_count"], 0);
  EXPECT_EQ(rows[0]["point_count"], 5);
  const ArrayData front = read_variable(sum, "pareto"), count = read_variable(sum, "point_count");
  std::ifstream in(csv);
  std::string line;
  std::size_t lines = 0;
  while (std::getline(in, line)) ++lines;
  EXPECT_EQ(lines, 19u);
  for (std::size_t i = 0; i < rows.size(); ++i) {
    EXPECT_EQ(front.values[i], rows[i]["pareto"].get<double>());
    EXPECT_EQ(count.values[i], rows[i]["point_count"].get<double>());
  }
}

void expect_input_error(const std::string& cmd, const std::string& says) {
  const auto r = run_command(cmd);
  EXPECT_EQ(r.exit_code, 2) << cmd << "\n" << r.output;
  EXPECT_NE(r.output.find(says), std::string::npos) << cmd << "\n" << r.output;
}

TEST(CliSummarize, BadInputExitsTwoNamingIt) {
  TempDir dir;
  const fs::path study = small_design(dir), sum = dir / "S.h5";
  const std::string in = quote(study.string()), o = " -o " + quote(sum.string());
  std::ofstream(dir / "text.h5") << "not hdf5\n";
  expect_input_error(summarize(quote((dir / "text.h5").string()) + o), "text.h5");
  expect_input_error(summarize(quote((dir / "missing.h5").string()) + o), "missing.h5");
  expect_input_error(summarize(in + o + " --pareto workspace_volume,nope"), "'nope'");
  expect_input_error(summarize(in + o + " --pareto point_count,feasible_fraction"), "better=none");
  expect_input_error(summarize(in + o + " --pareto workspace_volume"), "--pareto");
  expect_input_error(summarize(in + o + " --csv " + quote(sum.string())), "--csv");
  EXPECT_FALSE(fs::exists(sum)) << "nothing written on bad input";
  ASSERT_EQ(run_command(summarize(in + o)).exit_code, 0);
  const auto before = fs::last_write_time(sum);
  expect_input_error(summarize(in + o), "--force");
  EXPECT_EQ(fs::last_write_time(sum), before);
  EXPECT_EQ(run_command(summarize(in + o + " --force")).exit_code, 0);
  fs::rename(study, partial_path_for(study));
  expect_input_error(summarize(in + " -o " + quote((dir / "T.h5").string())), ".partial");
  EXPECT_FALSE(fs::exists(dir / "T.h5"));
  EXPECT_FALSE(fs::exists(dir / "T.h5.partial"));
}

}  // namespace
}  // namespace vcmap::out
