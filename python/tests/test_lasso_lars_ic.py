"""cml.LassoLarsIC against scikit-learn's LassoLarsIC (skipped without python3-sklearn)."""

import json
import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest

import cml

sklearn_linear = pytest.importorskip("sklearn.linear_model")
from sklearn.model_selection import GridSearchCV  # noqa: E402 (after the importorskip)
from sklearn.pipeline import make_pipeline  # noqa: E402
from sklearn.preprocessing import PolynomialFeatures, StandardScaler  # noqa: E402
from sklearn.utils.estimator_checks import parametrize_with_checks  # noqa: E402

DATA = pathlib.Path(__file__).resolve().parents[2] / "tests" / "data" / "sklearn"

# Two LARS implementations on one well-conditioned problem agree to rounding in the steps'
# linear solves: relative 1e-8 of the coefficient scale leaves room for ~1e4 growth.
PATH_AGREEMENT = 1e-8
# The criterion N log(2 pi s2) + RSS / s2 + c df: scikit-learn's RSS from the residuals,
# ours from the moments, differ by rounding of y^T y (a few eps relative), divided by s2.
CRITERION_AGREEMENT = 1e-9
# The reference's problem rebuilt from its moments: rounding of the Gram amplified by its
# condition, with a safety factor of 10 for the steps (as tests/core/sklearn_parity_test.cc).
SAFETY = 10.0
EPS = np.finfo(float).eps


@parametrize_with_checks([cml.LassoLarsIC(), cml.LassoLarsIC(criterion="bic-ml"),
                          cml.LassoLarsIC(criterion="bic", fit_intercept=False)])
def test_sklearn_check_estimator(estimator, check):
    check(estimator)


def random_problem(seed, n=150, k=12, offset=3.0):
    """A well-conditioned dense Gaussian design, half the coefficients planted, noise 0.5."""
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, k)) + rng.uniform(-2.0, 2.0, k)
    beta = rng.uniform(-2.0, 2.0, k) * (rng.random(k) < 0.5)
    return X, X @ beta + offset + 0.5 * rng.normal(size=n)


def expect_same_fit(ours, theirs, scale):
    """Every fitted attribute scikit-learn has, to PATH_AGREEMENT of the problem's scale."""
    assert ours.alphas_.shape == theirs.alphas_.shape
    np.testing.assert_allclose(ours.alphas_, theirs.alphas_, rtol=0,
                               atol=PATH_AGREEMENT * theirs.alphas_[0])
    assert ours.alpha_ == pytest.approx(theirs.alpha_, abs=PATH_AGREEMENT * theirs.alphas_[0])
    np.testing.assert_allclose(ours.coef_, theirs.coef_, rtol=0, atol=PATH_AGREEMENT * scale)
    assert ours.intercept_ == pytest.approx(theirs.intercept_, abs=PATH_AGREEMENT * scale)
    assert ours.noise_variance_ == pytest.approx(theirs.noise_variance_, rel=CRITERION_AGREEMENT)
    np.testing.assert_allclose(ours.criterion_, theirs.criterion_, rtol=CRITERION_AGREEMENT)
    assert ours.n_features_in_ == theirs.n_features_in_


@pytest.mark.parametrize("criterion", ["aic", "bic"])
@pytest.mark.parametrize("fit_intercept", [True, False])
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_matches_sklearn_on_random_problems(criterion, fit_intercept, seed):
    X, y = random_problem(seed)
    ours = cml.LassoLarsIC(criterion, fit_intercept=fit_intercept).fit(X, y)
    theirs = sklearn_linear.LassoLarsIC(criterion=criterion, fit_intercept=fit_intercept).fit(X, y)
    expect_same_fit(ours, theirs, np.abs(theirs.coef_).max() + abs(theirs.intercept_))
    np.testing.assert_allclose(ours.predict(X), theirs.predict(X), rtol=0,
                               atol=PATH_AGREEMENT * np.abs(y).max())
    assert ours.score(X, y) == pytest.approx(theirs.score(X, y), abs=PATH_AGREEMENT)


