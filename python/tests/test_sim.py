"""The simulation through Python (skipped when built without CML_BUILD_SIM): the built-in uBot
plant, and plants with their exploration and episodes, checked against the command line's
files."""

import gc
import json
import os
import subprocess
import threading
import time
import weakref
from pathlib import Path

import numpy as np
import pytest

import cml

pytestmark = pytest.mark.skipif(not cml.HAVE_SIM, reason="built without the MuJoCo simulation")

SOURCE = Path(os.environ.get("CML_SOURCE_DIR") or Path(__file__).resolve().parents[2])
UBOT5 = str(SOURCE / "plants" / "ubot5.json")


def test_the_built_in_plant_balances_with_arms_still():
    plant = cml.sim.Plant()
    assert plant.source == "plants/ubot5.json (built in)"
    run = cml.sim.PlantRun(plant)
    run.reset({"root.pitch": 0.02})
    for _ in range(50):
        status = run.step([0.0, 0.0])
    assert status == "ok" and run.status == "ok"
    assert run.state.shape == (len(plant.state_names),)
    # Two seconds after a 0.02 rad push the LQR has the pitch back near upright.
    assert abs(run.state_of("pitch")) < 0.02
    assert run.time_s == pytest.approx(50 * plant.action_period_s)


def test_bad_knobs_and_variants_raise_value_error():
    run = cml.sim.PlantRun(cml.sim.Plant())
    with pytest.raises(ValueError, match="slope_deg"):
        run.set_knob("slope_deg", 95.0)
    with pytest.raises(ValueError, match="sideways"):
        run.set_variant("sideways")


def test_a_missing_model_file_raises_an_error_naming_it(tmp_path):
    plant_file = tmp_path / "ubot5.json"
    text = (SOURCE / "plants" / "ubot5.json").read_text()
    plant_file.write_text(text.replace('"../models/ubot5.xml"', '"missing.xml"'))
    # FileNotFoundError, naming the plant file, the field and the MJCF file.
    with pytest.raises(FileNotFoundError,
                       match=r"ubot5.json: model: cannot open the MJCF file '.*missing.xml': "
                       "No such file"):
        cml.sim.Plant(plant_file)


def test_an_exploration_log_fits_the_papers_state():
    plant = cml.sim.Plant()
    log = cml.sim.explore(seconds=30.0, seed=3)
    columns = log["columns"]
    assert columns == ["t", "episode", *plant.state_names, *plant.action_names]
    assert log["values"].shape == (750, len(columns))
    assert log["falls"] == 0 and log["safety_state_max_abs"] < 0.6
    table = {name: log["values"][:, j] for j, name in enumerate(columns)}
    state = plant.state_names
    model = cml.ForwardModel().fit_log(table, state=state, action=plant.action_names)
    # The locked joints read as constants and are set aside: the paper's 10 states remain.
    assert len(model.state_names_) == 10
    assert {name for name, _ in model.dropped_} == set(state[10:])
    assert len(model.feature_names_) == 90


def test_explore_is_cml_explore_without_a_plant(cml_binary, tmp_path):
    out = tmp_path / "explore.csv"
    run_cli(cml_binary, "explore", "--seconds", "2", "--seed", "5", "--set", "slope_deg=5",
            "--start", "shoulder_left=0.2", "--no-safety-filter", "--out", str(out), "--quiet")
    log = cml.sim.explore(seconds=2.0, seed=5, knobs={"slope_deg": 5.0},
                          start={"shoulder_left": 0.2})
    assert cml.sim.format_log_csv(log) == out.read_text()
    again = cml.sim.explore_plant(cml.sim.Plant(), seconds=2.0, seed=5, knobs={"slope_deg": 5.0},
                                  start={"shoulder_left": 0.2})
    np.testing.assert_array_equal(again["values"], log["values"])


# Plants (cml.sim.Plant, PlantRun, explore_plant, run_episode): the plant layer's C++ code.

