// summarize_study (outputs/summary.hpp): one pass over the rows of a finished study,
// the points of each design combination gathered, then reduced.
#include "outputs/summary.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include "core/model/config.hpp"
#include "grids/parameters.hpp"

namespace vcmap::out {

namespace fs = std::filesystem;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

std::string string_attr(const Attributes& attrs, const std::string& name) {
  const AttrValue* a = find_attribute(attrs, name);
  return a && std::holds_alternative<std::string>(*a) ? std::get<std::string>(*a) : std::string();
}

const Variable* find_var(const StudySchema& s, const std::string& name) {
  for (const auto& v : s.variables)
    if (v.name == name) return &v;
  return nullptr;
}

/// The registry parameter of an axis: its own name, or (a zipped axis renamed with
/// `name:`) one of the parameters stored as "... (zipped with AXIS)".
std::optional<grid::Parameter> axis_parameter(const StudySchema& s, const Axis& axis, const RobotSpec& robot) {
  if (auto r = grid::resolve_parameter(axis.name, robot); r.parameter) return r.parameter;
  const std::string tag = "(zipped with " + axis.name + ")";
  for (const auto& v : s.variables)
    if (v.long_name.find(tag) != std::string::npos)
      if (auto r = grid::resolve_parameter(v.name, robot); r.parameter) return r.parameter;
  return std::nullopt;
}

/// Per-point statistics gathered over the workspace set of each combination.
struct StatSource {
  std::string variable;  ///< study variable
  int component;         ///< trailing index (-1: scalar; -2: every component, max |.|)
  std::string suffix;    ///< of the summary names
};

struct Combo {
  std::vector<std::uint8_t> in_set;          ///< per actuation point
  std::vector<Eigen::Vector3d> tips;         ///< FK: per actuation point, NaN outside the set
  std::vector<std::vector<double>> samples;  ///< per StatSource (component >= -1)
  std::vector<double> maxima;                ///< per StatSource (component == -2)
};

double median(std::vector<double> v) {
  if (v.empty()) return kNaN;
  const std::size_t m = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(m), v.end());
  const double hi = v[m];
  if (v.size() % 2) return hi;
  return 0.5 * (hi + *std::max_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(m)));
}

double min_of(const std::vector<double>& v) { return v.empty() ? kNaN : *std::min_element(v.begin(), v.end()); }
double max_of(const std::vector<double>& v) { return v.empty() ? kNaN : *std::max_element(v.begin(), v.end()); }

/// An angle axis sampled evenly over the full circle, e.g. a bending direction at 0, 30,
/// ..., 330 deg: its last sample neighbours its first.
bool full_circle(const Axis& a) {
  const std::vector<double>& v = a.values;
  if (a.units != "rad" || v.size() < 3) return false;
  const double step = v[1] - v[0];
  for (std::size_t i = 1; i < v.size(); ++i)
    if (std::abs(v[i] - v[i - 1] - step) > 1e-9 * std::abs(step)) return false;
  return std::abs(std::abs(step) * static_cast<double>(v.size()) - 2 * std::numbers::pi) < 1e-9;
}

/// Index arithmetic: a point's flat index -> (combination, actuation point).
struct Layout {
  std::vector<std::size_t> sizes;
  std::vector<bool> reduced;
  std::vector<std::size_t> kept_stride, act_stride;
  std::size_t combos = 1, act_points = 1;

  void init() {
    const std::size_t n = sizes.size();
    kept_stride.assign(n, 0);
    act_stride.assign(n, 0);
    for (std::size_t a = n; a-- > 0;) {
      if (reduced[a]) {
        act_stride[a] = act_points;
        act_points *= sizes[a];
      } else {
        kept_stride[a] = combos;
        combos *= sizes[a];
      }
    }
  }
};

struct Reader {
  std::string name;
  std::size_t per_point;
  RowReader rows;
};

class Summarizer {
 public:
  Summarizer(const StudyState& state, StudySummary* out) : st_(state), s_(state.schema), out_(out) {}
  void run();

 private:
  void classify();
  void read_rows();
  void reduce();
  void add(const std::string& name, const std::string& units, const std::string& long_name,
           const std::string& better, std::vector<double> values, bool int64 = false) {
    out_->variables.push_back({name, units, long_name, better, int64, std::move(values)});
  }
  VolumeEstimate volume(const Combo& c) const;

  const StudyState& st_;
  const StudySchema& s_;
  StudySummary* out_;
  bool ik_ = false;
  Layout layout_;
  std::vector<grid::Target> targets_;  ///< per axis
  std::vector<StatSource> stats_;
  std::vector<Combo> combos_;
};

