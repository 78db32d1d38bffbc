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
