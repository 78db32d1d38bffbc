// The output catalogue (grids/output_catalogue.hpp): the layout, the reserved axis names
// and the engine's column slots all derive from the one table.
#include <gtest/gtest.h>

#include <set>
#include <string>

#include "grids/engine.hpp"
#include "grids/output_catalogue.hpp"
#include "grids/study.hpp"
#include "grid_test_support.hpp"

namespace vcmap::grid {
namespace {

/// The flag_meanings attribute of `v` ("" if it has none).
std::string meanings(const Variable& v) {
  const AttrValue* a = find_attribute(v.extra_attrs, "flag_meanings");
  return a ? std::get<std::string>(*a) : std::string();
}

using testing::error_of;

Study load(const std::string& text) { return load_study_yaml(text, "s.yaml"); }

const char* const kEverythingFk = R"(
axes:
  - name: bend
    zip:
      - {param: theta1, values: [0, 0.1]}
      - {param: delta1, values: [0, 0.2]}
outputs: {solver: true, tip: true, tip_rotation: true, rings: true, shape: 5, rod_displacements: true,
          cc: true, discrepancy: true, assumption3: true, stiffness: true}
)";

const char* const kEverythingIk = R"(
kind: ik
ik:
  target: {position: [0mm, 0mm, 90mm]}
axes:
  - {param: target_x, values: [0, 1mm]}
outputs: {solver: true, tip: true, tip_rotation: true, actuation: true, rod_displacements: true, cc: true,
          cc_command: true, stiffness: true}
)";

TEST(OutputCatalogue, ReservedNamesAreEveryOutputAndTrailingDimension) {
  // The list grids/study.cpp held by hand before the catalogue.
  const std::set<std::string> before = {
      "status", "iterations", "integrations", "residual", "tip_position", "tip_rotation",
      "ring_position", "ring_rotation", "shape", "cc_shape", "rod_displacement",
      "cc_tip_position", "cc_tip_rotation", "tip_discrepancy", "tip_angle_discrepancy",
      "shape_discrepancy", "assumption3_error", "compliance", "directional_stiffness", "stable",
      "min_stiffness_eigenvalue", "lumped_directional_stiffness", "lumped_couple_error", "done",
      "xyz", "body_axis", "sample", "ring", "rod", "wrench", "twist",
      "theta", "delta", "position_error", "rotation_error", "reached_position", "reached_rotation",
      "cc_status", "cc_iterations", "cc_theta", "cc_delta", "cc_feed", "cc_base_rotation",
      "cc_rod_displacement", "cc_position_error", "cc_rotation_error", "cc_command_position_error",
      "cc_command_rotation_error", "segment"};
  // Added since: the rod loads, limit verdict and dexterity outputs (issue 15).
  std::set<std::string> expected = before;
  for (const char* name : {"rod_force", "rod_max_strain", "rod_max_strain_arc", "rod_max_stress", "feasible",
                           "limit_margin", "binding_limit", "manipulability", "inverse_condition",
                           "principal_stiffness"})
    expected.insert(name);
  EXPECT_EQ(reserved_output_names(), expected);
  EXPECT_NE(error_of("axes:\n  - {param: theta1, values: [0], name: tip_position}\n").find(
                "axis name 'tip_position' is taken by an output variable or dimension"),
            std::string::npos);
  EXPECT_NE(error_of("axes:\n  - {param: theta1, values: [0], name: wrench}\n").find("is taken"), std::string::npos);
}

