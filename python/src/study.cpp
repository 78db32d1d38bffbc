// Studies from Python: vcmap._core._run_study (the library's out::run_study with the GIL
// released; python/vcmap/__init__.py wraps it into vcmap.run_study, which returns the
// xarray.Dataset) and vcmap.validate (the size `vcmap validate` prints, as a dict).
#include <algorithm>
#include <atomic>
#include <filesystem>
#include <optional>
#include <string>
#include <system_error>

#include "common.hpp"
#include "core/solvers/fk.hpp"
#include "core/model/robot.hpp"
#include "grids/engine.hpp"
#include "grids/study.hpp"
#include "outputs/study_runner.hpp"
#include "outputs/study_writer.hpp"

namespace vcmap::py_bind {

namespace fs = std::filesystem;

namespace {

bool ends_with(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

/// The study of a `study=` argument: a dict in the study YAML schema (relative robot paths
/// against the current directory), a path (str or os.PathLike) of a study file, or YAML
/// text. A str names a file when it is one line and an existing file or ends in .yaml/.yml.
grid::Study study_of(const py::handle& h, std::string* shown) {
  if (py::isinstance<py::dict>(h)) {
    if (shown) *shown = "<dict>";
    return grid::load_study_yaml(yaml_text_of_dict(h), "<dict>", fs::current_path());
  }
  if (!py::isinstance<py::str>(h) && py::hasattr(h, "__fspath__")) {
    const std::string path = py::str(py::module_::import("os").attr("fspath")(h)).cast<std::string>();
    if (shown) *shown = py::repr(py::str(path)).cast<std::string>();
    return grid::load_study_file(path);
  }
  if (py::isinstance<py::str>(h)) {
    const std::string s = h.cast<std::string>();
    const bool one_line = !s.empty() && s.find('\n') == std::string::npos;
    std::error_code ec;
    if (one_line && (fs::is_regular_file(s, ec) || ends_with(s, ".yaml") || ends_with(s, ".yml"))) {
      if (shown) *shown = py::repr(h).cast<std::string>();
      return grid::load_study_file(s);
    }
    if (shown) *shown = "<yaml text>";
    return grid::load_study_yaml(s, "<string>", fs::current_path());
  }
  throw py::type_error("study: expected a study YAML path, YAML text or a dict in the study schema, got " +
                       py::repr(h).cast<std::string>());
}

py::dict progress_dict(const grid::Progress& p, bool done) {
  py::dict d;
  d["rows_done"] = p.rows_done;
  d["rows_total"] = p.rows_total;
  d["points_done"] = p.points_done;
  d["points_total"] = p.points_total;
  d["elapsed"] = p.elapsed;
  py::dict counts;
  for (std::size_t k = 0; k < 4; ++k) counts[to_string(static_cast<SolveStatus>(k))] = p.status_counts[k];
  d["status_counts"] = counts;
  d["done"] = done;
  return d;
}

/// Observer of a run started from Python: every progress() (after each row and about
/// every 200 ms) takes the GIL briefly to run Python's signal handlers
/// (PyErr_CheckSignals: Ctrl-C raises KeyboardInterrupt there) and the progress callable;
/// an exception of either sets the stop flag and is raised once the runner returned.
class PyObserver : public out::RunObserver {
 public:
  PyObserver(std::atomic<bool>& stop, py::object callback) : stop_(stop), callback_(std::move(callback)) {}

  void progress(const grid::Progress& p) override {
    last_ = p;
    py::gil_scoped_acquire gil;
    poll(p, false);
  }
  void computed() override {
    py::gil_scoped_acquire gil;
    poll(last_, true);
  }

  /// The pending Python exception (KeyboardInterrupt, or the callable's), if any.
  std::optional<py::error_already_set>& error() { return error_; }

 private:
  void poll(const grid::Progress& p, bool done) {
    if (error_) return;
    if (PyErr_CheckSignals() != 0) {
      error_.emplace();  // fetches (and clears) KeyboardInterrupt
      stop_.store(true);
      return;
    }
    if (callback_.is_none()) return;
    if (done && stop_.load()) return;
    try {
      callback_(progress_dict(p, done));
    } catch (py::error_already_set& e) {
      error_.emplace(std::move(e));
      stop_.store(true);
    }
  }

  std::atomic<bool>& stop_;
  py::object callback_;
  grid::Progress last_;
  std::optional<py::error_already_set> error_;
};

std::string py_repr(const py::handle& h) { return py::repr(h).cast<std::string>(); }

py::dict report_dict(const out::RunReport& r) {
  py::dict d;
  d["outcome"] = r.outcome == out::RunReport::Outcome::completed ? "completed" : "interrupted";
  d["output"] = r.output.string();
  d["partial"] = r.partial.string();
  d["xmf"] = r.xmf.empty() ? py::object(py::none()) : py::object(py::str(r.xmf.string()));
  d["resumed"] = r.resumed;
  d["rows_planned"] = r.rows_planned;
  d["rows_this_run"] = r.rows_this_run;
  d["rows_done"] = r.rows_done;
  d["row_count"] = r.row_count;
  d["points_this_run"] = r.points_this_run;
  d["failures"] = r.failures;
  d["wall_seconds"] = r.wall_seconds;
  d["write_seconds"] = r.write_seconds;
  d["threads"] = r.threads;
  d["backend"] = grid::to_string(r.backend);
  d["points_per_second"] = r.points_per_second();
  return d;
}

py::dict run_study_py(const py::object& study_arg, const py::object& out_arg, const py::object& threads,
                      const std::string& backend, bool resume, bool force, const py::object& progress, int deflate,
                      double flush_interval) {
  std::string shown;
  const grid::Study study = study_of(study_arg, &shown);
  const fs::path output = py::str(py::module_::import("os").attr("fspath")(out_arg)).cast<std::string>();
  const auto b = grid::parse_backend(backend);
  if (!b) throw InputError("run_study: backend \"" + backend + "\": expected tbb or openmp");
  if (resume && force) throw InputError("run_study: resume=True and force=True exclude each other");
  if (deflate < 0 || deflate > 9) throw InputError("run_study: deflate " + std::to_string(deflate) + ": expected 0..9");
  if (!(flush_interval >= 0 && flush_interval <= 3600))
    throw InputError("run_study: flush_interval " + text_of(py::float_(flush_interval)) +
                     ": expected a number of seconds from 0 to 3600 (as vcmap run --flush-interval)");
  int nthreads = 0;
  if (given(threads)) {
    nthreads = integer_in(threads, "run_study: threads", 1, 1024);
  }
  if (!progress.is_none() && !PyCallable_Check(progress.ptr())) {
    throw py::type_error("run_study: progress must be True, False, None or a callable taking a dict");
  }

  std::string cmd = "python: vcmap.run_study(" + shown + ", " + py_repr(py::str(output.string()));
  if (nthreads > 0) cmd += ", threads=" + std::to_string(nthreads);
  if (*b != grid::Backend::tbb) cmd += ", backend='" + backend + "'";
  if (resume) cmd += ", resume=True";
  if (force) cmd += ", force=True";
  cmd += ")";

  std::atomic<bool> stop{false};
  out::RunOptions o;
  o.strategy = out::RunStrategy::serial;
  o.backend = *b;
  o.threads = nthreads;
  o.resume = resume;
  o.force = force;
  o.deflate_level = deflate;
  o.flush_interval = flush_interval;
  o.command_line = cmd;
  o.stop = &stop;
  PyObserver observer(stop, progress);
  out::RunReport report;
  try {
    py::gil_scoped_release nogil;
    report = out::run_study(study, output, o, &observer);
  } catch (const out::ResumeMismatch& e) {
    throw InputError("the study changed since the interrupted run; refusing to resume (" + std::string(e.what()) +
                     "); write the changed study to another file, or pass force=True to start over");
  } catch (const out::FileBusy& e) {
    throw InputError(e.what());  // resume=True or force=True would be refused alike
  } catch (const out::OutputError& e) {
    std::string hint;
    if (!resume && fs::exists(out::partial_path_for(output))) {
      hint = "; pass resume=True to continue the interrupted run, or force=True to start over";
    } else if (!resume && fs::exists(output)) {
      hint = "; pass force=True to overwrite it, or choose another output";
    }
    throw InputError(std::string(e.what()) + hint);
  }
  if (observer.error()) throw std::move(*observer.error());
  return report_dict(report);
}

py::dict validate_py(const py::object& study_arg) {
  const grid::Study study = study_of(study_arg, nullptr);
  const grid::Engine engine(study);
  const Robot robot(study.robot, study.robot_source);
  py::dict d;
  d["name"] = study.name;
  d["source"] = study.source;
  d["kind"] = study.kind == grid::StudyKind::ik ? "ik" : study.kind == grid::StudyKind::disks ? "disks" : "fk";
  d["robot"] = study.robot.name;
  d["robot_source"] = study.robot_source;
  d["points"] = study.point_count();
  d["rows"] = study.row_count();
  d["row_length"] = study.row_length();
  py::dict axes;
  py::list params;
  for (const grid::GridAxis& a : study.axes) {
    axes[py::str(a.name)] = a.size();
    for (std::size_t m = 0; m < a.params.size(); ++m) {
      const grid::Parameter& p = a.params[m];
      const auto [lo, hi] = std::minmax_element(a.values[m].begin(), a.values[m].end());
      py::dict q;
      q["name"] = p.name;
      q["axis"] = a.name;
      q["size"] = a.size();
      q["min"] = *lo;
      q["max"] = *hi;
      q["units"] = p.units;
      q["long_name"] = p.long_name;
      q["zipped"] = m > 0;
      params.append(q);
    }
  }
  d["axes"] = axes;
  d["parameters"] = params;
  const grid::StudySchema layout = grid::output_layout(study);
  py::list vars;
  for (const grid::Variable& v : layout.variables) vars.append(v.name);
  d["variables"] = vars;
  d["expected_bytes"] = grid::expected_output_bytes(study, layout);
  if (study.has_design_axes()) {
    d["designs"] = engine.design_count();
    if (engine.design_count() <= grid::Engine::kMaxCachedDesigns) d["invalid_designs"] = engine.invalid_designs();
  }
  py::list warnings;
  for (const std::string& w : robot.warnings()) warnings.append(w);
  d["warnings"] = warnings;
  return d;
}

}  // namespace

void bind_studies(py::module_& m) {
  m.def("_run_study", &run_study_py, py::arg("study"), py::arg("out"), py::arg("threads") = py::none(),
        py::arg("backend") = "tbb", py::arg("resume") = false, py::arg("force") = false,
        py::arg("progress") = py::none(), py::arg("deflate") = 0, py::arg("flush_interval") = 5.0,
        "The library's study runner (vcmap.run_study wraps it); returns the run report as a dict.");
  m.def("validate", &validate_py, py::arg("study"),
        R"doc(Checks a study without running it and returns its size, as `vcmap validate` prints it.

study: a study YAML path (str or os.PathLike), YAML text, or a dict in the study schema
(configs/studies/*.yaml; relative robot paths against the current directory).
Returns a dict: name, source, kind ("fk"/"ik"/"disks"), robot, robot_source, points (grid
points), rows, row_length (points per warm-started row, the last axis), axes ({name:
size}, outermost first), parameters (per axis parameter: name, axis, size, min, max in
SI, units, long_name, zipped), variables (the stored datasets), expected_bytes (the
uncompressed output size [bytes]), designs / invalid_designs (studies with design axes),
warnings. Bad studies raise ValueError (vcmap.InputError) "FILE:LINE: key ...".)doc");
}

}  // namespace vcmap::py_bind
