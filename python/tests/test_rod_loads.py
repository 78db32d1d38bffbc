"""Rod loads, limits and dexterity on FkResult / IkResult: equal to the CLI's --json,
the equilibrium of the rod forces, limit verdicts that flip at the limit, the actuation
Jacobian against finite differences."""
import json
import math
import subprocess

import numpy as np
import pytest

import vcmap

ROD_KEYS = ("rod_forces", "rod_max_strain", "rod_max_strain_arc", "rod_max_stress")
FK_ARGS = dict(theta=["60deg", "30deg"], delta=["10deg", "100deg"], feed="20mm", tip_force=[0.05, 0.1, -0.02])
FK_FLAGS = ["--theta", "60deg,30deg", "--delta", "10deg,100deg", "--feed", "20mm", "--tip-force", "0.05,0.1,-0.02"]


def robot_with_limits(source_dir, limits):
    """The paper robot with a `limits:` map (YAML flow text), as YAML text."""
    text = (source_dir / "configs" / "paper_robot.yaml").read_text()
    return text + "\nlimits: {%s}\n" % limits


def rz(phi):
    c, s = math.cos(phi), math.sin(phi)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def axial_moment(robot, forces, k):
    """Body-frame moment sum_j F_kj w_kj of the axial rod forces of segment k, w = (r x e3)."""
    r = robot.segments[k]["rod_positions"]
    return np.array([np.dot(forces[k], r[:, 1]), -np.dot(forces[k], r[:, 0]), 0.0])


def test_rod_loads_and_limits_equal_the_cli_json(source_dir, cli, tmp_path):
    """Python and `vcmap fk --json` / `vcmap ik --json` call the same functions: the same
    doubles, the same verdict (JSON writes doubles to round-trip precision)."""
    path = tmp_path / "robot.yaml"
    path.write_text(robot_with_limits(source_dir, "rod_force: 2N, rod_strain: 0.5%, bend_angle: 100deg"))
    robot = vcmap.Robot.from_yaml(path)
    r = vcmap.fk(robot, **FK_ARGS)
    p = subprocess.run([cli, "fk", "--robot", str(path), "--json", *FK_FLAGS], capture_output=True, text=True)
    j = json.loads(p.stdout)
    for key in ROD_KEYS:
        got = getattr(r, key)
        assert len(got) == 2 and all(len(seg) == 4 for seg in got)
        for seg, ref in zip(got, j["vc"][key]):
            assert list(seg) == ref, key
    assert (r.feasible, r.limit_margin, r.binding_limit) == (
        j["limits"]["feasible"], j["limits"]["limit_margin"], j["limits"]["binding_limit"])
    target = ["20mm", "-10mm", "90mm"]
    k = vcmap.ik(robot, target_position=target)
    p = subprocess.run([cli, "ik", "--robot", str(path), "--json", "--target-position", "20mm,-10mm,90mm"],
                       capture_output=True, text=True)
    j = json.loads(p.stdout)
    assert k.converged
    for key in ROD_KEYS:
        for seg, ref in zip(getattr(k, key), j[key]):
            assert list(seg) == ref, key
    assert (k.feasible, k.limit_margin, k.binding_limit) == (
        j["limits"]["feasible"], j["limits"]["limit_margin"], j["limits"]["binding_limit"])


def test_rod_forces_balance_the_tip_load(paper):
    """docs/model.md §5.6: m(0) + R0 sum_kj F_kj w_kj = p_tip x F + M (the shear parts cancel
    for evenly spaced rods); without an axial load the forces of a segment sum to zero."""
    F, M = np.array([0.1, -0.2, 0.05]), np.array([0.002, 0.0, -0.001])
    r = vcmap.fk(paper, theta=["60deg", "30deg"], delta=["90deg", "-45deg"], base_rotation="30deg",
                 tip_force=F, tip_moment=M, steps=200, tolerance=1e-12)
    assert r.converged
    total = r.m0 + rz(math.radians(30)) @ (axial_moment(paper, r.rod_forces, 0) + axial_moment(paper, r.rod_forces, 1))
    expect = np.cross(r.tip_position, F) + M
    np.testing.assert_allclose(total, expect, atol=1e-9 * np.linalg.norm(expect))
    r = vcmap.fk(paper, theta=["40deg", "90deg"], delta=["30deg", "200deg"], tip_moment=[0.001, -0.002, 0],
                 steps=200, tolerance=1e-12)
    for seg in r.rod_forces:
        assert np.max(np.abs(seg)) > 0
        assert abs(np.sum(seg)) < 1e-12 * np.max(np.abs(seg))
    # Strain and stress as the C++ defines them: max_stress = E max_strain, arc on the segment.
    E = paper.youngs_moduli
    for k in range(2):
        np.testing.assert_array_equal(r.rod_max_stress[k], E[k] * r.rod_max_strain[k])
        assert np.all(r.rod_max_strain_arc[k] >= 0)


