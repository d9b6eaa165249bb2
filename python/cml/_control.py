"""The controller: descends an objective through a model's action Jacobian."""

import numpy as np

from . import _cml
from ._estimator import ForwardModel

_OPTIONS = ("scheme", "action_kinds", "evaluate_at", "jacobian_rows", "limits", "gain", "damping",
            "singular_ratio", "conflict_ratio", "horizon", "check_domain", "domain_margin", "progress_window",
            "estimate_disturbance", "effectors", "action_min", "action_max", "limit_to_training_range", "max_rate",
            "safe_action")


def _core_model(model):
    if isinstance(model, ForwardModel):
        model._check_fitted()
        return model.model_
    if isinstance(model, _cml.Model):
        return model
    raise ValueError(f"controller: expected a fitted cml.ForwardModel, got {type(model).__name__}")


def _controller_options(options):
    """A ControllerOptions from a mapping of option names to values (the defaults elsewhere)."""
    options_ = _cml.ControllerOptions()
    for name, value in options.items():
        if name not in _OPTIONS:
            raise ValueError(f"controller: unknown option {name!r}; options: {', '.join(_OPTIONS)}")
        if name in ("action_min", "action_max", "max_rate", "safe_action"):
            value = np.asarray(value, dtype=np.float64)
        elif name in ("effectors", "action_kinds"):
            value = [str(v) for v in value]
        setattr(options_, name, value)
    return options_


class Controller:
    """Damped-pseudoinverse descent of objective (text "name=target[:weight],...", levels
    separated by ";" for a task stack; an ObjectiveSpec, a list of ObjectiveTerm, or an
    Objective over the model's outputs) through model (a fitted cml.ForwardModel). Options
    (defaults in ControllerOptions, the library's, docs/control.md): scheme ("auto",
    "proportional", "incremental"), action_kinds ("velocity" or "torque" per action; default
    the model's), evaluate_at ("predicted", "current"), jacobian_rows ("objective", "all"),
    limits ("auto", "clip", "null_space"), gain in (0, 1], damping, singular_ratio,
    conflict_ratio, horizon (0: automatic), check_domain, domain_margin, progress_window,
    estimate_disturbance, effectors (action names), action_min, action_max, limit_to_training_range, max_rate,
    safe_action (per action)."""

    def __init__(self, model, objective, **options):
        self.model = model
        if isinstance(objective, _cml.Objective):
            objective = objective.spec
        self._controller = _cml.Controller(_core_model(model), objective,
                                           _controller_options(options))

    def step(self, s, a):
        """One step from the state s_t (model's state order) and the action a_{t-1}
        currently applied; returns a ControlOutput (action, step, status, objective, ...)."""
        return self._controller.step(np.asarray(s, dtype=np.float64), np.asarray(a, dtype=np.float64))

    @property
    def effectors(self):
        """Names of the actions the controller may move."""
        names = _core_model(self.model).action
        return [names[j] for j in self._controller.effectors]

    @property
    def horizon(self):
        """The prediction horizon in use (steps; the automatic choice resolved)."""
        return self._controller.horizon

    @property
    def options(self):
        return self._controller.options

    @property
    def objective(self):
        return self._controller.objective
