#!/usr/bin/python3
"""First measurements of the exploration strategies (docs/exploration.md, "Measurements").

For each plant, strategy (with the safety filter, and random without it) and seed: explore
with `cml explore`, fit a model with `cml fit` on the first N rows of the log for each N of
the checkpoints, predict a held-out log with `cml predict`, and print the held-out one-step
error (per output RMSE over the held-out target's standard deviation, averaged over the
outputs, and their median: an output the run never excited, such as an arm developmental has
not introduced yet, can miss by orders of magnitude and dominate the mean), the falls, the
filter's interventions and the time taken, as a markdown table ("mean / median" per cell).

The held-out log of a plant favours no strategy: the concatenation of a random walk without the
filter (seed 101) and an active and a developmental run with the filter (seeds 102, 103), each
HELD_OUT_SECONDS long, as separate episodes.

Usage: scripts/exploration_curves.py BUILD_DIR OUT_DIR [--seeds 1,2,3] [--seconds 120]
"""
import argparse
import csv
import os
import subprocess
import sys
import time

import numpy as np

PAPER_STATES = ("pitch,pitch_rate,wheel_left_pos,wheel_right_pos,wheel_left_vel,wheel_right_vel,"
                "shoulder_left_pos,shoulder_right_pos,shoulder_left_vel,shoulder_right_vel")
PAPER_ACTIONS = "shoulder_left_vel_ref,shoulder_right_vel_ref"
WHOLEBODY_STATES = ("pitch,pitch_rate,wheel_left_vel,wheel_right_vel,forward_speed,yaw_rate,"
                    "trunk_yaw_pos,trunk_yaw_vel,shoulder_pitch_left_pos,shoulder_roll_left_pos,"
                    "elbow_left_pos,shoulder_pitch_right_pos,shoulder_roll_right_pos,"
                    "elbow_right_pos,shoulder_pitch_left_vel,shoulder_roll_left_vel,"
                    "elbow_left_vel,shoulder_pitch_right_vel,shoulder_roll_right_vel,"
                    "elbow_right_vel")
WHOLEBODY_ACTIONS = ("shoulder_pitch_left_vel_ref,shoulder_roll_left_vel_ref,elbow_left_vel_ref,"
                     "shoulder_pitch_right_vel_ref,shoulder_roll_right_vel_ref,elbow_right_vel_ref,"
                     "trunk_yaw_vel_ref,forward_speed_ref,yaw_rate_ref")

# plant: (plant flag, fit states, fit actions, fit degree)
PLANTS = {
    "ubot5": ([], PAPER_STATES, PAPER_ACTIONS, 2),
    "ubot5_wholebody": (["--plant", "plants/ubot5_wholebody.json"], WHOLEBODY_STATES,
                        WHOLEBODY_ACTIONS, 1),
}
# (label, strategy, filter)
RUNS = [("random, no filter", "random", False), ("random", "random", True),
        ("active", "active", True), ("developmental", "developmental", True)]
HELD_OUT_SECONDS = 40
CHECKPOINTS = (250, 500, 1000, 2000, 3000)


def run(args):
    result = subprocess.run(args, capture_output=True, text=True)
    if result.returncode != 0:
        sys.exit("failed: " + " ".join(args) + "\n" + result.stderr)
    return result.stdout


def explore(cml, plant_flags, strategy, use_filter, seed, seconds, out):
    args = [cml, "explore", *plant_flags, "--strategy", strategy, "--seed", str(seed),
            "--seconds", str(seconds), "--out", out]
    if not use_filter:
        args.append("--no-safety-filter")
    start = time.time()
    text = run(args)
    elapsed = time.time() - start
    falls = int(text.split(" episode")[1].split(", ")[1].split(" fall")[0])
    changed = 0
    for line in text.splitlines():
        if line.startswith("strategy "):
            changed = int(line.split("filter on: ")[1].split(" actions")[0]) if "filter on" in line else 0
    return falls, changed, elapsed


def read_csv(path):
    with open(path) as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1:]


def write_rows(path, header, rows):
    with open(path, "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(header)
        w.writerows(rows)


def held_out_error(held_out, prediction, states):
    header, rows = read_csv(held_out)
    pheader, prows = read_csv(prediction)
    episode = header.index("episode")
    errors = []
    for name in states.split(","):
        c = header.index(name)
        p = pheader.index(name + "_pred")
        pred, true = [], []
        for r in range(len(rows) - 1):
            if rows[r][episode] != rows[r + 1][episode]:
                continue
            pred.append(float(prows[r][p]))
            true.append(float(rows[r + 1][c]))
        pred, true = np.array(pred), np.array(true)
        sd = true.std()
        if sd > 0:
            errors.append(np.sqrt(np.mean((pred - true) ** 2)) / sd)
    return float(np.mean(errors)), float(np.median(errors))


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("build")
    parser.add_argument("out")
    parser.add_argument("--seeds", default="1,2,3")
    parser.add_argument("--seconds", type=float, default=120)
    parser.add_argument("--plants", default="ubot5,ubot5_wholebody")
    o = parser.parse_args()
    cml = os.path.join(o.build, "cml")
    os.makedirs(o.out, exist_ok=True)
    seeds = [int(s) for s in o.seeds.split(",")]
    checkpoints = [n for n in CHECKPOINTS if n <= o.seconds * 25]
    for plant in o.plants.split(","):
        flags, states, actions, degree = PLANTS[plant]
        # The held-out log: three runs as three episodes.
        parts = [("random", False, 101), ("active", True, 102), ("developmental", True, 103)]
        held_rows, held_header = [], None
        for i, (strategy, use_filter, seed) in enumerate(parts):
            path = os.path.join(o.out, f"{plant}_held_{i}.csv")
            explore(cml, flags, strategy, use_filter, seed, HELD_OUT_SECONDS, path)
            header, rows = read_csv(path)
            e = header.index("episode")
            for r in rows:
                r[e] = str(int(r[e]) + 1000 * i)
            held_header = header
            held_rows += rows
        held = os.path.join(o.out, f"{plant}_held_out.csv")
        write_rows(held, held_header, held_rows)
        print(f"\n### {plant} (held out: {len(held_rows)} rows; model degree {degree})\n")
        print("| strategy | seed | falls | filter changes | explore s | " +
              " | ".join(f"error @{n}" for n in checkpoints) + " |")
        print("|---" * (5 + len(checkpoints)) + "|")
        for label, strategy, use_filter in RUNS:
            for seed in seeds:
                log = os.path.join(o.out, f"{plant}_{strategy}_{int(use_filter)}_{seed}.csv")
                falls, changed, elapsed = explore(cml, flags, strategy, use_filter, seed, o.seconds,
                                                  log)
                header, rows = read_csv(log)
                errors = []
                for n in checkpoints:
                    part = os.path.join(o.out, "part.csv")
                    write_rows(part, header, rows[:n])
                    model = os.path.join(o.out, "model.json")
                    run([cml, "fit", "--data", part, "--state", states, "--action", actions,
                         "--degree", str(degree), "-q", "--out", model])
                    pred = os.path.join(o.out, "pred.csv")
                    run([cml, "predict", "--model", model, "--data", held, "--out", pred, "-q"])
                    errors.append(held_out_error(held, pred, states))
                print(f"| {label} | {seed} | {falls} | {changed} | {elapsed:.1f} | " +
                      " | ".join(f"{m:.3g} / {d:.3f}" for m, d in errors) + " |", flush=True)


if __name__ == "__main__":
    main()
