"""MuJoCo plants from Python (built with CML_BUILD_SIM): a plant file loaded once (Plant), runs
of it (PlantRun), exploration and episodes under the learned-model controller, on the command
line's C++ code and in its file formats (docs/plants.md, docs/python.md "Plants").

    plant = cml.sim.Plant("plants/arm26.json")                # cml.sim.Plant(): the paper's uBot
    log = cml.sim.explore_plant(plant, seconds=60, seed=1)    # as `cml explore --plant`
    log = cml.sim.explore(seconds=240, seed=1)                # the uBot, as `cml explore`
    text = cml.sim.format_log_csv(log)                        # the log CSV it writes
    run = cml.sim.PlantRun(plant)
    episode = cml.sim.run_episode(run, seconds=5, model=model, objective="tip_x=0.3,tip_y=0.8",
                                  controller_options={"horizon": 3})   # as `cml run`
    episode.to_csv(), episode.to_json()                       # run.csv, run.json

A study's tasks (cml study; docs/wholebody.md), on the learned model or the oracle:

    spec = cml.sim.read_study("studies/wholebody.json")
    plant = cml.sim.Plant(spec.plant)
    model, log, explore_s, fit_s = cml.sim.explore_and_fit(plant, spec, seed=1)
    result = cml.sim.run_task(plant, spec.task("reach"), model, "oracle", spec=spec)
    oracle = cml.sim.OracleModel(plant, model, horizon=5)      # a model: cml.Controller(oracle, ...)

The paper's uBot is the plant built into the library (plants/ubot5.json on models/ubot5.xml):
Plant() without a path; its state and action names are plant.state_names, plant.action_names.
"""

import os
from collections.abc import Mapping

from . import _cml
from ._control import _controller_options, _core_model

if not _cml.HAVE_SIM:
    raise ImportError("cml.sim: this cml was built without the MuJoCo simulation (CML_BUILD_SIM=OFF)")

_core = _cml.sim
Plant = _core.Plant
PlantRun = _core.PlantRun
Episode = _core.Episode
explore_plant = _core.explore_plant
explore = _core.explore
format_log_csv = _core.format_log_csv
StudySpec = _core.StudySpec
StudyTask = _core.StudyTask
TaskResult = _core.TaskResult
read_study = _core.read_study
parse_study = _core.parse_study
check_study = _core.check_study
explore_and_fit = _core.explore_and_fit

_DEFAULTS = _core._EPISODE_DEFAULTS


def _model(model):
    """(core model or None, model file or ""): a path is read by the C++ reader, as `cml run`."""
    if model is None:
        return None, ""
    if isinstance(model, (str, os.PathLike)):
        return None, os.fspath(model)
    return _core_model(model), ""


def _objective(objective):
    if objective is None:
        return None
    if isinstance(objective, _cml.Objective):
        return objective.spec
    return _cml.ObjectiveSpec(objective)


def _options(options):
    if options is None:
        return _cml.ControllerOptions()
    if isinstance(options, _cml.ControllerOptions):
        return options
    if isinstance(options, Mapping):
        return _controller_options(options)
    raise ValueError("run_episode: controller_options: expected a dict of option names or a "
                     f"cml.ControllerOptions, got {type(options).__name__}")


def run_episode(run, seconds=_DEFAULTS["seconds"], model=None, objective=None,
                controller_options=None, settle_tolerance=_DEFAULTS["settle_tolerance"],
                settle_fraction=_DEFAULTS["settle_fraction"], adapt=None, refit_hz=2.0,
                prior=None, prior_weight=0.0, adapt_thread=False):
    """One episode of a plant as `cml run` runs it: from the run's current state (reset it, set
    its knobs and variant first; a Plant gets a new run at its start pose), for `seconds` of
    simulated time, under the controller made from `model` and `objective` with
    `controller_options`, or with the actions held without a model.

    model: a model file (read as `cml run --model` reads it), a fitted cml.ForwardModel or a
    cml.Model; its state inputs and actions must be the plant's, by name, of the plant's action
    kinds. objective: "name=target[:weight],..." over plant states, an ObjectiveSpec, a list of
    ObjectiveTerm or an Objective; the controller's, and the metrics' (needed with a model).
    controller_options: a cml.ControllerOptions or a dict of its fields (as cml.Controller's
    keywords). settle_tolerance, settle_fraction: the settle threshold on phi, max(tolerance,
    fraction x phi at the start).

    Learning while acting, as `cml run --adapt ... --refit-hz --prior --prior-weight
    --adapt-thread` (docs/contexts.md): adapt "forgetting=SECONDS" or
    "window=SECONDS[,blocks=B]" refits the model (a cml.Model or model file of kind
    "features") while it acts, refit_hz refits per second of samples (within the tick unless
    adapt_thread), from the rows of the statistics file prior (cml fit --save-stats) at
    prior_weight samples (0: the memory's settled weight). The episode then has the columns
    model_version and prediction_error, its refits (Episode.refits) and run.json's adapt.

    Returns a cml.sim.Episode: columns, values, controller_status per row, the metrics (fell,
    status, status_message, seconds, final, objective_start, objective_end, settle_threshold,
    settle_time_s, final_error, controller_status_steps, horizon), to_csv() and to_json() (run.csv
    and run.json, the text `cml run` writes). The simulation runs without the GIL."""
    if isinstance(run, Plant):
        run = PlantRun(run)
    core_model, model_file = _model(model)
    return _core._run_episode(run, core_model, model_file, _objective(objective),
                              _options(controller_options), float(seconds), float(settle_tolerance),
                              float(settle_fraction), adapt or "", float(refit_hz),
                              os.fspath(prior) if prior is not None else "", float(prior_weight),
                              bool(adapt_thread))


def OracleModel(plant, like, relative_step=1e-4, horizon=1):
    """The simulator's own dynamics as a model (docs/control.md, "Oracle"), with the names,
    kinds and action box of the learned model like; call .sync(run) before each step of a
    controller on it. horizon: action periods a prediction spans (the controller then at 1)."""
    return _core.OracleModel(plant, _core_model(like), relative_step, horizon)


def run_task(plant, task, model, controller="learned", options=None, spec=None):
    """One task of a study (spec.task(name)) under the controller on model (learned) or on the
    oracle with model's names ("oracle"), as `cml study` runs it; options: a dict of controller
    options (as Controller's keywords), else the spec's controller section, else the defaults."""
    if isinstance(options, Mapping):
        options = _controller_options(options)
    return _core.run_task(plant, task, _core_model(model), controller, options, spec)


__all__ = ["Plant", "PlantRun", "Episode", "explore_plant", "explore", "format_log_csv",
           "run_episode", "OracleModel", "StudySpec", "StudyTask", "TaskResult", "read_study",
           "parse_study", "check_study", "explore_and_fit", "run_task"]
