"""Single solves: physics and invariants of vcmap.fk, stiffness, ik, disks."""
import math

import numpy as np
import pytest

import vcmap
from conftest import assert_rotation


def test_straight_robot_at_zero_actuation(paper):
    for feed in (0.0, 0.02):
        r = vcmap.fk(paper, feed=feed)
        assert r.status == "converged" and r.converged
        L = feed + 0.043 + 0.025 + 0.01
        np.testing.assert_allclose(r.tip_position, [0, 0, L], atol=1e-12)
        np.testing.assert_allclose(r.tip_rotation, np.eye(3), atol=1e-12)
        assert r.discrepancy_position < 1e-12
        shape = r.shape(11)
        np.testing.assert_allclose(shape[:, 2], np.linspace(0, L, 11), atol=1e-12)


def test_single_segment_closed_form(single):
    """docs/model.md §13: one segment, no load, no stem: a circular arc with
    theta_VC = theta_CC * cL / (1 + cL), c = EA rho^2 / (2 EI L_all)."""
    seg = single.segments[0]
    d, rho, L, Lall = seg["rod_diameter"], seg["pitch_radii"][0], seg["length"], seg["rod_total_length"]
    c = (16.0 / d**2) * rho**2 / (2 * Lall)  # EA / EI = 16 / d^2
    for theta_cc, delta in ((math.radians(40), 0.0), (math.radians(75), math.radians(120))):
        r = vcmap.fk(single, theta=[theta_cc], delta=[delta], steps=64, tolerance=1e-12)
        assert r.converged
        th = theta_cc * c * L / (1 + c * L)
        ring = (L / th) * np.array([(1 - math.cos(th)) * math.cos(delta),
                                    (1 - math.cos(th)) * math.sin(delta), math.sin(th)])
        np.testing.assert_allclose(r.ring_positions[0], ring, atol=1e-9)
        z = np.array([math.sin(th) * math.cos(delta), math.sin(th) * math.sin(delta), math.cos(th)])
        np.testing.assert_allclose(r.tip_rotation[:, 2], z, atol=1e-9)
        # points of the arc lie at distance L/th from its centre
        centre = (L / th) * np.array([math.cos(delta), math.sin(delta), 0])
        pts = r.shape(np.linspace(0, 1, 9))
        np.testing.assert_allclose(np.linalg.norm(pts - centre, axis=1), L / th, rtol=1e-8)


def test_rotation_orthonormal_and_equilibrium(paper):
    F = np.array([0.05, 0.196, -0.03])
    r = vcmap.fk(paper, theta=["60deg", "30deg"], delta=["10deg", "100deg"], feed="20mm", tip_force=F)
    assert r.converged
    assert_rotation(r.tip_rotation, 1e-6)
    for R in r.ring_rotations:
        assert_rotation(R, 1e-6)
    np.testing.assert_allclose(r.n0, F, atol=1e-9)  # n(0) = sum of the external forces
    assert r.shape().shape == (101, 3) and r.sigma.shape == (101,)
    np.testing.assert_allclose(r.shape()[-1], r.tip_position, atol=1e-12)
    assert r.cc_shape(5).shape == (5, 3)
    assert set(r.solver) >= {"status", "iterations", "integrations", "residual", "message"}
    d = r.to_dict()
    assert {"tip_position", "tip_rotation", "rings", "solver", "cc_tip_position", "sigma"} <= set(d)
    assert "ring_positions" in dir(r) and "FkResult" in repr(r)
    with pytest.raises(AttributeError):
        r.no_such_attribute
    assert r.discrepancy_position > 0 and r.discrepancy_angle > 0
    assert r.discrepancy_shape >= r.discrepancy_position - 1e-15


def test_unit_strings_equal_si_floats(paper):
    a = vcmap.fk(paper, theta=["30deg", "10deg"], delta=["45deg", 0], feed="20mm",
                 tip_force="0,20g,0", tip_moment=[0, 0, "1mN*m"], base_rotation="15deg")
    q = vcmap.parse_quantity
    b = vcmap.fk(paper, theta=[q("30deg", "angle"), q("10deg", "angle")], delta=[q("45deg", "angle"), 0],
                 feed=0.02, tip_force=[0, 0.020 * 9.80665, 0], tip_moment=[0, 0, 1e-3],
                 base_rotation=q("15deg", "angle"))
    np.testing.assert_array_equal(a.tip_position, b.tip_position)
    np.testing.assert_array_equal(a.tip_rotation, b.tip_rotation)
    assert q("30deg", "angle") == pytest.approx(math.pi / 6, rel=1e-15)
    assert q("20g", "force") == pytest.approx(0.02 * 9.80665, rel=1e-15)
    assert q("5mm", "length") == 5e-3


