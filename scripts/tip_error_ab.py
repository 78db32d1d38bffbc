#!/usr/bin/env python3
"""Tip error of two vcmap binaries' integrators against one converged reference.

    /usr/bin/python3 scripts/tip_error_ab.py OLD/vcmap NEW/vcmap [REF_STEPS [STEPS]]

For seven configurations of the paper robot (bends up to 150 deg, tip loads up to 50 g,
feeds 0-80 mm; the first two are the README's "Convergence study" cases) solves
`vcmap fk` cold with each binary at STEPS RK4 steps per region (comma separated, default
8,16,32; tolerance 1e-13) and prints the distance of each tip from the NEW binary's tip
at REF_STEPS (default 2048) steps per region. A discretisation change is measured by
these errors, not by the distance between old and new tips. Cold solves on purpose: each
is a solve of its own step count's equations.
"""
import json
import math
import subprocess
import sys

CONFIGS = [  # theta, delta, feed, tip force
    ("50deg,60deg", "30deg,150deg", "40mm", "0,20g,0"),
    ("60deg,30deg", "90deg,-45deg", "20mm", "0,0,0"),
    ("120deg,150deg", "30deg,200deg", "80mm", "0,40g,0"),
    ("90deg,90deg", "0deg,0deg", "0mm", "0,0,0"),
    ("45deg,120deg", "10deg,100deg", "40mm", "20g,0,-30g"),
    ("150deg,60deg", "200deg,20deg", "60mm", "0,0,50g"),
    ("30deg,10deg", "0deg,180deg", "10mm", "10g,10g,0"),
]


def tip(exe, config, steps):
    theta, delta, feed, force = config
    cmd = [exe, "fk", "--theta", theta, "--delta", delta, "--feed", feed, "--tip-force", force,
           "--steps", str(steps), "--tolerance", "1e-13", "--json"]
    out = subprocess.run(cmd, capture_output=True, text=True)
    if out.returncode != 0:
        sys.exit(f"tip_error_ab: {' '.join(cmd)} failed ({out.returncode}): {out.stderr.strip()}")
    return json.loads(out.stdout)["vc"]["tip_position"]


def main():
    if len(sys.argv) not in (3, 4, 5):
        sys.exit(__doc__)
    old, new = sys.argv[1], sys.argv[2]
    try:
        ref_steps = int(sys.argv[3]) if len(sys.argv) >= 4 else 2048
        steps = [int(x) for x in sys.argv[4].split(",")] if len(sys.argv) == 5 else [8, 16, 32]
    except ValueError:
        sys.exit(f"tip_error_ab: REF_STEPS and STEPS must be integers, got {sys.argv[3:]}")
    print("theta delta feed tip_force | " + " ".join(f"old@{s} new@{s}" for s in steps) + "  [m]")
    for c in CONFIGS:
        ref = tip(new, c, ref_steps)
        errs = [math.dist(tip(exe, c, s), ref) for s in steps for exe in (old, new)]
        print(" ".join(c), "|", " ".join(f"{e:.2e}" for e in errs))


if __name__ == "__main__":
    main()
