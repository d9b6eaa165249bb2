#!/usr/bin/python3
"""Figures of a `cml ramp` or `cml reproduce` folder (the paper's Figure 1b and two more).

Usage: /usr/bin/python3 scripts/plot_results.py FOLDER

Reads FOLDER/{default_lqr,learned_arms,position_lqr}.csv (written by cml ramp) and
FOLDER/ramp.json, writes FOLDER/wheel_velocities.png (wheel velocities over time for the
three conditions, Figure 1b), FOLDER/distance_rolled.png and FOLDER/arm_angles.png.
Exit codes: 0 done, 2 bad input, 3 matplotlib (or numpy) missing.
"""
import csv
import json
import os
import sys

from plot_common import pyplot, save

CONDITIONS = [
    ("default_lqr", "default LQR", "tab:red"),
    ("learned_arms", "default LQR + learned arm controller", "tab:blue"),
    ("position_lqr", "position-holding LQR", "tab:green"),
]


def read_series(path):
    """Columns of a ramp CSV as lists of floats (the status column is skipped)."""
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise ValueError(f"{path}: no data rows")
    return {k: [float(r[k]) for r in rows] for k in rows[0] if k != "controller_status"}


def main(argv):
    if len(argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    folder = argv[1]
    plt = pyplot("plot_results.py")
    if plt is None:
        return 3
    try:
        with open(os.path.join(folder, "ramp.json")) as f:
            ramp = json.load(f)
        series = {c: read_series(os.path.join(folder, c + ".csv")) for c, _, _ in CONDITIONS}
    except (OSError, ValueError, KeyError) as error:
        print(f"plot_results.py: {error}", file=sys.stderr)
        return 2
    slope = ramp["slope_deg"]

    # Figure 1b: wheel velocities over time (left solid, right dashed).
    fig, ax = plt.subplots(figsize=(7.5, 4.0))
    for c, label, color in CONDITIONS:
        s = series[c]
        ax.plot(s["t"], s["wheel_left_vel"], color=color, label=label)
        ax.plot(s["t"], s["wheel_right_vel"], color=color, linestyle="--", linewidth=0.8)
    ax.axhline(0.0, color="black", linewidth=0.5)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("wheel velocity (rad/s)")
    ax.set_title(f"Wheel velocities on a {slope:g} deg ramp (left solid, right dashed)")
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    save(fig, folder, "wheel_velocities.png")

    # Distance rolled down the ramp, with a zoom on the two that stop.
    fig, axes = plt.subplots(1, 2, figsize=(9.0, 3.6))
    for ax, conditions in zip(axes, (CONDITIONS, CONDITIONS[1:])):
        for c, label, color in conditions:
            s = series[c]
            start = s["ground_position_m"][0]
            ax.plot(s["t"], [start - x for x in s["ground_position_m"]], color=color, label=label)
        ax.axhline(0.0, color="black", linewidth=0.5)
        ax.set_xlabel("time (s)")
        ax.set_ylabel("distance down the ramp (m)")
    axes[0].set_title("all conditions")
    axes[1].set_title("the two that stop")
    axes[0].legend(loc="upper left", fontsize=7)
    fig.tight_layout()
    save(fig, folder, "distance_rolled.png")

    # Arm angles under the learned controller (the others keep the arms still).
    fig, ax = plt.subplots(figsize=(7.5, 3.6))
    for c, label, color in CONDITIONS:
        s = series[c]
        ax.plot(s["t"], s["shoulder_left_pos"], color=color, label=f"{label}, left")
        ax.plot(s["t"], s["shoulder_right_pos"], color=color, linestyle="--", linewidth=0.8)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("shoulder angle (rad, > 0 forward)")
    ax.set_title("Arm angles (left solid, right dashed)")
    ax.legend(loc="center right", fontsize=7)
    fig.tight_layout()
    save(fig, folder, "arm_angles.png")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