ARM26 = str(SOURCE / "plants" / "arm26.json")
ARM26_MJCF = "/usr/share/mujoco/model/tendon_arm/arm26.xml"
needs_arm26 = pytest.mark.skipif(not os.path.exists(ARM26_MJCF),
                                 reason=f"{ARM26_MJCF} is missing (Debian's libmujoco-samples)")

# A damped pendulum hanging from a hinge, its motor's torque the action (docs/file-formats.md,
# "Plant JSON"): gravity's largest torque m g l / 2 = 2.45 N m exceeds the motor's 2 N m.
PENDULUM_XML = """
<mujoco model="pendulum">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.005"/>
  <worldbody>
    <body name="arm" pos="0 0 1">
      <joint name="hinge" type="hinge" axis="0 1 0" damping="0.3"/>
      <geom name="rod" type="capsule" fromto="0 0 0 0 0 -0.5" size="0.02" mass="1"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="motor" joint="hinge" ctrlrange="-2 2"/>
  </actuator>
</mujoco>
"""
PENDULUM_JSON = {
    "format": "cml-plant", "version": 1, "model": "pendulum.xml", "action_rate_hz": 20,
    "states": [
        {"name": "angle", "type": "joint_position", "joint": "hinge", "safe": [-2, 2]},
        {"name": "rate", "type": "joint_velocity", "joint": "hinge"},
    ],
    "actions": [{"name": "torque", "type": "control", "actuator": "motor", "range": [-2, 2]}],
    "knobs": [{"name": "strength", "type": "actuator_strength"},
              {"name": "gravity", "type": "gravity"}],
}


@pytest.fixture
def pendulum_path(tmp_path):
    (tmp_path / "pendulum.xml").write_text(PENDULUM_XML)
    path = tmp_path / "pendulum.json"
    path.write_text(json.dumps(PENDULUM_JSON))
    return str(path)


@pytest.fixture
def pendulum(pendulum_path):
    return cml.sim.Plant(pendulum_path)


def run_cli(binary, *args):
    result = subprocess.run([binary, *args], capture_output=True, text=True, check=False)
    assert result.returncode == 0, result.stderr
    return result.stdout


def log_table(log):
    return {name: log["values"][:, j] for j, name in enumerate(log["columns"])}


def fit_pendulum(plant, action_kinds=None):
    """A model of the pendulum fitted on 9 s of its exploration, of the plant's action kinds
    unless told otherwise."""
    log = cml.sim.explore_plant(plant, seconds=9, seed=1)
    return cml.ForwardModel().fit_log(log_table(log), state=plant.state_names, action=plant.action_names,
                                      action_kinds=action_kinds or plant.action_kinds)


def test_the_ubot5_plant_loads_with_its_names_timing_and_variants():
    plant = cml.sim.Plant(UBOT5)
    assert plant.source == UBOT5
    assert len(plant.state_names) == 16 and plant.state_names[0] == "pitch"
    assert plant.action_names == ["shoulder_left_vel_ref", "shoulder_right_vel_ref"]
    assert plant.action_kinds == ["velocity", "velocity"]
    assert plant.variants == ["default", "position_holding"]
    assert "slope_deg" in plant.knob_names
    assert plant.timestep_s == pytest.approx(0.002)
    assert plant.sense_period_s == pytest.approx(0.004)
    assert plant.action_period_s == pytest.approx(0.04)
    assert plant.state_index("pitch_rate") == 1
    assert plant.action_index("shoulder_right_vel_ref") == 1
    np.testing.assert_array_equal(plant.action_min, -plant.action_max)
    assert repr(plant) == f"<cml.sim.Plant '{UBOT5}': 16 states, 2 actions at 25 Hz>"


