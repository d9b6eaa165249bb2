#!/usr/bin/python3
"""cml.ForwardModel.fit against scikit-learn's LassoLarsIC on the paper-sized problem:
N = 6000 transitions, 12 inputs (10 state, 2 action), degree 2 -> 90 features, 10 outputs.
Same run, same data. Prints the median and best of several repeats of each.

Usage: PYTHONPATH=build/python /usr/bin/python3 scripts/bench_python.py [--repeats 7]
"""

import argparse
import statistics
import time

import numpy as np

import cml

N, N_STATE, N_ACTION = 6000, 10, 2


def paper_sized_data(seed=1):
    """Planted sparse quadratic dynamics with noise, seeded."""
    rng = np.random.default_rng(seed)
    S = rng.normal(size=(N, N_STATE))
    A = rng.uniform(-1.0, 1.0, size=(N, N_ACTION))
    Z = np.hstack([S, A])
    linear = 0.3 * rng.normal(size=(N_STATE, N_STATE + N_ACTION)) * (rng.random((N_STATE, 12)) < 0.5)
    S_next = Z @ linear.T
    for i in range(N_STATE):
        a, b = rng.integers(0, 12, size=2)
        S_next[:, i] += 0.1 * Z[:, a] * Z[:, b]
    S_next += 0.05 * rng.normal(size=S_next.shape)
    return S, A, S_next


def timed(function, repeats):
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        result = function()
        times.append(time.perf_counter() - start)
    return result, statistics.median(times), min(times)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    S, A, S_next = paper_sized_data()
    print(f"problem: N = {N}, {N_STATE} state + {N_ACTION} action inputs, degree 2, "
          f"90 features, {N_STATE} outputs; {args.repeats} repeats, times in seconds (median / best)")

    rows = []
    for criterion, paths in (("bic", True), ("bic", False), ("bic-fixed-variance", False)):
        estimator = cml.ForwardModel(degree=2, criterion=criterion, compute_paths=paths)
        model, median, best = timed(lambda: estimator.fit(S, A, S_next), args.repeats)
        rows.append((f"cml.ForwardModel(criterion={criterion!r}, compute_paths={paths}).fit", median, best))
        if criterion == "bic-fixed-variance":
            cml_selected = [len(s) for s in model.selected_]

    from sklearn.linear_model import LassoLarsIC
    from sklearn.preprocessing import PolynomialFeatures, StandardScaler
    import sklearn

    def features():
        psi = PolynomialFeatures(2, include_bias=False).fit_transform(np.hstack([S, A]))
        return StandardScaler().fit_transform(psi)

    psi, f_median, f_best = timed(features, args.repeats)

    def sklearn_fits():
        return [LassoLarsIC(criterion="bic").fit(psi, S_next[:, i]) for i in range(N_STATE)]

    fits, l_median, l_best = timed(sklearn_fits, args.repeats)
    rows.append((f"sklearn {sklearn.__version__} LassoLarsIC(criterion='bic') x {N_STATE} (features given)", l_median, l_best))
    rows.append(("sklearn PolynomialFeatures + StandardScaler + LassoLarsIC x 10", f_median + l_median, f_best + l_best))
    width = max(len(r[0]) for r in rows)
    for name, median, best in rows:
        print(f"{name:<{width}}  {median:8.4f}  {best:8.4f}")
    sk_selected = [int(np.count_nonzero(f.coef_)) for f in fits]
    print(f"selected features per output, cml bic-fixed-variance: {cml_selected}")
    print(f"selected features per output, sklearn LassoLarsIC:    {sk_selected}")


if __name__ == "__main__":
    main()
