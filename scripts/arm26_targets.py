#!/usr/bin/python3
"""plants/arm26.json through the command line: explore, fit, then move the forearm tip to
targets across the workspace with `cml run`, and print each target's miss (docs/plants.md).

Usage: /usr/bin/python3 scripts/arm26_targets.py [--cml build/cml] [--explore-seconds 300]
           [--seed 1] [--seconds 5] [--horizon 0] [--out DIR] [--analyse]

The targets are the tips of the arm at shoulder angles 0.3, 0.8, 1.3, 1.8 rad and elbow
angles 0.3, 0.9, 1.5 rad (two links of 0.5 m in the horizontal plane), 12 in all, each run
from the start pose (the arm straight along x), with the controller's defaults unless
--horizon is given (0: the automatic horizon). --analyse also prints what the automatic
horizon sees in the learned model (needs the Python module: PYTHONPATH=build/python): its
linearization at the middle of the training domain (the slowest modes, the settling times of
the whole state and of the tip), the step at which its rollout from there leaves the trusted
domain, and the spectral radius of its linearization where each run ended. Needs
libmujoco-samples. Exit codes: 0 done, 1 a command failed.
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
PLANT = os.path.normpath(os.path.join(HERE, "..", "plants", "arm26.json"))
STATES = ("tip_x,tip_y,shoulder_pos,elbow_pos,shoulder_vel,elbow_vel,"
          "act_SF,act_SE,act_EF,act_EE,act_BF,act_BE")
ACTIONS = "SF,SE,EF,EE,BF,BE"


def run(command):
    """Runs a cml command; exits with its message when it fails."""
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode != 0:
        sys.exit(f"{' '.join(command)}: {done.stderr.strip()}")


def settling(response, rows):
    """The 2 % settling steps of each action's response (k, outputs, actions) on rows."""
    import numpy as np
    r = response[:, rows, :]
    peak = np.linalg.norm(r, axis=1).max(axis=0)
    far = np.linalg.norm(r - r[-1], axis=1) > 0.02 * peak
    return [int(np.nonzero(far[:, j])[0].max()) + 2 if far[:, j].any() else 1
            for j in range(r.shape[2])]


def analyse(model_path, runs, margin=0.1):
    """Prints the linearization at the middle of the domain and the rollout from there."""
    import numpy as np
    import cml
    m = cml.load(model_path)
    names = m.state_names_
    lo, hi = np.array(m.model_.input_min), np.array(m.model_.input_max)
    n = len(names)
    mid = 0.5 * (lo + hi)
    s, a = mid[:n], mid[n:]
    A, B = np.asarray(m.jacobian_state(s, a)), np.asarray(m.jacobian_action(s, a))
    values, vectors = np.linalg.eig(A)
    print("linearization at the middle of the domain (elbow_vel there "
          f"{s[names.index('elbow_vel')]:.2f} rad/s); slowest modes:")
    for i in np.argsort(-np.abs(values))[:4]:
        v = np.abs(vectors[:, i]) / np.abs(vectors[:, i]).max()
        top = ", ".join(f"{names[j]} {v[j]:.2f}" for j in np.argsort(-v)[:4])
        print(f"  lambda {values[i]:.4f} (|lambda| {abs(values[i]):.4f}): {top}")
    response = [B]
    for _ in range(1999):
        response.append(A @ response[-1] + B)
    response = np.array(response)
    print(f"2 % settling steps per muscle: whole state {settling(response, list(range(n)))}, "
          f"tip {settling(response, [0, 1])}")
    x = s.copy()
    for k in range(1, 1001):
        x = np.asarray(m.predict(x[None], a[None]))[0]
        outside = [names[j] for j in range(n)
                   if not lo[j] - margin * (hi[j] - lo[j]) <= x[j] <= hi[j] + margin * (hi[j] - lo[j])]
        if outside:
            print(f"rollout from there, muscles held at {a.round(2).tolist()}: outside the trusted "
                  f"domain at step {k} ({', '.join(outside)})")
            break
    else:
        print("rollout from there: inside the trusted domain for 1000 steps")
    radii = []
    for folder in runs:
        with open(os.path.join(folder, "run.csv"), newline="") as f:
            last = list(csv.DictReader(f))[-1]
        z = np.array([float(last[v]) for v in names + ACTIONS.split(",")])
        radii.append(max(abs(np.linalg.eigvals(np.asarray(m.jacobian_state(z[:n], z[n:]))))))
    print("spectral radius of the linearization where each run ended: "
          + " ".join(f"{r:.3f}" for r in radii))


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cml", default=os.path.join(HERE, "..", "build", "cml"))
    p.add_argument("--explore-seconds", default="300")
    p.add_argument("--seed", default="1")
    p.add_argument("--seconds", default="5")
    p.add_argument("--horizon", default="0", help="prediction horizon in steps (0: automatic)")
    p.add_argument("--out", default=None, help="folder for the log, model and runs")
    p.add_argument("--analyse", action="store_true", help="also print what the horizon sees")
    a = p.parse_args()
    out = a.out or tempfile.mkdtemp(prefix="cml_arm26_")
    os.makedirs(out, exist_ok=True)
    log, model = os.path.join(out, "log.csv"), os.path.join(out, "model.json")
    run([a.cml, "explore", "--no-safety-filter", "--plant", PLANT, "--seconds", a.explore_seconds, "--seed", a.seed,
         "--out", log, "-q"])
    run([a.cml, "fit", "--data", log, "--state", STATES, "--action", ACTIONS,
         "--action-kinds", "torque", "--out", model, "-q"])
    print(f"{'shoulder':>8} {'elbow':>6} {'target x':>9} {'target y':>9} {'miss (m)':>10} "
          f"{'settle (s)':>10}")
    misses, horizons, folders = [], set(), []
    for s in (0.3, 0.8, 1.3, 1.8):
        for e in (0.3, 0.9, 1.5):
            x = 0.5 * math.cos(s) + 0.5 * math.cos(s + e)
            y = 0.5 * math.sin(s) + 0.5 * math.sin(s + e)
            folder = os.path.join(out, f"run_{s}_{e}")
            run([a.cml, "run", "--plant", PLANT, "--model", model, "--objective",
                 f"tip_x={x!r},tip_y={y!r}", "--seconds", a.seconds, "--horizon", a.horizon,
                 "--out", folder, "--force", "-q"])
            folders.append(folder)
            with open(os.path.join(folder, "run.json")) as f:
                result = json.load(f)
            miss = math.hypot(result["final"]["tip_x"] - x, result["final"]["tip_y"] - y)
            misses.append(miss)
            horizons.add(result["controller"]["horizon"])
            settle = result["settle_time_s"]
            print(f"{s:8.1f} {e:6.1f} {x:9.3f} {y:9.3f} {miss:10.2e} "
                  f"{'never' if settle is None else f'{settle:.2f}':>10}")
    misses.sort()
    print(f"median miss {misses[len(misses) // 2]:.2e} m, largest {misses[-1]:.2e} m; "
          f"horizon {', '.join(str(h) for h in sorted(horizons))} steps; files in {out}")
    if a.analyse:
        analyse(model, folders)


if __name__ == "__main__":
    main()
