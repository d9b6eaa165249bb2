"""cml.LassoLarsIC: a drop-in for scikit-learn's LassoLarsIC over the C++ core.

The same parameters, defaults and meanings as sklearn.linear_model.LassoLarsIC (1.2), plus
a 2-D y (every column's path from one shared Gram matrix) and cml's maximum-likelihood
variance criteria. Needs scikit-learn for its estimator protocol (validation, clone,
score); cml imports this module only when cml.LassoLarsIC is first used. See docs/sklearn.md.
"""

import numbers

import numpy as np

from . import _cml

try:
    from sklearn.base import BaseEstimator, RegressorMixin
    from sklearn.utils.validation import check_is_fitted
    _BASES = (RegressorMixin, BaseEstimator)
except ImportError:  # scikit-learn is optional for cml; fit then says that it is needed
    _BASES = ()

# The criterion names accepted, as cml's core names them: scikit-learn's "aic" and "bic"
# fix the noise variance s2; "aic-ml" and "bic-ml" use each knot's own ML variance RSS / N
# (the paper's BIC: N log(RSS / N) + df log N).
CRITERIA = {
    "aic": "aic-fixed-variance",
    "bic": "bic-fixed-variance",
    "aic-ml": "aic",
    "bic-ml": "bic",
}


class LassoLarsIC(*_BASES):
    """Lasso by LARS with the knot chosen by an information criterion, as scikit-learn's
    LassoLarsIC, by cml's C++ core.

    Parameters
    ----------
    criterion : {"aic", "bic", "aic-ml", "bic-ml"}, default="aic"
        "aic" and "bic" as scikit-learn: N log(2 pi s2) + RSS / s2 + c df with the noise
        variance s2 fixed (noise_variance, or least squares on all features), c = 2 or
        log N. "aic-ml" and "bic-ml": N log(RSS / N) + c df (cml's "aic" and "bic").
    fit_intercept : bool, default=True
        Centre X and y (the model's intercept takes one degree of freedom).
    verbose : bool or int, default=False
        Print each output's path length, termination and chosen knot.
    normalize : "deprecated" or False, default="deprecated"
        scikit-learn 1.2's deprecated option; True is not supported (use a StandardScaler).
    precompute : bool or "auto", default="auto"
        Accepted; cml always works on the Gram matrix (a given array is not supported).
    max_iter : int, default=500
        Upper bound on the LARS steps of each path (0: the empty model only).
    eps : float, default=np.finfo(float).eps
        Accepted and checked (> 0), not used: cml's stopping and collinearity rules are
        relative to the data's scale (cml.LarsPath, docs/learning.md).
    copy_X : bool, default=True
        Accepted; X is never written to (float64 input is read in place).
    positive : bool, default=False
        True is not supported (cml's LARS has no sign constraint): NotImplementedError.
    noise_variance : float > 0 or None, default=None
        s2 of "aic" and "bic"; None estimates it as RSS_OLS / (N - rank - fit_intercept),
        which needs n_samples > n_features + fit_intercept.

    Attributes
    ----------
    coef_ : (n_features,) or (n_targets, n_features)
    intercept_ : float or (n_targets,)
    alpha_ : float or (n_targets,), the chosen knot's alpha
    alphas_ : (n_knots,) or a list of them, alpha = max_j |x_j^T r| / N at every knot
    criterion_ : (n_knots,) or a list of them, the criterion at every knot
    noise_variance_ : float or (n_targets,), s2 used (0 for "aic-ml" and "bic-ml")
    n_iter_ : int or a list of them, LARS steps taken
    n_features_in_, feature_names_in_ (when X has string column names)
    """

    def __init__(self, criterion="aic", *, fit_intercept=True, verbose=False,
                 normalize="deprecated", precompute="auto", max_iter=500,
                 eps=np.finfo(float).eps, copy_X=True, positive=False, noise_variance=None):
        self.criterion = criterion
        self.fit_intercept = fit_intercept
        self.verbose = verbose
        self.normalize = normalize
        self.precompute = precompute
        self.max_iter = max_iter
        self.eps = eps
        self.copy_X = copy_X
        self.positive = positive
        self.noise_variance = noise_variance

    def _more_tags(self):
        tags = {"multioutput": True}
        if self._estimates_variance() and self.fit_intercept:
            tags["_xfail_checks"] = {"check_regressor_multioutput": (
                "11 samples of 10 features and an intercept leave no degree of freedom for "
                "the least-squares noise variance of 'aic' and 'bic' (scikit-learn's "
                "LassoLarsIC raises too); 'aic-ml', 'bic-ml' or a noise_variance pass")}
        return tags

    def _estimates_variance(self):
        """Whether the criterion fixes s2 and s2 is to be estimated by least squares."""
        fixed = CRITERIA.get(self.criterion, "").endswith("fixed-variance")
        return fixed and self.noise_variance is None

    def _check_params(self):
        """ValueError for values out of range, NotImplementedError for what cml lacks."""
        if not isinstance(self.criterion, str) or self.criterion not in CRITERIA:
            raise ValueError(f"LassoLarsIC: criterion should be one of {', '.join(CRITERIA)}, "
                             f"got {self.criterion!r}")
        if self.positive:
            raise NotImplementedError("LassoLarsIC: positive=True is not supported: cml's LARS "
                                      "has no sign constraint (use sklearn's LassoLarsIC)")
        if self.normalize not in ("deprecated", False):
            raise NotImplementedError("LassoLarsIC: normalize=True is not supported (deprecated "
                                      "in scikit-learn 1.2): put a StandardScaler before it")
        if not (isinstance(self.precompute, bool) or isinstance(self.precompute, str)
                and self.precompute == "auto"):
            raise NotImplementedError("LassoLarsIC: a precomputed Gram is not supported: cml "
                                      "forms X^T X itself; pass precompute='auto', True or False")
        if not isinstance(self.max_iter, numbers.Integral) or self.max_iter < 0:
            raise ValueError(f"LassoLarsIC: max_iter should be an integer >= 0, "
                             f"got {self.max_iter!r}")
        if not isinstance(self.eps, numbers.Real) or not self.eps > 0:
            raise ValueError(f"LassoLarsIC: eps should be a number > 0, got {self.eps!r}")
        s2 = self.noise_variance
        if s2 is not None and (not isinstance(s2, numbers.Real) or not 0 < s2 < np.inf):
            raise ValueError(f"LassoLarsIC: noise_variance should be None or a finite number "
                             f"> 0, got {s2!r}")

    def fit(self, X, y, copy_X=None):
        """Fits the path of y (n_samples,) or of every column of y (n_samples, n_targets)
        on X (n_samples, n_features), one shared Gram matrix, and chooses each one's knot.
        copy_X is accepted as scikit-learn's (X is never written to). Returns self."""
        if not _BASES:
            raise ImportError("cml.LassoLarsIC needs scikit-learn (Debian: python3-sklearn)")
        self._check_params()
        X, y = self._validate_data(X, y, dtype=np.float64, y_numeric=True, multi_output=True)
        n_samples, n_features = X.shape
        if self._estimates_variance() and n_samples <= n_features + bool(self.fit_intercept):
            raise ValueError(
                f"LassoLarsIC: criterion {self.criterion!r} estimates the noise variance by "
                f"least squares, which needs n_samples > n_features + fit_intercept, got "
                f"n_samples={n_samples} and n_features={n_features}: give noise_variance, or "
                f"use 'aic-ml' or 'bic-ml'")
        Y = y.reshape(n_samples, -1)
        result = _cml.lasso_lars_ic(
            X, Y, bool(self.fit_intercept), CRITERIA[self.criterion],
            None if self.noise_variance is None else float(self.noise_variance),
            int(self.max_iter))
        outputs = result["outputs"]
        if self.verbose:
            for i, out in enumerate(outputs):
                print(f"LassoLarsIC output {i}: {len(out['alphas'])} knots "
                      f"({out['termination']}), chose knot {out['knot']} "
                      f"at alpha {out['alphas'][out['knot']]:.6g}")

        # Per output, and as scikit-learn's scalars and 1-D arrays for a 1-D y.
        first = (lambda values: values[0]) if y.ndim == 1 else (lambda values: values)
        coef = np.array([out["coef"] for out in outputs])
        self.coef_ = first(coef)
        # The means are 0 without an intercept, and so is the intercept.
        self.intercept_ = first(result["mean_y"] - coef @ result["mean_x"])
        self.alpha_ = first(np.array([out["alphas"][out["knot"]] for out in outputs]))
        self.alphas_ = first([out["alphas"] for out in outputs])
        self.criterion_ = first([np.asarray(out["criterion"]) for out in outputs])
        self.noise_variance_ = first(np.array([out["noise_variance"] for out in outputs]))
        self.n_iter_ = first([out["steps"] for out in outputs])
        return self

    def predict(self, X):
        """X @ coef_.T + intercept_: (n_samples,) or (n_samples, n_targets)."""
        check_is_fitted(self)
        X = self._validate_data(X, dtype=np.float64, reset=False)
        return X @ self.coef_.T + self.intercept_
