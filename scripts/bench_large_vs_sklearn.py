#!/usr/bin/python3
"""cml's fit against ten scikit-learn LassoLarsIC fits on a wide problem, in one run.

Usage: PYTHONPATH=build/python /usr/bin/python3 scripts/bench_large_vs_sklearn.py \\
           [--inputs 30] [--rows 60000] [--outputs 10] [--repeats 3]

Issue 19's second size target (docs/benchmarks.md, "Large fits"): 30 inputs, degree 2 (495
features), 10 outputs, 60000 rows of a seeded synthetic log like bench/scale_bench.cc's
(correlated Gaussian inputs; next states sparse in the degree-2 library, with noise).
cml: `cml.fit` from the raw inputs (features, Gram, least squares, paths, BIC), with the
default stopping rule (path_stop "auto": capped at 495 features) and with whole paths
("full"). scikit-learn:
PolynomialFeatures + StandardScaler + one LassoLarsIC(criterion="bic") per output (its
defaults: max_iter=500, precompute="auto"). The two alternate; medians of the repeats. It
prints the BLAS numpy loaded, the path lengths (cml's knots per output, scikit-learn's
len(alphas_)) and the features each selects.
"""
import argparse
import statistics
import time

import numpy as np
from sklearn.linear_model import LassoLarsIC
from sklearn.preprocessing import PolynomialFeatures, StandardScaler
from threadpoolctl import threadpool_info

from cml import _cml


def log(inputs, rows, outputs, seed=7):
    rng = np.random.default_rng(seed)
    n_s = 2 * inputs // 3
    n_a = inputs - n_s
    mix = np.eye(inputs) + np.diag(np.full(inputs - 1, 0.4), 1)
    z = rng.normal(size=(rows, inputs)) @ mix
    y = np.empty((rows, outputs))
    for i in range(outputs):
        s, a, t = i % n_s, n_s + i % n_a, (i % n_s + 7) % n_s
        y[:, i] = (0.95 * z[:, s] + 0.1 * z[:, a] + 0.05 * z[:, t] + 0.05 * z[:, t] * z[:, a]
                   + 0.02 * z[:, s] ** 2 + 0.01 * rng.normal(size=rows))
    return z, y, n_s


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--inputs", type=int, default=30)
    parser.add_argument("--rows", type=int, default=60000)
    parser.add_argument("--outputs", type=int, default=10)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    z, y, n_s = log(args.inputs, args.rows, args.outputs)
    state = [f"s{i}" for i in range(n_s)]
    action = [f"a{i}" for i in range(args.inputs - n_s)]
    targets = state[: args.outputs]
    for lib in threadpool_info():
        print("BLAS:", lib["internal_api"], lib.get("version"), lib.get("architecture"),
              lib.get("num_threads"), "threads")

    def ours(rule):
        # The binding of ModelBuilder (cml._cml.fit): features, Gram, least squares, paths.
        options = _cml.FitOptions()
        options.criterion = "bic"
        options.path_stop = rule
        return _cml.fit(np.ascontiguousarray(z[:, :n_s]), np.ascontiguousarray(z[:, n_s:]), y,
                        state, action, targets, options, False)

    def theirs():
        x = StandardScaler().fit_transform(
            PolynomialFeatures(degree=2, include_bias=False).fit_transform(z))
        return x.shape[1], [LassoLarsIC(criterion="bic").fit(x, y[:, i]) for i in range(y.shape[1])]

    runs = {"cml (stopping rule)": lambda: ours("auto"), "cml (whole paths)": lambda: ours("full"),
            "scikit-learn": theirs}
    times = {name: [] for name in runs}
    results = {}
    for _ in range(args.repeats):
        for name, run in runs.items():
            start = time.perf_counter()
            results[name] = run()
            times[name].append(time.perf_counter() - start)
    median = {name: statistics.median(t) for name, t in times.items()}
    k, fits = results["scikit-learn"]
    print(f"{args.rows} rows, {args.inputs} inputs, {k} features, {args.outputs} outputs; "
          f"medians of {args.repeats}")
    for name, t in median.items():
        ratio = median["scikit-learn"] / t
        print(f"{name:22s} {t:8.3f} s   scikit-learn / this {ratio:6.1f}")
    for name in ("cml (stopping rule)", "cml (whole paths)"):
        model, summary = results[name][0], results[name][1]
        knots = [o.knots for o in summary.outputs]
        selected = [int(np.count_nonzero(row)) for row in model.W]
        print(f"{name}: knots per output {knots}; selected {selected}")
    print("scikit-learn: knots per output", [len(f.alphas_) for f in fits], "; selected",
          [int(np.count_nonzero(f.coef_)) for f in fits])


if __name__ == "__main__":
    main()