def test_given_noise_variance_matches_sklearn_also_when_wide():
    """A known s2 needs no least-squares fit: 30 samples, 40 features, both sides agree."""
    rng = np.random.default_rng(9)
    X = rng.normal(size=(30, 40))
    y = 2.0 * X[:, 3] - X[:, 17] + 0.3 * rng.normal(size=30)
    for criterion in ("aic", "bic"):
        ours = cml.LassoLarsIC(criterion, noise_variance=0.09).fit(X, y)
        theirs = sklearn_linear.LassoLarsIC(criterion=criterion, noise_variance=0.09).fit(X, y)
        expect_same_fit(ours, theirs, np.abs(theirs.coef_).max())
        assert ours.noise_variance_ == 0.09
    with pytest.raises(ValueError, match="noise_variance"):
        cml.LassoLarsIC("bic").fit(X, y)


def design_from_moments(reference):
    """Centred X (N x k) and y with the reference's X^T X, X^T y, y^T y and N: the rows of a
    square root of the augmented Gram, mirrored (zero column means), padded with zero rows."""
    gram, xty = np.array(reference["gram"]), np.array(reference["xty"])
    augmented = np.block([[gram, xty[:, None]], [xty[None, :], np.array([[reference["yty"]]])]])
    w, v = np.linalg.eigh(augmented)
    root = np.sqrt(np.clip(w, 0.0, None))[:, None] * v.T
    rows = np.vstack([root, -root]) / np.sqrt(2.0)
    z = np.vstack([rows, np.zeros((reference["n_samples"] - rows.shape[0], rows.shape[1]))])
    return z[:, :-1], z[:, -1], np.linalg.cond(gram)


@pytest.mark.parametrize("name", ["random", "random_centred", "ill_conditioned", "planted_poly"])
def test_matches_the_parity_references(name):
    """The data sets of tests/data/sklearn where scikit-learn is right, both criteria."""
    reference = json.loads((DATA / f"{name}.json").read_text())
    X, y, condition = design_from_moments(reference)
    for criterion in ("aic", "bic"):
        theirs = reference["lasso_lars_ic"][criterion]
        ours = cml.LassoLarsIC(criterion).fit(X, y)
        alphas = np.array(theirs["alphas"])
        coef = np.array(theirs["coef"])
        tolerance = SAFETY * EPS * condition
        # scikit-learn may end its path at its alpha cut (ill_conditioned: 10 of 13 knots):
        # the knots it has.
        knots = len(alphas)
        assert len(ours.alphas_) >= knots
        np.testing.assert_allclose(ours.alphas_[:knots], alphas, rtol=0,
                                   atol=tolerance * alphas[0])
        np.testing.assert_allclose(ours.coef_, coef, rtol=0,
                                   atol=tolerance * (1.0 + np.abs(coef).max()))
        assert np.argmin(ours.criterion_) == np.argmin(theirs["criterion"])
        np.testing.assert_allclose(ours.criterion_[:knots], theirs["criterion"],
                                   rtol=max(tolerance, CRITERION_AGREEMENT))
        assert ours.noise_variance_ == pytest.approx(theirs["noise_variance"], rel=tolerance)
        assert ours.intercept_ == pytest.approx(0.0, abs=tolerance * (1.0 + np.abs(y).max()))


def test_small_scale_is_the_unit_problem_scaled_where_sklearn_cuts_its_path():
    """y scaled by 1e-6: scikit-learn stops at alpha 1.19e-7 and misses knots; cml's fit
    is the unit-scale fit times 1e-6, knot for knot (its reference is not trusted)."""
    small = json.loads((DATA / "small_scale.json").read_text())
    unit = json.loads((DATA / "random.json").read_text())
    X, y, condition = design_from_moments(unit)
    for criterion in ("aic", "bic"):
        ours_unit = cml.LassoLarsIC(criterion).fit(X, y)
        ours_small = cml.LassoLarsIC(criterion).fit(X, 1e-6 * y)
        assert len(small["lasso_lars_ic"][criterion]["alphas"]) < len(ours_small.alphas_)
        tolerance = SAFETY * EPS * condition
        np.testing.assert_allclose(ours_small.alphas_, 1e-6 * ours_unit.alphas_, rtol=0,
                                   atol=1e-6 * tolerance * ours_unit.alphas_[0])
        np.testing.assert_allclose(ours_small.coef_, 1e-6 * ours_unit.coef_, rtol=0,
                                   atol=1e-6 * tolerance * np.abs(ours_unit.coef_).max())
        assert np.argmin(ours_small.criterion_) == np.argmin(ours_unit.criterion_)


