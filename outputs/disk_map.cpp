// Assumption map of the VCM against the discrete-disk model: see disk_map.hpp.
#include "outputs/disk_map.hpp"

#include <hdf5_hl.h>
#include <oneapi/tbb/parallel_for.h>
#include <oneapi/tbb/task_arena.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <mutex>
#include <sstream>
#include <numbers>
#include <thread>

#include "core/model/config.hpp"
#include "core/paper/fig8.hpp"
#include "core/model/units.hpp"
#include "grids/axis_checks.hpp"
#include "outputs/study_writer.hpp"

namespace vcmap::out {

namespace fs = std::filesystem;
using h5::check;
using h5::check_id;

namespace {

/// Values of an axis map: exactly one of `values` (list) or `linspace` ([start, stop,
/// count] or {start, stop, count}).
std::vector<double> axis_values(const YamlNode& entry, Dimension dim) {
  entry.exclusive_keys({"values", "linspace"}, true);
  if (const auto v = entry.find("values")) {
    auto out = v->as_quantity_list(dim);
    if (out.empty()) v->fail("expected at least one value");
    grid::check_distinct(*v, entry.path().substr(entry.path().rfind('.') + 1), out, si_unit(dim));
    return out;
  }
  const YamlNode spec = entry.at("linspace");
  if (spec.is_list()) {
    if (spec.size() != 3)
      spec.fail("expected [start, stop, count], e.g. [10deg, 90deg, 9], got " +
                std::to_string(spec.size()) + " item(s)");
  } else if (spec.is_map()) {
    spec.check_keys({"start", "stop", "count"});
  } else {
    spec.fail("expected [start, stop, count] or {start, stop, count}, got " + spec.kind());
  }
  const auto part = [&](std::size_t k, const char* name) {
    return spec.is_list() ? spec.item(k) : spec.at(name);
  };
  const YamlNode start_n = part(0, "start");
  const YamlNode stop_n = part(1, "stop");
  const YamlNode count_n = part(2, "count");
  const double a = start_n.as_quantity(dim), b = stop_n.as_quantity(dim);
  const int count = count_n.as_int(1, 10000);
  grid::check_spacing(spec, "linspace", a, b, count, start_n.as_string(), stop_n.as_string());
  std::vector<double> out(count);
  for (int k = 0; k < count; ++k)
    out[k] = count == 1 ? a : a + (b - a) * (static_cast<double>(k) / (count - 1));
  if (count > 1) out.back() = b;
  return out;
}

Eigen::Vector3d vec3(const YamlNode& n, Dimension dim) {
  const auto v = n.as_quantity_list(dim);
  if (v.size() != 3) n.fail("expected 3 components [x, y, z], got " + std::to_string(v.size()));
  return Eigen::Vector3d(v[0], v[1], v[2]);
}

std::vector<double> per_segment(const YamlNode& n, Dimension dim, int segments) {
  auto v = n.as_quantity_list(dim);
  if (v.size() == 1) v.assign(segments, v[0]);
  if (static_cast<int>(v.size()) != segments)
    n.fail((segments == 1 ? std::string("expected 1 value (the robot has one segment)")
                          : "expected 1 or " + std::to_string(segments) + " values (one per segment)") +
           ", got " + std::to_string(v.size()));
  return v;
}

}  // namespace

DiskMapConfig parse_disk_map(const std::string& text, const std::string& source_name) {
  const YamlDoc doc = YamlDoc::from_string(text, source_name);
  const YamlNode root = doc.root();
  if (root.is_null()) root.fail("the map config is empty: expected a map with key 'axes'");
  root.expect_map();
  root.check_keys({"title", "robot", "delta", "tip_force", "tip_moment", "distributed_force", "samples",
                   "warm_start", "solver", "axes"});
  DiskMapConfig c;
  c.source = source_name;
  c.text = text;
  c.title = root.string_or("title", "VCM assumption map (discrete-disk model)");
  c.robot = fig8_robot_spec();
  c.robot_source = "fig8 (built in)";
  if (const auto r = root.find("robot")) {
    if (r->is_map()) {
      c.robot = parse_robot_node(*r);
      c.robot_source = "inline";
    } else {
      const std::string name = r->as_string();
      if (name != "fig8") {
        fs::path rp(name);
        if (rp.is_relative()) rp = fs::path(source_name).parent_path() / rp;
        std::error_code ec;
        if (!fs::exists(rp, ec))
          r->fail("robot file '" + rp.string() + "' not found: expected 'fig8', a robot file "
                  "(relative to the map file) or an inline robot map");
        c.robot = load_robot_file(rp.string());
        c.robot_source = rp.string();
      }
    }
  }
  const int n = static_cast<int>(c.robot.segments.size());
  c.delta.assign(n, 0.0);
  if (const auto d = root.find("delta")) c.delta = per_segment(*d, Dimension::angle, n);
  if (const auto f = root.find("tip_force")) c.tip_force = vec3(*f, Dimension::force);
  if (const auto m = root.find("tip_moment")) c.tip_moment = vec3(*m, Dimension::moment);
  if (const auto f = root.find("distributed_force")) {
    c.distributed_force = vec3(*f, Dimension::force_per_length);
    if (n > 1 && c.distributed_force.norm() > 0)
      f->fail("the disk model takes a backbone distributed force only on single-segment robots");
  }
  c.samples = root.integer_or("samples", 41, 2, 10000);
  c.warm_start = root.boolean_or("warm_start", true);
  c.fk_options.steps_per_region = 200;  // reference accuracy, as vcmap disks
  if (const auto s = root.find("solver")) {
    s->check_keys({"disk_tolerance", "max_step", "max_continuation_steps", "vcm_steps_per_region"});
    if (const auto t = s->find("disk_tolerance")) {
      const double v = t->as_quantity(Dimension::dimensionless);
      if (!(v >= 1e-15 && v <= 1e-2)) t->fail("disk_tolerance = " + t->as_string() + ": expected a number from 1e-15 to 0.01");
      c.disk_options.tolerance = v;
    }
    if (const auto t = s->find("max_step")) {
      const double v = t->as_quantity(Dimension::length);
      // >= 1 um as --max-step: a smaller step multiplies the RK4 steps per rod span past 10^5.
      if (!(v >= 1e-6 && v <= 1.0)) t->fail("max_step = " + t->as_string() + ": expected a length from 1um to 1m, e.g. 0.5mm");
      c.disk_options.max_step = v;
    }
    c.disk_options.max_continuation_steps = s->integer_or("max_continuation_steps", 400, 1, 100000);
    c.fk_options.steps_per_region = s->integer_or("vcm_steps_per_region", 200, 1, 100000);
  }
  const YamlNode axes = root.at("axes");
  axes.expect_map();
  axes.check_keys({"theta", "disks", "load"});
  {
    const YamlNode th = axes.at("theta");
    th.expect_map();
    th.check_keys({"values", "linspace"});
    c.theta = axis_values(th, Dimension::angle);
    for (double v : c.theta)
      if (!(std::abs(v) <= std::numbers::pi))
        th.fail("bend angle " + format_exact(v) + " rad: expected |theta| <= 180deg");
  }
  c.disks = {10};
  if (const auto d = axes.find("disks")) {
    d->expect_map();
    d->check_keys({"values"});
    const YamlNode v = d->at("values");
    c.disks.clear();
    if (v.is_list()) {
      for (const YamlNode& item : v.items()) c.disks.push_back(item.as_int(1, 1000));
    } else {
      c.disks.push_back(v.as_int(1, 1000));
    }
    if (c.disks.empty()) v.fail("expected at least one disk count");
    grid::check_distinct(v, "disks", std::vector<double>(c.disks.begin(), c.disks.end()), "");
  }
  c.load = {0.0};
  if (const auto l = axes.find("load")) {
    l->expect_map();
    l->check_keys({"values", "linspace", "direction"});
    const YamlNode dir = l->at("direction");
    const Eigen::Vector3d d = vec3(dir, Dimension::dimensionless);
    if (!(d.norm() > 0) || !d.allFinite()) dir.fail("expected a non-zero direction vector");
    c.load_direction = d.normalized();
    c.load = axis_values(*l, Dimension::force);
  }
  return c;
}

DiskMapConfig load_disk_map(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path + ": cannot open the map config");
  std::stringstream ss;
  ss << in.rdbuf();
  return parse_disk_map(ss.str(), path);
}

