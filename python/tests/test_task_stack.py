"""The task stack through Python: objective levels, the controller's per-level report, and the
task-priority pieces (damped least squares, the null-space projector, the prioritized solver)
against their closed forms in numpy."""

import numpy as np
import pytest

import cml
from conftest import ACTION, STATE, planted_transitions


@pytest.fixture(scope="module")
def model():
    S, A, S_next = planted_transitions(3000)
    return cml.ForwardModel().fit(S, A, S_next, state_names=STATE, action_names=ACTION)


def test_objective_levels_parse_and_evaluate_alone():
    spec = cml.parse_objective_spec("wheel_left_vel=0 ; wheel_right_vel=1:2, pitch=0")
    assert [t.level for t in spec.terms] == [0, 1, 1]
    assert str(spec) == "wheel_left_vel=0:1;wheel_right_vel=1:2,pitch=0:1"
    objective = cml.Objective(spec, STATE)
    assert objective.num_levels == 2
    y = np.array([0.5, 0.0, 0.3, 0.25])
    value, grad = objective.level_value_and_gradient(1, y)
    assert value == pytest.approx(0.5 * 2 * 0.75 ** 2 + 0.5 * 0.25, rel=1e-15)
    np.testing.assert_allclose(grad, [0.5, 0, 0, -1.5], rtol=1e-15)
    assert objective.value(y) == pytest.approx(value + 0.5 * 0.09, rel=1e-15)
    assert cml.ObjectiveTerm("pitch", 0.0, 1.0, level=1).level == 1
    with pytest.raises(ValueError, match=r"level 2 out of range; it has 2 level"):
        objective.level_value_and_gradient(2, y)
    with pytest.raises(ValueError, match="empty"):
        cml.parse_objective_spec("pitch=0;;wheel_left_vel=0")


def test_the_controller_reports_every_level(model):
    controller = cml.Controller(model, "wheel_left_vel=0;wheel_right_vel=0", limits="null_space",
                                conflict_ratio=0.2)
    assert controller.options.limits == "null_space"
    assert controller.options.conflict_ratio == 0.2
    out = controller.step(np.array([0.1, 0.2, 0.6, 0.5]), np.zeros(2))
    assert len(out.levels) == 2
    for level in out.levels:
        assert level.status in cml.LEVEL_STATUSES
        assert 0.0 <= level.scale <= 1.0
    # Two actions, two one-row levels: both can be met, the first in full.
    assert out.levels[0].status in ("satisfied", "limited")
    assert out.objective == pytest.approx(out.levels[0].objective + out.levels[1].objective)
    assert "null_space" in cml.LIMIT_SCHEMES
    with pytest.raises(ValueError, match="limit scheme"):
        cml.Controller(model, "wheel_left_vel=0", limits="qp")


def test_damped_least_squares_is_the_pseudoinverse_when_well_conditioned():
    rng = np.random.default_rng(3)
    J = rng.normal(size=(3, 5))
    b = rng.normal(size=3)
    solver = cml.DampedLeastSquares(3, 5)
    solver.compute(J)
    np.testing.assert_allclose(solver.solve(b), np.linalg.pinv(J) @ b, atol=1e-12)
    sigma = np.linalg.svd(J, compute_uv=False)
    assert solver.sigma_max == pytest.approx(sigma[0], rel=1e-12)
    assert solver.sigma_min == pytest.approx(sigma[-1], rel=1e-12)
    assert solver.damping == 0.0 and not solver.near_singular


def test_damped_least_squares_damps_a_near_singular_jacobian():
    J = np.array([[1.0, 0.0], [0.0, 1e-4]])
    solver = cml.DampedLeastSquares(2, 2, damping=0.1, singular_ratio=1e-2)
    solver.compute(J)
    # lambda^2 = (0.1 sigma_max)^2 (1 - (r / 0.01)^2), r = 1e-4
    lam2 = 0.01 * (1.0 - 0.01 ** 2)
    assert solver.damping == pytest.approx(np.sqrt(lam2), rel=1e-12)
    assert solver.near_singular
    b = np.array([1.0, 1.0])
    expected = J.T @ np.linalg.solve(J @ J.T + lam2 * np.eye(2), b)
    np.testing.assert_allclose(solver.solve(b), expected, rtol=1e-10)


def test_the_projector_removes_directions_and_fixes_coordinates():
    projector = cml.NullSpaceProjector(3)
    v = np.array([[1.0], [1.0], [0.0]]) / np.sqrt(2.0)
    projector.remove(v)
    P = np.eye(3) - v @ v.T
    np.testing.assert_allclose(projector.matrix, P, atol=1e-15)
    assert projector.dimension == 2
    J = np.arange(6.0).reshape(2, 3)
    np.testing.assert_allclose(projector.project(J), J @ P, atol=1e-14)
    fixed, shift = projector.fix(2, 1e-9)
    assert fixed and shift[2] == pytest.approx(1.0)
    assert projector.dimension == 1
    np.testing.assert_allclose(projector.matrix[2], 0.0, atol=1e-15)
    projector.reset()
    np.testing.assert_array_equal(projector.matrix, np.eye(3))


def test_the_stack_is_siciliano_slotine_without_limits_and_keeps_priorities_with_them():
    rng = np.random.default_rng(5)
    J1, J2 = rng.normal(size=(2, 5)), rng.normal(size=(2, 5))
    x1, x2 = rng.normal(size=2), rng.normal(size=2)
    J, x = np.vstack([J1, J2]), np.concatenate([x1, x2])
    stack = cml.TaskStack([2, 2], 5)
    free = np.full(5, np.inf)
    delta = stack.solve(J, x, -free, free)
    # Siciliano-Slotine: delta_1 = J1^+ x1, then J2 in the null space of J1.
    J1p = np.linalg.pinv(J1)
    P1 = np.eye(5) - J1p @ J1
    d1 = J1p @ x1
    expected = d1 + np.linalg.pinv(J2 @ P1) @ (x2 - J2 @ d1)
    np.testing.assert_allclose(delta, expected, atol=1e-10)
    assert [level.status for level in stack.levels] == ["satisfied", "satisfied"]
    assert not stack.saturated
    # A box half the free solution's size: the box holds, and the first level, which no
    # longer fits, is scaled along its own direction (SNS), not bent by the second.
    bound = 0.5 * np.abs(expected).max()
    delta = stack.solve(J, x, np.full(5, -bound), np.full(5, bound))
    assert stack.saturated
    assert np.all(np.abs(delta) <= bound + 1e-12)
    first = stack.levels[0]
    assert first.status == "limited" and 0.0 < first.scale < 1.0
    np.testing.assert_allclose(J1 @ delta, first.scale * x1, atol=1e-9)


def test_bad_shapes_raise_value_errors():
    stack = cml.TaskStack([1, 2], 3)
    with pytest.raises(ValueError, match=r"TaskStack.solve: J: expected 3 x 3, got 2 x 3"):
        stack.solve(np.zeros((2, 3)), np.zeros(3), -np.ones(3), np.ones(3))
    with pytest.raises(ValueError, match="lo <= hi"):
        stack.solve(np.eye(3), np.zeros(3), np.ones(3), -np.ones(3))
    with pytest.raises(ValueError, match="at least one level"):
        cml.TaskStack([], 3)
    with pytest.raises(ValueError, match=r"DampedLeastSquares.compute: J: expected 2 x 2"):
        cml.DampedLeastSquares(2, 2).compute(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="j out of range"):
        cml.NullSpaceProjector(2).fix(2)
