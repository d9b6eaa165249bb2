#!/usr/bin/python3
"""cml.LassoLarsIC against scikit-learn's LassoLarsIC on the same problems, in one run.

Usage: PYTHONPATH=build/python /usr/bin/python3 scripts/bench_lasso_lars_ic.py [--repeats 5]

The paper-sized problem: 6000 rows of 12 inputs, degree-2 PolynomialFeatures (90 columns)
scaled by a StandardScaler, 10 outputs with sparse planted models. Times (median of the
repeats, alternating the two) one fit of one output, and the 10 outputs (cml: one fit of
a 2-D y on one Gram; scikit-learn: 10 fits), and prints the largest coefficient and
criterion differences of every output for criterion "bic" and "aic".
"""
import argparse
import statistics
import time

import numpy as np
import sklearn
from sklearn.linear_model import LassoLarsIC
from sklearn.preprocessing import PolynomialFeatures, StandardScaler

import cml


def problem(rows=6000, inputs=12, outputs=10, seed=3):
    rng = np.random.default_rng(seed)
    z = rng.uniform(-1.0, 1.0, (rows, inputs))
    X = StandardScaler().fit_transform(PolynomialFeatures(2, include_bias=False).fit_transform(z))
    W = rng.normal(size=(outputs, X.shape[1])) * (rng.random((outputs, X.shape[1])) < 0.08)
    return X, X @ W.T + 0.05 * rng.normal(size=(rows, outputs))


def seconds(fit):
    start = time.perf_counter()
    fit()
    return time.perf_counter() - start


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=5)
    repeats = parser.parse_args().repeats
    X, Y = problem()
    print(f"X {X.shape}, Y {Y.shape}; scikit-learn {sklearn.__version__}, numpy {np.__version__}")
    for criterion in ("bic", "aic"):
        ours = cml.LassoLarsIC(criterion).fit(X, Y)
        coef, crit = 0.0, 0.0
        for i in range(Y.shape[1]):
            theirs = LassoLarsIC(criterion=criterion).fit(X, Y[:, i])
            scale = np.abs(theirs.coef_).max()
            coef = max(coef, np.abs(ours.coef_[i] - theirs.coef_).max() / scale)
            knots = len(theirs.criterion_)
            crit = max(crit, np.abs(ours.criterion_[i][:knots] / theirs.criterion_ - 1).max())
        print(f"{criterion}: max |delta coef| / max |coef| {coef:.2g}, "
              f"max relative criterion difference {crit:.2g}")
    cases = {
        "1 output": (lambda: cml.LassoLarsIC("bic").fit(X, Y[:, 0]),
                     lambda: LassoLarsIC(criterion="bic").fit(X, Y[:, 0])),
        "10 outputs": (lambda: cml.LassoLarsIC("bic").fit(X, Y),
                       lambda: [LassoLarsIC(criterion="bic").fit(X, y) for y in Y.T]),
    }
    for name, (ours, theirs) in cases.items():
        t_ours, t_theirs = [], []
        for _ in range(repeats):
            t_ours.append(seconds(ours))
            t_theirs.append(seconds(theirs))
        a, b = statistics.median(t_ours), statistics.median(t_theirs)
        print(f"{name}: cml {1e3 * a:.1f} ms, scikit-learn {1e3 * b:.1f} ms, ratio {b / a:.1f}")


if __name__ == "__main__":
    main()