Conditions disk_map_conditions(const DiskMapConfig& c, std::size_t il, std::size_t it) {
  Conditions cond;
  const int n = static_cast<int>(c.robot.segments.size());
  cond.actuation = Actuation::configuration(std::vector<double>(n, c.theta[it]), c.delta);
  cond.loads.tip_force = c.tip_force + c.load[il] * c.load_direction;
  cond.loads.tip_moment = c.tip_moment;
  cond.loads.distributed_force = c.distributed_force;
  return cond;
}

namespace {

DiskMapPoint to_point(const DiskComparison& C) {
  DiskMapPoint p;
  p.vcm_status = static_cast<std::uint8_t>(C.vcm.summary.status);
  p.disk_status = static_cast<std::uint8_t>(C.disks.summary.status);
  p.disk_start = static_cast<std::uint8_t>(C.disks.start);
  p.disk_iterations = C.disks.summary.iterations;
  p.disk_continuation_steps = C.disks.continuation_steps;
  p.disk_unknowns = C.disks.unknowns;
  p.vcm_iterations = C.vcm.summary.iterations;
  p.disk_solve_time = C.disk_seconds;
  p.vcm_solve_time = C.vcm_seconds;
  if (C.vcm.summary.ok()) p.vcm_tip = C.vcm.tip.p;
  if (C.disks.summary.ok()) {
    p.disk_tip = C.disks.tip.p;
    p.disk_max_twist = C.disks.max_twist;
    p.disk_max_torsion = C.disks.max_torsion;
    p.disk_residual = C.disks.summary.residual;
  }
  if (C.ok()) {
    p.tip_discrepancy = C.tip_distance;
    p.tip_discrepancy_percent = C.tip_percent;
    p.shape_discrepancy_max = C.shape_max;
    p.shape_discrepancy_mean = C.shape_mean;
    p.tip_angle_discrepancy = C.tip_angle;
    p.tip_twist_discrepancy = C.tip_twist;
  }
  return p;
}

}  // namespace

