#include "core/paper/fig7.hpp"

#include <optional>
#include <string>

#include "core/solvers/cc.hpp"

namespace vcmap {

RobotSpec fig7_segment_spec(const Fig7Study& study, double length) {
  RobotSpec s;
  s.name = "Fig. 7 segment";
  SegmentSpec seg;
  seg.length = length;
  seg.rod_total_length = study.routing_length + length;
  seg.material = study.material;
  for (int j = 0; j < study.rods; ++j) {
    seg.rods.push_back({2.0 * std::numbers::pi * j / study.rods, study.pitch_radius});
  }
  s.segments.push_back(seg);
  return s;
}

std::vector<Fig7Point> run_fig7_study(const Fig7Study& study) {
  std::string err;
  if (!study.fk.IsValid(&err)) throw InputError("fig7 study: fk options: " + err);
  if (!study.lumped.IsValid(&err)) throw InputError("fig7 study: lumped-rod options: " + err);
  if (!study.stiffness.IsValid(&err)) throw InputError("fig7 study: stiffness options: " + err);
  if (study.lengths.empty() || study.bend_angles.empty()) {
    throw InputError("fig7 study: lengths and bend_angles must not be empty");
  }
  if (!(study.routing_length >= 0)) {
    throw InputError("fig7 study: routing_length = " + std::to_string(study.routing_length) +
                     " is invalid: expected >= 0 [m]");
  }
  std::vector<Fig7Point> pts;
  for (double L : study.lengths) {
    const Robot robot(fig7_segment_spec(study, L), "fig7 study");
    Workspace ws(robot);
    StiffnessWorkspace sws(robot);
    const SegmentConstants& k = robot.segment(0);
    // c = EA rho^2 / (2 EI L_all) for evenly spaced rods (docs/model.md §13).
    const double c = k.EA * study.pitch_radius * study.pitch_radius /
                     (2.0 * k.EI * robot.spec().segments[0].rod_total_length);
    std::optional<FkGuess> guess;
    for (double th : study.bend_angles) {
      Fig7Point pt;
      pt.length = L;
      pt.bend_angle = th;
      pt.commanded_angle = th * (1.0 + c * L) / (c * L);
      Conditions cond;
      cond.actuation = Actuation::configuration({pt.commanded_angle}, {study.bend_direction});
      const FkSolution vc = solve_fk(robot, ws, cond, guess ? &*guess : nullptr, study.fk);
      pt.vc_status = vc.summary.status;
      if (vc.summary.ok()) {
        pt.achieved_angle = rotation_angle_between(Eigen::Matrix3d::Identity(), vc.tip.R);
        vcm_compliance(robot, sws, vc, study.fk, study.stiffness, &pt.vc);
        pt.lumped = compare_with_lumped_rod(robot, vc, study.lumped, study.stiffness);
        LumpedRodOptions follower = study.lumped;
        follower.follower_couple = true;
        const LumpedComparison alt = compare_with_lumped_rod(robot, vc, follower, study.stiffness);
        if (alt.ok) pt.lumped_follower_directional = alt.compliance.directional;
        guess = vc.as_guess();
      } else {
        pt.vc.message = vc.summary.message;
        guess.reset();
      }
      pts.push_back(std::move(pt));
    }
  }
  return pts;
}

}  // namespace vcmap
