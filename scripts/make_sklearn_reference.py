#!/usr/bin/python3
"""Writes scikit-learn reference results for the LARS-lasso parity tests.

Usage: /usr/bin/python3 scripts/make_sklearn_reference.py [OUT_DIR]
(default OUT_DIR: tests/data/sklearn next to this script's repository root).

Needs Debian's python3-sklearn (1.2.1) and numpy. Each data set is centred (and, like
cml's default, standardized to unit variance with ddof = 0) here, so both sides see the
same problem: scikit-learn gets X and y, cml gets the sufficient statistics G = X^T X,
X^T y, y^T y and N written below. Each file holds:
  name, description, sklearn_version, n_samples, n_features, gram, xty, yty,
  ols_rss (least squares on all columns), rank, n_features_for_variance,
  sklearn_trusted (false where scikit-learn is known to be wrong on this data),
  lars_path: alphas (knots), coefs (knots x features), warnings,
  lasso_lars_ic (when N > k + 1): bic / aic: alpha, coef, alphas, criterion,
  noise_variance.
"""
import json
import pathlib
import sys
import warnings

import numpy as np
import sklearn
from sklearn.linear_model import LassoLarsIC, lars_path
from sklearn.preprocessing import PolynomialFeatures


def standardize(x):
    x = x - x.mean(axis=0)
    return x / x.std(axis=0)


def centre(v):
    return v - v.mean(axis=0)


def random_problem():
    rng = np.random.default_rng(101)
    n, k = 80, 10
    x = rng.standard_normal((n, k)) @ (np.eye(k) + 0.3 * rng.standard_normal((k, k)))
    y = x @ rng.uniform(-2.0, 2.0, k) + 0.5 * rng.standard_normal(n)
    return x, y


def datasets():
    """(name, description, X already centred/standardized, centred y, trusted)."""
    x, y = random_problem()
    yield ("random", "80 x 10 correlated Gaussian columns, dense model, noise 0.5",
           standardize(x), centre(y), True)

    scales = np.logspace(-1.0, 1.0, x.shape[1])
    yield ("random_centred", "the 'random' data centred only, columns scaled 0.1 to 10",
           centre(x * scales), centre(y), True)

    rng = np.random.default_rng(202)
    n = 60
    x = rng.standard_normal((n, 8))
    x[:, 5] = x[:, 0] + 1e-4 * rng.standard_normal(n)
    x[:, 6] = x[:, 1] - x[:, 2] + 1e-5 * rng.standard_normal(n)
    y = x[:, 0] + 2.0 * x[:, 1] - x[:, 3] + 0.5 * x[:, 6] + 0.1 * rng.standard_normal(n)
    yield ("ill_conditioned",
           "60 x 8, column 5 = column 0 + 1e-4 noise, column 6 = column 1 - column 2 + 1e-5 noise",
           standardize(x), centre(y), True)

    # Rows i and i + half mirror each other: symmetric columns repeat, columns 2 and 3
    # swap halves, so the problem is invariant under exchanging features 2 and 3.
    rng = np.random.default_rng(3)
    half = 20

    def mirrored():
        v = rng.standard_normal(half)
        return np.r_[v, v]

    x2 = rng.standard_normal(2 * half)
    x3 = np.r_[x2[half:], x2[:half]]
    x4 = 0.7 * (x2 + x3) + 0.3 * mirrored()
    x0 = mirrored()
    x = np.c_[x0, x0, x2, x3, x4, mirrored()]
    y = 1.0 * x4 - 0.9 * (x2 + x3) + 0.3 * x0 + 0.1 * mirrored()
    yield ("tied_duplicate",
           "40 x 6: column 1 duplicates column 0; columns 2 and 3 tie along the whole path",
           standardize(x), centre(y), False)

    # Two identical independent blocks: every add and drop of the single block happens
    # twice at the same knot (ties at entry, two drops at one step).
    rng = np.random.default_rng(9)
    n1 = 15
    x1 = rng.standard_normal((n1, 4))
    x1[:, 1] += 0.8 * x1[:, 0]
    x1[:, 2] += 0.8 * x1[:, 1]
    y1 = x1 @ rng.uniform(-2.0, 2.0, 4) + 0.3 * rng.standard_normal(n1)
    x1 = standardize(x1)
    y1 = centre(y1)
    zero = np.zeros_like(x1)
    x = np.block([[x1, zero], [zero, x1]])
    y = np.r_[y1, y1]
    yield ("tied_blocks",
           "30 x 8: two copies of one 15 x 4 block with a lasso drop; ties and double drops",
           x, y, False)

    rng = np.random.default_rng(404)
    n, k = 20, 30
    x = rng.standard_normal((n, k))
    beta = np.zeros(k)
    beta[[1, 7, 19]] = [3.0, -2.0, 1.5]
    y = x @ beta + 0.2 * rng.standard_normal(n)
    yield ("wide", "20 x 30 (more features than samples), 3 true features",
           standardize(x), centre(y), True)

    rng = np.random.default_rng(505)
    n = 300
    z = rng.uniform(-1.0, 1.0, (n, 4))
    psi = PolynomialFeatures(degree=2, include_bias=False).fit_transform(z)
    y = 2.0 * z[:, 0] - 1.5 * z[:, 1] * z[:, 2] + 1.0 * z[:, 3] ** 2 + 0.05 * rng.standard_normal(n)
    yield ("planted_poly",
           "300 samples, 4 inputs, degree-2 monomials (14 features), 3 planted terms, noise 0.05",
           standardize(psi), centre(y), True)

    x, y = random_problem()
    yield ("small_scale",
           "the 'random' data with y scaled by 1e-6: scikit-learn cuts its path at alpha < 1.19e-7",
           standardize(x), centre(y) * 1e-6, False)


