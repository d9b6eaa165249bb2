#!/usr/bin/python3
"""Figures of a `cml study contexts` folder.

Usage: /usr/bin/python3 scripts/plot_contexts.py FOLDER

Reads FOLDER/summary.json (its contexts, each run's CSV and the learning curves) and writes
FOLDER/prediction_error.png: per context, the one-step prediction error of the wheel
velocities over time (RMS, rad/s, log scale) of the frozen, online and bootstrapped models
for every seed, the change dashed; and FOLDER/learning_curve.png: per context, the held-out
error against the samples of the new context, from scratch and bootstrapped, every seed, the
batch reference dotted; with humanoid_push, FOLDER/humanoid_push.png: the largest push survived
per controller, one dot a seed, the median a bar.
Exit codes: 0 done, 2 bad input, 3 matplotlib missing.
"""
import csv
import json
import os
import sys

from plot_common import pyplot, save

COLORS = {"frozen": "tab:gray", "online": "tab:red", "bootstrapped": "tab:blue"}


def read_series(path, columns):
    """The named columns of a context CSV as lists of floats (empty cells: NaN)."""
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise ValueError(f"{path}: no data rows")
    return {k: [float(r[k]) if r[k] != "" else float("nan") for r in rows] for k in columns}


def plot_push(plt, push, folder):
    """humanoid_push.png: the largest push survived (N s) per controller and seed."""
    names = push["controllers"]
    fig, ax = plt.subplots(figsize=(1.2 * len(names) + 2.0, 3.4))
    for i, name in enumerate(names):
        values = [r["largest_push_survived_ns"] for r in push[name]["runs"]]
        values = [v if v is not None else -push["push_step_ns"] for v in values]
        median = push[name]["summary"]["median_largest_push_survived_ns"]
        ax.bar(i, median if median is not None else 0.0, color="tab:blue", alpha=0.4)
        ax.plot([i] * len(values), values, "o", color="black", markersize=3)
    ax.set_xticks(range(len(names)))
    ax.set_xticklabels(names)
    ax.set_ylabel("largest push survived (N s)")
    ax.set_title(f"humanoid_push: floor friction {push['slippery_friction']}, "
                 f"push at {push['push_s']} s", fontsize=8)
    fig.tight_layout()
    save(fig, folder, "humanoid_push.png")
    plt.close(fig)


def main(argv):
    if len(argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    folder = argv[1]
    plt = pyplot("plot_contexts.py")
    if plt is None:
        return 3
    try:
        with open(os.path.join(folder, "summary.json")) as f:
            summary = json.load(f)
        push = summary["contexts"].get("humanoid_push")
        contexts = {k: v for k, v in summary["contexts"].items() if k != "humanoid_push"}
        n = len(contexts)
        if push is not None:
            plot_push(plt, push, folder)
        if n == 0:
            return 0
        fig, axes = plt.subplots(1, n, figsize=(4.2 * n, 3.4), squeeze=False)
        for ax, (name, context) in zip(axes[0], contexts.items()):
            for controller, color in COLORS.items():
                if controller not in context:
                    continue
                for i, run in enumerate(context[controller]["runs"]):
                    s = read_series(os.path.join(folder, run["csv"]), ["t", "prediction_error"])
                    ax.plot(s["t"], s["prediction_error"], color=color, linewidth=0.7, alpha=0.7,
                            label=controller if i == 0 else None)
            ax.axvline(context["change_s"], color="black", linestyle="--", linewidth=0.6)
            ax.set_yscale("log")
            ax.set_xlabel("time (s)")
            ax.set_ylabel("prediction error (rad/s)")
            ax.set_title(f"{name}: {context['description']}", fontsize=8)
            ax.legend(fontsize=7)
        fig.tight_layout()
        save(fig, folder, "prediction_error.png")
        plt.close(fig)

        fig, axes = plt.subplots(1, n, figsize=(4.2 * n, 3.4), squeeze=False)
        for ax, (name, context) in zip(axes[0], contexts.items()):
            for i, run in enumerate(context["learning_curve"]["runs"]):
                ax.plot(run["samples"], [e if e is not None else float("nan")
                                         for e in run["scratch_error"]],
                        color="tab:red", linewidth=0.8, label="scratch" if i == 0 else None)
                ax.plot(run["samples"], [e if e is not None else float("nan")
                                         for e in run["bootstrapped_error"]],
                        color="tab:blue", linewidth=0.8, label="bootstrapped" if i == 0 else None)
                ax.axhline(run["reference_error"], color="black", linestyle=":", linewidth=0.6)
            ax.set_yscale("log")
            ax.set_xlabel("samples of the new context")
            ax.set_ylabel("held-out error (rad/s)")
            ax.set_title(name, fontsize=9)
            ax.legend(fontsize=7)
        fig.tight_layout()
        save(fig, folder, "learning_curve.png")
        plt.close(fig)
    except (OSError, KeyError, ValueError, TypeError) as error:
        print(f"plot_contexts.py: {error}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