def test_input_errors(paper):
    with pytest.raises(ValueError, match=r'theta "\[0.1\]": 1 value\(s\) given, expected one per segment \(2\)'):
        vcmap.fk(paper, theta=[0.1])
    with pytest.raises(ValueError, match="theta"):
        vcmap.fk(paper, theta=["30 parsec", 0])
    with pytest.raises(ValueError, match="feed"):
        vcmap.fk(paper, feed=-0.01)
    with pytest.raises(ValueError, match="tip_force"):
        vcmap.fk(paper, tip_force=[0, 1])
    with pytest.raises(ValueError, match="rods cannot be combined"):
        vcmap.fk(paper, theta=[0, 0], rods=[[0] * 4, [0] * 4])
    with pytest.raises(ValueError, match="integrator"):
        vcmap.fk(paper, integrator="rk45")
    with pytest.raises(ValueError, match="steps: 0 is out of range: expected an integer from 1 to 100000"):
        vcmap.fk(paper, steps=0)
    with pytest.raises(ValueError):
        vcmap.fk(paper, tip_force=[0, float("nan"), 0])
    with pytest.raises(TypeError):
        vcmap.fk(paper, 0.1)  # keyword-only


def test_input_error_messages_equal_cli(paper, cli):
    """The same bad value gives the CLI's message, naming the keyword instead of the flag."""
    import subprocess
    cases = [("--theta", "theta", "30deg"), ("--feed", "feed", "-2mm"), ("--theta", "theta", "3 parsec,0")]
    for flag, key, value in cases:
        p = subprocess.run([cli, "fk", flag, value], capture_output=True, text=True)
        assert p.returncode == 2
        with pytest.raises(ValueError) as e:
            vcmap.fk(paper, **{key: value})
        assert str(e.value).replace(key, flag, 1) in p.stderr, (p.stderr, str(e.value))


def test_numbers_outside_the_accepted_ranges_are_refused(paper):
    """The ranges of README "Accepted ranges of numbers", as the CLI flags apply them."""
    bad_fk = [
        (dict(tolerance=float("nan")), "tolerance: nan is not a finite number: expected a number from 1e-15 to 0.01"),
        (dict(tolerance=0), "tolerance: 0 is out of range"),
        (dict(tolerance=1.0), "tolerance: 1.0 is out of range"),
        (dict(steps=10_000_000), "steps: 10000000 is out of range: expected an integer from 1 to 100000"),
        (dict(steps=2**80), "steps: .* is out of range"),
        (dict(steps=2.5), "steps: 2.5 is not an integer"),
        (dict(steps=True), "steps: True is not an integer"),
        (dict(steps="16"), "steps: 16 is not an integer"),
    ]
    for kwargs, message in bad_fk:
        with pytest.raises(ValueError, match=message):
            vcmap.fk(paper, **kwargs)
    target = dict(target_position=[0.01, 0, 0.09], position_only=True)
    bad_ik = [
        (dict(position_tolerance=0), "position_tolerance: 0 is out of range: expected a number from 1e-15 to 1 m"),
        (dict(position_tolerance="inf m"), "position_tolerance: \"inf m\" is not a finite number"),
        (dict(rotation_tolerance="4rad"), "rotation_tolerance: 4rad is out of range"),
        (dict(max_feed="-1mm"), "max_feed: -1mm is out of range"),
        (dict(max_iterations=0), "max_iterations: 0 is out of range: expected an integer from 1 to 100000"),
        (dict(max_iterations=10**6), "max_iterations: 1000000 is out of range"),
    ]
    for kwargs, message in bad_ik:
        with pytest.raises(ValueError, match=message):
            vcmap.ik(paper, **target, **kwargs)
    # The bounds themselves and NumPy integers pass.
    assert vcmap.fk(paper, steps=np.int64(16), tolerance=1e-2).converged
    assert vcmap.ik(paper, **target, max_iterations=np.int32(100_000), position_tolerance="1e-15 m").status


def test_not_converged_is_a_status(paper):
    r = vcmap.fk(paper, theta=[1.0, 0.5], tip_force=[0, 50, 0])  # 50 N: far past what the rods take
    assert r.status in ("max_iterations", "diverged")
    assert not r.converged
    assert np.isnan(r.tip_position).all() and math.isnan(r.discrepancy_position)
    assert np.isnan(r.shape(7)).all()


def test_rods_actuation_equals_configuration(paper):
    a = vcmap.fk(paper, theta=["20deg", "10deg"], delta=["30deg", "60deg"])
    # q = Q alpha with rows w_ij = [r_y, -r_x]
    rods = []
    for i in range(2):
        r = paper.segments[i]["rod_positions"]
        Q = np.c_[r[:, 1], -r[:, 0]]
        rods.append(Q @ a.alpha[i])
    b = vcmap.fk(paper, rods=rods)
    np.testing.assert_allclose(b.tip_position, a.tip_position, atol=1e-12)


