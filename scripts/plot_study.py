#!/usr/bin/python3
"""Figures of a `cml study` folder: one per task.

Usage: /usr/bin/python3 scripts/plot_study.py FOLDER

Reads FOLDER/summary.json (its tasks, their metrics and each run's CSV) and writes
FOLDER/<task>.png: per metric, its error e = sqrt(sum w (s - r)^2) over time for every seed
and controller (the metric's tolerance dashed), and the base's path (base_x, base_y).
Exit codes: 0 done, 2 bad input, 3 matplotlib missing.
"""
import csv
import json
import os
import sys

from plot_common import pyplot, save

COLORS = {"learned": "tab:blue", "oracle": "tab:orange"}


def read_series(path, columns):
    """The named columns of an episode CSV as lists of floats."""
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise ValueError(f"{path}: no data rows")
    return {k: [float(r[k]) for r in rows] for k in columns}


def main(argv):
    if len(argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    folder = argv[1]
    plt = pyplot("plot_study.py")
    if plt is None:
        return 3
    try:
        with open(os.path.join(folder, "summary.json")) as f:
            summary = json.load(f)
        for name, task in summary["tasks"].items():
            metrics = task["metrics"]
            fig, axes = plt.subplots(1, len(metrics) + 1, figsize=(4.2 * (len(metrics) + 1), 3.4))
            for controller in summary["controllers"]:
                for run in task[controller]["runs"]:
                    columns = ["t", "base_x", "base_y"] + ["error_" + m["name"] for m in metrics]
                    s = read_series(os.path.join(folder, run["csv"]), columns)
                    label = f"{controller}, seed {run['seed']}"
                    color = COLORS.get(controller, "tab:gray")
                    for ax, m in zip(axes, metrics):
                        ax.plot(s["t"], s["error_" + m["name"]], color=color, linewidth=0.8,
                                alpha=0.8, label=label)
                    axes[-1].plot(s["base_x"], s["base_y"], color=color, linewidth=0.8,
                                  alpha=0.8, label=label)
            for ax, m in zip(axes, metrics):
                ax.axhline(m["tolerance"], color="black", linestyle="--", linewidth=0.6)
                ax.set_xlabel("time (s)")
                ax.set_ylabel(f"{m['name']} error")
                ax.set_title(f"{m['name']} ({m['require']} within {m['tolerance']:g})", fontsize=9)
            axes[-1].set_xlabel("base x (m)")
            axes[-1].set_ylabel("base y (m)")
            axes[-1].set_title("base path", fontsize=9)
            axes[-1].axis("equal")
            axes[0].legend(fontsize=6)
            fig.suptitle(f"{name}: {task['objective']}", fontsize=9)
            fig.tight_layout()
            save(fig, folder, name + ".png")
            plt.close(fig)
    except (OSError, ValueError, KeyError) as error:
        print(f"plot_study.py: {error}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
