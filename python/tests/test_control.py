"""Objectives and the controller through Python."""

import numpy as np
import pytest

import cml
from conftest import ACTION, STATE, planted_transitions


@pytest.fixture(scope="module")
def model():
    S, A, S_next = planted_transitions(3000)
    return cml.ForwardModel().fit(S, A, S_next, state_names=STATE, action_names=ACTION)


def test_objective_value_and_gradient():
    objective = cml.Objective("wheel_left_vel=0:2, wheel_right_vel=1", STATE)
    y = np.array([0.3, -0.2, 0.5, 0.25])
    value, grad = objective.value_and_gradient(y)
    assert value == pytest.approx(0.5 * 2 * 0.25 + 0.5 * 0.75 ** 2, rel=1e-15)
    np.testing.assert_allclose(grad, [0, 0, 1.0, -0.75], rtol=1e-15)
    assert objective.value(y) == value
    np.testing.assert_array_equal(objective.hessian_diagonal(), [0, 0, 2, 1])
    assert str(cml.parse_objective_spec("a=0:1,b=2")) == "a=0:1,b=2:1"


def test_a_step_reduces_the_predicted_objective(model):
    controller = cml.Controller(model, "wheel_left_vel=0,wheel_right_vel=0", gain=0.5)
    assert controller.effectors == ACTION
    s = np.array([0.1, 0.2, 0.6, 0.5])
    objective = cml.Objective("wheel_left_vel=0,wheel_right_vel=0", model.output_names_)
    before = objective.value(model.predict(s, np.zeros(2)))
    out = controller.step(s, np.zeros(2))
    assert out.status == "ok"
    assert out.action.shape == (2,)
    # A damped Gauss-Newton direction is a descent direction of phi(f(s, a)).
    after = objective.value(model.predict(s, out.action))
    assert after < before


def test_non_finite_state_gives_the_safe_action(model):
    controller = cml.Controller(model, "wheel_left_vel=0", safe_action=[0.0, 0.0])
    out = controller.step(np.array([np.nan, 0, 0, 0]), np.zeros(2))
    assert out.status == "non_finite_input"
    np.testing.assert_array_equal(out.action, [0.0, 0.0])


def test_held_effector_does_not_move(model):
    controller = cml.Controller(model, "wheel_left_vel=0", effectors=["shoulder_right_ref"])
    out = controller.step(np.array([0.0, 0.0, 0.5, 0.0]), np.zeros(2))
    assert out.action[0] == 0.0 and out.action[1] != 0.0
    assert controller.effectors == ["shoulder_right_ref"]