TEST(OutputCatalogue, LayoutFollowsTheCatalogue) {
  for (const char* text : {kEverythingFk, kEverythingIk}) {
    const Study s = load(text);
    const StudySchema L = output_layout(s);
    std::size_t next = 0;
    for (const OutputEntry& e : output_catalogue()) {
      if (e.kind != s.kind) continue;
      SCOPED_TRACE(e.name);
      const int i = L.index(e.name);
      if (i < 0) continue;  // not selected
      EXPECT_GE(static_cast<std::size_t>(i), next) << "catalogue order";
      next = static_cast<std::size_t>(i) + 1;
      const Variable& v = L.variables[i];
      EXPECT_EQ(v.type, e.type);
      EXPECT_EQ(v.units, e.units);
      EXPECT_EQ(find_attribute(v.extra_attrs, "flag_values") == nullptr, e.flags == OutputFlags::none);
      std::size_t vpp = 1;
      for (const std::string& t : v.trailing) {
        bool found = false;
        for (const TrailingDim& d : L.trailing) {
          if (d.name == t) vpp *= d.size, found = true;
        }
        EXPECT_TRUE(found) << t;
      }
      EXPECT_EQ(L.values_per_point(v), vpp);
    }
  }
}

TEST(OutputCatalogue, SelectionDecidesTheVariables) {
  const Study fk = load(kEverythingFk);
  const StudySchema L = output_layout(fk);
  for (const char* name : {"status", "iterations", "tip_position", "ring_rotation", "shape", "cc_shape",
                           "shape_discrepancy", "assumption3_error", "compliance", "stable", "delta1"}) {
    EXPECT_GE(L.index(name), 0) << name;
  }
  EXPECT_EQ(L.index("lumped_couple_error"), -1);
  EXPECT_EQ(L.variables.back().name, "delta1");  // zipped parameters last
  EXPECT_EQ(L.variables.back().long_name, "bending direction of segment 1 (zipped with bend)");
  const StudySchema M = output_layout(load("axes: [{param: theta1, values: [0]}]\noutputs: {solver: false}\n"));
  EXPECT_EQ(M.index("iterations"), -1);
  EXPECT_EQ(meanings(M.variables.front()), "converged max_iterations diverged invalid_input");

  const Study ik = load(kEverythingIk);
  const StudySchema K = output_layout(ik);
  for (const char* name : {"position_error", "rotation_error", "feed", "base_rotation", "cc_feed",
                           "cc_command_rotation_error", "reached_rotation"}) {
    EXPECT_GE(K.index(name), 0) << name;
  }
  EXPECT_EQ(K.variables[K.index("position_error")].long_name,
            "VC IK: distance of the reached tip from the target (closest pose when unreachable)");
  EXPECT_EQ(meanings(K.variables[K.index("cc_status")]), "converged unreachable max_iterations invalid_input");
  // A fixed feed is no output; position-only targets have no rotation errors.
  const Study fixed = load(R"(
kind: ik
ik:
  target: {position: [0mm, 0mm, 90mm]}
  feed: 10mm
  orientation: free
  frame: ring
axes:
  - {param: target_x, values: [0, 1mm]}
outputs: {cc: true, cc_command: true}
)");
  const StudySchema G = output_layout(fixed);
  for (const char* name : {"feed", "cc_feed", "rotation_error", "cc_rotation_error", "cc_command_rotation_error"}) {
    EXPECT_EQ(G.index(name), -1) << name;
  }
  EXPECT_EQ(G.variables[G.index("position_error")].long_name,
            "VC IK: distance of the reached end ring n from the target (closest pose when unreachable)");
}

TEST(OutputCatalogue, SlotsBindByName) {
  for (const char* text : {kEverythingFk, kEverythingIk}) {
    const Study s = load(text);
    const StudySchema L = output_layout(s);
    OutputSlots slots;
    bind_output_slots(L, &slots);
    for (const OutputEntry& e : output_catalogue()) {
      SCOPED_TRACE(e.name);
      EXPECT_EQ(slots.*e.slot, L.index(e.name));
      // One slot per name (FK and IK entries of one name share it).
      for (const OutputEntry& f : output_catalogue()) {
        if (f.slot == e.slot) {
          EXPECT_EQ(std::string(f.name), e.name);
        }
      }
    }
  }
}

}  // namespace
}  // namespace vcmap::grid