def run_lars(x, y):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        alphas, _, coefs = lars_path(x, y, method="lasso")
    return {
        "alphas": alphas.tolist(),
        "coefs": coefs.T.tolist(),
        "warnings": sorted({str(w.message).split(",")[0] for w in caught}),
    }


def run_ic(x, y, criterion):
    # scikit-learn 1.2 normalizes nothing by default (normalize=False is deprecated).
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = LassoLarsIC(criterion=criterion).fit(x, y)
    return {
        "alpha": float(model.alpha_),
        "coef": model.coef_.tolist(),
        "alphas": model.alphas_.tolist(),
        "criterion": model.criterion_.tolist(),
        "noise_variance": float(model.noise_variance_),
    }


def main():
    root = pathlib.Path(__file__).resolve().parent.parent
    out_dir = pathlib.Path(sys.argv[1]) if len(sys.argv) > 1 else root / "tests/data/sklearn"
    out_dir.mkdir(parents=True, exist_ok=True)
    for name, description, x, y, trusted in datasets():
        n, k = x.shape
        coef_ols, _, rank, _ = np.linalg.lstsq(x, y, rcond=None)
        record = {
            "name": name,
            "description": description,
            "sklearn_version": sklearn.__version__,
            "n_samples": n,
            "n_features": k,
            "gram": (x.T @ x).tolist(),
            "xty": (x.T @ y).tolist(),
            "yty": float(y @ y),
            "ols_rss": float(np.sum((y - x @ coef_ols) ** 2)),
            "rank": int(rank),
            "sklearn_trusted": trusted,
            "lars_path": run_lars(x, y),
        }
        if n > k + 1:
            record["lasso_lars_ic"] = {c: run_ic(x, y, c) for c in ("bic", "aic")}
        path = out_dir / f"{name}.json"
        path.write_text(json.dumps(record, indent=1) + "\n")
        print(f"{path}: {len(record['lars_path']['alphas'])} knots")


if __name__ == "__main__":
    main()
