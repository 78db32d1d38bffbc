"""fk_batch / ik_batch: equal to single cold solves, deterministic, GIL released."""
import threading
import time

import numpy as np
import pytest

import vcmap


def grid(N=24, seed=1):
    rng = np.random.default_rng(seed)
    theta = np.c_[np.linspace(0, 1.8, N), rng.uniform(0, 1.0, N)]
    delta = np.c_[rng.uniform(-np.pi, np.pi, N), rng.uniform(-np.pi, np.pi, N)]
    feed = rng.uniform(0, 0.03, N)
    force = np.c_[np.zeros(N), rng.uniform(0, 0.4, N), np.zeros(N)]
    return theta, delta, feed, force


def test_fk_batch_equals_single_cold_solves(paper):
    theta, delta, feed, force = grid(16)
    b = vcmap.fk_batch(paper, theta=theta, delta=delta, feed=feed, tip_force=force, chunk_size=8, samples=11)
    assert b["tip_position"].shape == (16, 3) and b["tip_rotation"].shape == (16, 3, 3)
    assert b["mu"].shape == (16, 2, 2) and b["shape"].shape == (16, 11, 3)
    assert b["status"].dtype.kind == "U" and b["converged"].all()
    assert b["warm"][1:8].any()  # warm starts within a chunk
    assert not b["warm"][0] and not b["warm"][8]  # chunk starts are cold
    for i in range(16):
        r = vcmap.fk(paper, theta=theta[i], delta=delta[i], feed=feed[i], tip_force=force[i], samples=11)
        assert r.status == b["status"][i]
        np.testing.assert_allclose(b["tip_position"][i], r.tip_position, atol=1e-9)
        np.testing.assert_allclose(b["tip_rotation"][i], r.tip_rotation, atol=1e-8)
        np.testing.assert_allclose(b["n0"][i], r.n0, atol=1e-7)
        np.testing.assert_allclose(b["cc_tip_position"][i], r.cc_tip_position, atol=0)
        assert b["discrepancy_position"][i] == pytest.approx(r.discrepancy_position, abs=1e-9)
        assert b["discrepancy_shape"][i] == pytest.approx(r.discrepancy_shape, abs=1e-9)
        np.testing.assert_allclose(b["shape"][i], r.shape(), atol=1e-9)


def test_fk_batch_bit_identical_for_any_thread_count(paper):
    theta, delta, feed, force = grid(40, seed=2)
    kw = dict(theta=theta, delta=delta, feed=feed, tip_force=force, chunk_size=5)
    one = vcmap.fk_batch(paper, threads=1, **kw)
    two = vcmap.fk_batch(paper, threads=2, **kw)
    auto = vcmap.fk_batch(paper, **kw)
    for key in one:
        if key == "seconds":
            continue
        np.testing.assert_array_equal(one[key], two[key], err_msg=key)
        np.testing.assert_array_equal(one[key], auto[key], err_msg=key)


def test_fk_batch_broadcasting_units_and_errors(paper):
    # constant inputs broadcast; strings with units are parsed item by item
    b = vcmap.fk_batch(paper, theta=[["30deg", "10deg"], ["40deg", "0deg"]], tip_force=[0, "20g", 0], feed="5mm")
    c = vcmap.fk_batch(paper, theta=np.radians([[30, 10], [40, 0]]), tip_force=[0, 0.02 * 9.80665, 0], feed=0.005)
    np.testing.assert_allclose(b["tip_position"], c["tip_position"], atol=1e-15)
    assert b["tip_position"].shape == (2, 3)
    np.testing.assert_array_equal(b["feed"], [0.005, 0.005])
    one = vcmap.fk_batch(paper)  # no per-point input: one point, the straight robot
    np.testing.assert_allclose(one["tip_position"], [[0, 0, 0.078]], atol=1e-12)
    with pytest.raises(ValueError, match="same number of points"):
        vcmap.fk_batch(paper, theta=np.zeros((3, 2)), feed=np.zeros(4))
    with pytest.raises(ValueError, match=r"theta: shape \(3, 3\)"):
        vcmap.fk_batch(paper, theta=np.zeros((3, 3)))
    with pytest.raises(ValueError, match="point 2"):
        vcmap.fk_batch(paper, theta=[[0, 0], [0, 0], [np.nan, 0]])
    with pytest.raises(ValueError, match="feed"):
        vcmap.fk_batch(paper, feed=[0.0, -1.0])
    with pytest.raises(ValueError, match="threads"):
        vcmap.fk_batch(paper, threads=0)


def test_fk_batch_dataset(paper):
    theta, delta, feed, force = grid(6)
    b = vcmap.fk_batch(paper, theta=theta, delta=delta, samples=5)
    ds = vcmap.batch_to_dataset(b, coords={"theta1": theta[:, 0]})
    assert ds.sizes["point"] == 6 and ds.sizes["xyz"] == 3
    assert ds["tip_position"].dims == ("point", "xyz")
    assert ds["shape"].dims == ("point", "sample", "xyz")
    np.testing.assert_array_equal(ds["tip_position"].values, b["tip_position"])