void Summarizer::classify() {
  const std::string file = st_.file.string();
  if (find_var(s_, "disk_status"))
    throw OutputError("'" + file + "' is a disk study (kind: disks): it has no workspace to summarize");
  const Variable* status = find_var(s_, "status");
  if (!status) throw OutputError("'" + file + "' has no 'status' variable: not a vcmap study file");
  for (const auto& [k, v] : status->extra_attrs)
    if (k == "flag_meanings" && std::holds_alternative<std::string>(v))
      ik_ = std::get<std::string>(v).find("unreachable") != std::string::npos;
  out_->kind = ik_ ? "ik" : "fk";
  const std::string robot_yaml = string_attr(s_.attributes, "robot_yaml");
  if (robot_yaml.empty()) throw OutputError("'" + file + "' has no 'robot_yaml' attribute: not a vcmap study file");
  const RobotSpec robot = parse_robot_yaml(robot_yaml, file + ": robot_yaml");
  for (const auto& a : s_.axes) {
    const auto p = axis_parameter(s_, a, robot);
    if (!p) throw OutputError("'" + file + "': axis '" + a.name + "' is no parameter of the registry");
    const grid::Role role = grid::parameter_family(p->target).role;
    const bool reduced = ik_ ? role == grid::Role::ik_target
                             : role == grid::Role::actuation || role == grid::Role::operating;
    layout_.sizes.push_back(a.values.size());
    layout_.reduced.push_back(reduced);
    targets_.push_back(p->target);
    if (reduced) out_->reduced_axes.push_back(a.name);
    else out_->axes.push_back({a.name, a.values, a.units, a.long_name});
  }
  layout_.init();
  if (!ik_ && !find_var(s_, "tip_position"))
    throw OutputError("'" + file + "' has no 'tip_position' (outputs.tip: false): the FK workspace needs it");
  // The statistics the study's outputs allow (docs/hdf5-layout.md §14).
  if (find_var(s_, "directional_stiffness"))
    for (int k = 0; k < 3; ++k) stats_.push_back({"directional_stiffness", k, std::string(1, "xyz"[k])});
  if (find_var(s_, "manipulability")) stats_.push_back({"manipulability", -1, ""});
  if (find_var(s_, "tip_discrepancy")) stats_.push_back({"tip_discrepancy", -1, ""});
  if (find_var(s_, "rod_max_strain")) stats_.push_back({"rod_max_strain", -2, ""});
  if (find_var(s_, "rod_force")) stats_.push_back({"rod_force", -2, ""});
}

void Summarizer::read_rows() {
  const Eigen::Vector3d nan3 = Eigen::Vector3d::Constant(kNaN);
  combos_.resize(layout_.combos);
  for (auto& c : combos_) {
    c.in_set.assign(layout_.act_points, 0);
    if (!ik_) c.tips.assign(layout_.act_points, nan3);
    c.samples.resize(stats_.size());
    c.maxima.assign(stats_.size(), kNaN);
  }
  auto open = [&](const std::string& name) -> std::optional<Reader> {
    const Variable* v = find_var(s_, name);
    if (!v) return std::nullopt;
    return Reader{name, s_.values_per_point(*v), RowReader(st_.file, name)};
  };
  std::optional<Reader> status = open("status"), stable = open("stable"), feasible = open("feasible"),
                        tip = ik_ ? std::nullopt : open("tip_position");
  std::vector<Reader> stat_readers;
  for (const auto& src : stats_) stat_readers.push_back(*open(src.variable));

  const std::size_t n_axes = layout_.sizes.size(), row_len = s_.row_length();
  std::vector<std::size_t> idx(n_axes, 0);
  for (std::size_t row = 0; row < s_.row_count(); ++row) {
    std::size_t r = row, kept0 = 0, act0 = 0;
    for (std::size_t a = n_axes - 1; a-- > 0;) {
      idx[a] = r % layout_.sizes[a];
      r /= layout_.sizes[a];
      kept0 += idx[a] * layout_.kept_stride[a];
      act0 += idx[a] * layout_.act_stride[a];
    }
    auto read = [&](Reader& rd) {
      try {
        return rd.rows.row(row).values;
      } catch (const H5Error& e) {
        throw OutputError("'" + st_.file.string() + "': row " + std::to_string(row) + " of '" + rd.name +
                          "' cannot be read (a damaged file: " + e.what() + ")");
      }
    };
    const std::vector<double> stv = read(*status);
    const std::vector<double> sbv = stable ? read(*stable) : std::vector<double>();
    const std::vector<double> fev = feasible ? read(*feasible) : std::vector<double>();
    const std::vector<double> tpv = tip ? read(*tip) : std::vector<double>();
    std::vector<std::vector<double>> stat_rows;
    for (auto& rd : stat_readers) stat_rows.push_back(read(rd));
    for (std::size_t j = 0; j < row_len; ++j) {
      const std::size_t last = n_axes - 1;
      Combo& c = combos_[kept0 + j * layout_.kept_stride[last]];
      const std::size_t act = act0 + j * layout_.act_stride[last];
      const bool in = stv[j] == 0 && (sbv.empty() || sbv[j] == 1) && (fev.empty() || fev[j] == 1);
      if (!in) continue;
      c.in_set[act] = 1;
      if (tip) c.tips[act] = Eigen::Vector3d(tpv[3 * j], tpv[3 * j + 1], tpv[3 * j + 2]);
      for (std::size_t k = 0; k < stats_.size(); ++k) {
        const std::size_t per = stat_readers[k].per_point;
        const double* v = stat_rows[k].data() + j * per;
        if (stats_[k].component >= 0) {
          if (!std::isnan(v[stats_[k].component])) c.samples[k].push_back(v[stats_[k].component]);
        } else if (stats_[k].component == -1) {
          if (!std::isnan(v[0])) c.samples[k].push_back(v[0]);
        } else {
          for (std::size_t q = 0; q < per; ++q)
            if (!std::isnan(v[q]) && !(std::abs(v[q]) <= c.maxima[k])) c.maxima[k] = std::abs(v[q]);
        }
      }
    }
  }
}

