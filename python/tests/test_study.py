"""A study's tasks and the oracle from Python, on the C++ code of `cml study`: a tiny study on
the whole-body plant (30 s of exploration, a degree-1 model), its tasks on the learned model
and on the oracle, and the oracle under cml.Controller directly."""

import json
import os
from pathlib import Path

import numpy as np
import pytest

import cml

if not cml.HAVE_SIM:
    pytest.skip("built without the MuJoCo simulation", allow_module_level=True)
sim = cml.sim

SOURCE = Path(os.environ.get("CML_SOURCE_DIR") or Path(__file__).resolve().parents[2])
PLANT = str(SOURCE / "plants" / "ubot5_wholebody.json")

STUDY = {
    "format": "cml-study-spec", "version": 1, "name": "tiny", "plant": PLANT,
    "exploration": {"seconds": 30},
    "model": {"degree": 1,
              "state": ["pitch", "pitch_rate", "wheel_left_vel", "wheel_right_vel",
                        "forward_speed", "yaw_rate", "shoulder_pitch_left_pos",
                        "shoulder_pitch_left_vel", "hand_left_hz", "reach_left_x",
                        "reach_left_y"],
              "action": ["shoulder_pitch_left_vel_ref", "forward_speed_ref"]},
    "controller": {"horizon": 5},
    "tasks": [
        {"name": "hold", "seconds": 1, "objective": "forward_speed=0",
         "pushes": [{"body": "trunk", "force_n": [10, 0, 0], "start_s": 0.2, "duration_s": 0.1}],
         "metrics": [{"name": "speed", "error": "forward_speed=0", "tolerance": 0.05}]},
    ],
}


@pytest.fixture(scope="module")
def study():
    spec = sim.parse_study(json.dumps(STUDY), "tiny.json")
    plant = sim.Plant(spec.plant)
    sim.check_study(plant, spec)
    model, log, explore_s, fit_s = sim.explore_and_fit(plant, spec, seed=1)
    return spec, plant, model, log


def test_the_study_file_reads_as_the_command_line_reads_it(study):
    spec, _, model, log = study
    assert spec.name == "tiny" and spec.degree == 1 and spec.controller.horizon == 5
    assert [t.name for t in spec.tasks] == ["hold"]
    assert spec.task("hold").metrics == ["speed"]
    assert model.state == STUDY["model"]["state"]
    assert log["values"].shape[0] == 750
    with pytest.raises(ValueError, match=r"tiny.json: no task 'reach'; tasks: hold"):
        spec.task("reach")
    bad = dict(STUDY, tasks=[dict(STUDY["tasks"][0], objective="forward_speed=0;;pitch=0")])
    with pytest.raises(ValueError, match=r"tasks\[0\]\.objective"):
        sim.parse_study(json.dumps(bad), "bad.json")


def test_a_task_runs_on_the_learned_model_and_on_the_oracle(study):
    spec, plant, model, _ = study
    task = spec.task("hold")
    results = {c: sim.run_task(plant, task, model, c, spec=spec) for c in ("learned", "oracle")}
    for result in results.values():
        assert result.task == "hold" and not result.fell
        assert result.columns[0] == "t" and "push_x" in result.columns
        values = result.values
        assert values.shape == (26, len(result.columns))  # a row a step (25), and the end
        push = values[:, result.columns.index("push_x")]
        assert push.max() == 10.0 and np.count_nonzero(push) == 3  # 0.2 s to 0.3 s at 25 Hz
        speed = result.metrics[0]
        assert speed["name"] == "speed" and speed["require"] == "settle"
        error = values[-1, result.columns.index("error_speed")]
        assert speed["final_error"] == result.final_error == pytest.approx(error)
    # The oracle's look-ahead is the study's horizon; the two controllers differ
    assert results["oracle"].values[-1, 1:].tolist() != results["learned"].values[-1, 1:].tolist()
    with pytest.raises(ValueError, match="controller: expected 'learned' or 'oracle'"):
        sim.run_task(plant, task, model, "exact")


def test_the_oracle_is_a_model_for_the_controller(study):
    _, plant, model, _ = study
    oracle = sim.OracleModel(plant, model)
    assert oracle.state == model.state and oracle.action == model.action
    run = sim.PlantRun(plant)
    run.reset()
    names = plant.state_names
    controller = cml.Controller(oracle, "shoulder_pitch_left_pos=0.5", horizon=1,
                                estimate_disturbance=False)
    action = np.zeros(len(plant.action_names))
    index = [plant.action_names.index(a) for a in model.action]
    for _ in range(25):
        oracle.sync(run)
        s = np.array([run.state_of(n) for n in model.state])
        out = controller.step(s, action[index])
        action[index] = out.action
        assert run.step(action) == "ok"
    assert run.state_of("shoulder_pitch_left_pos") == pytest.approx(0.5, abs=0.05)
    with pytest.raises(ValueError, match="horizon"):
        cml.Controller(oracle, "shoulder_pitch_left_pos=0.5")  # the automatic horizon
    with pytest.raises(ValueError, match="OracleModel: expected a horizon"):
        sim.OracleModel(plant, model, horizon=0)
    assert names == plant.state_names
