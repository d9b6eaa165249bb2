"""cml.fit: one call that fits a model of each method on the same C++ code as `cml fit`."""

import numpy as np

from . import _cml
from ._estimator import ForwardModel, _as_2d, _kinds, _names

# LWPR's parameters as cml.fit and `cml fit --lwpr` name them (cml.LwprOptions attributes),
# and the fit's own.
LWPR_PARAMETERS = ("init_D", "init_alpha", "penalty", "w_gen", "w_prune", "prune_wider",
                   "init_lambda", "final_lambda", "tau_lambda", "init_S2", "add_threshold",
                   "update_D", "diag_only", "meta", "meta_rate", "cutoff", "norm_in", "epochs",
                   "seed")


def _lwpr_options(params, Z, num_outputs):
    """LwprOptions from keyword parameters; norm_in "range" (the default): each input's
    range in Z, 1 where it is constant."""
    unknown = sorted(set(params) - set(LWPR_PARAMETERS))
    if unknown:
        raise ValueError(f"lwpr: unknown parameter {unknown[0]!r}; known: "
                         f"{', '.join(LWPR_PARAMETERS)}")
    options = _cml.LwprOptions()
    for name, value in params.items():
        if name not in ("norm_in", "epochs", "seed"):
            setattr(options, name, value)
    norm_in = params.get("norm_in", "range")
    if isinstance(norm_in, str) and norm_in == "range":
        spread = np.ptp(Z, axis=0) if Z.shape[0] else np.ones(Z.shape[1])
        options.norm_in = np.where(spread > 0, spread, 1.0)
    else:
        options.norm_in = np.broadcast_to(np.asarray(norm_in, dtype=np.float64),
                                          (Z.shape[1],)).copy()
    options.validate(Z.shape[1], num_outputs)
    return options


def fit(S, A, S_next, method="lasso", *, state_names=None, action_names=None,
        target_names=None, action_kinds="velocity", **params):
    """Fits a forward model of S_next (n x n_y) from S (n x n_s) and A (n x n_a, or None).

    method "lasso" (the paper's) or "ridge": params are cml.ForwardModel's (degree, basis
    (the feature library, as `cml fit --basis`: "poly:2 + trig(q1):1 * poly:1"), grow (lasso
    only: True or a mapping of cml.GrowthOptions fields), criterion (lasso only),
    standardize, ...); returns the fitted cml.ForwardModel.
    method "lwpr": params are LWPR's (cml.LwprOptions: init_D, init_alpha, w_gen, w_prune,
    update_D, diag_only, meta, ...; norm_in "range" (default: each input's range in the
    data) or a number or one per input), epochs (passes over the rows, default 1) and seed
    (of each epoch's order, default 1), as `cml fit --method lwpr --lwpr ... --seed`;
    returns a cml.LwprModel. Names and action_kinds as in ForwardModel.fit. Either model
    predicts, gives Jacobians, drives cml.Controller, saves (save) and loads (cml.load).
    """
    if method in _cml.FIT_METHODS:
        return ForwardModel(method=method, **params).fit(
            S, A, S_next, state_names=state_names, action_names=action_names,
            target_names=target_names, action_kinds=action_kinds)
    if method != "lwpr":
        raise ValueError(f"method: expected one of {', '.join(_cml.FIT_METHODS)}, lwpr, "
                         f"got {method!r}")
    S = _as_2d(S, "fit: S")
    A = np.empty((S.shape[0], 0)) if A is None else _as_2d(A, "fit: A")
    Y = _as_2d(S_next, "fit: S_next")
    state = _names(state_names, S.shape[1], "s", "state")
    action = _names(action_names, A.shape[1], "a", "action")
    targets = state if target_names is None else [str(n) for n in target_names]
    if S.shape[0] != A.shape[0] or S.shape[0] != Y.shape[0]:
        raise ValueError(f"fit: S, A and S_next: expected arrays with the same number of rows, "
                         f"got {S.shape[0]}, {A.shape[0]} and {Y.shape[0]}")
    Z = np.hstack([S, A])
    lwpr = _cml.Lwpr(Z.shape[1], Y.shape[1], _lwpr_options(params, Z, Y.shape[1]))
    lwpr.fit(Z, Y, int(params.get("epochs", 1)), int(params.get("seed", 1)))
    return _cml.make_lwpr_model(lwpr, Z, Y, state, action, targets,
                                _kinds(action_kinds, len(action)))