def test_the_ubot5_plant_balances_a_push_and_switches_variants():
    run = cml.sim.PlantRun(cml.sim.Plant(UBOT5))
    # "joint.component" splits at the last '.': the free joint root's pitch.
    run.reset({"root.pitch": 0.02})
    assert run.state_of("pitch") == pytest.approx(0.02, abs=1e-3)
    for _ in range(50):
        status = run.step([0.0, 0.0])
    assert status == "ok" and run.status == "ok" and run.status_message == ""
    assert abs(run.state_of("pitch")) < 0.02
    assert run.time_s == pytest.approx(2.0)
    assert run.inner_loop_controls.shape == (2,)
    assert run.variant == "default"
    run.set_variant("position_holding")
    assert run.variant == "position_holding"
    with pytest.raises(ValueError, match="sideways"):
        run.set_variant("sideways")


@needs_arm26
def test_the_arm26_plant_flexes_its_shoulder_under_the_flexor():
    plant = cml.sim.Plant(ARM26)
    assert len(plant.state_names) == 12 and plant.state_names[:2] == ["tip_x", "tip_y"]
    assert plant.action_kinds == ["torque"] * 6
    np.testing.assert_array_equal(plant.action_min, np.zeros(6))
    np.testing.assert_array_equal(plant.action_max, np.ones(6))
    assert plant.variants == []
    run = cml.sim.PlantRun(plant)
    # The start: the arm straight along x, its tip 0.5 m + the upper arm out.
    tip_x = run.state_of("tip_x")
    flexor = np.zeros(6)
    flexor[plant.action_index("SF")] = 1.0
    for _ in range(20):
        run.step(flexor)
    # The shoulder flexor's activation rose and the shoulder turned, moving the tip off x.
    assert run.state_of("act_SF") > 0.5
    assert run.state_of("shoulder_pos") > 0.1
    assert run.state_of("tip_x") < tip_x
    np.testing.assert_array_equal(run.action, flexor)


def test_a_pendulum_steps_falls_back_and_keeps_its_knobs(pendulum):
    assert pendulum.state_names == ["angle", "rate"]
    assert pendulum.action_names == ["torque"] and pendulum.action_kinds == ["torque"]
    assert pendulum.knob_names == ["strength", "gravity"]
    assert pendulum.timestep_s == 0.005 and pendulum.action_period_s == pytest.approx(0.05)
    assert "torque in [-2, 2], held 2 to 12 steps" in pendulum.describe()
    run = cml.sim.PlantRun(pendulum)
    run.reset({"hinge": 0.3})
    np.testing.assert_array_equal(run.state, [0.3, 0.0])
    assert run.step([0.0]) == "ok"
    # Gravity swings it back toward hanging; the rate is negative.
    assert run.state_of("angle") < 0.3 and run.state_of("rate") < 0.0
    assert run.time_s == pytest.approx(0.05)
    # Actions are clamped into their range.
    run.step(np.array([5.0]))
    np.testing.assert_array_equal(run.action, [2.0])
    # Without gravity and torque it stays where it is put; the knob survives the reset, and a
    # start given as the command line's text is the same pose.
    run.set_knob("gravity", 0.0)
    run.reset("hinge=0.3")
    assert run.knob("gravity") == 0.0 and run.time_s == 0.0
    for _ in range(5):
        run.step([0.0])
    assert run.state_of("angle") == pytest.approx(0.3, abs=1e-12)
    assert repr(run) == f"<cml.sim.PlantRun '{pendulum.source}' at t = 0.25 s: ok>"


def test_a_run_keeps_its_plant_alive(pendulum_path):
    plant = cml.sim.Plant(pendulum_path)
    alive = weakref.ref(plant)
    run = cml.sim.PlantRun(plant)
    del plant
    gc.collect()
    assert alive() is not None
    assert run.plant.source == pendulum_path
    del run
    gc.collect()
    assert alive() is None


