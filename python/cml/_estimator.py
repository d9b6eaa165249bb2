"""The forward model estimator over the C++ core (the compiled module _cml), following
scikit-learn's conventions where its fit(S, A, S_next) allows (docs/python.md says which).

Arrays are read in place: float64 input of any layout reaches the C++ code without a copy
(other dtypes are converted once). See docs/python.md for the rules.
"""

import os
import tempfile
from collections.abc import Mapping

import numpy as np

from . import _cml

_PARAMS = ("method", "degree", "basis", "grow", "criterion", "standardize", "target_mode",
           "max_steps", "compute_paths", "keep_constant_inputs")

# cml.GrowthOptions' fields, the keys of ForwardModel's grow when it is a mapping.
GROW_OPTIONS = ("max_rounds", "features_per_round", "max_features", "max_candidates",
                "min_improvement")


class NotFittedError(ValueError, AttributeError):
    """A method that needs a fitted model was called before fit (as scikit-learn's)."""


def _as_float_array(x, name):
    """x as a float64 array without copying float64 input; ValueError for non-numbers."""
    try:
        return np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{name}: expected numbers, got {type(x).__name__} ({error})") from None


def _as_2d(x, name):
    array = _as_float_array(x, name)
    if array.ndim != 2:
        raise ValueError(f"{name}: expected a 2-D array (rows x columns), got shape {array.shape}")
    return array


def _names(names, count, prefix, what):
    """Column names given, or prefix0, prefix1, ... when None."""
    if names is None:
        return [f"{prefix}{i}" for i in range(count)]
    names = [str(n) for n in names]
    if len(names) != count:
        raise ValueError(f"fit: expected {count} {what} names (one per column), got {len(names)}")
    return names


def _kinds(kinds, count):
    """Action kinds: one string for every action, or one per action."""
    if isinstance(kinds, str):
        return [kinds] * count
    kinds = [str(k) for k in kinds]
    if len(kinds) != count:
        raise ValueError(f"fit: expected one action kind, or {count} (one per action), "
                         f"got {len(kinds)}")
    return kinds


def _table_to_csv(table, path):
    """Writes a table (mapping of names to 1-D arrays, structured array, DataFrame) as CSV."""
    if getattr(getattr(table, "dtype", None), "names", None):
        names = list(table.dtype.names)
        columns = [table[n] for n in names]
    elif hasattr(table, "columns") and hasattr(table, "to_numpy"):
        names = [str(c) for c in table.columns]
        columns = [table[c].to_numpy() for c in table.columns]
    elif isinstance(table, Mapping):
        names = [str(n) for n in table.keys()]
        columns = list(table.values())
    else:
        raise ValueError("fit_log: expected a CSV path, a mapping of column names to 1-D arrays, "
                         f"a structured array or a DataFrame, got {type(table).__name__}")
    for name in names:
        if not name or any(c in name for c in ",\r\n\""):
            raise ValueError(f"fit_log: column name {name!r} cannot be written to a CSV header")
    arrays = [_as_float_array(c, f"fit_log: column '{n}'") for n, c in zip(names, columns)]
    for name, array in zip(names, arrays):
        if array.ndim != 1 or array.shape[0] != arrays[0].shape[0]:
            raise ValueError(f"fit_log: column '{name}' has shape {array.shape}, expected "
                             f"({arrays[0].shape[0]},) like '{names[0]}'")
    # 17 significant digits read back as the same doubles.
    np.savetxt(path, np.column_stack(arrays), delimiter=",", header=",".join(names),
               comments="", fmt="%.17g")