VolumeEstimate Summarizer::volume(const Combo& c) const {
  if (!ik_) {
    std::vector<std::size_t> shape;
    std::vector<bool> periodic;
    for (std::size_t a = 0; a < layout_.sizes.size(); ++a)
      if (layout_.reduced[a]) {
        shape.push_back(layout_.sizes[a]);
        periodic.push_back(full_circle(s_.axes[a]));
      }
    return refined_voxel_volume(c.tips, shape, periodic);
  }
  // IK: the target position axes (x, y, z order); a position counts when any target
  // orientation sampled there is reachable and feasible.
  std::vector<double> coords[3];
  std::size_t pos_axis[3] = {0, 0, 0};
  for (std::size_t a = 0; a < layout_.sizes.size(); ++a) {
    const int k = targets_[a] == grid::Target::target_x   ? 0
                  : targets_[a] == grid::Target::target_y ? 1
                  : targets_[a] == grid::Target::target_z ? 2
                                                          : -1;
    if (k >= 0) {
      coords[k] = s_.axes[a].values;
      pos_axis[k] = a;
    }
  }
  std::vector<std::uint8_t> inside(coords[0].size() * coords[1].size() * coords[2].size(), 0);
  std::vector<std::size_t> idx(layout_.sizes.size());
  for (std::size_t p = 0; p < c.in_set.size(); ++p) {
    if (!c.in_set[p]) continue;
    std::size_t cell = 0;
    for (int k = 0; k < 3; ++k) {
      const std::size_t a = pos_axis[k];
      cell = cell * coords[k].size() + (p / layout_.act_stride[a]) % layout_.sizes[a];
    }
    inside[cell] = 1;
  }
  return cell_volume(inside, coords[0], coords[1], coords[2]);
}