DiskMapResult run_disk_map(const DiskMapConfig& c, int threads,
                           const std::function<void(std::size_t)>& progress) {
  const Robot robot(c.robot);
  const int n = robot.num_segments();
  std::string err;
  if (!c.disk_options.IsValid(&err)) throw InputError(c.source + ": solver: " + err);
  // Reject what the disk model cannot do before any work (feed, distributed loads, ...).
  for (int k : c.disks) {
    DiskProblem P;
    if (!make_disk_problem(robot, disk_map_conditions(c, 0, 0), DiskLayout{std::vector<int>(n, k)}, &P, &err))
      throw InputError(c.source + ": " + err);
  }
  DiskMapResult res;
  res.points.resize(c.points());
  res.threads = threads > 0 ? threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  const auto t0 = std::chrono::steady_clock::now();
  std::atomic<std::size_t> finished{0};
  std::mutex progress_mutex;
  const std::size_t nt = c.theta.size(), nd = c.disks.size();
  auto row = [&](std::size_t r) {
    const std::size_t il = r / nd, id = r % nd;
    const DiskLayout layout{std::vector<int>(n, c.disks[id])};
    // The last converged point of the row seeds the next one: Newton from it, then
    // continuation from its configuration to this one.
    DiskComparison prev, cur;
    bool have_prev = false;
    for (std::size_t it = 0; it < nt; ++it) {
      std::string e;
      const DiskWarmStart warm{&prev.problem, &prev.disks};
      const bool valid = compare_disks_vcm(robot, disk_map_conditions(c, il, it), layout, c.fk_options,
                                           c.disk_options, c.samples, &cur, &e,
                                           c.warm_start && have_prev ? &warm : nullptr);
      DiskMapPoint& p = res.points[r * nt + it];
      if (!valid) {
        p = DiskMapPoint{};  // invalid_input status, NaN outputs
        continue;
      }
      p = to_point(cur);
      if (cur.disks.summary.ok()) {
        std::swap(prev, cur);
        have_prev = true;
      }
    }
    const std::size_t done = ++finished;
    if (progress) {
      std::lock_guard<std::mutex> lock(progress_mutex);
      progress(done);
    }
  };
  tbb::task_arena arena(res.threads);
  arena.execute([&] {
    tbb::parallel_for(
        tbb::blocked_range<std::size_t>(0, c.rows(), 1),
        [&](const tbb::blocked_range<std::size_t>& br) {
          for (std::size_t r = br.begin(); r < br.end(); ++r) row(r);
        },
        tbb::simple_partitioner());
  });
  res.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return res;
}

// ---- Writer ----------------------------------------------------------------------

