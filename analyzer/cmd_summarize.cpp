// vcmap summarize: design figures of merit of a finished study (outputs/summary.hpp):
// SUMMARY.h5, optionally a CSV table, JSON on stdout and the Pareto front of two variables.
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>

#include "analyzer/commands.hpp"
#include "analyzer/common.hpp"
#include "analyzer/stop_and_output.hpp"
#include "outputs/summary.hpp"

namespace vcmap::cli {

namespace {

struct SummarizeFlags {
  std::string input, output, csv, pareto;
  bool json = false, force = false;
};

std::pair<std::string, std::string> parse_pareto(const std::string& text) {
  const auto comma = text.find(',');
  if (comma == std::string::npos || comma == 0 || comma + 1 == text.size() ||
      text.find(',', comma + 1) != std::string::npos)
    throw InputError("--pareto: \"" + text + "\": expected two variable names x,y (e.g. workspace_volume,"
                     "min_stiffness_x)");
  return {text.substr(0, comma), text.substr(comma + 1)};
}

nlohmann::json value_json(const out::SummaryVariable& v, std::size_t c) {
  if (v.int64) return static_cast<long long>(v.values[c]);
  if (!std::isfinite(v.values[c])) return nullptr;
  return v.values[c];
}

nlohmann::json summary_json(const out::StudySummary& s, const std::vector<std::uint8_t>& front,
                            const std::string& pareto_axes) {
  nlohmann::json j;
  j["source"] = s.source.string();
  j["source_study_name"] = s.study_name;
  j["summary_kind"] = s.kind;
  j["reduced_axes"] = s.reduced_axes;
  j["volume_method"] = s.volume_method;
  j["volume_note"] = s.volume_note.empty() ? nlohmann::json(nullptr) : nlohmann::json(s.volume_note);
  nlohmann::json axes = nlohmann::json::array(), vars = nlohmann::json::object();
  for (const auto& a : s.axes) axes.push_back({{"name", a.name}, {"units", a.units}, {"long_name", a.long_name},
                                               {"values", a.values}});
  for (const auto& v : s.variables)
    vars[v.name] = {{"units", v.units}, {"long_name", v.long_name}, {"better", v.better}};
  j["axes"] = axes;
  j["variables"] = vars;
  nlohmann::json rows = nlohmann::json::array();
  for (std::size_t c = 0; c < s.combinations(); ++c) {
    nlohmann::json row;
    std::size_t r = c;
    for (std::size_t a = s.axes.size(); a-- > 0;) {
      row[s.axes[a].name] = s.axes[a].values[r % s.axes[a].values.size()];
      r /= s.axes[a].values.size();
    }
    for (const auto& v : s.variables) row[v.name] = value_json(v, c);
    if (!front.empty()) row["pareto"] = front[c];
    rows.push_back(row);
  }
  j["combinations"] = rows;
  if (!front.empty()) j["pareto_axes"] = pareto_axes;
  return j;
}

std::string unit(const out::SummaryVariable& v) { return v.units.empty() || v.units == "1" ? "" : " " + v.units; }

void print_front(const out::StudySummary& s, const std::vector<std::uint8_t>& front, const std::string& x,
                 const std::string& y) {
  const out::SummaryVariable *vx = s.find(x), *vy = s.find(y);
  std::cout << "Pareto front of " << x << " (" << vx->better << ") and " << y << " (" << vy->better << "):\n";
  for (std::size_t c = 0; c < front.size(); ++c)
    if (front[c])
      std::cout << "  " << out::combination_label(s, c) << ": " << x << " = " << vx->values[c] << unit(*vx) << ", "
                << y << " = " << vy->values[c] << unit(*vy) << "\n";
}

/// Writes the CSV through `path.partial`, renamed when complete (a regular file), or
/// straight into a non-regular target such as /dev/stdout.
void write_csv(const std::string& path, const std::string& text) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const bool special = fs::exists(path, ec) && !fs::is_regular_file(path, ec);
  const std::string tmp = special ? path : path + ".partial";
  std::ofstream csv(tmp, std::ios::binary | std::ios::trunc);
  csv << text;
  csv.close();
  if (!csv) {
    if (!special) fs::remove(tmp, ec);
    throw WriteFailure("--csv " + path + ": writing failed");
  }
  if (special) return;
  fs::rename(tmp, path, ec);
  if (ec) {
    fs::remove(tmp, ec);
    throw WriteFailure("--csv " + path + ": cannot rename " + tmp + " into place: " + ec.message());
  }
}

int run_summarize(const SummarizeFlags& f) {
  check_output_file(f.output, "-o", f.input, "OUT.h5", f.force);
  if (!f.csv.empty()) {
    check_output_file(f.csv, "--csv", f.input, "OUT.h5", f.force);
    std::error_code ec;
    if (f.csv == f.output || std::filesystem::equivalent(f.csv, f.output, ec))
      throw InputError("--csv " + f.csv + ": is the same file as -o " + f.output + ": choose another file");
  }
  std::pair<std::string, std::string> axes;
  if (!f.pareto.empty()) axes = parse_pareto(f.pareto);
  out::StudySummary s;
  std::vector<std::uint8_t> front;
  try {
    s = out::summarize_study(f.input);
    if (!f.pareto.empty()) front = out::pareto_front(s, axes.first, axes.second);
    out::write_summary(s, f.output, f.force, front, f.pareto);
  } catch (const out::OutputError& e) {
    throw InputError(e.what());
  } catch (const out::H5Error& e) {
    throw InputError(f.input + ": " + e.what());
  }
  if (!f.csv.empty()) write_csv(f.csv, out::summary_csv(s, front));
  if (f.json) {
    std::cout << summary_json(s, front, f.pareto).dump(2) << "\n";
    return kExitOk;
  }
  std::string reduced;
  for (const auto& r : s.reduced_axes) reduced += (reduced.empty() ? "" : ", ") + r;
  std::cout << "summarized " << f.input << " (" << s.kind << ", reduced over " << reduced << ") into "
            << s.combinations() << " design combinations: wrote " << f.output << "\n";
  if (!s.volume_note.empty()) std::cout << "note: " << s.volume_note << "\n";
  if (!front.empty()) print_front(s, front, axes.first, axes.second);
  return kExitOk;
}

}  // namespace

Runner register_summarize(CLI::App& app) {
  auto f = std::make_shared<SummarizeFlags>();
  CLI::App* sub = app.add_subcommand(
      "summarize", "Design figures of merit of a finished study: workspace volume (with its error bound), "
                   "feasible fraction, stiffness, manipulability, discrepancy and rod loads per design");
  sub->add_option("file", f->input, "Finished study output (OUT.h5)")->required();
  sub->add_option("-o,--output", f->output, "Summary file to write (SUMMARY.h5)")->required();
  sub->add_option("--csv", f->csv, "Also write one CSV row per design combination to this file");
  sub->add_flag("--json", f->json, "Print the summary as JSON on stdout");
  sub->add_option("--pareto", f->pareto,
                  "x,y: list the design combinations that no other beats on both variables (each in its "
                  "'better' sense) and store them as the variable 'pareto'");
  sub->add_flag("--force", f->force, "Replace existing output files");
  return [sub, f]() -> int {
    if (!sub->parsed()) return -1;
    return run_summarize(*f);
  };
}

}  // namespace vcmap::cli