def test_explore_plant_writes_the_log_cml_explore_writes(cml_binary, pendulum, pendulum_path, tmp_path):
    # Without gravity random torques spin the pendulum past its safe bound: several episodes.
    out = tmp_path / "log.csv"
    run_cli(cml_binary, "explore", "--plant", pendulum_path, "--seconds", "8", "--seed", "3",
            "--set", "gravity=0,strength=0.8", "--start", "hinge=0.2", "--no-safety-filter", "--out",
            str(out), "--quiet")
    log = cml.sim.explore_plant(pendulum, seconds=8, seed=3, start={"hinge": 0.2},
                                knobs={"gravity": 0.0, "strength": 0.8})
    assert cml.sim.format_log_csv(log) == out.read_text()
    assert log["columns"] == ["t", "episode", "angle", "rate", "torque"]
    assert log["values"].shape == (160, 5)
    assert log["episodes"] == log["falls"] + 1 > 1
    assert "state 'angle'" in log["episode_endings"][0]
    # Every episode starts at the start pose.
    starts = np.flatnonzero(np.diff(log["values"][:, 1])) + 1
    np.testing.assert_array_equal(log["values"][np.r_[0, starts], 2], 0.2)
    # A run keeps the knobs and start it explored with.
    run = cml.sim.PlantRun(pendulum)
    again = cml.sim.explore_plant(run, seconds=8, seed=3, start={"hinge": 0.2},
                                  knobs={"gravity": 0.0, "strength": 0.8})
    np.testing.assert_array_equal(again["values"], log["values"])
    assert run.knob("gravity") == 0.0


def test_explore_plant_of_ubot5_is_cml_explores_log(cml_binary, tmp_path):
    out = tmp_path / "ubot5.csv"
    run_cli(cml_binary, "explore", "--plant", UBOT5, "--seconds", "4", "--seed", "2", "--out", str(out),
            "--no-safety-filter", "--quiet")
    log = cml.sim.explore_plant(cml.sim.Plant(UBOT5), seconds=4, seed=2)
    assert cml.sim.format_log_csv(log) == out.read_text()
    assert log["values"].shape == (100, 2 + 16 + 2)


@needs_arm26
def test_explore_plant_of_arm26_is_cml_explores_log(cml_binary, tmp_path):
    out = tmp_path / "arm26.csv"
    run_cli(cml_binary, "explore", "--plant", ARM26, "--seconds", "3", "--seed", "1", "--set",
            "strength=0.8", "--no-safety-filter", "--out", str(out), "--quiet")
    log = cml.sim.explore_plant(cml.sim.Plant(ARM26), seconds=3, seed=1, knobs={"strength": 0.8})
    assert cml.sim.format_log_csv(log) == out.read_text()


def test_a_model_learned_from_exploration_takes_the_pendulum_to_the_objective(pendulum):
    model = fit_pendulum(pendulum)
    run = cml.sim.PlantRun(pendulum)
    episode = cml.sim.run_episode(run, seconds=3, model=model, objective="angle=0.5",
                                  controller_options={"horizon": 3})
    assert not episode.fell and episode.status == "ok" and episode.status_message == ""
    # Holding 0.5 rad takes a steady torque: the incremental (torque) scheme integrates to it.
    assert episode.final["angle"] == pytest.approx(0.5, abs=1e-4)
    assert episode.objective_start == 0.5 * 0.5 ** 2
    assert episode.objective_end == episode.final_error < 1e-8
    assert episode.settle_threshold == pytest.approx(0.01 * episode.objective_start)
    assert 0.0 < episode.settle_time_s < 1.5
    assert episode.horizon == 3 and episode.seconds == 3.0
    assert episode.columns == ["t", "angle", "rate", "torque"]
    assert episode.values.shape == (61, 4)
    np.testing.assert_allclose(episode.values[:, 0], np.arange(61) * 0.05, atol=1e-12)
    assert len(episode.controller_status) == 61
    assert sum(episode.controller_status_steps.values()) == 60
    assert set(episode.controller_status) <= set(cml.CONTROL_STATUSES)
    assert "settled at" in repr(episode)


