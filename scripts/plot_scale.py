#!/usr/bin/python3
"""Fit time against rows and against features, from bench_scale's JSON output.

Usage (the benchmark filter is a POSIX basic regular expression: no | or +):
  build/bench/bench_scale --benchmark_filter=BM_LargeFit/30/ \\
      --benchmark_out=rows.json --benchmark_out_format=json
  for n in 15 20 30 45 60 90; do build/bench/bench_scale \\
      --benchmark_filter=BM_LargeFit/$n/10000/10/ --benchmark_out=f$n.json \\
      --benchmark_out_format=json; done
  /usr/bin/python3 scripts/plot_scale.py docs/figures rows.json f*.json

Writes fit_time_rows.png (30 inputs, 495 features, 10 outputs) and fit_time_features.png
(10000 rows, 10 outputs): the whole fit's wall time, and its phases (features, Gram, paths
with least squares) from the benchmark's counters, for the stopping rule and whole paths.
"""
import json
import sys

from plot_common import pyplot, save


def runs(paths):
    benchmarks = []
    for path in paths:
        with open(path) as f:
            benchmarks += json.load(f)["benchmarks"]
    out = []
    for b in benchmarks:
        if b.get("run_type") == "aggregate" or not b["name"].startswith("BM_LargeFit/"):
            continue
        inputs, rows, outputs, rule = (int(v) for v in b["name"].split("/")[1:5])
        seconds = b["real_time"] * {"s": 1.0, "ms": 1e-3, "us": 1e-6}[b["time_unit"]]
        if "error_occurred" in b or "features" not in b:
            continue
        out.append(dict(inputs=inputs, rows=rows, outputs=outputs, rule=rule, total=seconds,
                        features=b["features"], gram=b["gram_s"], paths=b["paths_s"]))
    return out


def plot(plt, points, x_key, x_label, title):
    # One point per (x, rule): the first measured.
    unique = {}
    for p in points:
        unique.setdefault((p[x_key], p["rule"]), p)
    points = list(unique.values())
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for rule, label, style in ((0, "whole fit, capped paths", "o-"), (1, "whole fit, whole paths", "s--")):
        sel = sorted((p for p in points if p["rule"] == rule), key=lambda p: p[x_key])
        if sel:
            ax.plot([p[x_key] for p in sel], [p["total"] for p in sel], style, label=label)
    sel = sorted((p for p in points if p["rule"] == 0), key=lambda p: p[x_key])
    for key, label in (("gram", "Gram"), ("paths", "least squares + paths (capped)")):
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
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    plt = pyplot("plot_scale.py")
    if plt is None:
        sys.exit(3)
    folder = sys.argv[1]
    points = runs(sys.argv[2:])
    by_rows = [p for p in points if p["inputs"] == 30 and p["outputs"] == 10 and p["rule"] == 0]
    by_features = [p for p in points if p["rows"] == 10000 and p["outputs"] == 10]
    for p in by_features:
        p["k"] = p["features"]
    save(plot(plt, by_rows, "rows", "rows", "30 inputs, degree 2 (495 features), 10 outputs"),
         folder, "fit_time_rows.png")
    save(plot(plt, by_features, "k", "features (degree 2 of 15 to 90 inputs)",
              "10000 rows, 10 outputs"), folder, "fit_time_features.png")


if __name__ == "__main__":
    main()
