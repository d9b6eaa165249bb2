#!/usr/bin/python3
"""plants/humanoid.json through the command line: explore the arms while it stands, fit a
model of the right arm, then move the right hand to points with `cml run` while the LQR keeps
the body standing; prints each target's miss and the body's largest tilt (docs/plants.md).

Usage: /usr/bin/python3 scripts/humanoid_reach.py [--cml build/cml] [--explore-seconds 120]
           [--seed 1] [--seconds 5] [--horizon 3] [--targets 10] [--out DIR]

The targets are where the right hand was in the exploration log at t = 10, 20, ... s (points
the arm reached there), each run from the start pose. Needs libmujoco-samples. Exit codes:
0 done, 1 a command failed.
"""
import argparse
import csv
import json
import math
import os
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
PLANT = os.path.normpath(os.path.join(HERE, "..", "plants", "humanoid.json"))
HAND = ["right_hand_x", "right_hand_y", "right_hand_z"]
JOINTS = ["right_shoulder1", "right_shoulder2", "right_elbow"]
STATES = ",".join(HAND + JOINTS + [j + "_vel" for j in JOINTS])
ACTIONS = ",".join(j + "_ref" for j in JOINTS)


def run(command):
    """Runs a cml command; exits with its message when it fails."""
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode != 0:
        sys.exit(f"{' '.join(command)}: {done.stderr.strip()}")


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cml", default=os.path.join(HERE, "..", "build", "cml"))
    p.add_argument("--explore-seconds", default="120")
    p.add_argument("--seed", default="1")
    p.add_argument("--seconds", default="5")
    p.add_argument("--horizon", default="3")
    p.add_argument("--targets", type=int, default=10)
    p.add_argument("--out", default=None, help="folder for the log, model and runs")
    a = p.parse_args()
    out = a.out or tempfile.mkdtemp(prefix="cml_humanoid_")
    os.makedirs(out, exist_ok=True)
    log, model = os.path.join(out, "log.csv"), os.path.join(out, "model.json")
    run([a.cml, "explore", "--no-safety-filter", "--plant", PLANT, "--seconds", a.explore_seconds, "--seed", a.seed,
         "--out", log, "-q"])
    run([a.cml, "fit", "--data", log, "--state", STATES, "--action", ACTIONS,
         "--action-kinds", "torque", "--out", model, "-q"])
    with open(log, newline="") as f:
        rows = list(csv.DictReader(f))
    tilt = max(max(abs(float(r["torso_roll"])), abs(float(r["torso_pitch"]))) for r in rows)
    episodes = int(float(rows[-1]["episode"])) + 1
    print(f"exploration: {len(rows)} rows, {episodes} episode(s), largest torso tilt {tilt:.4f} rad")
    print(f"{'t (s)':>6} {'target x':>9} {'target y':>9} {'target z':>9} {'miss (m)':>10} "
          f"{'settle (s)':>10} {'tilt (rad)':>10} {'status':>8}")
    misses = []
    rate = len(rows) / float(a.explore_seconds)
    for k in range(1, a.targets + 1):
        row = rows[min(len(rows) - 1, int(10 * k * rate))]
        target = [float(row[h]) for h in HAND]
        folder = os.path.join(out, f"run_{k}")
        objective = ",".join(f"{h}={v!r}" for h, v in zip(HAND, target))
        run([a.cml, "run", "--plant", PLANT, "--model", model, "--objective", objective,
             "--seconds", a.seconds, "--horizon", a.horizon, "--out", folder, "--force", "-q"])
        with open(os.path.join(folder, "run.json")) as f:
            result = json.load(f)
        with open(os.path.join(folder, "run.csv"), newline="") as f:
            series = list(csv.DictReader(f))
        run_tilt = max(max(abs(float(r["torso_roll"])), abs(float(r["torso_pitch"])))
                       for r in series)
        miss = math.dist([result["final"][h] for h in HAND], target)
        misses.append(miss)
        settle = result["settle_time_s"]
        print(f"{float(row['t']):6.0f} {target[0]:9.3f} {target[1]:9.3f} {target[2]:9.3f} "
              f"{miss:10.2e} {'never' if settle is None else f'{settle:.2f}':>10} "
              f"{run_tilt:10.4f} {result['status']:>8}")
    misses.sort()
    print(f"median miss {misses[len(misses) // 2]:.2e} m, largest {misses[-1]:.2e} m; "
          f"files in {out}")


if __name__ == "__main__":
    main()
