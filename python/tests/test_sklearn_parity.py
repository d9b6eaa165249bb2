"""Parity with scikit-learn's lars_path and LassoLarsIC (skipped without python3-sklearn)."""

import numpy as np
import pytest

import cml
from conftest import planted_transitions

sklearn_linear = pytest.importorskip("sklearn.linear_model")
sklearn_preprocessing = pytest.importorskip("sklearn.preprocessing")

# Two LARS implementations on the same well-conditioned problem agree to rounding in the
# steps' linear solves: relative 1e-8 of the coefficient scale leaves room for ~1e4 growth.
PATH_AGREEMENT = 1e-8


def test_lars_path_matches_sklearn():
    rng = np.random.default_rng(5)
    X = rng.normal(size=(200, 12))
    y = X @ np.array([3.0, -2.0, 0, 0, 1.5, 0, 0, 0, 0.5, 0, 0, 0]) + 0.5 * rng.normal(size=200)
    alphas, active, coefs = cml.lars_path(X, y)
    ref_alphas, ref_active, ref_coefs = sklearn_linear.lars_path(X, y, method="lasso")
    assert alphas.shape == ref_alphas.shape
    # The last alpha is 0 up to rounding in both: absolute, relative to the first.
    np.testing.assert_allclose(alphas, ref_alphas, rtol=PATH_AGREEMENT, atol=PATH_AGREEMENT * ref_alphas[0])
    np.testing.assert_allclose(coefs, ref_coefs, rtol=0, atol=PATH_AGREEMENT * np.abs(ref_coefs).max())
    assert sorted(active) == sorted(ref_active)
    # C order, Fortran order and the Gram form give the same path (sums in another order).
    np.testing.assert_allclose(cml.lars_path(np.asfortranarray(X), y)[2], coefs, rtol=0,
                               atol=1e-12 * np.abs(coefs).max())
    gram_alphas, _, gram_coefs = cml.lars_path_gram(X.T @ y, X.T @ X, n_samples=200, yty=y @ y)
    np.testing.assert_allclose(gram_coefs, coefs, rtol=0, atol=1e-12 * np.abs(coefs).max())


@pytest.mark.parametrize("n, k, fit_intercept", [(10, 20, False), (10, 10, False), (30, 30, False),
                                                  (8, 50, False), (5, 5, False), (10, 9, True),
                                                  (10, 12, True)])
def test_wide_and_square_paths_match_sklearn(n, k, fit_intercept):
    """As many or more features than samples: the same knots to the interpolating end."""
    rng = np.random.default_rng(n * 100 + k)
    X, y = rng.normal(size=(n, k)), rng.normal(size=n)
    alphas, active, coefs = cml.lars_path(X, y, fit_intercept=fit_intercept)
    if fit_intercept:
        X, y = X - X.mean(axis=0), y - y.mean()
    ref_alphas, ref_active, ref_coefs = sklearn_linear.lars_path(X, y, method="lasso")
    assert alphas.shape == ref_alphas.shape
    np.testing.assert_allclose(alphas, ref_alphas, rtol=0, atol=PATH_AGREEMENT * ref_alphas[0])
    np.testing.assert_allclose(coefs, ref_coefs, rtol=0,
                               atol=PATH_AGREEMENT * np.abs(ref_coefs).max())
    assert sorted(active) == sorted(ref_active)
    assert np.all(np.diff(alphas) <= 0)


def test_forward_model_matches_lasso_lars_ic():
    S, A, S_next = planted_transitions(2000, noise=0.05)
    model = cml.ForwardModel(criterion="bic-fixed-variance").fit(S, A, S_next)
    Z = np.hstack([S, A])
    psi = sklearn_preprocessing.PolynomialFeatures(2, include_bias=False).fit_transform(Z)
    scaler = sklearn_preprocessing.StandardScaler().fit(psi)
    psi_scaled = scaler.transform(psi)
    for i in range(S_next.shape[1]):
        ref = sklearn_linear.LassoLarsIC(criterion="bic").fit(psi_scaled, S_next[:, i])
        coef = ref.coef_ / scaler.scale_
        intercept = ref.intercept_ - coef @ scaler.mean_
        assert list(model.selected_[i]) == list(np.flatnonzero(ref.coef_)), i
        np.testing.assert_allclose(model.coef_[i], coef, rtol=0, atol=PATH_AGREEMENT * np.abs(coef).max())
        assert model.intercept_[i] == pytest.approx(intercept, abs=PATH_AGREEMENT * abs(intercept) + 1e-12)
        # The same criterion values along the path (sklearn keeps them per knot too).
        path = model.paths_[i]
        np.testing.assert_allclose(path.criterion[: len(ref.criterion_)], ref.criterion_, rtol=1e-9)
