#include "core/paper/paper_path.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace vcmap {

// ---- The paper's test path ------------------------------------------------------------

std::vector<Pose> paper_path_targets(const PaperPathOptions& o) {
  // Corners in the plane, from the start (midpoint of the edge y = 0) around the rectangle.
  const double a = 0.5 * o.width, d = o.depth;
  const Eigen::Vector2d pts[6] = {{0, 0}, {a, 0}, {a, -d}, {-a, -d}, {-a, 0}, {0, 0}};
  const double perim = 2 * (o.width + o.depth);
  std::vector<Pose> out;
  out.reserve(std::max(o.count, 0));
  for (int k = 0; k < o.count; ++k) {
    double s = std::fmod(k * o.spacing, perim);
    Eigen::Vector2d q = pts[0];
    for (int e = 0; e < 5; ++e) {
      const double len = (pts[e + 1] - pts[e]).norm();
      if (s <= len || e == 4) {
        q = pts[e] + (pts[e + 1] - pts[e]) * (len > 0 ? std::min(s / len, 1.0) : 0.0);
        break;
      }
      s -= len;
    }
    Pose P;
    P.p = Eigen::Vector3d(q.x(), q.y(), o.height);
    out.push_back(P);
  }
  return out;
}

PaperPath make_paper_path(const Robot& robot, IkWorkspace& ws, const PaperPathOptions& o,
                          const IkOptions& ik) {
  PaperPath out;
  auto reachable = [&](double h, std::string* why) {
    PaperPathOptions po = o;
    po.height = h;
    const std::vector<Pose> targets = paper_path_targets(po);
    for (int loaded = 0; loaded < 2; ++loaded) {
      IkGuess g;
      bool have = false;
      for (std::size_t k = 0; k < targets.size(); ++k) {
        IkConditions c;
        c.target.p = targets[k].p;
        c.target.R = targets[k].R;
        if (loaded) c.loads.tip_force = o.tip_force;
        const IkSolution s = solve_ik(robot, ws, c, have ? &g : nullptr, ik);
        if (!s.summary.ok()) {
          char buf[256];
          std::snprintf(buf, sizeof buf, "target %zu [%.4g, %.4g, %.4g] mm%s: %s", k,
                        targets[k].p.x() * 1e3, targets[k].p.y() * 1e3, targets[k].p.z() * 1e3,
                        loaded ? " (loaded)" : "", s.summary.message.c_str());
          *why = buf;
          return false;
        }
        g = s.as_guess();
        have = true;
      }
    }
    out.targets = targets;
    return true;
  };
  std::string why, first_why;
  const int kmax = o.height_step > 0 ? static_cast<int>(std::floor(o.max_height_change / o.height_step + 1e-9)) : 0;
  for (int k = 0; k <= kmax; ++k) {
    for (int sign : {+1, -1}) {
      if (k == 0 && sign < 0) continue;
      const double h = o.height + sign * k * o.height_step;
      if (reachable(h, &why)) {
        out.height = h;
        out.reachable = true;
        out.fell_back = k > 0;
        char buf[512];
        if (k == 0) {
          std::snprintf(buf, sizeof buf, "every target reachable at the requested height %.4g mm, "
                        "unloaded and with the tip load", h * 1e3);
        } else {
          std::snprintf(buf, sizeof buf, "the requested height %.4g mm is not reachable (%s); the "
                        "nearest reachable height is %.4g mm", o.height * 1e3, first_why.c_str(), h * 1e3);
        }
        out.message = buf;
        return out;
      }
      if (k == 0) first_why = why;
    }
  }
  out.targets = paper_path_targets(o);
  out.height = o.height;
  out.message = "no height within " + std::to_string(o.max_height_change * 1e3) +
                " mm of the requested one makes every target reachable; at the requested height: " +
                first_why;
  return out;
}

}  // namespace vcmap
