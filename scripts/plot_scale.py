#!/usr/bin/python3
"""Fit time against rows and against features, from bench_scale's JSON output.

Usage:
  build/bench/bench_scale --benchmark_filter='BM_LargeFit/30/|BM_LargeFit/[0-9]+/10000/' \\
      --benchmark_out=scale.json --benchmark_out_format=json
  /usr/bin/python3 scripts/plot_scale.py scale.json docs/figures

Writes fit_time_rows.png (30 inputs, 495 features, 10 outputs) and fit_time_features.png
(10000 rows, 10 outputs): the whole fit's wall time, and its phases (features, Gram, paths
with least squares) from the benchmark's counters, for the stopping rule and whole paths.
"""
import json
import sys

from plot_common import pyplot, save


def runs(path):
    with open(path) as f:
        data = json.load(f)
    out = []
    for b in data["benchmarks"]:
        if b.get("run_type") == "aggregate" or not b["name"].startswith("BM_LargeFit/"):
            continue
        inputs, rows, outputs, rule = (int(v) for v in b["name"].split("/")[1:5])
        seconds = b["real_time"] * {"s": 1.0, "ms": 1e-3, "us": 1e-6}[b["time_unit"]]
        out.append(dict(inputs=inputs, rows=rows, outputs=outputs, rule=rule, total=seconds,
                        features=b["features"], gram=b["gram_s"], paths=b["paths_s"]))
    return out


def plot(plt, points, x_key, x_label, title):
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for rule, label, style in ((0, "whole fit, stopping rule", "o-"), (1, "whole fit, whole paths", "s--")):
        sel = sorted((p for p in points if p["rule"] == rule), key=lambda p: p[x_key])
        if sel:
            ax.plot([p[x_key] for p in sel], [p["total"] for p in sel], style, label=label)
    sel = sorted((p for p in points if p["rule"] == 0), key=lambda p: p[x_key])
    for key, label in (("gram", "Gram"), ("paths", "least squares + paths (stopping rule)")):
        ax.plot([p[x_key] for p in sel], [p[key] for p in sel], ":", marker=".", label=label)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(x_label)
    ax.set_ylabel("wall time (s)")
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    plt = pyplot("plot_scale.py")
    if plt is None:
        sys.exit(3)
    points = runs(sys.argv[1])
    by_rows = [p for p in points if p["inputs"] == 30 and p["outputs"] == 10]
    by_features = [p for p in points if p["rows"] == 10000 and p["outputs"] == 10]
    for p in by_features:
        p["k"] = p["features"]
    save(plot(plt, by_rows, "rows", "rows", "30 inputs, degree 2 (495 features), 10 outputs"),
         sys.argv[2], "fit_time_rows.png")
    save(plot(plt, by_features, "k", "features (degree 2 of 10 to 90 inputs)",
              "10000 rows, 10 outputs"), sys.argv[2], "fit_time_features.png")


if __name__ == "__main__":
    main()