def test_limit_verdicts_flip_at_the_limit(paper, source_dir):
    """A rod_force limit just above the largest |F| is feasible with that margin, just below
    it infeasible, binding rod_force; a bend_angle limit flips at theta; no limits: inf."""
    args = dict(theta=["70deg", "40deg"], delta=["0deg", "45deg"], tip_force=[0, 0.1, 0])
    free = vcmap.fk(paper, **args)
    assert (free.feasible, free.limit_margin, free.binding_limit) == (True, math.inf, "none")
    fmax = max(np.max(np.abs(seg)) for seg in free.rod_forces)
    for factor, feasible in ((1 + 1e-6, True), (1 - 1e-6, False)):
        robot = vcmap.Robot.from_yaml_string(robot_with_limits(source_dir, "rod_force: %rN" % (fmax * factor)))
        r = vcmap.fk(robot, **args)
        assert r.feasible is feasible and r.binding_limit == "rod_force"
        assert r.limit_margin == pytest.approx(1 - 1 / factor, rel=1e-6)
    for limit, feasible in (("70.01deg", True), ("69.99deg", False)):
        robot = vcmap.Robot.from_yaml_string(robot_with_limits(source_dir, "bend_angle: " + limit))
        r = vcmap.fk(robot, **args)
        assert r.feasible is feasible and r.binding_limit == "bend_angle", limit
    # Not converged: infeasible, NaN figures (as the studies mark a point without a solve).
    bad = vcmap.fk(paper, theta=["170deg", "170deg"], tip_force=[0, 50, 0])
    assert not bad.converged
    assert bad.feasible is False and math.isnan(bad.limit_margin) and bad.binding_limit == "none"
    assert np.isnan(bad.rod_forces[0]).all() and math.isnan(bad.manipulability)


def rods_of(robot, alpha):
    """Rod displacements q_i = Q_i alpha_i, Q's rows w = (r_y, -r_x) (docs/model.md §4)."""
    out = []
    for k, a in enumerate(alpha):
        r = robot.segments[k]["rod_positions"]
        out.append(r[:, 1] * a[0] - r[:, 0] * a[1])
    return out


