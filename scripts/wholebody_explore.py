#!/usr/bin/python3
"""plants/ubot5_wholebody.json explored with every effector at once: runs `cml explore` for
several seeds, counts the falls, prints each state's and action's range over all the logs
(min, 1st, 50th, 99th percentile, max) and checks that the logs cover what the tasks need
(docs/plants.md, section plants/ubot5_wholebody.json).

Usage: /usr/bin/python3 scripts/wholebody_explore.py [--cml build/cml] [--seeds 10]
           [--seconds 240] [--out DIR] [--reuse]

Coverage of the hands: the hand positions in the chassis frame are computed from the logged
joint angles by the arm's forward kinematics (checked against the logged hand states), then
the reachable set, the forward kinematics of joint angles drawn uniformly in the exploration
boxes, and the logged hand positions are binned into 5 cm cubes; the share of reachable cubes
the logs visit is printed per hand. Exit codes: 0 done, 1 a command failed or a check failed.
"""
import argparse
import csv
import os
import subprocess
import sys
import tempfile

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
PLANT = os.path.normpath(os.path.join(HERE, "..", "plants", "ubot5_wholebody.json"))

# Geometry of models/ubot5_wholebody.xml in the chassis frame (m).
TRUNK_Z = 0.1  # trunk joint above the axle
SHOULDER = {"left": np.array([0.0, 0.2, 0.35]), "right": np.array([0.0, -0.2, 0.35])}
UPPER_ARM, FOREARM = 0.2, 0.22
# The exploration boxes of the plant file (rad).
BOX = {"shoulder_pitch": (-1.0, 2.2), "shoulder_roll": (-0.1, 1.4), "elbow": (0.0, 2.2),
       "trunk_yaw": (-1.2, 1.2)}
CUBE = 0.05


def rot(axis, angle):
    """Rotation matrices about a unit axis for an array of angles: (n, 3, 3)."""
    x, y, z = axis
    c, s = np.cos(angle), np.sin(angle)
    k = np.array([[0, -z, y], [z, 0, -x], [-y, x, 0]], dtype=float)
    n = len(angle)
    eye = np.broadcast_to(np.eye(3), (n, 3, 3))
    return eye + s[:, None, None] * k + (1 - c)[:, None, None] * (k @ k)


def hand_fk(side, yaw, pitch, roll, elbow):
    """The hand site in the chassis frame for arrays of joint angles: (n, 3)."""
    roll_axis = (1, 0, 0) if side == "left" else (-1, 0, 0)
    down = np.array([0.0, 0.0, -1.0])
    fore = np.einsum("nij,j->ni", rot((0, -1, 0), elbow), FOREARM * down)
    arm = UPPER_ARM * down + fore
    arm = np.einsum("nij,nj->ni", rot(roll_axis, roll), arm)
    arm = np.einsum("nij,nj->ni", rot((0, -1, 0), pitch), arm)
    in_trunk = SHOULDER[side] + arm
    return np.einsum("nij,nj->ni", rot((0, 0, 1), yaw), in_trunk) + np.array([0, 0, TRUNK_Z])


def cubes(points):
    return set(map(tuple, np.floor(points / CUBE).astype(int)))


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cml", default=os.path.join(HERE, "..", "build", "cml"))
    p.add_argument("--seeds", type=int, default=10)
    p.add_argument("--seconds", default="240")
    p.add_argument("--out", default=None, help="folder for the logs (log_S.csv)")
    p.add_argument("--reuse", action="store_true", help="read logs already in --out")
    a = p.parse_args()
    out = a.out or tempfile.mkdtemp(prefix="cml_wholebody_")
    os.makedirs(out, exist_ok=True)

    # Explore each seed; the episode column counts the falls.
    columns, data, falls = None, [], 0
    for seed in range(1, a.seeds + 1):
        log = os.path.join(out, f"log_{seed}.csv")
        if not (a.reuse and os.path.exists(log)):
            done = subprocess.run([a.cml, "explore", "--no-safety-filter", "--plant", PLANT, "--seconds", a.seconds,
                                   "--seed", str(seed), "--out", log, "-q"],
                                  capture_output=True, text=True)
            if done.returncode != 0:
                sys.exit(f"cml explore --seed {seed}: {done.stderr.strip()}")
        with open(log, newline="") as f:
            reader = csv.reader(f)
            header = next(reader)
            rows = np.array([[float(v) for v in r] for r in reader])
        columns = columns or header
        seed_falls = int(rows[-1, header.index("episode")])
        falls += seed_falls
        print(f"seed {seed:2d}: {len(rows)} rows, {seed_falls} fall(s)")
        data.append(rows)
    x = np.vstack(data)
    col = {name: x[:, i] for i, name in enumerate(columns)}
    print(f"all: {len(x)} rows, {falls} fall(s)\n")

    # Per-column ranges over every log.
    print(f"{'column':28} {'min':>8} {'p1':>8} {'p50':>8} {'p99':>8} {'max':>8}")
    for name in columns[2:]:
        q = np.percentile(col[name], [0, 1, 50, 99, 100])
        print(f"{name:28} " + " ".join(f"{v:8.3f}" for v in q))

    # The forward kinematics agrees with the logged hands.
    ok = True
    rng = np.random.default_rng(1)
    print()
    for side in ("left", "right"):
        joints = [col["trunk_yaw_pos"]] + [col[f"{j}_{side}_pos"] for j in
                                           ("shoulder_pitch", "shoulder_roll", "elbow")]
        logged = np.stack([col[f"hand_{side}_{k}"] for k in "xyz"], axis=1)
        miss = np.abs(hand_fk(side, *joints) - logged).max()
        ok &= miss < 1e-6
        # Reachable cubes: joints drawn uniformly in the exploration boxes.
        n = 200000
        draw = [rng.uniform(*BOX[k], n) for k in ("trunk_yaw", "shoulder_pitch",
                                                   "shoulder_roll", "elbow")]
        reachable, visited = cubes(hand_fk(side, *draw)), cubes(logged)
        share = len(reachable & visited) / len(reachable)
        print(f"hand {side}: forward kinematics vs log {miss:.1e} m; {len(visited)} cubes of "
              f"{CUBE} m visited, {share:.1%} of the {len(reachable)} reachable in the boxes")
        ahead = np.mean(logged[:, 0] > 0.25)
        up = np.mean(logged[:, 2] > 0.6)
        side_out = np.mean(np.abs(logged[:, 1]) > 0.4)
        print(f"  rows with the hand ahead (x > 0.25 m) {ahead:.1%}, up (z > 0.6 m) {up:.1%}, "
              f"out to the side (|y| > 0.4 m) {side_out:.1%}")

    # The base drove both ways and turned both ways.
    v, w = col["forward_speed"], col["yaw_rate"]
    print(f"\nbase: forward_speed > 0.3 m/s {np.mean(v > 0.3):.1%}, < -0.3 m/s "
          f"{np.mean(v < -0.3):.1%}; yaw_rate > 0.5 rad/s {np.mean(w > 0.5):.1%}, < -0.5 rad/s "
          f"{np.mean(w < -0.5):.1%}")
    print(f"largest |pitch| {np.abs(col['pitch']).max():.3f} rad; rows with |pitch| > 0.2 rad "
          f"(safety active) {np.mean(np.abs(col['pitch']) > 0.2):.2%}")
    print(f"logs in {out}")
    return 0 if ok and falls == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