def test_run_episode_writes_what_cml_run_writes(cml_binary, pendulum, pendulum_path, tmp_path):
    model = fit_pendulum(pendulum)
    model_path = tmp_path / "model.json"
    model.save(model_path)
    out = tmp_path / "run"
    run_cli(cml_binary, "run", "--plant", pendulum_path, "--model", str(model_path), "--objective",
            "angle=-0.4:2,rate=0", "--horizon", "3", "--gain", "0.7", "--seconds", "2", "--set",
            "strength=0.9", "--start", "hinge=0.1", "--out", str(out), "--quiet")
    run = cml.sim.PlantRun(pendulum)
    run.set_knob("strength", 0.9)
    run.reset({"hinge": 0.1})
    episode = cml.sim.run_episode(run, seconds=2, model=model_path, objective="angle=-0.4:2,rate=0",
                                  controller_options={"horizon": 3, "gain": 0.7})
    assert episode.to_csv() == (out / "run.csv").read_text()
    assert episode.to_json() == (out / "run.json").read_text()
    summary = json.loads(episode.to_json())
    assert summary["knobs"] == {"strength": 0.9} and summary["start"] == {"hinge": 0.1}
    # The fitted model itself (a model file keeps every double) runs the same episode; run.json
    # names it <python>.
    run.reset({"hinge": 0.1})
    options = cml.ControllerOptions()
    options.horizon, options.gain = 3, 0.7
    in_memory = cml.sim.run_episode(run, seconds=2, model=model, objective="angle=-0.4:2,rate=0",
                                    controller_options=options)
    assert in_memory.to_csv() == episode.to_csv()
    assert json.loads(in_memory.to_json()) == {**summary, "model": "<python>"}


def test_without_a_model_the_actions_hold_and_the_objective_is_measured(cml_binary, pendulum,
                                                                        pendulum_path, tmp_path):
    out = tmp_path / "held"
    run_cli(cml_binary, "run", "--plant", pendulum_path, "--objective", "angle=0", "--seconds", "4",
            "--start", "hinge=0.3", "--out", str(out), "--quiet")
    run = cml.sim.PlantRun(pendulum)
    run.reset({"hinge": 0.3})
    episode = cml.sim.run_episode(run, seconds=4, objective="angle=0")
    assert episode.to_csv() == (out / "run.csv").read_text()
    assert episode.to_json() == (out / "run.json").read_text()
    assert episode.horizon is None and episode.controller_status_steps == {}
    assert set(episode.controller_status) == {"none"}
    assert episode.objective_start == pytest.approx(0.5 * 0.3 ** 2)
    # The damped swing decays below a hundredth of its start.
    assert episode.settle_time_s is not None and episode.objective_end < episode.settle_threshold


def test_a_plant_never_settled_says_none(pendulum):
    # Without its motor, held at 0.3 rad, the pendulum swings about 0: angle=0.3 is never kept.
    episode = cml.sim.run_episode(pendulum, seconds=1, objective="angle=0.3",
                                  settle_fraction=0.0)
    assert episode.settle_time_s is None
    assert np.isnan(cml.sim.run_episode(pendulum, seconds=1).objective_start)


def test_bad_plant_input_raises_errors_naming_it(pendulum, tmp_path):
    with pytest.raises(FileNotFoundError, match="missing.json: cannot open"):
        cml.sim.Plant(tmp_path / "missing.json")
    run = cml.sim.PlantRun(pendulum)
    with pytest.raises(ValueError, match="unknown knob 'wind'; the knobs are strength, gravity"):
        run.set_knob("wind", 1.0)
    with pytest.raises(ValueError, match="knob 'gravity': expected a magnitude >= 0"):
        run.set_knob("gravity", -1.0)
    with pytest.raises(ValueError, match="unknown state 'height'; the states are angle, rate"):
        run.state_of("height")
    with pytest.raises(ValueError, match="unknown action 'force'"):
        pendulum.action_index("force")
    with pytest.raises(ValueError, match=r"PlantRun.step: expected 1 action \(torque\), got 2"):
        run.step([0.1, 0.2])
    with pytest.raises(ValueError, match="got a 2-D array"):
        run.step([[0.1]])
    with pytest.raises(ValueError, match="knee"):
        run.reset({"knee": 0.1})
    with pytest.raises(ValueError, match="start: expected a number for 'hinge', got 'x'"):
        run.reset({"hinge": "x"})
    with pytest.raises(ValueError, match="start: expected a finite number for 'hinge'"):
        run.reset({"hinge": float("nan")})
    with pytest.raises(ValueError, match="the pose is already a failure: state .angle. = 2.5 outside its safe"):
        run.reset({"hinge": 2.5})
    with pytest.raises(ValueError, match="unknown knob 'wind'"):
        cml.sim.explore_plant(pendulum, seconds=1, knobs={"wind": 1.0})
    with pytest.raises(ValueError, match="seconds"):
        cml.sim.explore_plant(pendulum, seconds=-1)
    with pytest.raises(ValueError, match="format_log_csv: values: expected 1 columns"):
        cml.sim.format_log_csv({"columns": ["t"], "values": np.zeros((2, 3))})