void Summarizer::reduce() {
  // Axes that span a dimension of the workspace: FK, every actuation axis of >= 2
  // values; IK, the target position axes of >= 2 values.
  int spanning = 0;
  for (std::size_t a = 0; a < layout_.sizes.size(); ++a) {
    const bool position = targets_[a] == grid::Target::target_x || targets_[a] == grid::Target::target_y ||
                          targets_[a] == grid::Target::target_z;
    if (layout_.reduced[a] && layout_.sizes[a] >= 2 && (!ik_ || position)) ++spanning;
  }
  const bool solid = spanning >= 3;
  if (!solid) {
    const char* shape = spanning == 2 ? "a surface" : spanning == 1 ? "a curve" : "a point";
    out_->volume_note = std::string(ik_ ? "the target grid spans " : "the actuation grid spans ") +
                        std::to_string(spanning) + (ik_ ? " position" : "") + (spanning == 1 ? " axis" : " axes") +
                        " of more than one value: " +
                        "the workspace set is " + shape + ", of volume 0 (point_count counts its points)";
  }
  out_->volume_method =
      ik_ ? "target-grid cells: the Voronoi boxes of the reachable-and-feasible target positions; error: half "
            "the boxes with a 26-neighbour of the other kind (docs/model.md section 14.2)"
          : "voxel occupancy of the tip positions at the edge h = max(max_k d_k, sum_k d_k / 2) of the largest "
            "tip distances d_k of grid neighbours; midpoint of [interior, occupied + shell] voxels times h^3, "
            "error its half-width (docs/model.md section 14.1)";
  const std::size_t n = combos_.size();
  std::vector<double> vol(n), err(n), frac(n), count(n), hsize(n);
  for (std::size_t i = 0; i < n; ++i) {
    const Combo& c = combos_[i];
    const auto pts = static_cast<std::size_t>(std::count(c.in_set.begin(), c.in_set.end(), 1));
    count[i] = static_cast<double>(pts);
    frac[i] = static_cast<double>(pts) / static_cast<double>(c.in_set.size());
    const VolumeEstimate e = solid && pts ? volume(c) : VolumeEstimate{};
    vol[i] = e.volume;
    err[i] = e.error;
    hsize[i] = e.voxel_size;
  }
  add("workspace_volume", "m3", "workspace volume (converged, stable and feasible tip positions)", "higher", vol);
  add("workspace_volume_error", "m3", "bound on |workspace_volume - true volume| of the volume method", "none", err);
  add("feasible_fraction", "1", "fraction of the reduced grid points in the workspace set", "higher", frac);
  add("point_count", "1", "points of the workspace set", "none", count, true);
  if (!ik_ && solid) add("voxel_size", "m", "voxel edge h of the volume estimate", "none", hsize);
  for (std::size_t k = 0; k < stats_.size(); ++k) {
    const StatSource& src = stats_[k];
    std::vector<double> a(n), b(n);
    for (std::size_t i = 0; i < n; ++i) {
      const auto& v = combos_[i].samples[k];
      const bool max_kind = src.variable == "tip_discrepancy";
      a[i] = src.component == -2 ? combos_[i].maxima[k] : max_kind ? max_of(v) : min_of(v);
      b[i] = src.component == -2 ? kNaN : median(v);
    }
    if (src.variable == "directional_stiffness") {
      const std::string axis = " along " + src.suffix + "_w over the workspace set";
      add("min_stiffness_" + src.suffix, "N/m", "smallest directional tip stiffness" + axis, "higher", a);
      add("median_stiffness_" + src.suffix, "N/m", "median directional tip stiffness" + axis, "higher", b);
    } else if (src.variable == "manipulability") {
      add("min_manipulability", "SI", "smallest manipulability over the workspace set", "higher", a);
      add("median_manipulability", "SI", "median manipulability over the workspace set", "higher", b);
    } else if (src.variable == "tip_discrepancy") {
      add("max_tip_discrepancy", "m", "largest CC-vs-VC tip distance over the workspace set", "lower", a);
      add("median_tip_discrepancy", "m", "median CC-vs-VC tip distance over the workspace set", "lower", b);
    } else if (src.variable == "rod_max_strain") {
      add("max_rod_strain", "1", "largest rod surface strain over rods and the workspace set", "lower", a);
    } else {
      add("max_rod_force", "N", "largest rod force magnitude |EA eps| over rods and the workspace set", "lower", a);
    }
  }
}

void Summarizer::run() {
  classify();
  read_rows();
  reduce();
}

}  // namespace

std::size_t StudySummary::combinations() const {
  std::size_t n = 1;
  for (const auto& a : axes) n *= a.values.size();
  return n;
}

const SummaryVariable* StudySummary::find(const std::string& name) const {
  for (const auto& v : variables)
    if (v.name == name) return &v;
  return nullptr;
}

StudySummary summarize_study(const fs::path& file) {
  const StudyState state = read_state(file);
  const std::string name = state.file.string();
  if (state.file.extension() == ".partial")
    throw OutputError("'" + name + "' is an unfinished run (.partial): resume it (vcmap run ... --resume) first");
  if (state.rows_done != state.schema.row_count())
    throw OutputError("'" + name + "' holds " + std::to_string(state.rows_done) + " of " +
                      std::to_string(state.schema.row_count()) + " rows: not a finished study");
  StudySummary s;
  s.source = file;
  s.study_name = string_attr(state.schema.attributes, "title");
  Summarizer sum(state, &s);
  try {
    sum.run();
  } catch (const InputError& e) {
    throw OutputError(e.what());
  }
  return s;
}

}  // namespace vcmap::out