def test_tied_blocks_enter_together_and_the_choice_satisfies_kkt():
    """Two identical blocks (features j and j + 4 tie along the whole path; scikit-learn's
    reference is not trusted there): cml adds each tied pair at one knot (no zero-length
    steps), and the chosen coefficients satisfy the lasso optimality conditions at alpha_
    with the two halves equal."""
    X, y, condition = design_from_moments(json.loads((DATA / "tied_blocks.json").read_text()))
    n = X.shape[0]
    for criterion in ("aic", "bic", "bic-ml"):
        ours = cml.LassoLarsIC(criterion).fit(X, y)
        assert np.all(np.diff(ours.alphas_) < 0)
        b = ours.coef_
        correlation = X.T @ (y - X @ b) / n
        tolerance = SAFETY * EPS * condition * ours.alphas_[0]
        assert np.all(np.abs(correlation) <= ours.alpha_ + tolerance)
        active = b != 0
        np.testing.assert_allclose(correlation[active], ours.alpha_ * np.sign(b[active]),
                                   rtol=0, atol=tolerance)
        np.testing.assert_allclose(b[:4], b[4:], rtol=0, atol=tolerance)


def test_import_cml_leaves_sklearn_alone_until_used():
    """import cml does not import scikit-learn (seconds); without it fit says what is needed."""
    code = ("import sys, cml\n"
            "assert 'sklearn' not in sys.modules\n"
            "sys.modules['sklearn'] = None\n"
            "try:\n"
            "    cml.LassoLarsIC().fit([[0.0], [1.0], [2.0]], [0.0, 1.0, 2.0])\n"
            "except ImportError as e:\n"
            "    print(e)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=dict(os.environ), check=True).stdout
    assert "needs scikit-learn" in out


@pytest.mark.parametrize("fit_intercept", [True, False])
def test_ml_criteria_follow_the_papers_formula_on_the_cml_path(fit_intercept):
    """'bic-ml' and 'aic-ml': N log(RSS / N) + c df at every knot of cml.lars_path's path,
    +inf where no residual degree of freedom is left, the first minimum chosen."""
    X, y = random_problem(4, n=60, k=10)
    n = X.shape[0]
    _, _, coefs, path = cml.lars_path(X, y, fit_intercept=fit_intercept, return_path=True)
    rss, df = np.array(path.rss), np.array(path.df)
    for name, penalty in (("bic-ml", np.log(n)), ("aic-ml", 2.0)):
        ours = cml.LassoLarsIC(name, fit_intercept=fit_intercept).fit(X, y)
        np.testing.assert_allclose(ours.criterion_, n * np.log(rss / n) + penalty * df,
                                   rtol=1e-12)
        # X^T X summed in another order than lars_path's: rounding only.
        chosen = coefs[:, np.argmin(ours.criterion_)]
        np.testing.assert_allclose(ours.coef_, chosen, rtol=0, atol=1e-12 * np.abs(chosen).max())
        assert ours.noise_variance_ == 0.0


def test_two_dimensional_y_equals_one_fit_per_column():
    """One shared Gram for every column: the same paths as column-by-column fits."""
    X, y0 = random_problem(5)
    _, y1 = random_problem(6)
    Y = np.column_stack([y0, y1, -2.0 * y0])
    both = cml.LassoLarsIC("bic").fit(X, Y)
    assert both.coef_.shape == (3, X.shape[1])
    assert both.predict(X).shape == Y.shape
    for i in range(3):
        one = cml.LassoLarsIC("bic").fit(X, Y[:, i])
        scale = np.abs(one.coef_).max()
        np.testing.assert_allclose(both.coef_[i], one.coef_, rtol=0, atol=1e-12 * scale)
        assert both.intercept_[i] == pytest.approx(one.intercept_, abs=1e-12 * abs(one.intercept_))
        np.testing.assert_allclose(both.alphas_[i], one.alphas_, rtol=1e-12)
        np.testing.assert_allclose(both.criterion_[i], one.criterion_, rtol=1e-12)
        assert both.alpha_[i] == pytest.approx(one.alpha_, rel=1e-12)
        assert both.noise_variance_[i] == pytest.approx(one.noise_variance_, rel=1e-12)


def test_pipeline_and_grid_search_match_sklearn():
    """PolynomialFeatures -> StandardScaler -> LassoLarsIC, and a grid over the criteria."""
    rng = np.random.default_rng(8)
    Z = rng.uniform(-1.0, 1.0, size=(400, 4))
    y = 2.0 * Z[:, 0] - 1.5 * Z[:, 1] * Z[:, 2] + Z[:, 3] ** 2 + 0.05 * rng.normal(size=400)

    def pipeline(regressor):
        return make_pipeline(PolynomialFeatures(2, include_bias=False), StandardScaler(),
                             regressor).fit(Z, y)

    ours = pipeline(cml.LassoLarsIC("bic"))
    theirs = pipeline(sklearn_linear.LassoLarsIC(criterion="bic"))
    np.testing.assert_allclose(ours.predict(Z), theirs.predict(Z), rtol=0,
                               atol=PATH_AGREEMENT * np.abs(y).max())
    grid = GridSearchCV(make_pipeline(PolynomialFeatures(2), StandardScaler(),
                                      cml.LassoLarsIC()),
                        {"lassolarsic__criterion": ["aic", "bic", "aic-ml", "bic-ml"]}, cv=3)
    grid.fit(Z, y)
    assert grid.best_params_["lassolarsic__criterion"] in cml._lasso_lars_ic.CRITERIA
    # Three planted terms and noise 0.05: every criterion explains nearly all the variance.
    assert grid.best_score_ > 0.99


def test_unsupported_and_bad_parameters_say_why():
    X, y = random_problem(7, n=40, k=5)
    with pytest.raises(NotImplementedError, match="positive=True"):
        cml.LassoLarsIC(positive=True).fit(X, y)
    with pytest.raises(NotImplementedError, match="normalize"):
        cml.LassoLarsIC(normalize=True).fit(X, y)
    with pytest.raises(NotImplementedError, match="precomputed Gram"):
        cml.LassoLarsIC(precompute=X.T @ X).fit(X, y)
    for params, match in (({"criterion": "BIC"}, "criterion should be one of"),
                          ({"max_iter": -1}, "max_iter"), ({"eps": 0.0}, "eps"),
                          ({"noise_variance": 0.0}, "noise_variance"),
                          ({"noise_variance": np.nan}, "noise_variance")):
        with pytest.raises(ValueError, match=match):
            cml.LassoLarsIC(**params).fit(X, y)
    # sklearn's rule for the estimated variance: n_samples > n_features + fit_intercept.
    with pytest.raises(ValueError, match="n_samples=6 and n_features=5"):
        cml.LassoLarsIC().fit(X[:6], y[:6])
    cml.LassoLarsIC(fit_intercept=False).fit(X[:6], y[:6])


def test_max_iter_bounds_the_path_and_verbose_reports(capsys):
    X, y = random_problem(3)
    empty = cml.LassoLarsIC("bic", max_iter=0).fit(X, y)
    assert len(empty.alphas_) == 1 and not empty.coef_.any() and empty.n_iter_ == 0
    assert empty.intercept_ == pytest.approx(y.mean())
    short = cml.LassoLarsIC("bic", max_iter=2, verbose=True).fit(X, y)
    assert len(short.alphas_) == 3 and short.n_iter_ == 2
    np.testing.assert_allclose(short.alphas_,
                               cml.LassoLarsIC("bic").fit(X, y).alphas_[:3], rtol=1e-12)
    assert "3 knots (max-steps)" in capsys.readouterr().out