def test_bad_episode_input_raises_errors_naming_it(pendulum, tmp_path):
    model = fit_pendulum(pendulum)
    with pytest.raises(ValueError, match="objective: the controller needs an objective"):
        cml.sim.run_episode(pendulum, seconds=1, model=model)
    with pytest.raises(ValueError, match="height"):
        cml.sim.run_episode(pendulum, seconds=1, objective="height=1")
    with pytest.raises(ValueError, match="unknown option 'gian'"):
        cml.sim.run_episode(pendulum, seconds=1, model=model, objective="angle=0",
                            controller_options={"gian": 0.5})
    with pytest.raises(ValueError, match="settle_fraction"):
        cml.sim.run_episode(pendulum, seconds=1, objective="angle=0", settle_fraction=-1)
    with pytest.raises(FileNotFoundError, match="nothing.json"):
        cml.sim.run_episode(pendulum, seconds=1, model=tmp_path / "nothing.json", objective="angle=0")
    # A model fitted with the default (velocity) kinds on a torque plant would use the wrong scheme.
    velocity = fit_pendulum(pendulum, action_kinds="velocity")
    with pytest.raises(ValueError, match="<python>: action 'torque' is of kind velocity to the "
                                         "controller and of kind torque to the plant"):
        cml.sim.run_episode(pendulum, seconds=1, model=velocity, objective="angle=0")


def test_exploration_and_episodes_release_the_gil():
    plant = cml.sim.Plant(UBOT5)
    count = 0
    done = threading.Event()

    def counter():
        nonlocal count
        while not done.is_set():
            count += 1
            time.sleep(0.001)

    thread = threading.Thread(target=counter)
    thread.start()
    try:
        time.sleep(0.05)
        before = count
        start = time.perf_counter()
        # Several short calls: with the GIL held the counter could tick only between them.
        for seed in range(3):
            cml.sim.explore_plant(plant, seconds=5, seed=seed)
            cml.sim.run_episode(plant, seconds=5)
        elapsed = time.perf_counter() - start
        during = count - before
    finally:
        done.set()
        thread.join()
    assert elapsed > 0.1, f"the runs took {elapsed:.3f} s, too short to tell"
    assert during >= max(20, 0.1 * elapsed / 0.001), f"{during} ticks in {elapsed:.3f} s"


def _without_wall_times(run_json):
    """run.json without its refits' wall-clock durations (the rest is deterministic)."""
    summary = json.loads(run_json)
    for refit in summary["adapt"]["refits"]:
        refit.pop("duration_s")
    return summary


