// vcmap stiffness: tip compliance, stiffness and stability of one configuration (same
// flags as fk), optionally against the lumped rod (--lumped), or the paper's Fig. 7 sweep
// over segment length x bend angle for one 4-rod segment (--fig7 [--csv FILE]).
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <limits>
#include <memory>
#include <numbers>
#include <sstream>

#include "analyzer/commands.hpp"
#include "analyzer/common.hpp"
#include "core/model/config.hpp"
#include "core/reference/lumped_rod.hpp"
#include "core/paper/fig7.hpp"
#include "core/solvers/stiffness.hpp"

namespace vcmap::cli {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

struct StiffnessFlags {
  SolveFlags solve;
  bool lumped = false;
  bool follower = false;
  std::vector<int> rings;
  bool fig7 = false;
  std::string csv;
  std::string lengths, angles, routing_length;
};

/// A number, or null when it is not finite (inf stiffness of a rigid direction).
nlohmann::json num(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

nlohmann::json mat_json(const Matrix6d& M) {
  nlohmann::json j = nlohmann::json::array();
  for (int a = 0; a < 6; ++a) {
    nlohmann::json row = nlohmann::json::array();
    for (int b = 0; b < 6; ++b) row.push_back(num(M(a, b)));
    j.push_back(row);
  }
  return j;
}

nlohmann::json stability_json(const Stability& s) {
  return {{"stable", s.stable},
          {"conservative", s.conservative},
          {"min_stiffness_eigenvalue", num(s.min_stiffness_eigenvalue)},
          {"rigid_directions", s.rigid_directions},
          {"jacobian_det_sign", s.jacobian_det_sign},
          {"reference_det_sign", s.reference_det_sign},
          {"message", s.message}};
}

nlohmann::json compliance_json(const Compliance& c) {
  nlohmann::json j;
  j["ok"] = c.ok;
  j["compliance"] = mat_json(c.C);
  j["stiffness"] = c.stiffness_exists ? mat_json(c.K) : nlohmann::json(nullptr);
  j["directional_stiffness"] = {num(c.directional.x()), num(c.directional.y()), num(c.directional.z())};
  j["asymmetry"] = num(c.asymmetry);
  j["stability"] = stability_json(c.stability);
  if (!c.ok) j["message"] = c.message;
  return j;
}

std::string fmt_k(double k) {
  if (std::isinf(k)) return k > 0 ? "inf" : "-inf";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", k);
  return buf;
}

void print_matrix(const char* title, const Matrix6d& M) {
  std::cout << title << "\n";
  static const char* rows[6] = {"dp_x ", "dp_y ", "dp_z ", "dth_x", "dth_y", "dth_z"};
  std::printf("         %12s %12s %12s %12s %12s %12s\n", "F_x", "F_y", "F_z", "M_x", "M_y", "M_z");
  for (int a = 0; a < 6; ++a) {
    std::printf("  %s ", rows[a]);
    for (int b = 0; b < 6; ++b) std::printf(" %12.5e", M(a, b));
    std::printf("\n");
  }
}

void print_compliance(const std::string& who, const Compliance& c) {
  print_matrix((who + " tip compliance C = d[p; theta]/d[F; M] (world, SI: m/N, m/(N m), rad/N, "
                      "rad/(N m)):").c_str(),
               c.C);
  if (c.stiffness_exists) {
    print_matrix((who + " tip stiffness K = C^-1 (SI):").c_str(), c.K);
  } else {
    std::cout << who << " tip stiffness K = C^-1: does not exist (C is singular: "
              << c.stability.rigid_directions
              << " rigid direction(s), e.g. the inextensible, torsion-free axis of a straight "
                 "segment)\n";
  }
  std::cout << who << " directional stiffness k_a = 1/C_aa [N/m]: k_x = " << fmt_k(c.directional.x())
            << ", k_y = " << fmt_k(c.directional.y()) << ", k_z = " << fmt_k(c.directional.z())
            << "\n";
  std::cout << who << " stability: " << c.stability.message << "\n";
  std::printf("%s compliance asymmetry ||C~ - C~^T|| / ||C~|| = %.3g\n", who.c_str(), c.asymmetry);
}

Fig7Study fig7_from_flags(const StiffnessFlags& f) {
  const SolveFlags& s = f.solve;
  if (!s.robot.empty() || !s.theta.empty() || !s.delta.empty() || !s.rods.empty() ||
      !s.feed.empty() || !s.base_rotation.empty() || !s.tip_force.empty() ||
      !s.tip_moment.empty() || !s.distributed_force.empty() || f.lumped || f.follower ||
      !f.rings.empty()) {
    throw InputError(
        "--fig7 builds its own robot (one 4-rod segment with the paper's rods, no load): it takes "
        "--lengths, --angles, --routing-length, --steps, --integrator, --tolerance, --json and "
        "--csv, not --robot, actuation, feed, load, --lumped, --follower-couple or --ring flags "
        "(it reports the lumped rod with both couple models)");
  }
  Fig7Study st;
  st.fk = options_from_flags(s);
  if (!f.lengths.empty()) st.lengths = parse_quantity_list(f.lengths, Dimension::length, "--lengths");
  if (!f.angles.empty()) st.bend_angles = parse_quantity_list(f.angles, Dimension::angle, "--angles");
  if (!f.routing_length.empty()) {
    st.routing_length = parse_quantity(f.routing_length, Dimension::length, "--routing-length");
  }
  for (double L : st.lengths) {
    if (!(L > 0)) throw InputError("--lengths \"" + f.lengths + "\": every length must be > 0");
  }
  for (double a : st.bend_angles) {
    if (!(a >= 0) || !(a < std::numbers::pi)) {
      throw InputError("--angles \"" + f.angles + "\": bend angles must be in [0, 180) deg");
    }
  }
  return st;
}

int run_fig7(const StiffnessFlags& f) {
  const Fig7Study st = fig7_from_flags(f);
  const std::vector<Fig7Point> pts = run_fig7_study(st);
  bool all_ok = true;
  for (const Fig7Point& p : pts) all_ok = all_ok && p.vc.ok && p.lumped.ok;
  if (!f.csv.empty()) {
    std::ofstream os(f.csv);
    if (!os) throw InputError("--csv \"" + f.csv + "\": cannot open the file for writing");
    os << "length_m,bend_angle_deg,commanded_angle_deg,status,vc_kx_N_per_m,vc_ky_N_per_m,"
          "vc_kz_N_per_m,lumped_kx_N_per_m,lumped_ky_N_per_m,lumped_kz_N_per_m,"
          "lumped_follower_kx_N_per_m,lumped_follower_ky_N_per_m,lumped_follower_kz_N_per_m,"
          "vc_stable,vc_min_stiffness_eigenvalue,lumped_couple_Nm\n";
    os.precision(10);
    for (const Fig7Point& p : pts) {
      const bool ok = p.vc.ok && p.lumped.ok;
      os << p.length << "," << p.bend_angle / kDeg << "," << p.commanded_angle / kDeg << ","
         << (ok ? "converged" : to_string(p.vc_status));
      for (int a = 0; a < 3; ++a) os << "," << fmt_k(p.vc.directional[a]);
      for (int a = 0; a < 3; ++a) os << "," << fmt_k(p.lumped.compliance.directional[a]);
      for (int a = 0; a < 3; ++a) os << "," << fmt_k(p.lumped_follower_directional[a]);
      os << "," << (p.vc.stability.stable ? 1 : 0) << "," << p.vc.stability.min_stiffness_eigenvalue
         << "," << p.lumped.match.couple.norm() << "\n";
    }
  }
  if (f.solve.json) {
    nlohmann::json j;
    j["study"] = {{"rods", st.rods},
                  {"rod_diameter", st.material.diameter},
                  {"E", st.material.E},
                  {"nu", st.material.nu},
                  {"pitch_radius", st.pitch_radius},
                  {"routing_length", st.routing_length},
                  {"bend_direction", st.bend_direction}};
    nlohmann::json arr = nlohmann::json::array();
    for (const Fig7Point& p : pts) {
      nlohmann::json q;
      q["length"] = p.length;
      q["bend_angle"] = p.bend_angle;
      q["commanded_angle"] = p.commanded_angle;
      q["achieved_angle"] = num(p.achieved_angle);
      q["status"] = to_string(p.vc_status);
      q["vc"] = {{"directional_stiffness",
                  {num(p.vc.directional.x()), num(p.vc.directional.y()), num(p.vc.directional.z())}},
                 {"stability", stability_json(p.vc.stability)}};
      const Compliance& lc = p.lumped.compliance;
      q["lumped"] = {{"directional_stiffness",
                      {num(lc.directional.x()), num(lc.directional.y()), num(lc.directional.z())}},
                     {"follower_couple_directional_stiffness",
                      {num(p.lumped_follower_directional.x()), num(p.lumped_follower_directional.y()),
                       num(p.lumped_follower_directional.z())}},
                     {"couple", to_json(p.lumped.match.couple)},
                     {"ok", p.lumped.ok}};
      arr.push_back(q);
    }
    j["points"] = arr;
    j["status"] = all_ok ? "converged" : "failed";
    std::cout << j.dump(2) << "\n";
  } else {
    std::cout << "Fig. 7: one " << st.rods << "-rod segment (d = " << st.material.diameter * 1e3
              << " mm, E = " << st.material.E / 1e9 << " GPa, rho = " << st.pitch_radius * 1e3
              << " mm, L_all = L + " << st.routing_length * 1e3
              << " mm), VCM vs lumped rod (m K_B, m K_E, tip couple)\n";
    std::printf("%7s %8s %8s | %11s %11s %11s | %11s %11s %11s | %s\n", "L[mm]", "th[deg]",
                "cmd[deg]", "VC k_x", "VC k_y", "VC k_z", "rod k_x", "rod k_y", "rod k_z",
                "VC/rod min");
    for (const Fig7Point& p : pts) {
      const Eigen::Vector3d& a = p.vc.directional;
      const Eigen::Vector3d& b = p.lumped.compliance.directional;
      const double ratio = (a.cwiseQuotient(b)).minCoeff();
      std::printf("%7.1f %8.1f %8.1f | %11s %11s %11s | %11s %11s %11s | %.3f%s\n", p.length * 1e3,
                  p.bend_angle / kDeg, p.commanded_angle / kDeg, fmt_k(a.x()).c_str(),
                  fmt_k(a.y()).c_str(), fmt_k(a.z()).c_str(), fmt_k(b.x()).c_str(),
                  fmt_k(b.y()).c_str(), fmt_k(b.z()).c_str(), ratio,
                  (p.vc.ok && p.lumped.ok) ? "" : "  (failed)");
    }
    std::cout << "k in N/m; inf: the straight VCM axis is inextensible (docs/model.md section 9)\n";
    if (!f.csv.empty()) std::cout << "wrote " << f.csv << "\n";
  }
  return all_ok ? kExitOk : kExitNotConverged;
}

}  // namespace

Runner register_stiffness(CLI::App& app) {
  auto flags = std::make_shared<StiffnessFlags>();
  CLI::App* sub = app.add_subcommand(
      "stiffness",
      "Tip compliance C, stiffness K = C^-1, directional stiffness and elastic stability of one "
      "configuration (same flags as fk), by the implicit function theorem on the exact shooting "
      "Jacobian; --lumped compares with the lumped Cosserat rod; --fig7 runs the paper's Fig. 7 sweep");
  add_solve_flags(sub, &flags->solve);
  sub->add_flag("--lumped", flags->lumped,
                "Also the lumped rod (m K_B, m K_E) bent by a tip couple to the same tip orientation "
                "(one-segment robot, feed 0)");
  sub->add_flag("--follower-couple", flags->follower,
                "With --lumped: the actuation couple turns with the tip (follower) instead of "
                "keeping its world direction (changes the out-of-plane compliance only)");
  sub->add_option("--ring", flags->rings,
                  "Also the transfer compliance d[p_i; theta_i]/d[F_tip; M_tip] of ring i (1..n); "
                  "repeat or separate by ','")
      ->delimiter(',');
  sub->add_flag("--fig7", flags->fig7,
                "Fig. 7 sweep: segment length x tip bend angle for one 4-rod segment with the "
                "paper's rods, both models' k_x, k_y, k_z");
  sub->add_option("--csv", flags->csv, "With --fig7: write the sweep to this CSV file");
  sub->add_option("--lengths", flags->lengths,
                  "With --fig7: segment lengths (default 20mm,30mm,40mm,50mm,60mm) [m]");
  sub->add_option("--angles", flags->angles,
                  "With --fig7: tip bend angles of the VCM segment (default 0deg to 90deg by 15deg) [rad]");
  sub->add_option("--routing-length", flags->routing_length,
                  "With --fig7: L_all - L, rod length from the actuator to the base ring (default 500mm) [m]");
  return [sub, flags]() -> int {
    if (!sub->parsed()) return -1;
    const StiffnessFlags& f = *flags;
    if (f.fig7) return run_fig7(f);
    if (!f.csv.empty() || !f.lengths.empty() || !f.angles.empty() || !f.routing_length.empty()) {
      throw InputError("--csv, --lengths, --angles and --routing-length need --fig7");
    }
    const Robot robot = load_robot(f.solve.robot);
    print_robot_warnings(robot);
    const Conditions c = conditions_from_flags(robot, f.solve);
    const FkOptions opt = options_from_flags(f.solve);
    StiffnessOptions so;
    so.rings = f.rings;
    for (int i : so.rings) {
      if (i < 1 || i > robot.num_segments()) {
        throw InputError("--ring " + std::to_string(i) + ": the robot has rings 1.." +
                         std::to_string(robot.num_segments()));
      }
    }
    if (f.lumped && robot.num_segments() != 1) {
      throw InputError("--lumped compares one segment with one rod: the robot has " +
                       std::to_string(robot.num_segments()) +
                       " segments (use --robot with a one-segment robot, e.g. "
                       "configs/examples/single_segment.yaml)");
    }
    Workspace ws(robot);
    const FkSolution vc = solve_fk(robot, ws, c, nullptr, opt);
    if (vc.summary.status == SolveStatus::invalid_input) throw InputError(vc.summary.message);
    if (f.lumped && vc.conditions.feed != 0) {
      throw InputError("--lumped: the lumped rod is clamped at the base ring, so the feed must be 0 "
                       "(it is " + std::to_string(vc.conditions.feed) + " m)");
    }
    StiffnessWorkspace sws(robot);
    Compliance cv;
    const bool ok = vc.summary.ok() && vcm_compliance(robot, sws, vc, opt, so, &cv);
    LumpedComparison lc;
    if (f.follower && !f.lumped) throw InputError("--follower-couple needs --lumped");
    LumpedRodOptions lo;
    lo.follower_couple = f.follower;
    if (f.lumped && vc.summary.ok()) lc = compare_with_lumped_rod(robot, vc, lo, so);
    const bool lumped_ok = !f.lumped || lc.ok;
    if (f.solve.json) {
      nlohmann::json j;
      j["status"] = to_string(vc.summary.status);
      nlohmann::json jvc = compliance_json(cv);
      jvc["tip_position"] = vc.summary.ok() ? to_json(vc.tip.p) : nlohmann::json(nullptr);
      jvc["tip_rotation"] = vc.summary.ok() ? to_json(vc.tip.R) : nlohmann::json(nullptr);
      nlohmann::json rings = nlohmann::json::array();
      for (std::size_t k = 0; k < cv.ring_compliance.size(); ++k) {
        rings.push_back({{"ring", so.rings[k]}, {"compliance", mat_json(cv.ring_compliance[k])}});
      }
      jvc["rings"] = rings;
      j["vc"] = jvc;
      if (f.lumped) {
        nlohmann::json jl = compliance_json(lc.compliance);
        jl["ok"] = lc.ok;
        jl["message"] = lc.message;
        jl["couple"] = to_json(lc.match.couple);
        jl["couple_model"] = f.follower ? "follower" : "world-fixed";
        jl["orientation_error"] = num(lc.match.orientation_error);
        jl["tip_position"] = lc.ok ? to_json(lc.match.solution.tip.p) : nlohmann::json(nullptr);
        j["lumped"] = jl;
      }
      j["solver"] = summary_json(vc.summary);
      std::cout << j.dump(2) << "\n";
    } else {
      std::cout << "robot: " << robot.spec().name << "\n";
      std::cout << "solver: " << vc.summary.message << "\n";
      if (vc.summary.ok()) {
        std::cout << "VC tip position [mm]: " << fmt_vec(vc.tip.p, 1e3, 4) << "\n";
        if (cv.ok) {
          print_compliance("VC", cv);
          for (std::size_t k = 0; k < cv.ring_compliance.size(); ++k) {
            print_matrix(("VC ring " + std::to_string(so.rings[k]) +
                          " transfer compliance d[p_i; theta_i]/d[F_tip; M_tip] (SI):").c_str(),
                         cv.ring_compliance[k]);
          }
        } else {
          std::cout << "VC compliance: " << cv.message << "\n";
        }
        if (f.lumped) {
          if (lc.ok) {
            std::cout << "lumped rod: K_B = " << fmt_vec(lc.rod.K_B, 1.0, 8) << " N m^2, K_E = "
                      << fmt_vec(lc.rod.K_E, 1.0, 3) << " N, " << (f.follower ? "follower" : "world-fixed")
                      << " tip couple M_a = "
                      << fmt_vec(lc.match.couple, 1e3, 6) << " N mm (orientation error "
                      << lc.match.orientation_error << " rad)\n";
            print_compliance("lumped", lc.compliance);
            std::cout << "VC / lumped directional stiffness: x " << fmt_k(cv.directional.x() / lc.compliance.directional.x())
                      << ", y " << fmt_k(cv.directional.y() / lc.compliance.directional.y()) << ", z "
                      << fmt_k(cv.directional.z() / lc.compliance.directional.z()) << "\n";
          } else {
            std::cout << "lumped rod: " << lc.message << "\n";
          }
        }
      }
    }
    return ok && lumped_ok ? kExitOk : kExitNotConverged;
  };
}

}  // namespace vcmap::cli
