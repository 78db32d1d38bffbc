#include "analyzer/rod_loads_output.hpp"

#include <cmath>
#include <iomanip>
#include <sstream>

namespace vcmap::cli {

const char* limit_name(LimitKind k) {
  switch (k) {
    case LimitKind::none: return "none";
    case LimitKind::rod_strain: return "rod_strain";
    case LimitKind::rod_force: return "rod_force";
    case LimitKind::rod_displacement: return "rod_displacement";
    case LimitKind::feed: return "feed";
    case LimitKind::bend_angle: return "bend_angle";
  }
  return "none";
}

void put_rod_loads_json(const RodLoads& loads, nlohmann::json* j) {
  const char* keys[] = {"rod_forces", "rod_max_strain", "rod_max_strain_arc", "rod_max_stress"};
  if (!loads.ok) {
    for (const char* k : keys) (*j)[k] = nullptr;
    return;
  }
  nlohmann::json lists[4];
  for (auto& l : lists) l = nlohmann::json::array();
  for (const auto& seg : loads.segments) {
    nlohmann::json per[4];
    for (auto& p : per) p = nlohmann::json::array();
    for (const RodLoad& r : seg) {
      per[0].push_back(r.force);
      per[1].push_back(r.max_strain);
      per[2].push_back(r.max_strain_arc);
      per[3].push_back(r.max_stress);
    }
    for (int k = 0; k < 4; ++k) lists[k].push_back(per[k]);
  }
  for (int k = 0; k < 4; ++k) (*j)[keys[k]] = lists[k];
}

nlohmann::json limits_json(const Robot& robot, const Feasibility& f) {
  if (!robot.spec().limits.any()) return nullptr;
  return {{"feasible", f.feasible},
          {"limit_margin", std::isfinite(f.margin) ? nlohmann::json(f.margin) : nlohmann::json(nullptr)},
          {"binding_limit", limit_name(f.binding)}};
}

void print_rod_loads(std::ostream& os, const Robot& robot, const RodLoads& loads, const Feasibility& f) {
  if (loads.ok) {
    os << "rod loads: axial force [N] (tension > 0), largest surface strain [%] at arc length [mm], stress [MPa]\n";
    for (std::size_t k = 0; k < loads.segments.size(); ++k) {
      os << "  segment " << k + 1 << ":";
      for (std::size_t j = 0; j < loads.segments[k].size(); ++j) {
        const RodLoad& r = loads.segments[k][j];
        std::ostringstream item;
        item << std::setprecision(4) << " rod " << j + 1 << " " << r.force << " N, " << r.max_strain * 100 << " % at "
             << r.max_strain_arc * 1e3 << " mm, " << r.max_stress * 1e-6 << " MPa;";
        os << item.str();
      }
      os << "\n";
    }
  }
  if (robot.spec().limits.any()) {
    os << "limits: " << (f.feasible ? "feasible" : "NOT feasible") << " (smallest margin "
       << (std::isfinite(f.margin) ? std::to_string(f.margin * 100) + " %" : std::string("n/a"))
       << ", binding " << limit_name(f.binding) << ")\n";
  }
}

}  // namespace vcmap::cli