def test_gil_released_during_batch(paper):
    theta, delta, feed, force = grid(2000, seed=3)
    count = [0]
    stop = threading.Event()

    def spin():
        while not stop.is_set():
            count[0] += 1

    t = threading.Thread(target=spin)
    t.start()
    try:
        time.sleep(0.05)
        before = count[0]
        t0 = time.perf_counter()
        b = vcmap.fk_batch(paper, theta=theta, delta=delta, feed=feed, tip_force=force, threads=1)
        elapsed = time.perf_counter() - t0
        during = count[0] - before
    finally:
        stop.set()
        t.join()
    assert b["converged"].all()
    assert during > 1000, (during, elapsed)  # the Python thread ran while C++ solved


def test_keyboard_interrupt_stops_a_batch(paper):
    import _thread
    theta, delta, feed, force = grid(20000, seed=4)
    timer = threading.Timer(0.3, _thread.interrupt_main)
    timer.start()
    t0 = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        vcmap.fk_batch(paper, theta=theta, delta=delta, feed=feed, tip_force=force, threads=2)
    assert time.perf_counter() - t0 < 10
    timer.cancel()


def test_ik_batch_equals_single_and_round_trips(paper):
    theta, delta, feed, force = grid(8, seed=5)
    f = vcmap.fk_batch(paper, theta=theta * 0.6, delta=delta, feed=feed, tip_force=force)
    assert f["converged"].all()
    kw = dict(target_position=f["tip_position"], target_rotation=f["tip_rotation"], tip_force=force)
    one = vcmap.ik_batch(paper, threads=1, chunk_size=4, **kw)
    two = vcmap.ik_batch(paper, threads=2, chunk_size=4, **kw)
    for key in one:
        if key != "seconds":
            np.testing.assert_array_equal(one[key], two[key], err_msg=key)
    assert one["converged"].all(), one["status"]
    assert one["theta"].shape == (8, 2) and one["rod_displacements"].shape == (8, 8)
    back = vcmap.fk_batch(paper, theta=one["theta"], delta=one["delta"], feed=one["feed"],
                          base_rotation=one["base_rotation"], tip_force=force, tolerance=1e-12)
    np.testing.assert_allclose(back["tip_position"], f["tip_position"], atol=1e-8)
    for i in (0, 5):
        k = vcmap.ik(paper, target_position=f["tip_position"][i], target_rotation=f["tip_rotation"][i],
                     tip_force=force[i])
        np.testing.assert_allclose(one["theta"][i], k.theta, atol=1e-6)
        assert one["feed"][i] == pytest.approx(k.feed, abs=1e-8)


def split_rods(paper, q):
    """(total rods,) -> one list per segment, the form of vcmap.fk(rods=...)."""
    out, k = [], 0
    for m in paper.rods:
        out.append(list(q[k:k + m]))
        k += m
    return out


def test_fk_batch_rods_equal_single_solves(paper):
    theta, delta, feed, force = grid(8, seed=7)
    ik = vcmap.ik_batch(paper, target_position=vcmap.fk_batch(paper, theta=theta * 0.5, delta=delta)["tip_position"],
                        position_only=True, feed=0.0, base_rotation=0.0)
    q = ik["rod_displacements"]
    assert np.isfinite(q).all() and q.shape == (8, paper.total_rods)
    b = vcmap.fk_batch(paper, rods=q, tip_force=force, chunk_size=4)
    assert b["converged"].all()
    for i in range(8):
        r = vcmap.fk(paper, rods=split_rods(paper, q[i]), tip_force=force[i])
        np.testing.assert_allclose(b["tip_position"][i], r.tip_position, atol=1e-9)
        np.testing.assert_allclose(b["tip_rotation"][i], r.tip_rotation, atol=1e-8)
        np.testing.assert_allclose(b["cc_tip_position"][i], r.cc_tip_position, atol=1e-12)
        assert b["discrepancy_position"][i] == pytest.approx(r.discrepancy_position, abs=1e-9)
    # one rod vector for every point (broadcast), units parsed item by item
    c = vcmap.fk_batch(paper, rods=q[3], tip_force=force)
    d = vcmap.fk_batch(paper, rods=np.tile(q[3], (8, 1)), tip_force=force)
    np.testing.assert_array_equal(c["tip_position"], d["tip_position"])
    mm = vcmap.fk_batch(paper, rods=[[f"{v * 1e3:.12f}mm" for v in q[3]]])
    np.testing.assert_allclose(mm["tip_position"], vcmap.fk_batch(paper, rods=q[3:4])["tip_position"], atol=1e-12)
    with pytest.raises(ValueError, match="rods cannot be combined"):
        vcmap.fk_batch(paper, rods=q, theta=theta)
    with pytest.raises(ValueError, match=r"rods: shape \(8, 7\)"):
        vcmap.fk_batch(paper, rods=q[:, :7])