namespace {

constexpr const char* kDimOnly = "This is a netCDF dimension but not a netCDF variable.";

h5::PropList dataset_plist(std::string_view where) {
  h5::PropList dcpl = h5::make_plist(H5P_DATASET_CREATE, where);
  check(H5Pset_attr_creation_order(dcpl, H5P_CRT_ORDER_TRACKED | H5P_CRT_ORDER_INDEXED),
        "tracking attribute creation order", where);
  return dcpl;
}

struct MapWriter {
  h5::File file;
  std::string path;
  std::vector<h5::Dataset> scales;  // load, disks, theta, xyz

  std::string at(const std::string& name) const { return h5::where(path, name); }

  h5::Dataset axis(const std::string& name, const std::vector<double>& v, const std::string& units,
                   const std::string& long_name) {
    const std::string w = at(name);
    h5::PropList dcpl = dataset_plist(w);
    h5::Dataspace space = h5::make_space({v.size()}, w);
    h5::Dataset ds(check_id(H5Dcreate2(file, name.c_str(), H5T_IEEE_F64LE, space, H5P_DEFAULT, dcpl, H5P_DEFAULT),
                            "creating axis dataset", w));
    check(H5Dwrite(ds, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()), "writing axis values", w);
    check(H5DSset_scale(ds, name.c_str()), "making a dimension scale", w);
    if (!units.empty()) h5::write_attribute(ds, "units", units, w);
    h5::write_attribute(ds, "long_name", long_name, w);
    return ds;
  }

  /// A variable over the dimensions `dims` (indices into scales) with fill and attributes.
  void variable(const std::string& name, hid_t file_type, hid_t mem_type, const void* data,
                const void* fill, const std::vector<int>& dims, const std::string& units,
                const std::string& long_name, const Attributes& extra = {}) {
    const std::string w = at(name);
    std::vector<hsize_t> shape;
    for (int d : dims) shape.push_back(h5::dataset_dims(scales[d], w)[0]);
    h5::PropList dcpl = dataset_plist(w);
    check(H5Pset_fill_value(dcpl, mem_type, fill), "setting the fill value", w);
    h5::Dataspace space = h5::make_space(shape, w);
    h5::Dataset ds(check_id(H5Dcreate2(file, name.c_str(), file_type, space, H5P_DEFAULT, dcpl, H5P_DEFAULT),
                            "creating variable", w));
    check(H5Dwrite(ds, mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data), "writing variable", w);
    h5::write_attribute(ds, "long_name", long_name, w);
    if (!units.empty()) h5::write_attribute(ds, "units", units, w);
    h5::write_scalar_attribute(ds, "_FillValue", mem_type, fill, w);
    for (const auto& [k, v] : extra) h5::write_attribute(ds, k, v, w);
    for (std::size_t i = 0; i < dims.size(); ++i)
      check(H5DSattach_scale(ds, scales[dims[i]], static_cast<unsigned>(i)), "attaching a dimension scale", w);
  }

  void f64(const std::string& name, const std::vector<double>& v, const std::vector<int>& dims,
           const std::string& units, const std::string& long_name, const Attributes& extra = {}) {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    variable(name, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, v.data(), &nan, dims, units, long_name, extra);
  }
  void i32(const std::string& name, const std::vector<std::int32_t>& v, const std::string& long_name) {
    const std::int32_t fill = -1;
    variable(name, H5T_STD_I32LE, H5T_NATIVE_INT32, v.data(), &fill, {0, 1, 2}, "1", long_name);
  }
  void u8(const std::string& name, const std::vector<std::uint8_t>& v, const std::string& long_name,
          const std::vector<std::uint8_t>& flags, const std::string& meanings) {
    const std::uint8_t fill = 255;
    variable(name, H5T_STD_U8LE, H5T_NATIVE_UINT8, v.data(), &fill, {0, 1, 2}, "", long_name,
             {{"flag_values", flags}, {"flag_meanings", meanings}});
  }
};

}  // namespace

