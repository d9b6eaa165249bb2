"""cml: control model learning, the C++ core from Python.

    import cml
    model = cml.ForwardModel(degree=2, criterion="bic").fit(S, A, S_next)
    cml.fit(S, A, S_next, basis="poly:2 + trig(q1):1 * poly:1"); cml.fit(..., grow=True)
    model.predict(S, A); model.jacobian_action(s, a); model.save("model.json")
    cml.fit(S, A, S_next, method="ridge"); cml.fit(S, A, S_next, method="lwpr", init_D=25)
    cml.load("model.json"); cml.lars_path(X, y)
    cml.Controller(model, "wheel_left_vel=0,wheel_right_vel=0").step(s, a)
    learner = cml.OnlineLearner(state, action, memory="forgetting", seconds=20, refit_hz=2)
    learner.add_sample(s, a, s_next); learner.install(controller); learner.log

Errors on bad input raise ValueError with the command line's messages; a missing input
file raises FileNotFoundError.
"""

from . import _cml
from ._cml import (ACTION_KINDS, ACTION_SCHEMES, CONTROL_STATUSES, CRITERIA, FIT_METHODS,
                   JACOBIAN_ROWS, LEVEL_STATUSES, LIMIT_SCHEMES, MEMORY_KINDS, OBJECTIVE_POINTS,
                   TARGET_MODES, Basis, ControllerOptions, ControlOutput, DampedLeastSquares,
                   FeatureModel, FitOptions, FitSummary, GrowthOptions, GrowthRound, LarsPath,
                   LevelOutput, LevelResult, Lwpr, LwprModel, LwprOptions, MemoryOptions, Model,
                   NullSpaceProjector, Objective, ObjectiveSpec, ObjectiveTerm,
                   OnlineLearnerOptions, OutputFit, OutputModel, OutputPath, PolynomialBasis,
                   RefitRecord, Statistics, TaskStack, fit_statistics, make_lwpr_model,
                   merge_statistics, parse_objective_spec, read_statistics, statistics_of_log,
                   write_statistics)
from ._control import Controller
from ._estimator import GROW_OPTIONS, ForwardModel, NotFittedError, from_json, load
from ._fit import LWPR_PARAMETERS, fit
from ._online import OnlineLearner
from ._paths import lars_path, lars_path_gram

# cml.LassoLarsIC (scikit-learn's regressor) imports scikit-learn, seconds: only when used.
def __getattr__(name):
    if name == "LassoLarsIC":
        from ._lasso_lars_ic import LassoLarsIC
        return LassoLarsIC
    raise AttributeError(f"module 'cml' has no attribute {name!r}")


# MuJoCo plants (cml.sim: Plant, PlantRun, explore_plant, run_episode), when built with
# CML_BUILD_SIM.
HAVE_SIM = _cml.HAVE_SIM
if HAVE_SIM:
    from . import sim

__version__ = "0.1.0"

__all__ = [
    "ACTION_KINDS", "ACTION_SCHEMES", "Basis", "CONTROL_STATUSES", "CRITERIA", "FIT_METHODS",
    "GROW_OPTIONS", "GrowthOptions", "GrowthRound", "JACOBIAN_ROWS", "LEVEL_STATUSES",
    "LIMIT_SCHEMES", "LWPR_PARAMETERS", "MEMORY_KINDS", "OBJECTIVE_POINTS", "TARGET_MODES",
    "HAVE_SIM", "Controller", "ControllerOptions", "ControlOutput",
    "DampedLeastSquares", "FeatureModel", "FitOptions", "FitSummary", "ForwardModel", "LarsPath",
    "LevelOutput", "LevelResult", "Lwpr", "LwprModel", "LwprOptions", "MemoryOptions", "Model",
    "NotFittedError", "NullSpaceProjector", "Objective", "ObjectiveSpec", "ObjectiveTerm",
    "OnlineLearner", "OnlineLearnerOptions", "OutputFit", "OutputModel", "OutputPath",
    "PolynomialBasis", "RefitRecord", "Statistics", "TaskStack", "fit_statistics",
    "merge_statistics", "read_statistics", "statistics_of_log", "write_statistics", "fit", "from_json", "lars_path",
    "lars_path_gram", "load", "make_lwpr_model", "parse_objective_spec", "LassoLarsIC",
]