def test_fk_batch_ring_loads_equal_single_solves(paper):
    theta, delta, feed, _ = grid(8, seed=8)
    rng = np.random.default_rng(8)
    rf = rng.uniform(-0.2, 0.2, (8, 2, 3))
    rm = rng.uniform(-2e-3, 2e-3, (8, 2, 3))
    b = vcmap.fk_batch(paper, theta=theta, delta=delta, feed=feed, ring_force=rf, ring_moment=rm, chunk_size=4)
    assert b["converged"].all()
    for i in range(8):
        r = vcmap.fk(paper, theta=theta[i], delta=delta[i], feed=feed[i], ring_force=rf[i], ring_moment=rm[i])
        np.testing.assert_allclose(b["tip_position"][i], r.tip_position, atol=1e-9)
        np.testing.assert_allclose(b["tip_rotation"][i], r.tip_rotation, atol=1e-8)
        np.testing.assert_allclose(b["n0"][i], r.n0, atol=1e-7)
    # loads change the answer; one (n, 3) load broadcasts to every point
    free = vcmap.fk_batch(paper, theta=theta, delta=delta, feed=feed)
    assert np.abs(free["tip_position"] - b["tip_position"]).max() > 1e-4
    c = vcmap.fk_batch(paper, theta=theta, delta=delta, ring_force=rf[0])
    d = vcmap.fk_batch(paper, theta=theta, delta=delta, ring_force=np.repeat(rf[:1], 8, axis=0))
    np.testing.assert_array_equal(c["tip_position"], d["tip_position"])
    with pytest.raises(ValueError, match=r"ring_force: shape \(8, 3\)"):
        vcmap.fk_batch(paper, theta=theta, ring_force=rf[:, 0])


@pytest.mark.parametrize("warm_start", [False, True])
def test_ik_batch_cc_answer_and_fk_check_equal_single(paper, warm_start):
    theta, delta, feed, force = grid(6, seed=9)
    f = vcmap.fk_batch(paper, theta=theta * 0.6, delta=delta, feed=feed, tip_force=force)
    rf = np.zeros((6, 2, 3))
    rf[:, 0, 1] = 0.05
    kw = dict(target_position=f["tip_position"], target_rotation=f["tip_rotation"], tip_force=force)
    b = vcmap.ik_batch(paper, warm_start=warm_start, chunk_size=3, ring_force=rf, **kw)
    assert b["converged"].all(), b["status"]
    assert b["cc_theta"].shape == (6, 2) and b["cc_rod_displacements"].shape == (6, paper.total_rods)
    assert b["check_tip_position"].shape == (6, 3) and b["check_tip_rotation"].shape == (6, 3, 3)
    tol = 1e-12 if not warm_start else 1e-7
    for i in range(6):
        k = vcmap.ik(paper, target_position=f["tip_position"][i], target_rotation=f["tip_rotation"][i],
                     tip_force=force[i], ring_force=rf[i])
        assert b["status"][i] == k.status and b["check_status"][i] == k.check_status
        np.testing.assert_allclose(b["check_tip_position"][i], k.check_tip_position, atol=tol)
        np.testing.assert_allclose(b["check_tip_rotation"][i], k.check_tip_rotation, atol=tol * 10)
        assert b["check_position_error"][i] == pytest.approx(k.check_position_error, abs=tol)
        assert b["check_rotation_error"][i] == pytest.approx(k.check_rotation_error, abs=tol * 10)
        assert b["check_position_error"][i] < 1e-7
        # the CC answer does not depend on the warm start: equal to the single solve
        assert b["cc_status"][i] == k.cc.status and b["cc_converged"][i] == k.cc.converged
        np.testing.assert_allclose(b["cc_theta"][i], k.cc.theta, atol=1e-12)
        np.testing.assert_allclose(b["cc_delta"][i], k.cc.delta, atol=1e-12)
        np.testing.assert_allclose(b["cc_rod_displacements"][i], np.concatenate(k.cc.rod_displacements), atol=1e-15)
        assert b["cc_feed"][i] == pytest.approx(k.cc.feed, abs=1e-15)
        assert b["cc_base_rotation"][i] == pytest.approx(k.cc.base_rotation, abs=1e-15)
        np.testing.assert_allclose(b["cc_reached_position"][i], k.cc.reached_position, atol=1e-15)
        assert b["cc_position_error"][i] == pytest.approx(k.cc.position_error, abs=1e-15)
        if not warm_start:
            np.testing.assert_array_equal(b["theta"][i], k.theta)
    # the ring load is part of the problem: without it the answer differs
    free = vcmap.ik_batch(paper, warm_start=warm_start, chunk_size=3, **kw)
    assert np.abs(free["theta"] - b["theta"]).max() > 1e-6
