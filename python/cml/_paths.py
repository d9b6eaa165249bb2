"""The lasso path of one output, in scikit-learn's lars_path conventions."""

import numpy as np

from . import _cml


def lars_path(X, y, *, fit_intercept=False, max_steps=0, return_path=False):
    """The LARS-lasso path of y (n) on the columns of X (n x k), by the C++ core.

    As scikit-learn's ``lars_path(X, y, method="lasso")``: X and y are used as given
    (no intercept; at most n features active) unless fit_intercept=True centres both (at
    most n - 1). Returns (alphas, active, coefs):
    alphas (n_knots,) with alphas[0] = max_j |x_j^T y| / n, active the features active at
    the end of the path in entry order, coefs (k, n_knots). With return_path=True a fourth
    value, the LarsPath (every knot's active set, RSS, df, the add/drop events, set-aside
    features, the termination). Differences: the path stops by rules relative to the
    data's scale (not at an absolute alpha of 1.19e-7), ties enter at one knot, and
    constant or collinear columns are set aside (listed in LarsPath.set_aside).
    """
    X = np.asarray(X, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    path = _cml.lars_path(X, y, fit_intercept=bool(fit_intercept), max_steps=int(max_steps))
    return _result(path, return_path)


def lars_path_gram(Xy, Gram, *, n_samples, yty, centred=False, max_steps=0,
                   return_path=False):
    """The path from X^T y (k), X^T X (k x k), the sample count and y^T y (for the RSS),
    as scikit-learn's ``lars_path_gram`` (which takes no y^T y). centred=True says that
    the moments are of centred columns and target (a model with an intercept): the active
    set then stops at n_samples - 1 features instead of n_samples."""
    Xy = np.asarray(Xy, dtype=np.float64)
    Gram = np.asarray(Gram, dtype=np.float64)
    path = _cml.lars_path_gram(Xy, Gram, int(n_samples), float(yty), centred=bool(centred),
                               max_steps=int(max_steps))
    return _result(path, return_path)


def _result(path, return_path):
    active = path.active[-1] if len(path) else []
    result = (path.alphas, list(active), path.coefs)
    return result + (path,) if return_path else result