def test_actuation_jacobian_matches_finite_differences(paper):
    """d p_tip / d alpha by the implicit function theorem against central differences of FK
    solves actuated by rod displacements; manipulability and inverse condition from its
    singular values; principal stiffnesses from vcmap.stiffness's compliance."""
    r = vcmap.fk(paper, theta=["50deg", "30deg"], delta=["20deg", "100deg"], steps=64, tolerance=1e-12)
    J = r.actuation_jacobian
    assert J.shape == (6, 4)
    h = 1e-6
    for c in range(4):
        cols = []
        for sign in (1, -1):
            a = r.alpha.copy()
            a[c // 2, c % 2] += sign * h
            cols.append(vcmap.fk(paper, rods=rods_of(paper, a), steps=64, tolerance=1e-12).tip_position)
        np.testing.assert_allclose((cols[0] - cols[1]) / (2 * h), J[:3, c], atol=1e-6 * np.abs(J[:3]).max())
    s = np.linalg.svd(J[:3], compute_uv=False)
    assert r.manipulability == pytest.approx(np.prod(s), rel=1e-10)
    assert r.inverse_condition == pytest.approx(s[-1] / s[0], rel=1e-10)
    C = vcmap.stiffness(paper, theta=["50deg", "30deg"], delta=["20deg", "100deg"], steps=64,
                        tolerance=1e-12).compliance[:3, :3]
    k = np.sort(1 / np.linalg.eigvalsh((C + C.T) / 2))
    np.testing.assert_allclose(r.principal_stiffness, k, rtol=1e-8)


def test_analysis_attributes_listed_and_cached(paper):
    r = vcmap.fk(paper, theta=["30deg", 0])
    assert {"rod_forces", "feasible", "manipulability", "principal_stiffness"} <= set(dir(r))
    first = r.rod_forces
    assert r.rod_forces is first  # built once
    assert {"rod_max_strain", "binding_limit"} <= set(vars(r))  # the whole group cached
    k = vcmap.ik(paper, target_position=["10mm", 0, "90mm"], position_only=True)
    assert {"rod_forces", "manipulability"} <= set(k.to_dict())
    with pytest.raises(AttributeError):
        k.no_such_attribute


def test_batches_carry_the_single_solves_figures(paper, source_dir):
    """fk_batch / ik_batch with rod_loads and dexterity: each point equals the single solve's
    attributes (cold solves, warm_start=False), bit-identical for 1 and 2 threads."""
    robot = vcmap.Robot.from_yaml_string(robot_with_limits(source_dir, "rod_force: 1.5N, rod_displacement: 0.4mm"))
    t = np.radians(np.linspace(0, 100, 7))
    theta, delta = np.c_[t, t / 2], np.c_[np.zeros(7), np.full(7, 1.0)]
    kw = dict(theta=theta, delta=delta, tip_force=[0, 0.05, 0], rod_loads=True, dexterity=True, warm_start=False)
    b1 = vcmap.fk_batch(robot, threads=1, chunk_size=2, **kw)
    b2 = vcmap.fk_batch(robot, threads=2, chunk_size=2, **kw)
    keys = ROD_KEYS + ("feasible", "limit_margin", "binding_limit", "manipulability", "inverse_condition",
                       "actuation_jacobian", "principal_stiffness")
    for key in keys:
        np.testing.assert_array_equal(b1[key], b2[key], err_msg=key)
    assert b1["rod_forces"].shape == (7, 8) and b1["actuation_jacobian"].shape == (7, 6, 4)
    assert b1["feasible"].any() and not b1["feasible"].all()  # the limits bind inside the sweep
    for i in range(7):
        r = vcmap.fk(robot, theta=theta[i], delta=delta[i], tip_force=[0, 0.05, 0])
        for key in ROD_KEYS:
            np.testing.assert_array_equal(b1[key][i], np.concatenate(getattr(r, key)), err_msg=key)
        assert (bool(b1["feasible"][i]), b1["limit_margin"][i], b1["binding_limit"][i]) == (
            r.feasible, r.limit_margin, r.binding_limit)
        for key in ("manipulability", "inverse_condition", "actuation_jacobian", "principal_stiffness"):
            np.testing.assert_array_equal(b1[key][i], getattr(r, key), err_msg=key)
    targets = np.array([[0.01, 0.0, 0.09], [0.02, -0.01, 0.085], [0.5, 0, 0]])
    ik = vcmap.ik_batch(robot, target_position=targets, position_only=True, rod_loads=True, dexterity=True,
                        warm_start=False)
    for i, p in enumerate(targets):
        k = vcmap.ik(robot, target_position=p, position_only=True)
        np.testing.assert_array_equal(ik["rod_forces"][i], np.concatenate(k.rod_forces))
        assert ik["binding_limit"][i] == k.binding_limit
        np.testing.assert_array_equal(ik["manipulability"][i], k.manipulability)
    assert "rod_forces" not in vcmap.fk_batch(robot, theta=theta)  # only on request


def test_robot_limits_property_in_si_with_segment_overrides(paper, source_dir):
    text = robot_with_limits(source_dir, "rod_strain: 4%, rod_force: 30N, feed: [0mm, 80mm], bend_angle: 180deg")
    text = text.replace("  - length: 25mm\n", "  - length: 25mm\n    limits: {rod_force: 20N}\n")
    lim = vcmap.Robot.from_yaml_string(text).limits
    assert lim["any"] and lim["rod_strain"] == pytest.approx(0.04) and lim["rod_force"] == 30.0
    assert lim["rod_displacement"] is None and lim["feed"] == pytest.approx((0.0, 0.08))
    assert lim["bend_angle"] == pytest.approx(math.pi)
    assert [s["rod_force"] for s in lim["segments"]] == [30.0, 20.0]
    assert [s["rod_strain"] for s in lim["segments"]] == pytest.approx([0.04, 0.04])
    free = paper.limits
    assert not free["any"] and free["feed"] is None and free["rod_force"] is None
