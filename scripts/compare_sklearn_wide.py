#!/usr/bin/env python3
"""cml.lars_path against scikit-learn's lars_path(method="lasso") on square and wide designs.

Prints, per design (rows x features, with or without an intercept): the knot counts of both
paths, the largest coefficient difference, whether cml's alphas never increase, why cml's
path ended and its final active-set size; then, for wide designs with an intercept, the df
of the knot the paper's BIC and AIC (each model's own ML variance) choose.

Usage: PYTHONPATH=build/python /usr/bin/python3 scripts/compare_sklearn_wide.py
Needs Debian's python3-sklearn. The data are those of the pytest parity tests (seeded).
"""

import numpy as np
from sklearn.linear_model import lars_path

import cml

DESIGNS = [(10, 20, False), (10, 10, False), (30, 30, False), (8, 50, False), (5, 5, False),
           (10, 9, True), (10, 12, True)]


def compare(n, k, fit_intercept):
    rng = np.random.default_rng(n * 100 + k)
    X, y = rng.normal(size=(n, k)), rng.normal(size=n)
    alphas, active, coefs, path = cml.lars_path(X, y, fit_intercept=fit_intercept,
                                                return_path=True)
    if fit_intercept:
        X, y = X - X.mean(axis=0), y - y.mean()
    ref_alphas, _, ref_coefs = lars_path(X, y, method="lasso")
    common = min(len(alphas), len(ref_alphas))
    diff = np.abs(coefs[:, :common] - ref_coefs[:, :common]).max()
    print(f"| {n} x {k} | {'yes' if fit_intercept else 'no'} | {len(alphas)} / {len(ref_alphas)} "
          f"| {diff:.1e} | {'yes' if np.all(np.diff(alphas) <= 0) else 'no'} "
          f"| {path.termination} | {len(active)} |")


def criterion_choice(n, k, seed):
    """df of the knots BIC and AIC choose on y = 2 x_0 - x_1 + noise, with an intercept."""
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, k))
    y = 2 * X[:, 0] - X[:, 1] + 0.5 * rng.normal(size=n)
    _, _, _, path = cml.lars_path(X, y, fit_intercept=True, return_path=True)
    yty = np.sum((y - y.mean()) ** 2)
    rss = np.maximum(np.asarray(path.rss), 1e-12 * yty)
    df = np.asarray(path.df)
    fit = np.where(df >= n - 1, np.inf, n * np.log(rss / n))
    return df[np.argmin(fit + df * np.log(n))], df[np.argmin(fit + 2 * df)]


def main():
    print("| rows x features | intercept | knots cml / scikit-learn | largest coefficient "
          "difference | alphas never increase | termination | active at the end |")
    print("|---|---|---|---|---|---|---|")
    for design in DESIGNS:
        compare(*design)
    print()
    print("| rows x features | seed | df chosen by bic | by aic | N - 1 |")
    print("|---|---|---|---|---|")
    for seed in range(5):
        bic, aic = criterion_choice(12, 36, seed)
        print(f"| 12 x 36 | {seed} | {bic} | {aic} | 11 |")


if __name__ == "__main__":
    main()