void write_disk_map(const DiskMapConfig& c, const DiskMapResult& r, const std::string& path_in,
                    bool force, const Attributes& extra) {
  const auto lock = h5::lock();
  h5::silence_errors();
  const fs::path final_path(path_in);
  fs::path partial = final_path;
  partial += ".partial";
  if (fs::exists(final_path) && !force)
    throw OutputError("'" + final_path.string() + "' exists; refusing to overwrite it without --force");
  if (r.points.size() != c.points()) throw OutputError("disk map: result does not match the config");
  MapWriter W;
  W.path = partial.string();
  {
    const std::string w = h5::where(W.path);
    h5::PropList fcpl = h5::make_plist(H5P_FILE_CREATE, w);
    check(H5Pset_link_creation_order(fcpl, H5P_CRT_ORDER_TRACKED | H5P_CRT_ORDER_INDEXED),
          "tracking link creation order", w);
    check(H5Pset_attr_creation_order(fcpl, H5P_CRT_ORDER_TRACKED | H5P_CRT_ORDER_INDEXED),
          "tracking attribute creation order", w);
    W.file = h5::File(check_id(H5Fcreate(W.path.c_str(), H5F_ACC_TRUNC, fcpl, h5::file_access(w)),
                               "creating the file", w));
    const Robot robot(c.robot);
    h5::write_attribute(W.file, "title", c.title, w);
    h5::write_attribute(W.file, "Conventions", std::string("CF-1.8"), w);
    h5::write_attribute(W.file, "source", std::string("vcmap disks --map: VCM vs discrete-disk Cosserat model (issue 8)"), w);
    h5::write_attribute(W.file, "map_config", c.source, w);
    h5::write_attribute(W.file, "config_yaml", c.text, w);
    h5::write_attribute(W.file, "robot", c.robot_source, w);
    h5::write_attribute(W.file, "robot_yaml", emit_robot_yaml(c.robot), w);
    h5::write_attribute(W.file, "delta", c.delta, w);
    h5::write_attribute(W.file, "fixed_tip_force", std::vector<double>{c.tip_force.x(), c.tip_force.y(), c.tip_force.z()}, w);
    h5::write_attribute(W.file, "tip_moment", std::vector<double>{c.tip_moment.x(), c.tip_moment.y(), c.tip_moment.z()}, w);
    h5::write_attribute(W.file, "distributed_force",
                        std::vector<double>{c.distributed_force.x(), c.distributed_force.y(), c.distributed_force.z()}, w);
    h5::write_attribute(W.file, "load_direction",
                        std::vector<double>{c.load_direction.x(), c.load_direction.y(), c.load_direction.z()}, w);
    h5::write_attribute(W.file, "length", robot.flexible_length() + robot.end_effector_length(), w);
    h5::write_attribute(W.file, "warm_start", static_cast<std::int64_t>(c.warm_start), w);
    h5::write_attribute(W.file, "disk_tolerance", c.disk_options.tolerance, w);
    h5::write_attribute(W.file, "disk_max_step", c.disk_options.max_step, w);
    h5::write_attribute(W.file, "vcm_steps_per_region", static_cast<std::int64_t>(c.fk_options.steps_per_region), w);
    h5::write_attribute(W.file, "shape_samples", static_cast<std::int64_t>(c.samples), w);
    for (const auto& [k, v] : extra) h5::write_attribute(W.file, k, v, w);

    std::vector<double> disks_d(c.disks.begin(), c.disks.end());
    W.scales.push_back(W.axis("tip_load", c.load, "N", "tip-load magnitude along load_direction"));
    W.scales.push_back(W.axis("disks", disks_d, "1", "disks per segment incl. its end disk"));
    W.scales.push_back(W.axis("theta", c.theta, "rad", "bend angle of every segment"));
    {
      const std::string wx = W.at("xyz");
      h5::PropList dcpl = dataset_plist(wx);
      h5::Dataspace space = h5::make_space({3}, wx);
      h5::Dataset ds(check_id(H5Dcreate2(W.file, "xyz", H5T_IEEE_F32BE, space, H5P_DEFAULT, dcpl, H5P_DEFAULT),
                              "creating dimension dataset", wx));
      char name[96];
      std::snprintf(name, sizeof name, "%s%10d", kDimOnly, 3);
      check(H5DSset_scale(ds, name), "making a dimension scale", wx);
      W.scales.push_back(std::move(ds));
    }
    const double L1 = c.robot.segments[0].length;
    std::vector<double> spacing;
    for (int k : c.disks) spacing.push_back(L1 / k);
    W.f64("disk_spacing", spacing, {1}, "m", "disk spacing L/K of segment 1");

    const auto& P = r.points;
    auto col = [&](auto get) {
      using T = decltype(get(P[0]));
      std::vector<T> v;
      v.reserve(P.size());
      for (const auto& p : P) v.push_back(get(p));
      return v;
    };
    const std::vector<int> g{0, 1, 2};
    const std::vector<std::uint8_t> sflags{0, 1, 2, 3};
    const std::string smean = "converged max_iterations diverged invalid_input";
    W.u8("vcm_status", col([](const DiskMapPoint& p) { return p.vcm_status; }), "VCM solve status", sflags, smean);
    W.u8("disk_status", col([](const DiskMapPoint& p) { return p.disk_status; }), "disk-model solve status", sflags, smean);
    W.u8("disk_start", col([](const DiskMapPoint& p) { return p.disk_start; }),
         "how the disk solve converged", {0, 1, 2, 3, 4},
         "none vcm_guess warm_start warm_continuation straight_continuation");
    W.f64("tip_discrepancy", col([](const DiskMapPoint& p) { return p.tip_discrepancy; }), g, "m",
          "tip position discrepancy |p_disk - p_VCM|");
    W.f64("tip_discrepancy_percent", col([](const DiskMapPoint& p) { return p.tip_discrepancy_percent; }), g, "%",
          "tip position discrepancy in percent of the length (segments + end effector)");
    W.f64("shape_discrepancy_max", col([](const DiskMapPoint& p) { return p.shape_discrepancy_max; }), g, "m",
          "max over the arc length of the shape discrepancy");
    W.f64("shape_discrepancy_mean", col([](const DiskMapPoint& p) { return p.shape_discrepancy_mean; }), g, "m",
          "mean over the arc length of the shape discrepancy");
    W.f64("tip_angle_discrepancy", col([](const DiskMapPoint& p) { return p.tip_angle_discrepancy; }), g, "rad",
          "angle between the VCM and disk-model tip frames");
    W.f64("tip_twist_discrepancy", col([](const DiskMapPoint& p) { return p.tip_twist_discrepancy; }), g, "rad",
          "z component of log(R_VCM^T R_disk) at the tip");
    W.f64("disk_max_twist", col([](const DiskMapPoint& p) { return p.disk_max_twist; }), g, "rad",
          "disk model: max over rods and arc length of the accumulated twist |int u_z|");
    W.f64("disk_max_torsion", col([](const DiskMapPoint& p) { return p.disk_max_torsion; }), g, "rad/m",
          "disk model: max over rods and nodes of the twist rate |u_z|");
    W.f64("disk_residual", col([](const DiskMapPoint& p) { return p.disk_residual; }), g, "1",
          "disk model: final scaled residual (max norm)");
    W.i32("disk_iterations", col([](const DiskMapPoint& p) { return p.disk_iterations; }), "disk model: Newton iterations");
    W.i32("disk_continuation_steps", col([](const DiskMapPoint& p) { return p.disk_continuation_steps; }),
          "disk model: accepted continuation steps");
    W.i32("disk_unknowns", col([](const DiskMapPoint& p) { return p.disk_unknowns; }), "disk model: unknowns");
    W.i32("vcm_iterations", col([](const DiskMapPoint& p) { return p.vcm_iterations; }), "VCM: solver iterations");
    W.f64("disk_solve_time", col([](const DiskMapPoint& p) { return p.disk_solve_time; }), g, "s",
          "disk model: wall-clock solve time (not reproducible)");
    W.f64("vcm_solve_time", col([](const DiskMapPoint& p) { return p.vcm_solve_time; }), g, "s",
          "VCM: wall-clock solve time (not reproducible)");
    auto xyz = [&](bool disk) {
      std::vector<double> v;
      for (const auto& p : P)
        for (int k = 0; k < 3; ++k) v.push_back(disk ? p.disk_tip(k) : p.vcm_tip(k));
      return v;
    };
    W.f64("vcm_tip_position", xyz(false), {0, 1, 2, 3}, "m", "VCM tip position");
    W.f64("disk_tip_position", xyz(true), {0, 1, 2, 3}, "m", "disk-model tip position");
    h5::write_attribute(W.file, "map_seconds", r.seconds, w);
    h5::write_attribute(W.file, "threads", static_cast<std::int64_t>(r.threads), w);
    W.scales.clear();
    W.file.close(w);
  }
  std::error_code ec;
  fs::rename(partial, final_path, ec);
  if (ec) throw OutputError("renaming '" + partial.string() + "' to '" + final_path.string() + "': " + ec.message());
}

}  // namespace vcmap::out
