#include "grids/study_internal.hpp"

#include <cmath>
#include <numbers>
#include <string>

#include "core/model/limits.hpp"
#include "core/paper/fig8.hpp"

namespace vcmap::grid {

namespace {

std::string written(const YamlNode& n) { return n.is_scalar() ? n.raw().Scalar() : std::string(); }

}  // namespace

bool read_builtin_disk_robot(const YamlNode& root, Study* s) {
  const auto r = root.find("robot");
  if (r && (r->is_map() || r->as_string() != "fig8")) return false;
  s->robot = fig8_robot_spec();
  s->robot_source = kFig8RobotSource;
  return true;
}

void set_disk_defaults(Study* s) {
  s->solver.steps_per_region = 200;  // reference accuracy, as `vcmap disks`
  s->outputs.discrepancy_samples = 41;
}

void read_disk_model(const YamlNode& d, Study* s) {
  d.expect_map();
  d.check_keys({"disks", "tolerance", "max_step", "max_iterations", "max_continuation_steps"});
  const int n = static_cast<int>(s->robot.segments.size());
  DiskOptions& o = s->disk.options;
  if (const auto k = d.find("disks")) {
    std::vector<int> v;
    if (k->is_list()) {
      for (const YamlNode& it : k->items()) v.push_back(it.as_int(1, 1000));
    } else {
      v.push_back(k->as_int(1, 1000));
    }
    if (v.size() == 1) v.assign(n, v[0]);
    if (static_cast<int>(v.size()) != n) {
      k->fail("expected one disk count, or one per segment (" + std::to_string(n) + "), got " +
              std::to_string(v.size()));
    }
    s->disk.disks = v;
  }
  if (const auto t = d.find("tolerance")) {
    o.tolerance = t->as_quantity(Dimension::dimensionless);
    if (!(o.tolerance >= limits::kMinTolerance && o.tolerance <= limits::kMaxTolerance)) {
      t->fail("tolerance = " + written(*t) + " is invalid: expected a number from 1e-15 to 0.01, e.g. 1e-6");
    }
  }
  if (const auto t = d.find("max_step")) {
    o.max_step = t->as_quantity(Dimension::length);
    if (!(o.max_step >= 1e-6 && o.max_step <= 1.0)) {
      t->fail("max_step = " + written(*t) + " is invalid: expected a length from 1um to 1m, e.g. 0.5mm");
    }
  }
  o.max_iterations = d.integer_or("max_iterations", o.max_iterations, 1, limits::kMaxIterations);
  o.max_continuation_steps =
      d.integer_or("max_continuation_steps", o.max_continuation_steps, 1, limits::kMaxIterations);
  std::string err;
  if (!o.IsValid(&err)) d.fail(err);
}

void read_disk_outputs(const YamlNode& o, Study* s) {
  o.expect_map();
  o.check_keys({"discrepancy_samples", "timings"});
  s->outputs.discrepancy_samples = o.integer_or("discrepancy_samples", s->outputs.discrepancy_samples, 2, 100000);
  s->disk.timings = o.boolean_or("timings", s->disk.timings);
}

void check_disk_study(const Study& s, const YamlNode& root, const std::vector<YamlNode>& axis_nodes) {
  const bool one_segment = s.robot.segments.size() == 1;
  if (const auto so = root.find("solver"); so && so->has("continuation")) {
    so->at("continuation").fail("a disk study solves the VCM directly (the disk model has its own "
                                "continuation, disk_model.max_continuation_steps): expected no continuation");
  }
  if (const auto c = root.find("conditions")) {
    if (c->has("feed") && s.conditions.feed.value_or(0) != 0) {
      c->at("feed").fail("the disk model has no stem: expected feed 0 (or no feed) in a disk study");
    }
    if (c->has("distributed_moment") && s.conditions.loads.distributed_moment.norm() > 0) {
      c->at("distributed_moment").fail("the disk model takes no distributed moment: expected [0, 0, 0]");
    }
    if (c->has("distributed_force") && !one_segment && s.conditions.loads.distributed_force.norm() > 0) {
      c->at("distributed_force").fail("the disk model takes a backbone distributed force only on "
                                      "single-segment robots");
    }
  }
  if (s.robot.stem.default_feed != 0 && !s.conditions.feed) {
    (root.find("robot") ? root.at("robot") : root)
        .fail("the robot's default feed is " + std::to_string(s.robot.stem.default_feed) +
              " m but the disk model has no stem: expected conditions.feed: 0");
  }
  for (std::size_t a = 0; a < s.axes.size(); ++a) {
    const GridAxis& ax = s.axes[a];
    for (std::size_t m = 0; m < ax.params.size(); ++m) {
      const Parameter& p = ax.params[m];
      const YamlNode& node = axis_nodes[a];
      if (p.target == Target::feed) node.fail("the disk model has no stem: a disk study cannot sweep the feed");
      const bool dm = p.load == LoadKind::distributed_moment && parameter_family(p.target).load_part != LoadPart::none;
      const bool df = p.load == LoadKind::distributed_force && parameter_family(p.target).load_part != LoadPart::none;
      if (dm) node.fail("the disk model takes no distributed moment: a disk study cannot sweep " + p.name);
      if (df && !one_segment) {
        node.fail("the disk model takes a backbone distributed force only on single-segment robots: "
                  "expected no " + p.name + " axis");
      }
      if (p.target == Target::theta) {
        for (double v : ax.values[m]) {
          if (!(std::abs(v) <= std::numbers::pi)) {
            node.fail("bend angle " + format_exact(v) + " rad of " + p.name + ": expected |theta| <= 180deg");
          }
        }
      }
    }
  }
}

}  // namespace vcmap::grid
