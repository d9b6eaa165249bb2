#!/usr/bin/python3
"""Fit a sparse forward model on a robot log, print the selection, and plot the lasso path
of the wheel-velocity outputs (of the first outputs when there are none) to a PNG.

The log is, in order of preference: the CSV given as an argument; one recorded by
`cml explore` on the simulated robot when the cml binary has that command; one from
cml.sim.explore when the module has the simulation; a log generated here from a small
planar balancing-robot model. Action columns are those ending in "_ref"
(or --action), state columns the rest but "t" and "episode".

Usage:
  PYTHONPATH=build/python /usr/bin/python3 examples/fit_and_plot_path.py [log.csv]
      [--cml build/cml] [--out lasso_path.png] [--action a,b] [--criterion bic]
"""

import argparse
import os
import shutil
import subprocess
import sys
import tempfile

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import cml  # noqa: E402


def generated_log(path, seconds=240.0, rate_hz=25.0, seed=1):
    """A 4-minute log at 25 Hz of a linearized wheeled pendulum with two arms: random
    shoulder velocity references held for a few steps, wheels balanced by a fixed
    state feedback, a small arm-angle dependent coupling, and sensor noise."""
    rng = np.random.default_rng(seed)
    dt = 1.0 / rate_hz
    steps = int(seconds * rate_hz)
    names = ["pitch", "pitch_rate", "wheel_left_vel", "wheel_right_vel", "shoulder_left_pos",
             "shoulder_right_pos", "shoulder_left_vel", "shoulder_right_vel"]
    x = np.zeros(len(names))
    ref = np.zeros(2)
    hold = 0
    rows = []
    for step in range(steps):
        if hold == 0:
            ref = rng.uniform(-1.5, 1.5, size=2)
            hold = int(rng.integers(2, 13))
        hold -= 1
        # Keep the arms inside +-1 rad.
        ref = np.where(np.abs(x[4:6] + ref * dt) > 1.0, -np.sign(x[4:6]) * 0.5, ref)
        rows.append([step * dt, 0, *(x + 0.002 * rng.normal(size=x.size)), *ref])
        pitch, rate, wl, wr, ql, qr, vl, vr = x
        arm_moment = 0.6 * (np.sin(ql) + np.sin(qr))
        arm_reaction = 0.8 * (ref[0] - vl + ref[1] - vr)
        accel = 12.0 * pitch - 3.0 * rate - 0.4 * (wl + wr) + arm_moment + arm_reaction
        wheel_accel = 6.0 * pitch + 1.5 * rate - 0.3 * (wl + wr) + 0.5 * arm_moment
        x = np.array([
            pitch + dt * rate,
            rate + dt * (accel - 14.0 * pitch - 2.0 * rate),
            wl + dt * (wheel_accel + 0.3 * (ref[0] - ref[1])),
            wr + dt * (wheel_accel - 0.3 * (ref[0] - ref[1])),
            ql + dt * vl,
            qr + dt * vr,
            vl + dt * 20.0 * (ref[0] - vl),
            vr + dt * 20.0 * (ref[1] - vr),
        ]) + 0.001 * rng.normal(size=x.size)
    header = ",".join(["t", "episode", *names, "shoulder_left_vel_ref", "shoulder_right_vel_ref"])
    np.savetxt(path, np.array(rows), delimiter=",", header=header, comments="", fmt="%.17g")
    return path


def simulated_log(path, seconds=240.0, seed=1):
    """A 4-minute exploration log of the simulated robot, from the module itself."""
    log = cml.sim.explore(seconds=seconds, seed=seed)
    np.savetxt(path, log["values"], delimiter=",", header=",".join(log["columns"]), comments="", fmt="%.17g")
    return path


