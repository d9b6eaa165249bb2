"""cml.OnlineLearner: a forward model refitted while the robot acts, on the C++ learner."""

import numpy as np

from . import _cml
from ._control import Controller
from ._estimator import ForwardModel, _as_2d, _from_model


class OnlineLearner:
    """A forward model of target_names (default: the states' next values) over state_names
    and action_names, refitted from statistics that forget (docs/learning.md, "Online
    learning"; C++ cml::OnlineLearner).

    memory : "forgetting" (a sample t s old weighs exp(-t / seconds)), "window" (the newest
        seconds of samples, in window_blocks blocks), or "all".
    seconds : the memory's time constant (forgetting) or length (window).
    sample_period : s between two samples (the control period).
    refit_hz : refits per second of samples (every 1 / (refit_hz sample_period) samples).
    threaded : refit on a worker thread (True), or within add_sample when one is due (a
        deterministic sequence of refits, for simulations and tests).
    fit parameters : those of cml.ForwardModel (method, degree, criterion, standardize,
        target_mode, max_steps); constant inputs always keep their place (zero coefficients),
        so every model has the same inputs and outputs.

    Bad options raise ValueError naming the field before anything runs.
    """

    def __init__(self, state_names, action_names, target_names=None, *, memory="forgetting",
                 seconds=20.0, sample_period=0.04, window_blocks=10, refit_hz=2.0,
                 threaded=True, pending_capacity=256, action_kinds="velocity", **fit_params):
        state = [str(n) for n in state_names]
        action = [str(n) for n in action_names]
        targets = state if target_names is None else [str(n) for n in target_names]
        unknown = sorted(set(fit_params) - {"method", "degree", "criterion", "standardize",
                                            "target_mode", "max_steps"})
        if unknown:
            raise ValueError(f"online: unknown parameter {unknown[0]!r}")
        options = _cml.OnlineLearnerOptions()
        options.fit = ForwardModel(keep_constant_inputs=True, **fit_params)._options(
            action_kinds, len(action))
        m = _cml.MemoryOptions()
        m.kind = str(memory)
        m.sample_period = float(sample_period)
        m.forgetting_s = float(seconds)
        m.window_s = float(seconds)
        m.window_blocks = int(window_blocks)
        options.memory = m
        options.refit_hz = float(refit_hz)
        options.threaded = bool(threaded)
        options.pending_capacity = int(pending_capacity)
        self._learner = _cml.OnlineLearner(state, action, targets, options)
        self.state_names = state
        self.action_names = action
        self.target_names = targets

    def add_sample(self, s, a, y, weight=1.0):
        """One sample: the state s_t, the action a_t and y, the targets at t + 1. False when
        a value is not finite (the sample is rejected, its time passes)."""
        return self._learner.add_sample(np.asarray(s, dtype=np.float64).ravel(),
                                        np.asarray(a, dtype=np.float64).ravel(),
                                        np.asarray(y, dtype=np.float64).ravel(), float(weight))

    def add_samples(self, S, A, Y, weights=None):
        """Rows of S (n x n_s), A (n x n_a) and Y (n x n_y) as samples, in order; returns
        how many were accepted."""
        S = _as_2d(S, "add_samples: S")
        A = np.empty((S.shape[0], 0)) if A is None else _as_2d(A, "add_samples: A")
        Y = _as_2d(Y, "add_samples: Y")
        w = None if weights is None else np.asarray(weights, dtype=np.float64).ravel()
        return self._learner.add_samples(S, A, Y, w)

    def refit_now(self):
        """A refit now, on this thread (after the worker's refit in progress); its
        cml.RefitRecord (ok, reason, version, samples, rows, weight, times)."""
        return self._learner.refit_now()

    def update(self):
        """Takes the newest finished model as `model`; True when there was a new one."""
        return self._learner.update()

    def install(self, controller):
        """update(), then hands the model to controller (a cml.Controller built on a model of
        the same inputs and outputs, or one of this learner's); True when its model changed."""
        core = controller._controller if isinstance(controller, Controller) else controller
        changed = self._learner.install(core)
        if changed and isinstance(controller, Controller):
            controller.model = self.model
        return changed

    @property
    def model(self):
        """The model taken by the last update() (a fitted cml.ForwardModel, a copy), or None."""
        model = self._learner.model
        return None if model is None else _from_model(model, None)

    @property
    def version(self):
        """The version of `model` (1, 2, ... in the order of the refits; 0 before the first)."""
        return self._learner.version

    @property
    def log(self):
        """Every refit so far, in order: cml.RefitRecord."""
        return self._learner.log

    @property
    def samples(self):
        return self._learner.samples

    @property
    def rejected(self):
        """Samples rejected for a value that is not finite."""
        return self._learner.rejected

    @property
    def dropped(self):
        """Samples dropped because the worker held the statistics for longer than the queue."""
        return self._learner.dropped

    @property
    def refit_period_samples(self):
        return self._learner.refit_period_samples

    @property
    def options(self):
        return self._learner.options

    def seconds(self):
        """The learner's clock (s since construction), the clock of the log's times."""
        return self._learner.seconds()
