"""The simulated robot through Python (skipped when built without CML_BUILD_SIM)."""

import numpy as np
import pytest

import cml

pytestmark = pytest.mark.skipif(not cml.HAVE_SIM, reason="built without the MuJoCo simulation")


def test_robot_balances_with_arms_still():
    robot = cml.sim.Robot()
    robot.reset(cml.sim.RobotPose(pitch_rad=0.02))
    for _ in range(50):
        status = robot.step(0.0, 0.0)
    assert status == "ok" and robot.status == "ok"
    assert robot.state.shape == (len(cml.sim.STATE_NAMES),)
    # Two seconds after a 0.02 rad push the LQR has the pitch back near upright.
    assert abs(robot.state_of("pitch")) < 0.02
    assert robot.time_s == pytest.approx(50 * robot.action_period_s)


def test_bad_options_raise_value_error():
    options = cml.sim.RobotOptions()
    options.slope_deg = 45.0
    with pytest.raises(ValueError, match="slope"):
        cml.sim.Robot(options)
    with pytest.raises(ValueError, match="balancer"):
        options.balancer = "sideways"


def test_a_missing_robot_file_raises_file_not_found(tmp_path):
    options = cml.sim.RobotOptions()
    options.model_path = str(tmp_path / "missing.xml")
    with pytest.raises(FileNotFoundError, match="missing.xml: cannot open"):
        cml.sim.Robot(options)


def test_an_exploration_log_fits_the_papers_state():
    log = cml.sim.explore(seconds=30.0, seed=3)
    columns = log["columns"]
    assert columns[:2] == ["t", "episode"]
    table = {name: log["values"][:, j] for j, name in enumerate(columns)}
    state = list(cml.sim.STATE_NAMES)
    action = list(cml.sim.ACTION_NAMES)
    model = cml.ForwardModel().fit_log(table, state=state, action=action)
    # The locked joints read as constants and are set aside: the paper's 10 states remain.
    assert len(model.state_names_) == 10
    assert {name for name, _ in model.dropped_} == set(state[10:])
    assert len(model.feature_names_) == 90