def test_compliance_matches_central_differences_of_fk(paper):
    kw = dict(theta=["50deg", "20deg"], delta=["0deg", "70deg"], feed="10mm")
    s = vcmap.stiffness(paper, **kw)
    assert s.converged and s.ok
    C = s.compliance
    assert C.shape == (6, 6)
    h = 1e-3  # N
    for j in range(3):
        e = np.zeros(3)
        e[j] = h
        plus = vcmap.fk(paper, tip_force=e, tolerance=1e-12, **kw)
        minus = vcmap.fk(paper, tip_force=-e, tolerance=1e-12, **kw)
        dp = (plus.tip_position - minus.tip_position) / (2 * h)
        np.testing.assert_allclose(C[:3, j], dp, rtol=1e-4, atol=1e-7 * np.abs(C[:3, :3]).max())
    assert s.stiffness is not None
    np.testing.assert_allclose(s.stiffness @ C, np.eye(6), atol=1e-6)
    np.testing.assert_allclose(s.directional_stiffness, 1 / np.diag(C)[:3], rtol=1e-12)
    assert s.stability["stable"]


def test_straight_robot_is_rigid_along_its_axis(paper):
    s = vcmap.stiffness(paper, rings=[1, 2])
    assert s.ok
    assert s.stiffness is None  # C is singular
    assert math.isinf(s.directional_stiffness[2])
    assert np.isfinite(s.directional_stiffness[:2]).all()
    assert sorted(s.ring_compliance) == [1, 2]
    assert s.lumped is None


def test_lumped_rod(single, paper):
    s = vcmap.stiffness(single, theta=["45deg"], lumped=True)
    assert s.lumped is not None and s.lumped.ok
    assert s.lumped.compliance.shape == (6, 6)
    assert (np.asarray(s.lumped.directional_stiffness) > 0).all()
    with pytest.raises(ValueError, match="lumped"):
        vcmap.stiffness(paper, lumped=True)
    with pytest.raises(ValueError, match="rings"):
        vcmap.stiffness(paper, rings=[3])


def test_fk_of_ik_reaches_the_target(paper):
    ref = vcmap.fk(paper, theta=["55deg", "35deg"], delta=["20deg", "150deg"], feed="15mm",
                   base_rotation="10deg", tip_force=[0, "20g", 0])
    k = vcmap.ik(paper, target_position=ref.tip_position, target_rotation=ref.tip_rotation,
                 tip_force=[0, "20g", 0])
    assert k.status == "converged", k.solver["message"]
    assert k.position_error < 1e-8 and k.rotation_error < 1e-7
    assert k.check_position_error < 1e-8 and k.check_rotation_error < 1e-7
    again = vcmap.fk(paper, theta=k.theta, delta=k.delta, feed=k.feed, base_rotation=k.base_rotation,
                     tip_force=[0, "20g", 0], tolerance=1e-12)
    np.testing.assert_allclose(again.tip_position, ref.tip_position, atol=1e-8)
    assert len(k.rod_displacements) == 2 and k.rod_displacements[0].shape == (4,)
    assert k.cc.status == "converged" and k.cc.position_error < 1e-8


def test_ik_position_only_fixed_feed_and_errors(paper):
    k = vcmap.ik(paper, target_position=["10mm", "5mm", "85mm"], position_only=True, feed="10mm")
    assert k.converged and k.feed == pytest.approx(0.01, abs=0)
    assert k.check_position_error < 1e-8
    far = vcmap.ik(paper, target_position=[0, 0, 1.0], max_feed="50mm")
    assert far.status == "unreachable" and not far.converged  # a status, not an exception
    with pytest.raises(ValueError, match="rotation"):
        vcmap.ik(paper, target_position=[0, 0, 0.09], target_rotation=np.ones((3, 3)))
    with pytest.raises(ValueError, match="target_position"):
        vcmap.ik(paper)


def test_disks_against_the_vcm():
    fig8 = vcmap.Robot.fig8()
    r = vcmap.disks(fig8, theta=["30deg"], disks=10, samples=11)
    assert r.converged, (r.vcm.solver["message"], r.disk_model.solver["message"])
    assert r.shape_error.shape == (11,) and r.disk_model.shape.shape == (11, 3)
    assert 0 <= r.tip_percent < 5
    np.testing.assert_allclose(r.disk_model.shape[0], [0, 0, 0], atol=1e-9)
    assert r.disk_model.disk_positions.shape == (10, 3)
    with pytest.raises(ValueError):
        vcmap.disks(fig8, theta=["30deg"], disks=0)