def test_run_episode_adapts_as_cml_run_adapt_does(cml_binary, pendulum, pendulum_path, tmp_path):
    # A model and its statistics from 9 s of exploration; then 3 s at 70 % motor strength with
    # the learner refitting it at 4 Hz from the prior's rows: the same rows and run.json as
    # `cml run --adapt --refit-hz --prior --prior-weight`.
    log, model, stats = tmp_path / "log.csv", tmp_path / "model.json", tmp_path / "stats.json"
    run_cli(cml_binary, "explore", "--plant", pendulum_path, "--seconds", "9", "--seed", "1",
            "--out", str(log), "--quiet")
    run_cli(cml_binary, "fit", "--data", str(log), "--state", "angle,rate", "--action", "torque",
            "--action-kinds", "torque", "--out", str(model), "--save-stats", str(stats), "--quiet")
    out = tmp_path / "run"
    run_cli(cml_binary, "run", "--plant", pendulum_path, "--model", str(model), "--objective",
            "angle=0.5", "--horizon", "3", "--seconds", "3", "--set", "strength=0.7", "--adapt",
            "forgetting=2", "--refit-hz", "4", "--prior", str(stats), "--prior-weight", "30",
            "--out", str(out), "--quiet")
    run = cml.sim.PlantRun(pendulum)
    run.set_knob("strength", 0.7)
    run.reset()
    episode = cml.sim.run_episode(run, seconds=3, model=model, objective="angle=0.5",
                                  controller_options={"horizon": 3}, adapt="forgetting=2",
                                  refit_hz=4, prior=stats, prior_weight=30)
    assert episode.to_csv() == (out / "run.csv").read_text()
    summary = _without_wall_times(episode.to_json())
    assert summary == _without_wall_times((out / "run.json").read_text())
    adapt = summary["adapt"]
    assert adapt["memory"] == "forgetting" and adapt["refit_hz"] == 4
    assert adapt["prior_weight"] == 30 and adapt["prior"] == str(stats)
    # 59 samples (one per step after the first) at a refit every 5: 11 refits, every one ok from
    # the prior's rows; the rows' model version climbs to the last refit's.
    refits = episode.refits
    assert len(refits) == len(adapt["refits"]) == 11
    assert all(r["ok"] and r["reason"] is None for r in refits)
    assert [r["version"] for r in refits] == list(range(1, 12))
    assert [r["samples"] for r in refits] == list(range(5, 60, 5))
    versions = episode.values[:, episode.columns.index("model_version")]
    assert versions[0] == 0 and versions[-1] == 11 and np.all(np.diff(versions) >= 0)
    assert "prediction_error" in episode.columns
    # The first refit had the prior's rows besides its 5 samples (weighing 30, faded by the
    # forgetting); without a prior the first refit (at 2 Hz: 10 samples) has its samples only.
    assert refits[0]["rows"] > 5 and 30 < refits[0]["weight"] < 35
    run.reset()
    scratch = cml.sim.run_episode(run, seconds=3, model=model, objective="angle=0.5",
                                  controller_options={"horizon": 3}, adapt="window=2")
    assert scratch.refits[0]["rows"] == 10 and scratch.refits[0]["weight"] == 10
    summary = json.loads(scratch.to_json())
    assert summary["adapt"]["prior"] is None and summary["adapt"]["memory"] == "window"


def test_bad_adapt_input_raises_errors_naming_it(pendulum, tmp_path):
    model = fit_pendulum(pendulum)
    episode = dict(seconds=1, model=model, objective="angle=0")
    with pytest.raises(ValueError, match="adapt 'forever=3': expected forgetting=SECONDS"):
        cml.sim.run_episode(pendulum, adapt="forever=3", **episode)
    with pytest.raises(ValueError, match="adapt: "):
        cml.sim.run_episode(pendulum, adapt="forgetting=-1", **episode)
    with pytest.raises(ValueError, match="refit_hz"):
        cml.sim.run_episode(pendulum, adapt="forgetting=2", refit_hz=1000, **episode)
    with pytest.raises(ValueError, match="prior: applies to adapt only"):
        cml.sim.run_episode(pendulum, prior=tmp_path / "stats.json", **episode)
    with pytest.raises(ValueError, match="adapt: expected a model"):
        cml.sim.run_episode(pendulum, seconds=1, objective="angle=0", adapt="forgetting=2")
    with pytest.raises(FileNotFoundError, match="stats.json"):
        cml.sim.run_episode(pendulum, adapt="forgetting=2", prior=tmp_path / "stats.json",
                            **episode)