def explore_log(binary, path):
    """A log from `cml explore`, or None when the binary lacks the command or it fails."""
    if not binary:
        return None
    help_text = subprocess.run([binary, "explore", "--help"], capture_output=True, text=True)
    if help_text.returncode != 0 or "--out" not in help_text.stdout:
        return None
    result = subprocess.run([binary, "explore", "--out", path], capture_output=True, text=True)
    if result.returncode != 0:
        print(f"cml explore failed ({result.stderr.strip()}); using a generated log", file=sys.stderr)
        return None
    return path


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("log", nargs="?", help="CSV log (header: t, episode, state and action columns)")
    parser.add_argument("--cml", default=os.environ.get("CML_BINARY") or shutil.which("cml"),
                        help="the cml binary, for `cml explore` (default: $CML_BINARY or cml on PATH)")
    parser.add_argument("--action", help="action columns, comma separated (default: columns ending in _ref)")
    parser.add_argument("--criterion", default="bic", choices=cml.CRITERIA)
    parser.add_argument("--out", default="lasso_path.png", help="PNG to write")
    args = parser.parse_args()

    with tempfile.TemporaryDirectory(prefix="cml-example-") as folder:
        # The log: given, explored in simulation, or generated.
        log = args.log
        source = "given"
        if log is None:
            log = explore_log(args.cml, os.path.join(folder, "explore.csv"))
            source = "cml explore"
        if log is None and cml.HAVE_SIM:
            log = simulated_log(os.path.join(folder, "sim.csv"))
            source = "cml.sim.explore (240 s)"
        if log is None:
            log = generated_log(os.path.join(folder, "generated.csv"))
            source = "generated by this script"
        table = np.genfromtxt(log, delimiter=",", names=True)
        columns = list(table.dtype.names)
        action = args.action.split(",") if args.action else [c for c in columns if c.endswith("_ref")]
        state = [c for c in columns if c not in ("t", "episode") and c not in action]

        # The fit, by the same reader and code as `cml fit`.
        model = cml.ForwardModel(degree=2, criterion=args.criterion).fit_log(log, state=state, action=action)

    # The selection of every output.
    info = model.log_info_
    print(f"log ({source}): {info['rows']} rows, {info['transitions']} transitions")
    print(f"inputs: {len(model.state_names_)} state, {len(model.action_names_)} action; "
          f"dropped: {', '.join(f'{n} ({r})' for n, r in model.dropped_) or 'none'}")
    print(f"{len(model.feature_names_)} features; criterion {args.criterion}")
    print(f"{'output':<22} {'selected':>9} {'R^2':>10}  strongest terms (standardized)")
    Z = np.column_stack([table[n] for n in model.state_names_ + model.action_names_])
    feature_sd = cml.PolynomialBasis(model.state_names_ + model.action_names_, 2).evaluate(Z).std(axis=0)
    for i, name in enumerate(model.output_names_):
        effect = np.abs(model.coef_[i]) * feature_sd
        top = [model.feature_names_[j] for j in np.argsort(-effect)[:3] if effect[j] > 0]
        print(f"{name:<22} {len(model.selected_[i]):>5} / {len(model.feature_names_):<3}"
              f"{model.r2_[i]:>8.5f}  {', '.join(top)}")

    # The path of the wheel-velocity outputs: standardized coefficients against log alpha,
    # with the criterion below and the chosen knot marked.
    outputs = [i for i, n in enumerate(model.output_names_) if "wheel" in n and "vel" in n] or [0, 1]
    outputs = outputs[: 2]
    figure, axes = plt.subplots(2, len(outputs), figsize=(6.5 * len(outputs), 7.5), sharex="col",
                                gridspec_kw={"height_ratios": [3, 1]}, squeeze=False)
    for column, i in enumerate(outputs):
        path = model.paths_[i]
        # Knots down to 1e-6 alpha_max (the rest is the least-squares end, alpha ~ 0).
        shown = path.alphas >= 1e-6 * path.alphas[0]
        shown[: path.chosen + 1] = True
        log_alpha = np.log10(path.alphas[shown])
        standardized = (path.coefs * feature_sd[:, np.newaxis])[:, shown]
        top, bottom = axes[0, column], axes[1, column]
        top.plot(log_alpha, standardized.T, linewidth=0.8)
        # Small terms stay visible next to the dominant one on a symmetric log scale.
        top.set_yscale("symlog", linthresh=1e-3 * np.abs(standardized).max())
        chosen = log_alpha[path.chosen]
        for ax in (top, bottom):
            ax.axvline(chosen, color="k", linestyle="--", linewidth=1)
        strongest = np.argsort(-np.abs(standardized[:, path.chosen]))[:4]
        for j in strongest:
            top.annotate(path.features[j], (chosen, standardized[j, path.chosen]), fontsize=7,
                         xytext=(4, 0), textcoords="offset points")
        top.set_title(f"{path.target}: {len(model.selected_[i])} of {len(path.features)} features "
                      f"at the {args.criterion} minimum (dashed)")
        top.set_ylabel("coefficient x feature sd")
        if len(path.criterion):
            bottom.plot(log_alpha, np.asarray(path.criterion)[shown], color="tab:red")
        bottom.set_ylabel(args.criterion)
        bottom.set_xlabel("log10 alpha (penalty decreasing to the right)")
        top.invert_xaxis()
    figure.tight_layout()
    figure.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
