"""Benchmark of the Python layer (README "Python", benchmark):

1. Per-call overhead of vcmap.fk over the C++ work it does: the wall time of a call
   minus the C++ time it reports (FkResult.seconds: solve, CC, discrepancy).
2. fk_batch points/s against `vcmap run` on the points of the default study (paper
   robot, 8,856 points, rows of 41 theta1 values = chunks of 41), both in this run.

    PYTHONPATH=build/python /usr/bin/python3 python/bench/bench_python.py [build/analyzer/vcmap] [threads]
"""
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

import vcmap

exe = sys.argv[1] if len(sys.argv) > 1 else "build/analyzer/vcmap"
threads = int(sys.argv[2]) if len(sys.argv) > 2 else 2
robot = vcmap.Robot.paper()
kw = dict(theta=[np.radians(50), np.radians(60)], delta=[np.radians(30), np.radians(150)],
          feed=0.04, tip_force=[0, 0.02 * 9.80665, 0])

# 1. overhead per call: wall time of vcmap.fk minus the C++ time it reports (r.seconds:
# workspace, solve, CC, discrepancy), i.e. argument conversion and result building.
M = 300
for _ in range(20):
    vcmap.fk(robot, **kw)
wall, cpp = [], []
for _ in range(M):
    t0 = time.perf_counter()
    r = vcmap.fk(robot, **kw)
    wall.append(time.perf_counter() - t0)
    cpp.append(r.seconds)
wall, cpp = np.array(wall), np.array(cpp)
over = np.median(wall - cpp)
print(f"fk: median {np.median(wall) * 1e6:.1f} us per vcmap.fk call, of which C++ {np.median(cpp) * 1e6:.1f} us: "
      f"overhead {over * 1e6:.1f} us per call (samples=101 default shape outputs)")
r_min = vcmap.fk(robot, samples=2, **kw)
wall2 = []
for _ in range(M):
    t0 = time.perf_counter()
    r = vcmap.fk(robot, samples=2, **kw)
    wall2.append(time.perf_counter() - t0 - r.seconds)
print(f"fk(samples=2): overhead {np.median(wall2) * 1e6:.1f} us per call")

# 2. fk_batch vs vcmap run on the default study's points
g = 9.80665
weights = [0.0, 0.02 * g, 0.04 * g]
deltas = np.radians(np.linspace(0, 345, 24))
theta2s = np.radians([0, 45, 90])
theta1s = np.radians(np.linspace(0, 120, 41))
rows = [(w, d, t2) for w in weights for d in deltas for t2 in theta2s]
N = len(rows) * len(theta1s)
theta = np.array([[t1, t2] for (w, d, t2) in rows for t1 in theta1s])
delta = np.array([[d, d] for (w, d, t2) in rows for t1 in theta1s])
force = np.array([[0, w, 0] for (w, d, t2) in rows for t1 in theta1s])
with tempfile.TemporaryDirectory() as tmp:
    out = os.path.join(tmp, "default.h5")
    t0 = time.perf_counter()
    subprocess.run([exe, "run", "-o", out, "--threads", str(threads), "--quiet"], check=True,
                   stdout=subprocess.DEVNULL)
    t_run = time.perf_counter() - t0
t0 = time.perf_counter()
b = vcmap.fk_batch(robot, theta=theta, delta=delta, feed=0.02, tip_force=force, threads=threads,
                   chunk_size=len(theta1s), samples=21)
t_batch = time.perf_counter() - t0
print(f"default study points ({N}): vcmap run {t_run:.2f} s ({N / t_run:.0f} points/s), "
      f"fk_batch {t_batch:.2f} s ({N / t_batch:.0f} points/s), ratio {t_run / t_batch:.2f}x, "
      f"{int(b['converged'].sum())} converged, {threads} threads")
