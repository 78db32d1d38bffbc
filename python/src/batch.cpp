// Batches: vcmap.fk_batch and vcmap.ik_batch. The points are cut into chunks of
// `chunk_size` consecutive points (boundaries fixed by the input order, independent of
// the thread count); each chunk is solved by one oneTBB task with its own workspaces,
// each point warm-started from the previous converged point of its chunk (a cold solve
// when that fails, or for the chunk's first point), as the grid engine does along a row.
// A point's result depends only on its chunk's inputs, so the output is bit-identical for
// any thread count. The GIL is released while solving; the calling thread wakes every
// 50 ms to check for KeyboardInterrupt (then the workers stop at the next point).
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <exception>
#include <future>
#include <mutex>
#include <optional>
#include <algorithm>
#include <thread>

#include "analysis.hpp"
#include "common.hpp"
#include "core/solvers/cc.hpp"
#include "core/solvers/cc_ik.hpp"
#include "core/solvers/ik.hpp"

namespace vcmap::py_bind {

using namespace pybind11::literals;

namespace {

/// One input column: either constant (one value of shape `tail`) or per point
/// (N values of shape `tail`), in SI.
struct Column {
  bool present = false;
  bool per_point = false;
  std::size_t points = 0;
  std::size_t width = 1;  ///< product of the tail
  std::vector<double> v;
  const double* at(std::size_t i) const { return v.data() + (per_point ? i * width : 0); }
};

std::string shape_text(const std::vector<py::ssize_t>& s) {
  std::string t = "(";
  for (std::size_t k = 0; k < s.size(); ++k) t += (k ? ", " : "") + std::to_string(s[k]);
  return t + (s.size() == 1 ? ",)" : ")");
}

/// Converts a batch argument: numeric arrays directly, anything with strings item by
/// item through the unit parser. `tail` is the shape of one point's value.
Column column(const py::object& obj, Dimension dim, const std::string& where,
              const std::vector<py::ssize_t>& tail, const std::string& tail_name) {
  Column c;
  if (!given(obj)) return c;
  c.present = true;
  const py::module_ np = py::module_::import("numpy");
  py::array arr = np.attr("asarray")(obj);
  const char kind = arr.dtype().kind();
  std::vector<py::ssize_t> shape(arr.shape(), arr.shape() + arr.ndim());
  if (kind == 'f' || kind == 'i' || kind == 'u') {
    const auto d = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(arr);
    c.v.assign(d.data(), d.data() + d.size());
  } else {
    const py::array objs = np.attr("asarray")(obj, "dtype"_a = "object").attr("ravel")();
    std::size_t i = 0;
    for (const py::handle item : objs) {
      c.v.push_back(quantity(item, dim, where + "[" + std::to_string(i++) + "]"));
    }
  }
  c.width = 1;
  for (py::ssize_t t : tail) c.width *= static_cast<std::size_t>(t);
  const std::size_t nt = tail.size();
  const bool tail_match = shape.size() >= nt &&
                          std::equal(tail.begin(), tail.end(), shape.end() - static_cast<std::ptrdiff_t>(nt));
  if (nt == 1 && tail[0] == 1 && shape.size() == 1) {
    c.per_point = true;  // one value per point of a one-segment robot: (N,)
    c.points = static_cast<std::size_t>(shape[0]);
  } else if (shape.size() == nt && tail_match) {
    c.per_point = false;
  } else if (shape.size() == nt + 1 && tail_match) {
    c.per_point = true;
    c.points = static_cast<std::size_t>(shape[0]);
  } else {
    throw InputError(where + ": shape " + shape_text(shape) + ": expected " + shape_text(tail) +
                     " (the same for every point) or (N, " + tail_name + ") (one per point)");
  }
  return c;
}

/// The number of points N of the batch: the common length of the per-point columns.
std::size_t batch_size(const std::vector<std::pair<const char*, const Column*>>& cols) {
  std::size_t n = 0;
  const char* first = nullptr;
  for (const auto& [name, c] : cols) {
    if (!c->present || !c->per_point) continue;
    if (first == nullptr) {
      n = c->points;
      first = name;
    } else if (c->points != n) {
      throw InputError(std::string(name) + " has " + std::to_string(c->points) + " points, " + first +
                       " has " + std::to_string(n) + ": expected the same number of points N");
    }
  }
  return first == nullptr ? 1 : n;
}

Eigen::Vector3d v3(const Column& c, std::size_t i) {
  const double* d = c.at(i);
  return {d[0], d[1], d[2]};
}

/// The per-ring loads of point i of a (N, n, 3) / (n, 3) column (nothing when absent).
void ring_loads(const Column& c, std::size_t i, py::ssize_t n, std::vector<Eigen::Vector3d>* out) {
  if (!c.present) return;
  const double* d = c.at(i);
  for (py::ssize_t s = 0; s < n; ++s) out->emplace_back(d[3 * s], d[3 * s + 1], d[3 * s + 2]);
}

/// The operating and load columns both batches take: feed, base rotation and the loads.
struct OperatingColumns {
  Column feed, phi, tf, tm, df, dm, rf, rm;
  OperatingColumns(const SolveArgs& a, py::ssize_t n)
      : feed(column(a.feed, Dimension::length, "feed", {}, "")),
        phi(column(a.base_rotation, Dimension::angle, "base_rotation", {}, "")),
        tf(column(a.tip_force, Dimension::force, "tip_force", {3}, "3")),
        tm(column(a.tip_moment, Dimension::moment, "tip_moment", {3}, "3")),
        df(column(a.distributed_force, Dimension::force_per_length, "distributed_force", {3}, "3")),
        dm(column(a.distributed_moment, Dimension::moment_per_length, "distributed_moment", {3}, "3")),
        rf(column(a.ring_force, Dimension::force, "ring_force", {n, 3}, "segments, 3")),
        rm(column(a.ring_moment, Dimension::moment, "ring_moment", {n, 3}, "segments, 3")) {}

