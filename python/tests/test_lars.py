"""cml.lars_path on its own: the lasso optimality conditions at every knot, and exact paths."""

import json
from pathlib import Path

import numpy as np
import pytest

import cml

# |c_j| = N alpha on the active set up to rounding of the correlations (sums of 300
# products of O(1) numbers): 1e-9 relative to the initial maximum correlation.
KKT = 1e-9


def test_every_knot_satisfies_the_lasso_conditions():
    rng = np.random.default_rng(9)
    X = rng.normal(size=(300, 15))
    y = X[:, :4] @ np.array([2.0, -1.0, 0.5, 0.25]) + 0.3 * rng.normal(size=300)
    alphas, active, coefs, path = cml.lars_path(X, y, return_path=True)
    n = X.shape[0]
    scale = np.abs(X.T @ y).max()
    for knot in range(1, len(alphas)):
        c = X.T @ (y - X @ coefs[:, knot])
        on = path.active[knot]
        np.testing.assert_allclose(np.abs(c[on]), n * alphas[knot], rtol=0, atol=KKT * scale)
        assert np.all(np.abs(c) <= n * alphas[knot] + KKT * scale)
        # Signs where the correlation is above rounding (at the least-squares end c ~ 0).
        signed = (coefs[:, knot] != 0) & (np.abs(c) > KKT * scale)
        assert np.all(np.sign(coefs[signed, knot]) == np.sign(c[signed]))
    assert path.termination == "all-entered"
    assert sorted(active) == list(range(15))
    np.testing.assert_allclose(path.rss, [np.sum((y - X @ coefs[:, k]) ** 2) for k in range(len(alphas))],
                               rtol=1e-9)


def test_fit_intercept_centres_the_columns():
    rng = np.random.default_rng(2)
    X = rng.normal(size=(100, 5)) + 10.0
    y = X[:, 0] - X[:, 1] + 3.0 + 0.1 * rng.normal(size=100)
    centred = cml.lars_path(X - X.mean(axis=0), y - y.mean())
    with_intercept = cml.lars_path(X, y, fit_intercept=True)
    # The same path up to rounding of the centring (the last alpha is ~0: absolute).
    np.testing.assert_allclose(with_intercept[0], centred[0], rtol=0, atol=1e-9 * centred[0][0])
    np.testing.assert_allclose(with_intercept[2], centred[2], rtol=0, atol=1e-9)


def test_constant_columns_are_set_aside():
    rng = np.random.default_rng(4)
    X = np.hstack([rng.normal(size=(50, 3)), np.zeros((50, 1))])
    y = X[:, 0] + 0.1 * rng.normal(size=50)
    *_, path = cml.lars_path(X, y, return_path=True)
    assert path.set_aside == [(3, "constant")]


# Knots of a path in exact rational arithmetic (scripts/make_exact_lars_reference.py), to
# the rounding of a few small, well-conditioned solves.
EXACT = 1e-10
EXACT_DATA = Path(__file__).resolve().parents[2] / "tests" / "data" / "lars_exact"


@pytest.mark.parametrize("name", ["r_5x5", "int_8x30_u", "int_7x20_c"])
def test_wide_and_square_paths_match_exact_arithmetic(name):
    """R's lars on scikit-learn's 5 x 5 design, and wide designs with and without an
    intercept: every knot, through drops and re-entries, to the interpolating fit."""
    ref = json.loads((EXACT_DATA / f"{name}.json").read_text())
    X, y = np.array(ref["x"]), np.array(ref["y"])
    alphas, _, coefs, path = cml.lars_path(X, y, fit_intercept=ref["intercept"], return_path=True)
    knots = ref["knots"]
    assert len(alphas) == len(knots)
    assert [list(a) for a in path.active] == [k["active"] for k in knots]
    expected = np.array([k["coefficients"] for k in knots]).T
    np.testing.assert_allclose(coefs, expected, rtol=0, atol=EXACT * np.abs(expected).max())
    np.testing.assert_allclose(alphas, [k["alpha"] for k in knots], rtol=0, atol=EXACT * alphas[0])
    assert np.all(np.diff(alphas) <= 0)
    # The same moments through lars_path_gram, declared centred where they are.
    if ref["intercept"]:
        X, y = X - X.mean(axis=0), y - y.mean()
    gram_coefs = cml.lars_path_gram(X.T @ y, X.T @ X, n_samples=len(y), yty=y @ y,
                                    centred=ref["intercept"])[2]
    np.testing.assert_allclose(gram_coefs, expected, rtol=0, atol=EXACT * np.abs(expected).max())
