#!/usr/bin/python3
"""Figures of a `cml compare` folder.

Usage: /usr/bin/python3 scripts/plot_compare.py FOLDER

Reads FOLDER/compare.json, writes FOLDER/nmse.png (held-out one-step and rollout nMSE per
output and model class, mean over seeds, log scale) and FOLDER/ramp.png (distance rolled on
the ramp per class, one point per seed; falls marked) when the comparison ran the ramp, or
FOLDER/tasks.png (per study task and class, the runs that succeeded and every run's final
error) when it ran a study's tasks. Exit codes: 0 done, 2 bad input, 3 matplotlib (or numpy)
missing.
"""
import json
import os
import sys

from plot_common import pyplot, save


def mean_nmse(runs, key, output):
    """Mean over seeds of one output's nMSE; None when a seed diverged or lacks it."""
    values = [r[key].get(output) for r in runs]
    if not values or any(v is None for v in values):
        return None
    return sum(values) / len(values)


def plot_ramp(plt, folder, data, classes):
    """Ramp distance per class and seed, with the model-free conditions' means."""
    fig, ax = plt.subplots(figsize=(9, 4.5))
    for k, c in enumerate(classes):
        runs = [r for r in c["runs"] if r.get("control")]
        rolled = [r["control"]["rolled_m"] for r in runs]
        fell = [r["control"]["fell"] for r in runs]
        ax.scatter([k] * len(rolled), rolled, color=["tab:red" if f else "tab:blue" for f in fell],
                   zorder=3)
    references = [("default_lqr", "default LQR (no model)", "tab:red"),
                  ("position_lqr", "position-holding LQR (no model)", "tab:green")]
    for key, label, color in references:
        values = [s[key]["rolled_m"] for s in data["seeds"] if key in s]
        if values:
            ax.axhline(sum(values) / len(values), color=color, linestyle="--", label=label)
    ax.set_yscale("symlog", linthresh=0.1)
    ax.set_xticks(range(len(classes)))
    ax.set_xticklabels([c["name"] for c in classes], rotation=20, ha="right")
    ax.set_ylabel("distance rolled down the ramp (m)")
    ax.set_title(f"Ramp ({data['control']['slope_deg']:g} deg), learned arm controller; "
                 "one point per seed (red: fell)")
    ax.grid(True, axis="y", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    save(fig, folder, "ramp.png")
    plt.close(fig)


def plot_tasks(plt, folder, control, classes):
    """Per task, grouped by class: runs that succeeded over runs, and each run's final error."""
    tasks = control["tasks"]
    fig, axes = plt.subplots(2, 1, figsize=(11, 7), sharex=True)
    width = 0.8 / len(classes)
    for k, c in enumerate(classes):
        xs = [j + (k - (len(classes) - 1) / 2) * width for j in range(len(tasks))]
        runs = [r["control"] for r in c["runs"] if r.get("control")]
        rates = [sum(r[t]["success"] for r in runs) / len(runs) if runs else 0 for t in tasks]
        color = axes[0].bar(xs, rates, width, label=c["name"])[0].get_facecolor()
        for x, t in zip(xs, tasks):
            for fell in (False, True):
                errors = [r[t]["final_error"] for r in runs
                          if r[t]["final_error"] is not None and r[t]["fell"] == fell]
                axes[1].scatter([x] * len(errors), errors, s=14, color=color,
                                marker="x" if fell else "o", zorder=3)
    axes[0].set_ylabel("success rate")
    axes[0].set_ylim(0, 1.05)
    axes[0].legend(ncol=min(4, len(classes)), fontsize=8)
    axes[0].set_title(f"Study {control['study']}: every model class on every task "
                      "(one point per seed; x: fell)")
    axes[1].set_yscale("log")
    axes[1].set_ylabel("final error (task's first metric)")
    axes[1].set_xticks(range(len(tasks)))
    axes[1].set_xticklabels(tasks, rotation=20, ha="right")
    for ax in axes:
        ax.grid(True, axis="y", alpha=0.3)
    fig.tight_layout()
    save(fig, folder, "tasks.png")
    plt.close(fig)


def main(argv):
    if len(argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    folder = argv[1]
    plt = pyplot("plot_compare.py")
    if plt is None:
        return 3
    try:
        with open(os.path.join(folder, "compare.json")) as f:
            data = json.load(f)
        outputs = data["state"]
        classes = data["classes"]
    except (OSError, ValueError, KeyError) as error:
        print(f"plot_compare.py: {error}", file=sys.stderr)
        return 2

    # nMSE per output, one bar per class; diverged rollouts drawn as a hatched bar at the top.
    fig, axes = plt.subplots(2, 1, figsize=(11, 7), sharex=True)
    width = 0.8 / len(classes)
    for ax, key, title in ((axes[0], "one_step_nmse", "one-step"),
                           (axes[1], "rollout_nmse", f"{data['rollout']['horizon']}-step rollout")):
        values = [[mean_nmse(c["runs"], key, o) for o in outputs] for c in classes]
        finite = [v for row in values for v in row if v is not None and v > 0]
        top = max(finite) * 10 if finite else 1.0
        for k, c in enumerate(classes):
            xs = [j + (k - (len(classes) - 1) / 2) * width for j in range(len(outputs))]
            heights = [v if v is not None and v > 0 else top for v in values[k]]
            bars = ax.bar(xs, heights, width, label=c["name"])
            for bar, v in zip(bars, values[k]):
                if v is None:
                    bar.set_hatch("//")
        ax.set_yscale("log")
        ax.set_ylabel(f"{title} nMSE")
        ax.grid(True, axis="y", alpha=0.3)
    axes[1].set_xticks(range(len(outputs)))
    axes[1].set_xticklabels(outputs, rotation=30, ha="right")
    axes[0].legend(ncol=min(4, len(classes)), fontsize=8)
    axes[0].set_title("Held-out prediction error (mean over seeds; hatched: diverged)")
    fig.tight_layout()
    save(fig, folder, "nmse.png")
    plt.close(fig)

    control = data.get("control")
    if control is not None and control["experiment"] == "study tasks":
        plot_tasks(plt, folder, control, classes)
    elif control is not None:
        plot_ramp(plt, folder, data, classes)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