  /// The batch size of `first` (the actuation or target columns) and these columns;
  /// checks that every given feed is >= 0.
  std::size_t size(std::vector<std::pair<const char*, const Column*>> first) const {
    for (const auto& c : std::initializer_list<std::pair<const char*, const Column*>>{
             {"feed", &feed}, {"base_rotation", &phi}, {"tip_force", &tf}, {"tip_moment", &tm},
             {"distributed_force", &df}, {"distributed_moment", &dm}, {"ring_force", &rf}, {"ring_moment", &rm}})
      first.push_back(c);
    const std::size_t N = batch_size(first);
    for (std::size_t i = 0; feed.present && i < (feed.per_point ? N : 1); ++i) {
      if (*feed.at(i) < 0) {
        throw InputError("feed: point " + std::to_string(i) + ": " + format_exact(*feed.at(i)) +
                         ": expected a length >= 0");
      }
    }
    return N;
  }

  /// Sets the feed, base rotation and loads of point i (Conditions or IkConditions).
  template <class C>
  void apply(std::size_t i, py::ssize_t n, C* c) const {
    if (feed.present) c->feed = *feed.at(i);
    if (phi.present) c->base_rotation = *phi.at(i);
    if (tf.present) c->loads.tip_force = v3(tf, i);
    if (tm.present) c->loads.tip_moment = v3(tm, i);
    if (df.present) c->loads.distributed_force = v3(df, i);
    if (dm.present) c->loads.distributed_moment = v3(dm, i);
    ring_loads(rf, i, n, &c->loads.ring_force);
    ring_loads(rm, i, n, &c->loads.ring_moment);
  }
};

/// Runs fn(chunk_index) for every chunk in parallel (threads <= 0: all cores) with the
/// GIL released; checks for KeyboardInterrupt while waiting and then sets `cancel`.
template <class F>
void run_chunks(std::size_t chunks, int threads, std::atomic<bool>* cancel, F fn) {
  std::exception_ptr error;
  {
    py::gil_scoped_release nogil;
    auto work = [&] {
      try {
        tbb::task_arena arena(threads > 0 ? threads : tbb::task_arena::automatic);
        arena.execute([&] {
          tbb::parallel_for(tbb::blocked_range<std::size_t>(0, chunks, 1),
                            [&](const tbb::blocked_range<std::size_t>& r) {
                              for (std::size_t k = r.begin(); k != r.end(); ++k) {
                                if (!cancel->load(std::memory_order_relaxed)) fn(k);
                              }
                            });
        });
      } catch (...) {
        error = std::current_exception();
      }
    };
    std::future<void> done = std::async(std::launch::async, work);
    while (done.wait_for(std::chrono::milliseconds(50)) != std::future_status::ready) {
      py::gil_scoped_acquire gil;
      if (PyErr_CheckSignals() != 0) {
        cancel->store(true);
        {
          py::gil_scoped_release again;
          done.wait();
        }
        throw py::error_already_set();
      }
    }
    done.get();
  }
  if (error) std::rethrow_exception(error);
}

/// Solves points 0..N-1 in fixed chunks of `chunk_size` consecutive points (so results do
/// not depend on the thread count), in parallel through run_chunks:
/// body(begin, end, cancel) solves the points [begin, end) of one chunk, warm-starting
/// along them, and returns early once `cancel` is set. Returns the wall-clock seconds.
template <class F>
double solve_in_chunks(std::size_t N, int chunk_size, int threads, F body) {
  std::atomic<bool> cancel{false};
  const std::size_t cs = static_cast<std::size_t>(chunk_size);
  const std::size_t chunks = (N + cs - 1) / cs;
  const auto t0 = std::chrono::steady_clock::now();
  run_chunks(chunks, threads, &cancel,
             [&](std::size_t chunk) { body(chunk * cs, std::min(N, (chunk + 1) * cs), cancel); });
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

py::array_t<double> f64(std::vector<py::ssize_t> shape) {
  py::array_t<double> a(shape);
  std::fill(a.mutable_data(), a.mutable_data() + a.size(), NAN);
  return a;
}
template <class T>
py::array_t<T> zeros(std::vector<py::ssize_t> shape) {
  py::array_t<T> a(shape);
  std::fill(a.mutable_data(), a.mutable_data() + a.size(), T{});
  return a;
}

py::object names_of(const py::array_t<std::uint8_t>& codes, const std::vector<std::string>& names) {
  const py::module_ np = py::module_::import("numpy");
  return np.attr("array")(names).attr("__getitem__")(codes);
}

void put3(double* d, const Eigen::Vector3d& v) { d[0] = v.x(), d[1] = v.y(), d[2] = v.z(); }
void put33(double* d, const Eigen::Matrix3d& R) {
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) d[3 * r + c] = R(r, c);
}

struct PointError {
  std::size_t index = 0;
  std::string message;
};

/// The first invalid point (lowest index) found by the workers.
struct ErrorSlot {
  std::mutex mutex;
  std::optional<PointError> first;
  void report(std::size_t i, const std::string& msg) {
    std::lock_guard<std::mutex> lock(mutex);
    if (!first || i < first->index) first = PointError{i, msg};
  }
  void raise() const {
    if (first) throw InputError("point " + std::to_string(first->index) + ": " + first->message);
  }
};

// ---- fk_batch --------------------------------------------------------------------------

py::dict fk_batch(const py::object& robot_arg, const SolveArgs& a, int threads, bool warm_start,
                  int chunk_size, int samples, bool want_loads, bool want_dexterity) {
  const std::shared_ptr<const Robot> rp = robot_of(robot_arg);
  const Robot& robot = *rp;
  const py::ssize_t n = robot.num_segments();
  const FkOptions opt = options_from_args(a);
  if (chunk_size < 1) throw InputError("chunk_size: " + std::to_string(chunk_size) + ": expected >= 1");
  if (samples < 0 || samples == 1) throw InputError("samples: " + std::to_string(samples) + ": expected 0 or >= 2");
  const py::ssize_t nrods = robot.total_rods();
  if (given(a.rods) && (given(a.theta) || given(a.delta))) {
    throw InputError("rods cannot be combined with theta/delta: give one actuation");
  }
  const Column theta = column(a.theta, Dimension::angle, "theta", {n}, "n");
  const Column delta = column(a.delta, Dimension::angle, "delta", {n}, "n");
  const Column rods = column(a.rods, Dimension::length, "rods", {nrods}, "total rods");
  const OperatingColumns op(a, n);
  const std::size_t N = op.size({{"theta", &theta}, {"delta", &delta}, {"rods", &rods}});
  const auto Np = static_cast<py::ssize_t>(N);
  const py::ssize_t K = samples;

  py::array_t<std::uint8_t> status = zeros<std::uint8_t>({Np});
  py::array_t<bool> warm = zeros<bool>({Np});
  py::array_t<std::int32_t> iterations = zeros<std::int32_t>({Np}), integrations = zeros<std::int32_t>({Np});
  py::array_t<double> residual = f64({Np}), tip_p = f64({Np, 3}), tip_R = f64({Np, 3, 3});
  py::array_t<double> n0 = f64({Np, 3}), m0 = f64({Np, 3}), mu = f64({Np, n, 2});
  py::array_t<double> ring_p = f64({Np, n, 3}), cc_p = f64({Np, 3}), cc_R = f64({Np, 3, 3});
  py::array_t<double> dpos = f64({Np}), dang = f64({Np}), dshape = f64({Np});
  py::array_t<double> rfeed = f64({Np}), rphi = f64({Np}), a3 = f64({Np});
  py::array_t<double> shape = f64({Np, K, 3}), cc_shape = f64({Np, K, 3});
  struct Out {
    std::uint8_t* status; bool* warm; std::int32_t *iterations, *integrations;
    double *residual, *tip_p, *tip_R, *n0, *m0, *mu, *ring_p, *cc_p, *cc_R, *dpos, *dang, *dshape,
        *feed, *phi, *a3, *shape, *cc_shape;
  } out{status.mutable_data(), warm.mutable_data(), iterations.mutable_data(), integrations.mutable_data(),
        residual.mutable_data(), tip_p.mutable_data(), tip_R.mutable_data(), n0.mutable_data(),
        m0.mutable_data(), mu.mutable_data(), ring_p.mutable_data(), cc_p.mutable_data(),
        cc_R.mutable_data(), dpos.mutable_data(), dang.mutable_data(), dshape.mutable_data(),
        rfeed.mutable_data(), rphi.mutable_data(), a3.mutable_data(), shape.mutable_data(),
        cc_shape.mutable_data()};
  FkOutputs outs;
  for (int k = 0; k < samples; ++k) outs.shape_samples.push_back(k / double(samples - 1));
  BatchAnalysis analysis(robot, Np, want_loads, want_dexterity);

  ErrorSlot errors;
  const double seconds = solve_in_chunks(N, chunk_size, threads, [&](std::size_t begin, std::size_t end,
                                                                     const std::atomic<bool>& cancel) {
    Workspace ws(robot);
    std::optional<StiffnessWorkspace> sws;
    FkGuess guess;
    bool have = false;
    for (std::size_t i = begin; i < end; ++i) {
      if (cancel.load(std::memory_order_relaxed)) return;
      Conditions c;
      std::vector<double> th(static_cast<std::size_t>(n), 0.0), de(static_cast<std::size_t>(n), 0.0);
      if (theta.present) th.assign(theta.at(i), theta.at(i) + n);
      if (delta.present) de.assign(delta.at(i), delta.at(i) + n);
      if (rods.present) {
        std::vector<Eigen::VectorXd> q;
        const double* d = rods.at(i);
        for (py::ssize_t g = 0; g < n; ++g) {
          const int m = robot.segment(static_cast<int>(g)).rods;
          q.push_back(Eigen::Map<const Eigen::VectorXd>(d, m));
          d += m;
        }
        c.actuation = Actuation::rods(std::move(q));
      } else {
        c.actuation = Actuation::configuration(th, de);
      }
      op.apply(i, n, &c);
      ResolvedConditions rc;
      std::string err;
      if (!resolve_conditions(robot, c, &rc, &err)) {
        out.status[i] = static_cast<std::uint8_t>(SolveStatus::invalid_input);
        errors.report(i, err);
        have = false;
        continue;
      }
      FkSolution f;
      int its = 0, ints = 0;
      if (warm_start && have) {
        f = solve_fk_resolved(robot, ws, rc, &guess, opt, outs);
        its += f.summary.iterations, ints += f.summary.integrations;
        out.warm[i] = f.summary.ok();
      }
      if (!f.summary.ok()) {
        f = solve_fk_resolved(robot, ws, rc, nullptr, opt, outs);
        its += f.summary.iterations, ints += f.summary.integrations;
      }
      const bool ok = f.summary.ok();
      have = ok;
      if (ok && warm_start) guess = f.as_guess();
      out.status[i] = static_cast<std::uint8_t>(f.summary.status);
      out.iterations[i] = its;
      out.integrations[i] = ints;
      out.residual[i] = f.summary.residual;
      out.feed[i] = rc.feed;
      out.phi[i] = rc.base_rotation;
      const CcSolution cc = solve_cc(robot, rc, outs.shape_samples);
      put3(out.cc_p + 3 * i, cc.tip.p);
      put33(out.cc_R + 9 * i, cc.tip.R);
      for (py::ssize_t k = 0; k < K; ++k) put3(out.cc_shape + 3 * (i * K + k), cc.shape[k]);
      if (!ok) continue;
      put3(out.tip_p + 3 * i, f.tip.p);
      put33(out.tip_R + 9 * i, f.tip.R);
      put3(out.n0 + 3 * i, f.n0);
      put3(out.m0 + 3 * i, f.m0);
      for (py::ssize_t s = 0; s < n; ++s) {
        out.mu[2 * (i * n + s)] = f.mu[s].x();
        out.mu[2 * (i * n + s) + 1] = f.mu[s].y();
        put3(out.ring_p + 3 * (i * n + s), f.rings[s].p);
      }
      for (py::ssize_t k = 0; k < K; ++k) put3(out.shape + 3 * (i * K + k), f.shape[k]);
      const Discrepancy d = discrepancy(f, cc);
      out.dpos[i] = d.position;
      out.dang[i] = d.angle;
      if (K > 0) out.dshape[i] = d.shape;
      if (want_loads || want_dexterity) analysis.store(i, &f, opt, ws, &sws);
    }
  });
  errors.raise();

  py::dict r;
  std::vector<std::string> names;
  for (int s = 0; s <= 3; ++s) names.push_back(to_string(static_cast<SolveStatus>(s)));
  r["status"] = names_of(status, names);
  r["status_code"] = status;
  r["converged"] = status.attr("__eq__")(0);
  r["warm"] = warm;
  r["iterations"] = iterations;
  r["integrations"] = integrations;
  r["residual"] = residual;
  r["tip_position"] = tip_p;
  r["tip_rotation"] = tip_R;
  r["n0"] = n0;
  r["m0"] = m0;
  r["mu"] = mu;
  r["ring_positions"] = ring_p;
  r["feed"] = rfeed;
  r["base_rotation"] = rphi;
  r["cc_tip_position"] = cc_p;
  r["cc_tip_rotation"] = cc_R;
  r["discrepancy_position"] = dpos;
  r["discrepancy_angle"] = dang;
  if (K > 0) {
    r["shape"] = shape;
    r["cc_shape"] = cc_shape;
    r["discrepancy_shape"] = dshape;
  }
  analysis.put(&r);
  r["seconds"] = seconds;
  return r;
}

// ---- ik_batch --------------------------------------------------------------------------

py::dict ik_batch(const py::object& robot_arg, const SolveArgs& a, const IkArgs& k, int threads,
                  bool warm_start, int chunk_size, bool want_loads, bool want_dexterity) {
  const std::shared_ptr<const Robot> rp = robot_of(robot_arg);
  const Robot& robot = *rp;
  const py::ssize_t n = robot.num_segments();
  const py::ssize_t nrods = robot.total_rods();
  if (chunk_size < 1) throw InputError("chunk_size: " + std::to_string(chunk_size) + ": expected >= 1");
  // Frame, position_only and options as vcmap.ik; fixed feed / base rotation and loads per point.
  SolveArgs none = a;
  none.feed = none.base_rotation = none.tip_force = none.tip_moment = py::none();
  none.distributed_force = none.distributed_moment = py::none();
  none.ring_force = none.ring_moment = py::none();
  const IkConditions base = ik_conditions_from_args(robot, none, k, /*with_target=*/false);
  const IkOptions o = ik_options_from_args(a, k);
  if (!given(k.target_position)) throw InputError("target_position is required, (N, 3) [m]");
  const Column tp = column(k.target_position, Dimension::length, "target_position", {3}, "3");
  const Column tr = column(k.target_rotation, Dimension::dimensionless, "target_rotation", {3, 3}, "3, 3");
  const OperatingColumns op(a, n);
  const std::size_t N = op.size({{"target_position", &tp}, {"target_rotation", &tr}});
  const auto Np = static_cast<py::ssize_t>(N);
  py::array_t<std::uint8_t> status = zeros<std::uint8_t>({Np}), method = zeros<std::uint8_t>({Np});
  py::array_t<bool> warm = zeros<bool>({Np});
  py::array_t<std::int32_t> iterations = zeros<std::int32_t>({Np}), integrations = zeros<std::int32_t>({Np});
  py::array_t<double> residual = f64({Np}), theta = f64({Np, n}), delta = f64({Np, n});
  py::array_t<double> alpha = f64({Np, n, 2}), mu = f64({Np, n, 2}), rods = f64({Np, nrods});
  py::array_t<double> rfeed = f64({Np}), rphi = f64({Np}), reached_p = f64({Np, 3}), reached_R = f64({Np, 3, 3});
  py::array_t<double> perr = f64({Np}), rerr = f64({Np});
  // The CC model's IK answer and the FK check of the VC answer, as vcmap.ik.
  py::array_t<std::uint8_t> cc_status = zeros<std::uint8_t>({Np}), chk_status = zeros<std::uint8_t>({Np});
  py::array_t<double> cc_theta = f64({Np, n}), cc_delta = f64({Np, n}), cc_alpha = f64({Np, n, 2});
  py::array_t<double> cc_rods = f64({Np, nrods}), cc_feed = f64({Np}), cc_phi = f64({Np});
  py::array_t<double> cc_p = f64({Np, 3}), cc_R = f64({Np, 3, 3}), cc_perr = f64({Np}), cc_rerr = f64({Np});
  py::array_t<double> chk_p = f64({Np, 3}), chk_R = f64({Np, 3, 3}), chk_rp = f64({Np, 3});
  py::array_t<double> chk_rR = f64({Np, 3, 3}), chk_perr = f64({Np}), chk_rerr = f64({Np});
  struct Out {
    std::uint8_t *status, *method; bool* warm; std::int32_t *iterations, *integrations;
    double *residual, *theta, *delta, *alpha, *mu, *rods, *feed, *phi, *reached_p, *reached_R, *perr, *rerr;
    std::uint8_t *cc_status, *chk_status;
    double *cc_theta, *cc_delta, *cc_alpha, *cc_rods, *cc_feed, *cc_phi, *cc_p, *cc_R, *cc_perr, *cc_rerr;
    double *chk_p, *chk_R, *chk_rp, *chk_rR, *chk_perr, *chk_rerr;
  } out{status.mutable_data(), method.mutable_data(), warm.mutable_data(), iterations.mutable_data(),
        integrations.mutable_data(), residual.mutable_data(), theta.mutable_data(), delta.mutable_data(),
        alpha.mutable_data(), mu.mutable_data(), rods.mutable_data(), rfeed.mutable_data(),
        rphi.mutable_data(), reached_p.mutable_data(), reached_R.mutable_data(), perr.mutable_data(),
        rerr.mutable_data(), cc_status.mutable_data(), chk_status.mutable_data(), cc_theta.mutable_data(),
        cc_delta.mutable_data(), cc_alpha.mutable_data(), cc_rods.mutable_data(), cc_feed.mutable_data(),
        cc_phi.mutable_data(), cc_p.mutable_data(), cc_R.mutable_data(), cc_perr.mutable_data(),
        cc_rerr.mutable_data(), chk_p.mutable_data(), chk_R.mutable_data(), chk_rp.mutable_data(),
        chk_rR.mutable_data(), chk_perr.mutable_data(), chk_rerr.mutable_data()};
  // Check status codes: the FK SolveStatus codes, kNotRun when there is no VC answer.
  constexpr std::uint8_t kNotRun = 4;
  const FkOptions check_options = [&] {
    FkOptions f;
    f.integrator = o.integrator;
    f.steps_per_region = o.steps_per_region;
    f.tolerance = 1e-12;
    return f;
  }();
  BatchAnalysis analysis(robot, Np, want_loads, want_dexterity);

  ErrorSlot errors;
  const double seconds = solve_in_chunks(N, chunk_size, threads, [&](std::size_t begin, std::size_t end,
                                                                     const std::atomic<bool>& cancel) {
    IkWorkspace ws(robot);
    std::optional<StiffnessWorkspace> sws;
    IkGuess guess;
    bool have = false;
    for (std::size_t i = begin; i < end; ++i) {
      if (cancel.load(std::memory_order_relaxed)) return;
      IkConditions ic = base;
      ic.target.p = v3(tp, i);
      if (tr.present) {
        const double* d = tr.at(i);
        ic.target.R << d[0], d[1], d[2], d[3], d[4], d[5], d[6], d[7], d[8];
      }
      op.apply(i, n, &ic);
      IkSolution s;
      int its = 0, ints = 0;
      bool ok = false;
      if (warm_start && have) {
        s = solve_ik(robot, ws, ic, &guess, o);
        its += s.summary.iterations, ints += s.summary.integrations;
        ok = s.summary.ok();
        out.warm[i] = ok;
      }
      if (!ok) {
        IkSolution cold = solve_ik(robot, ws, ic, nullptr, o);
        its += cold.summary.iterations, ints += cold.summary.integrations;
        // Keep the warm result when the cold one is no better (e.g. both unreachable).
        if (!(warm_start && have) || cold.summary.ok() || !(s.position_error <= cold.position_error)) {
          s = std::move(cold);
        }
        ok = s.summary.ok();
      }
      out.status[i] = static_cast<std::uint8_t>(s.summary.status);
      out.method[i] = static_cast<std::uint8_t>(s.summary.method);
      out.iterations[i] = its;
      out.integrations[i] = ints;
      if (s.summary.status == IkStatus::invalid_input) {
        errors.report(i, s.summary.message);
        have = false;
        continue;
      }
      have = ok;
      if (ok && warm_start) guess = s.as_guess();
      out.residual[i] = s.summary.residual >= 0 ? s.summary.residual : NAN;
      // The CC IK (independent of the warm start, as in vcmap.ik).
      const CcIkSolution cc = solve_cc_ik(robot, ic, o);
      out.cc_status[i] = static_cast<std::uint8_t>(cc.status);
      if (!cc.alpha.empty()) {
        out.cc_feed[i] = cc.feed;
        out.cc_phi[i] = cc.base_rotation;
        out.cc_perr[i] = cc.position_error;
        out.cc_rerr[i] = cc.rotation_error;
        put3(out.cc_p + 3 * i, cc.reached.p);
        put33(out.cc_R + 9 * i, cc.reached.R);
        std::size_t q = 0;
        for (py::ssize_t g = 0; g < n && static_cast<std::size_t>(g) < cc.alpha.size(); ++g) {
          out.cc_theta[i * n + g] = cc.theta[g];
          out.cc_delta[i * n + g] = cc.delta[g];
          out.cc_alpha[2 * (i * n + g)] = cc.alpha[g].x();
          out.cc_alpha[2 * (i * n + g) + 1] = cc.alpha[g].y();
          if (static_cast<std::size_t>(g) < cc.rod_displacements.size()) {
            for (Eigen::Index j = 0; j < cc.rod_displacements[g].size(); ++j) {
              out.cc_rods[i * nrods + q++] = cc.rod_displacements[g][j];
            }
          }
        }
      }
      out.chk_status[i] = kNotRun;
      if (s.alpha.empty()) continue;
      {
        // The FK check of vcmap ik: the commanded actuation, feed and base rotation.
        const FkSolution chk = solve_fk(robot, ws.fk, s.fk_conditions(ic.loads), &s.guess.fk, check_options);
        out.chk_status[i] = static_cast<std::uint8_t>(chk.summary.status);
        if (chk.summary.ok()) {
          const Pose& cf = ic.target.frame == IkFrame::tip ? chk.tip : chk.rings.back();
          put3(out.chk_p + 3 * i, chk.tip.p);
          put33(out.chk_R + 9 * i, chk.tip.R);
          put3(out.chk_rp + 3 * i, chk.rings.back().p);
          put33(out.chk_rR + 9 * i, chk.rings.back().R);
          out.chk_perr[i] = (cf.p - ic.target.p).norm();
          out.chk_rerr[i] = ic.target.orientation ? rotation_angle_between(cf.R, ic.target.R) : 0.0;
        }
        // Rod loads, limits and dexterity at the IK actuation, from the check's solve.
        if (want_loads || want_dexterity) analysis.store(i, &chk, check_options, ws.fk, &sws);
      }
      out.feed[i] = s.feed;
      out.phi[i] = s.base_rotation;
      out.perr[i] = s.position_error;
      out.rerr[i] = s.rotation_error;
      put3(out.reached_p + 3 * i, s.reached.p);
      put33(out.reached_R + 9 * i, s.reached.R);
      std::size_t q = 0;
      for (py::ssize_t g = 0; g < n; ++g) {
        out.theta[i * n + g] = s.theta[g];
        out.delta[i * n + g] = s.delta[g];
        out.alpha[2 * (i * n + g)] = s.alpha[g].x();
        out.alpha[2 * (i * n + g) + 1] = s.alpha[g].y();
        if (static_cast<std::size_t>(g) < s.mu.size()) {
          out.mu[2 * (i * n + g)] = s.mu[g].x();
          out.mu[2 * (i * n + g) + 1] = s.mu[g].y();
        }
        for (Eigen::Index j = 0; j < s.rod_displacements[g].size(); ++j) {
          out.rods[i * nrods + q++] = s.rod_displacements[g][j];
        }
      }
    }
  });
  errors.raise();

  py::dict r;
  std::vector<std::string> names, methods;
  for (int s = 0; s <= 3; ++s) names.push_back(to_string(static_cast<IkStatus>(s)));
  for (IkMethod m : {IkMethod::automatic, IkMethod::tip_to_base, IkMethod::damped_least_squares}) {
    methods.resize(std::max<std::size_t>(methods.size(), static_cast<std::size_t>(m) + 1));
    methods[static_cast<std::size_t>(m)] = to_string(m);
  }
  r["status"] = names_of(status, names);
  r["status_code"] = status;
  r["converged"] = status.attr("__eq__")(0);
  r["method"] = names_of(method, methods);
  r["warm"] = warm;
  r["iterations"] = iterations;
  r["integrations"] = integrations;
  r["residual"] = residual;
  r["theta"] = theta;
  r["delta"] = delta;
  r["alpha"] = alpha;
  r["mu"] = mu;
  r["rod_displacements"] = rods;
  r["feed"] = rfeed;
  r["base_rotation"] = rphi;
  r["reached_position"] = reached_p;
  r["reached_rotation"] = reached_R;
  r["position_error"] = perr;
  r["rotation_error"] = rerr;
  std::vector<std::string> check_names;
  for (int c = 0; c <= 3; ++c) check_names.push_back(to_string(static_cast<SolveStatus>(c)));
  check_names.push_back("not_run");
  r["check_status"] = names_of(chk_status, check_names);
  r["check_tip_position"] = chk_p;
  r["check_tip_rotation"] = chk_R;
  r["check_ring_position"] = chk_rp;
  r["check_ring_rotation"] = chk_rR;
  r["check_position_error"] = chk_perr;
  r["check_rotation_error"] = chk_rerr;
  r["cc_status"] = names_of(cc_status, names);
  r["cc_converged"] = cc_status.attr("__eq__")(0);
  r["cc_theta"] = cc_theta;
  r["cc_delta"] = cc_delta;
  r["cc_alpha"] = cc_alpha;
  r["cc_rod_displacements"] = cc_rods;
  r["cc_feed"] = cc_feed;
  r["cc_base_rotation"] = cc_phi;
  r["cc_reached_position"] = cc_p;
  r["cc_reached_rotation"] = cc_R;
  r["cc_position_error"] = cc_perr;
  r["cc_rotation_error"] = cc_rerr;
  analysis.put(&r);
  r["seconds"] = seconds;
  return r;
}

constexpr const char* kAnalysisDoc = R"doc(
rod_loads=True adds the FkResult attributes of the same names per point: rod_forces,
rod_max_strain, rod_max_strain_arc, rod_max_stress (N, total rods) (segments in order, as
rod_displacements), feasible (N,) bool, limit_margin (N,), binding_limit (N,) str;
dexterity=True adds manipulability, inverse_condition (N,), actuation_jacobian (N, 6, 2n),
principal_stiffness (N, 3) [N/m] (ik_batch: at the FK check's solve, as vcmap.ik).)doc";

constexpr const char* kBatchDoc = R"doc(
Per-point inputs are arrays with N rows (theta, delta (N, n) [rad]; feed, base_rotation
(N,); loads (N, 3)); an input of one point's shape ((n,), scalar, (3,)) is used for every
point. Numbers are SI; arrays of strings with unit suffixes ("30deg") are parsed item by
item. The points are solved in C++ with the GIL released, in parallel (oneTBB, `threads`
workers, None = all cores) over chunks of `chunk_size` consecutive points; within a chunk
each point is warm-started from the previous converged one (warm_start=True; order the
points along a path or sweep for speed), the first point of a chunk and any point whose
warm solve fails start cold. Chunk boundaries do not depend on the thread count, so the
results are bit-identical for any `threads`, and equal to single cold solves within the
solver tolerance. Ctrl-C (KeyboardInterrupt) stops the workers. An invalid point raises
ValueError "point I: ..."; a point that does not converge is a status with NaN outputs.
Returns a dict of numpy arrays (and "seconds", the wall-clock solve time).)doc";

}  // namespace

void bind_batches(py::module_& m) {
  m.def(
      "fk_batch",
      [](const py::object& robot, py::object theta, py::object delta, py::object rods, py::object feed,
         py::object base_rotation, py::object tip_force, py::object tip_moment,
         py::object distributed_force, py::object distributed_moment, py::object ring_force,
         py::object ring_moment, py::object steps, py::object integrator, py::object jacobian,
         py::object tolerance, py::object threads, bool warm_start, int chunk_size, int samples,
         bool rod_loads, bool dexterity) {
        SolveArgs a{theta, delta, rods, feed, base_rotation, tip_force, tip_moment, distributed_force,
                    distributed_moment, ring_force, ring_moment, steps, integrator, jacobian, tolerance};
        const int t = given(threads) ? integer_in(threads, "threads", 1, 1024) : 0;
        return fk_batch(robot, a, t, warm_start, chunk_size, samples, rod_loads, dexterity);
      },
      py::arg("robot") = py::none(), py::kw_only(), py::arg("theta") = py::none(), py::arg("delta") = py::none(),
      py::arg("rods") = py::none(), py::arg("feed") = py::none(), py::arg("base_rotation") = py::none(),
      py::arg("tip_force") = py::none(), py::arg("tip_moment") = py::none(),
      py::arg("distributed_force") = py::none(), py::arg("distributed_moment") = py::none(),
      py::arg("ring_force") = py::none(), py::arg("ring_moment") = py::none(), py::arg("steps") = py::none(),
      py::arg("integrator") = "rk4", py::arg("jacobian") = "ad", py::arg("tolerance") = py::none(),
      py::arg("threads") = py::none(), py::arg("warm_start") = true, py::arg("chunk_size") = 32,
      py::arg("samples") = 0, py::arg("rod_loads") = false, py::arg("dexterity") = false,
      (std::string(R"doc(Forward kinematics of N configurations (the VC and CC models, as vcmap.fk).

  b = vcmap.fk_batch(theta=np.c_[t1, t2], delta=np.zeros((N, 2)), tip_force=[0, 0.196, 0])
  b["tip_position"]  # (N, 3) [m]

Keys: status (N,) str, status_code (uint8: 0 converged, 1 max_iterations, 2 diverged,
3 invalid_input), converged (bool), warm (converged from the warm guess), iterations,
integrations, residual; tip_position (N, 3) [m], tip_rotation (N, 3, 3), n0 (N, 3) [N],
m0 (N, 3) [N m], mu (N, n, 2) [1/m], ring_positions (N, n, 3) [m], feed, base_rotation
(N,) as resolved; cc_tip_position, cc_tip_rotation; discrepancy_position [m],
discrepancy_angle [rad]; with samples=K >= 2 also shape, cc_shape (N, K, 3) [m] and
discrepancy_shape (N,) [m]. Solver options (steps, integrator, jacobian, tolerance) as
vcmap.fk. Instead of theta/delta: rods (N, total rods) or (total rods,) rod
displacements [m] (segments in order, as IK's rod_displacements). ring_force [N] /
ring_moment [N m]: (N, n, 3) or (n, 3), one load per ring, base to tip, as vcmap.fk.)doc") + kAnalysisDoc + kBatchDoc).c_str());

  m.def(
      "ik_batch",
      [](const py::object& robot, py::object target_position, py::object target_rotation,
         py::object target_frame, py::object position_only, py::object method, py::object feed,
         py::object base_rotation, py::object tip_force, py::object tip_moment,
         py::object distributed_force, py::object distributed_moment, py::object ring_force,
         py::object ring_moment, py::object steps, py::object integrator, py::object jacobian,
         py::object tolerance, py::object position_tolerance, py::object rotation_tolerance,
         py::object max_feed, py::object max_iterations, py::object refine, py::object threads,
         bool warm_start, int chunk_size, bool rod_loads, bool dexterity) {
        SolveArgs a{py::none(), py::none(), py::none(), feed, base_rotation, tip_force, tip_moment,
                    distributed_force, distributed_moment, ring_force, ring_moment, steps, integrator,
                    jacobian, tolerance};
        IkArgs k{target_position, target_rotation, target_frame, position_only, method,
                 position_tolerance, rotation_tolerance, max_feed, max_iterations, refine};
        const int t = given(threads) ? integer_in(threads, "threads", 1, 1024) : 0;
        return ik_batch(robot, a, k, t, warm_start, chunk_size, rod_loads, dexterity);
      },
      py::arg("robot") = py::none(), py::kw_only(), py::arg("target_position") = py::none(),
      py::arg("target_rotation") = py::none(), py::arg("target_frame") = "tip",
      py::arg("position_only") = false, py::arg("method") = "auto", py::arg("feed") = py::none(),
      py::arg("base_rotation") = py::none(), py::arg("tip_force") = py::none(),
      py::arg("tip_moment") = py::none(), py::arg("distributed_force") = py::none(),
      py::arg("distributed_moment") = py::none(), py::arg("ring_force") = py::none(),
      py::arg("ring_moment") = py::none(), py::arg("steps") = py::none(), py::arg("integrator") = "rk4",
      py::arg("jacobian") = "ad", py::arg("tolerance") = py::none(),
      py::arg("position_tolerance") = py::none(), py::arg("rotation_tolerance") = py::none(),
      py::arg("max_feed") = py::none(), py::arg("max_iterations") = py::none(), py::arg("refine") = true,
      py::arg("threads") = py::none(), py::arg("warm_start") = true, py::arg("chunk_size") = 32,
      py::arg("rod_loads") = false, py::arg("dexterity") = false,
      (std::string(R"doc(Inverse kinematics of N targets (as vcmap.ik, with the CC answer and the FK check).

  b = vcmap.ik_batch(target_position=path, tip_force=[0, "20g", 0])   # path (N, 3) [m]

target_position (N, 3) [m] (required), target_rotation (N, 3, 3) or (3, 3) (default
identity), feed / base_rotation fixed per point ((N,) or scalar) or None = free; other
options as vcmap.ik. Keys: status (N,) str ("converged", "unreachable", "max_iterations",
"invalid_input"), status_code (uint8), converged, method, warm, iterations, integrations,
residual; theta, delta (N, n) [rad], alpha, mu (N, n, 2), rod_displacements (N, total
rods) [m] (segments in order), feed, base_rotation (N,), reached_position (N, 3),
reached_rotation (N, 3, 3), position_error [m], rotation_error [rad] (the closest pose for
unreachable targets). The FK check of the VC answer (the commanded actuation, feed and
base rotation solved by the FK, as vcmap.ik): check_status (N,) str ("not_run" without an
answer), check_tip_position (N, 3), check_tip_rotation (N, 3, 3), check_ring_position,
check_ring_rotation, check_position_error [m], check_rotation_error [rad] (against the
target). The CC model's IK answer (IkResult.cc): cc_status (N,) str, cc_converged, cc_theta,
cc_delta (N, n) [rad], cc_alpha (N, n, 2), cc_rod_displacements (N, total rods) [m],
cc_feed, cc_base_rotation (N,), cc_reached_position (N, 3), cc_reached_rotation (N, 3, 3),
cc_position_error [m], cc_rotation_error [rad]. ring_force / ring_moment: (N, n, 3) or
(n, 3) as in fk_batch.)doc") + kAnalysisDoc + kBatchDoc).c_str());
}

}  // namespace vcmap::py_bind