class ForwardModel:
    """A forward model s_{t+1} = W psi(s_t, a_t) + b + eps linear in polynomial features,
    fitted on shared sufficient statistics: by default (method "lasso", the paper's) sparse,
    by the LARS-lasso path of every output and one knot per output chosen by an information
    criterion; with method "ridge" every feature, shrunk by a penalty per output chosen by
    generalized cross-validation (alpha_ the penalties, df_ their degrees of freedom).

    Parameters
    ----------
    method : "lasso" (the paper's) or "ridge".
    degree : int, polynomial degree of the features psi (all monomials of degree 1..d), the
        library when basis is None.
    basis : the feature library's specification (docs/learning.md, "Feature libraries"), as
        `cml fit --basis`: "poly:2 + trig(q1,q2):1 * poly:1", say; None: "poly:<degree>".
    grow : False; True (or a mapping of cml.GrowthOptions fields: max_rounds,
        features_per_round, max_features, max_candidates, min_improvement) grows the library
        from basis by products of the selected features while the criterion improves, as
        `cml fit --grow` (lasso only); the rounds are in growth_ and fit_summary_.growth.
    criterion : the lasso's: "bic" (the paper's), "bic-fixed-variance" (scikit-learn's
        LassoLarsIC), "aic", "aic-fixed-variance", or "ols" (no selection). Only the
        default "bic" with ridge.
    standardize : standardize feature columns before LARS (coefficients are reported in
        original units either way).
    target_mode : "next" predicts s_{t+1}; "delta" fits s_{t+1} - s_t (predictions are
        still next values).
    max_steps : upper bound on LARS steps per output; 0 means 8 k.
    compute_paths : keep every output's whole path in paths_ (from the fit's own LARS runs;
        the lasso's: ignored by ridge, whose paths_ is None).
    keep_constant_inputs : keep inputs that are constant in the data as inputs with zero
        coefficients (and the targets of constant states, predicted as the constant), so
        that the model's inputs are the names given to fit whatever the data; default: set
        them aside (dropped_), as the paper ignores state variables that remain constant.
    """

    def __init__(self, method="lasso", degree=2, basis=None, grow=False, criterion="bic",
                 standardize=True, target_mode="next", max_steps=0, compute_paths=True,
                 keep_constant_inputs=False):
        self.method = method
        self.degree = degree
        self.basis = basis
        self.grow = grow
        self.criterion = criterion
        self.standardize = standardize
        self.target_mode = target_mode
        self.max_steps = max_steps
        self.compute_paths = compute_paths
        self.keep_constant_inputs = keep_constant_inputs

    # scikit-learn's parameter protocol (sklearn.base.clone; not GridSearchCV or Pipeline,
    # which need fit(X, y)).
    def get_params(self, deep=True):
        return {name: getattr(self, name) for name in _PARAMS}

    def set_params(self, **params):
        for name, value in params.items():
            if name not in _PARAMS:
                raise ValueError(f"Invalid parameter {name!r} for estimator ForwardModel; "
                                 f"valid parameters: {', '.join(_PARAMS)}")
            setattr(self, name, value)
        return self

    def __repr__(self):
        args = ", ".join(f"{k}={v!r}" for k, v in self.get_params().items())
        return f"ForwardModel({args})"

    def _options(self, action_kinds, count):
        """The C++ FitOptions of these parameters, and the action kinds of count actions."""
        if str(self.method) == "lwpr":
            raise ValueError("method: lwpr is no feature model: fit it with "
                             "cml.fit(S, A, S_next, method=\"lwpr\", ...)")
        if str(self.method) != "lasso" and str(self.criterion) != "bic":
            raise ValueError(f"criterion applies to method lasso only, not to method "
                             f"{self.method} (got criterion {self.criterion!r})")
        options = _cml.FitOptions()
        options.method = str(self.method)
        options.degree = int(self.degree)
        options.basis = "" if self.basis is None else str(self.basis)
        options.criterion = str(self.criterion)
        options.standardize = bool(self.standardize)
        options.target_mode = str(self.target_mode)
        options.max_steps = int(self.max_steps)
        options.keep_constant_inputs = bool(self.keep_constant_inputs)
        options.action_kinds = _kinds(action_kinds, count)
        options.validate()
        return options

    def _growth(self):
        """cml.GrowthOptions of grow, or None when the library is not grown."""
        if self.grow is False or self.grow is None:
            return None
        if str(self.method) != "lasso":
            raise ValueError(f"grow applies to method lasso only, not to method {self.method}")
        growth = _cml.GrowthOptions()
        if isinstance(self.grow, Mapping):
            unknown = sorted(set(self.grow) - set(GROW_OPTIONS))
            if unknown:
                raise ValueError(f"grow: unknown option {unknown[0]!r}; known: "
                                 f"{', '.join(GROW_OPTIONS)}")
            for name, value in self.grow.items():
                setattr(growth, name, value)
        elif self.grow is not True:
            raise ValueError(f"grow: expected False, True or a mapping of "
                             f"{', '.join(GROW_OPTIONS)}, got {self.grow!r}")
        growth.validate()
        return growth

    def fit(self, S, A, S_next, *, state_names=None, action_names=None, target_names=None,
            action_kinds="velocity"):
        """Fits from transitions: S (n x n_s), A (n x n_a, or None), S_next (n x n_y).

        Without target_names the outputs are the state variables (S_next has n_s columns).
        Names default to s0, s1, ... and a0, a1, ... action_kinds: what the actions are to the
        plant, one for all or one per action, "velocity" (a reference the plant integrates)
        or "torque" (a level the plant settles under); the controller's defaults follow.
        """
        S = _as_2d(S, "fit: S")
        A = np.empty((S.shape[0], 0)) if A is None else _as_2d(A, "fit: A")
        Y = _as_2d(S_next, "fit: S_next")
        state = _names(state_names, S.shape[1], "s", "state")
        action = _names(action_names, A.shape[1], "a", "action")
        targets = state if target_names is None else [str(n) for n in target_names]
        options = self._options(action_kinds, len(action))
        growth = self._growth()
        if growth is not None:
            model, summary = _cml.grow_basis(S, A, Y, state, action, targets, options, growth)
            paths = None
        else:
            model, summary, paths = _cml.fit(S, A, Y, state, action, targets, options,
                                             with_paths=self._with_paths())
        self._set_fitted(model, summary, paths, state, action)
        return self

    def fit_log(self, log, state, action=(), targets=None, action_kinds="velocity",
                gap_ratio=1.5):
        """Fits from a log as `cml fit` does: a CSV path, or a table with column names
        (a mapping of names to 1-D arrays, a structured array, a DataFrame), whose rows are
        control steps; transitions are consecutive rows of one episode (column "episode"),
        or explicit "<name>_next" / targets columns. Read statistics go to log_info_.
        Errors about a table name it "<table>", its lines counted in its CSV form (the
        header is line 1). action_kinds as in fit. With a column "t", a step longer than
        gap_ratio times the log's nominal step (or one that does not advance t) splits the
        episode (0: never); log_info_["time_steps"] has the steps and the gaps."""
        state = [str(n) for n in state]
        action = [str(n) for n in action]
        targets = [] if targets is None else [str(n) for n in targets]
        options = dict(options=self._options(action_kinds, len(action)), gap_ratio=gap_ratio)
        growth = self._growth()

        def run(path):
            if growth is None:
                return _cml.fit_log(path, state, action, targets, with_paths=self._with_paths(),
                                    **options)
            model, summary, info = _cml.grow_basis_log(path, state, action, targets,
                                                       growth=growth, **options)
            return model, summary, None, info

        if isinstance(log, (str, os.PathLike)):
            model, summary, paths, info = run(os.fspath(log))
        else:
            with tempfile.TemporaryDirectory(prefix="cml-") as folder:
                path = os.path.join(folder, "log.csv")
                _table_to_csv(log, path)
                try:
                    model, summary, paths, info = run(path)
                except ValueError as error:
                    # Name the table, not the temporary CSV it was written to.
                    raise ValueError(str(error).replace(path, "<table>")) from None
        self._set_fitted(model, summary, paths, state, action)
        self.log_info_ = info
        return self

    def _with_paths(self):
        """Whether the fit keeps its paths: the lasso's, when asked."""
        return bool(self.compute_paths) and str(self.method) == "lasso"

    def _set_fitted(self, model, summary, paths, state_in, action_in):
        """The fitted attributes, from the C++ model (coef_ and intercept_ are views of it)
        and the fit's summary (None for a model file without one: those attributes are
        then NaN or None)."""
        if not isinstance(model, _cml.FeatureModel):
            raise ValueError(f"cml.ForwardModel holds feature models; this model is of kind "
                             f"{model.kind!r}: use it as a cml.Model")
        self.model_ = model
        self.fit_summary_ = summary
        self.state_names_in_ = list(state_in)
        self.action_names_in_ = list(action_in)
        self.state_names_ = model.state
        self.action_names_ = model.action
        self.action_kinds_ = model.action_kinds
        self.output_names_ = model.output_names
        self.dropped_ = summary.dropped if summary else []
        self.feature_names_ = model.feature_names
        self.basis_ = model.basis
        self.powers_ = model.powers
        self.growth_ = list(summary.growth) if summary and summary.growth else None
        self.coef_ = model.W
        self.intercept_ = model.b
        self.noise_covariance_ = model.noise_covariance
        self.selected_ = [np.asarray(o.selected, dtype=np.intp) for o in model.outputs]
        fits = summary.outputs if summary else []
        unknown = np.full(len(self.output_names_), np.nan)
        self.alpha_ = np.array([o.alpha for o in fits]) if fits else unknown
        self.df_ = np.array([o.df for o in fits]) if fits else unknown
        self.criterion_value_ = np.array([o.criterion_value for o in fits]) if fits else unknown
        self.rss_ = np.array([o.rss for o in fits]) if fits else unknown
        self.r2_ = np.array([o.r2 for o in fits]) if fits else unknown
        self.n_samples_ = summary.samples if summary else None
        self.timing_ = summary.timing if summary else None
        self.paths_ = list(paths) if paths else None
        self._state_columns = [self.state_names_in_.index(n) for n in self.state_names_]
        self._action_columns = [self.action_names_in_.index(n) for n in self.action_names_]

    def _check_fitted(self):
        if not hasattr(self, "model_"):
            raise NotFittedError("This ForwardModel is not fitted yet: call fit, fit_log or cml.load first")

    def _inputs(self, S, A, what):
        """S and A as 2-D arrays in the model's input order; whether the input was one row.

        Columns of inputs the fit set aside as constant are left out (a copy) when S or A
        has one column per name given to fit."""
        self._check_fitted()
        S = _as_float_array(S, f"{what}: S")
        single = S.ndim == 1
        if single:
            S = S[np.newaxis, :]
        if A is None:
            A = np.empty((S.shape[0], 0))
        else:
            A = _as_float_array(A, f"{what}: A")
            if A.ndim == 1 and single:
                A = A[np.newaxis, :]
        for name, array in (("S", S), ("A", A)):
            if array.ndim != 2:
                raise ValueError(f"{what}: {name}: expected a 1-D row or a 2-D array, got shape {array.shape}")
        if S.shape[1] != len(self.state_names_) and S.shape[1] == len(self.state_names_in_):
            S = S[:, self._state_columns]
        if A.shape[1] != len(self.action_names_) and A.shape[1] == len(self.action_names_in_):
            A = A[:, self._action_columns]
        return S, A, single

    def predict(self, S, A=None):
        """Predicted next values (n x n_y) for rows of S and A (a 1-D row gives n_y)."""
        S, A, single = self._inputs(S, A, "predict")
        Y = self.model_.predict(S, A)
        return Y[0] if single else Y

    def jacobian_action(self, s, a=None):
        """d f / d a: (n_y x n_a) at one row, (n x n_y x n_a) for rows."""
        S, A, single = self._inputs(s, a, "jacobian_action")
        J = self.model_.jacobian_action(S, A)
        return J[0] if single else J

    def jacobian_state(self, s, a=None):
        """d f / d s: (n_y x n_s) at one row, (n x n_y x n_s) for rows."""
        S, A, single = self._inputs(s, a, "jacobian_state")
        J = self.model_.jacobian_state(S, A)
        return J[0] if single else J

    def score(self, S, A, S_next):
        """R^2 of the predicted next state, as scikit-learn's RegressorMixin.score: the mean
        over outputs i of 1 - sum_t (y_ti - p_ti)^2 / sum_t (y_ti - mean_t y_ti)^2, with y =
        S_next and p = predict(S, A) (r2_score, multioutput="uniform_average"). An output
        constant in S_next scores 1 when predicted exactly, else 0. S_next has one column
        per output, or one per state name given to fit (the outputs' are then taken)."""
        S = _as_2d(S, "score: S")
        Y = _as_2d(S_next, "score: S_next")
        P = self.predict(S, A)
        if Y.shape[1] != P.shape[1] and Y.shape[1] == len(self.state_names_in_) and \
                set(self.output_names_) <= set(self.state_names_in_):
            Y = Y[:, [self.state_names_in_.index(n) for n in self.output_names_]]
        if Y.shape != P.shape:
            raise ValueError(f"score: S_next: expected shape {P.shape} (one column per output: "
                             f"{', '.join(self.output_names_)}), got {Y.shape}")
        residual = ((Y - P) ** 2).sum(axis=0)
        total = ((Y - Y.mean(axis=0)) ** 2).sum(axis=0)
        r2 = np.where(total > 0, 1.0 - residual / np.where(total > 0, total, 1.0),
                      np.where(residual == 0, 1.0, 0.0))
        return float(r2.mean())

    def in_training_domain(self, S, A=None, margin=0.0):
        """Whether each row lies within the training range of every input (widened by margin)."""
        S, A, single = self._inputs(S, A, "in_training_domain")
        inside = self.model_.in_training_domain(S, A, float(margin))
        return bool(inside[0]) if single else inside

    def save(self, path):
        """Writes the model file `cml inspect`, `cml predict` and cml.load read (atomically)."""
        self._check_fitted()
        _cml.save_model(self.model_, os.fspath(path), self.fit_summary_)

    def to_json(self):
        self._check_fitted()
        return _cml.model_to_json(self.model_, self.fit_summary_)

    # Pickling goes through the model file format.
    def __getstate__(self):
        state = {"params": self.get_params()}
        if hasattr(self, "model_"):
            state["model"] = self.to_json()
            state["inputs"] = (self.state_names_in_, self.action_names_in_)
        return state

    def __setstate__(self, state):
        self.__init__(**state["params"])
        if "model" in state:
            model, summary = _cml.model_from_json(state["model"], "<pickle>")
            self._set_fitted(model, summary, None, *state["inputs"])


def _from_model(model, summary):
    """A feature model as a fitted ForwardModel; a model of another kind (an LwprModel) as
    it is."""
    if not isinstance(model, _cml.FeatureModel):
        return model
    params = dict(target_mode=model.target_mode)
    if model.degree is not None:
        params.update(degree=model.degree)
    else:
        params.update(basis=model.basis)
    if summary is not None:
        params.update(method=summary.method, standardize=summary.standardize)
        if summary.method == "lasso":
            params.update(criterion=summary.criterion)
    estimator = ForwardModel(**params)
    estimator._set_fitted(model, summary, None, model.state, model.action)
    return estimator


def load(path):
    """Reads a model file (from `cml fit`, ForwardModel.save or Model.save): a feature
    model (lasso or ridge) as a fitted ForwardModel, whose paths_ is None (the file holds
    none); an LWPR model as a cml.LwprModel."""
    return _from_model(*_cml.load_model(os.fspath(path)))


def from_json(text):
    """A fitted ForwardModel (or cml.LwprModel) from model JSON text, as load."""
    return _from_model(*_cml.model_from_json(text, "<string>"))
