"""Control your own system: a torque-driven two-link arm on springs, not the uBot.

Simulates the arm in numpy, explores it with random torques into a CSV log, fits a model
with `cml fit --action-kinds torque`, and drives the first joint to q1 = 0.5 rad from Python
with the controller's default options (docs/control.md, "Control your own system").

    PYTHONPATH=build/python /usr/bin/python3 examples/control_your_own_system.py --cml build/cml
"""

import argparse
import os
import subprocess
import tempfile

import numpy as np

import cml

DT = 0.02  # s, 50 Hz
STATE = ["q1", "q2", "w1", "w2"]
ACTION = ["tau1", "tau2"]


def arm_step(s, tau):
    """One step of two joints on springs with dampers and a mild coupling (semi-implicit
    Euler): s = [q1, q2, w1, w2] (rad, rad/s), tau = [tau1, tau2] (N m)."""
    q1, q2, w1, w2 = s
    acc1 = -4.0 * q1 + 0.5 * q2 - 2.0 * w1 + 0.3 * q1 * q2 + tau[0]
    acc2 = (0.5 * q1 - 3.5 * q2 - 1.5 * w2 + tau[1]) / 0.6
    w1, w2 = w1 + DT * acc1, w2 + DT * acc2
    return np.array([q1 + DT * w1, q2 + DT * w2, w1, w2])


def explore(path, seconds=60.0, seed=1):
    """Random torques in +-3 N m, each held for 0.1 to 0.5 s, logged as CSV."""
    rng = np.random.default_rng(seed)
    s, tau, hold = np.zeros(4), np.zeros(2), 0
    with open(path, "w") as f:
        f.write("t,episode," + ",".join(STATE + ACTION) + "\n")
        for k in range(int(seconds / DT)):
            if hold == 0:
                tau, hold = rng.uniform(-3.0, 3.0, size=2), int(rng.integers(5, 26))
            hold -= 1
            f.write(",".join(repr(float(x)) for x in [k * DT, 0, *s, *tau]) + "\n")
            s = arm_step(s, tau)


def control(model, objective="q1=0.5", seconds=10.0, **options):
    """Runs the controller (its defaults, or options) on the arm from rest; returns the
    joint angles (one row per step) and the statuses."""
    controller = cml.Controller(model, objective, **options)
    s, tau = np.zeros(4), np.zeros(2)
    angles, statuses = [], []
    for _ in range(int(seconds / DT)):
        out = controller.step(s, tau)
        tau = out.action
        s = arm_step(s, tau)
        angles.append(s[:2])
        statuses.append(out.status)
    return np.array(angles), statuses


def fit(cml_binary, log, model_file, kinds="torque"):
    subprocess.run([cml_binary, "fit", "--data", log, "--state", ",".join(STATE),
                    "--action", ",".join(ACTION), "--action-kinds", kinds,
                    "--out", model_file, "-q"], check=True)
    return cml.load(model_file)


def compare(cml_binary, folder):
    """The defaults beside the options before them and a wrong action kind."""
    log = os.path.join(folder, "arm.csv")
    explore(log)
    before = dict(scheme="proportional", horizon=1, jacobian_rows="all", domain_margin=0.0,
                  limit_to_training_range=False, estimate_disturbance=False)
    for kinds, name, options in [("torque", "defaults", {}), ("torque", "before", before),
                                 ("torque", "incremental, h = 1",
                                  dict(scheme="incremental", horizon=1)),
                                 ("velocity", "defaults", {})]:
        model = fit(cml_binary, log, os.path.join(folder, kinds + ".json"), kinds)
        angles, statuses = control(model, **options)
        h = cml.Controller(model, "q1=0.5", **options).horizon
        print(f"{kinds} | {name} | {h} | {angles[-1, 0]:.4f} | {', '.join(sorted(set(statuses)))}")
    print(f"q1 explored in [{model.model_.input_min[0]:.2f}, {model.model_.input_max[0]:.2f}] rad")


def main(cml_binary, folder):
    log, model_file = os.path.join(folder, "arm.csv"), os.path.join(folder, "arm.json")
    explore(log)
    model = fit(cml_binary, log, model_file)
    angles, statuses = control(model)
    print(f"horizon {cml.Controller(model, 'q1=0.5').horizon} steps; q1 after 10 s: "
          f"{angles[-1, 0]:.4f} rad; over the last 2 s: {angles[-100:, 0].min():.4f} to "
          f"{angles[-100:, 0].max():.4f}; last status {statuses[-1]}")
    return model, angles, statuses


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cml", default="build/cml", help="the cml command line tool")
    parser.add_argument("--compare", action="store_true",
                        help="also run the options before the defaults and a wrong action kind")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="cml-arm-") as tmp:
        (compare if args.compare else main)(args.cml, tmp)
