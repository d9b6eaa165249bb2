"""cml.lars_path on its own: the lasso optimality conditions at every knot."""

import numpy as np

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
