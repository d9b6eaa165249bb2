"""cml.OnlineLearner: statistics that forget, refits inline and on the worker thread, the
hand-over to a controller, the refit log, bad options."""

import time

import numpy as np
import pytest

import cml
from conftest import ACTION, STATE, planted_transitions


def test_inline_refits_come_due_in_sample_time_and_fit_the_system():
    S, A, S_next = planted_transitions(400)
    learner = cml.OnlineLearner(STATE, ACTION, memory="forgetting", seconds=8.0,
                                sample_period=0.04, refit_hz=1.0, threaded=False)
    assert learner.refit_period_samples == 25
    assert learner.add_samples(S, A, S_next) == 400
    log = learner.log
    assert [r.attempt for r in log] == list(range(1, 17))
    assert [r.samples for r in log] == [25 * (i + 1) for i in range(16)]
    # 25 samples are too few for 27 features; then every refit makes a version
    assert not log[0].ok and "too few" in log[0].reason
    ok = [r for r in log if r.ok]
    assert [r.version for r in ok] == list(range(1, len(ok) + 1))
    assert all(r.started_s <= r.finished_s for r in log)
    assert learner.update()
    assert learner.version == ok[-1].version
    model = learner.model
    assert isinstance(model, cml.ForwardModel)
    assert model.output_names_ == STATE
    # Forgetting over 8 s (200 samples) of 400: a model of the system all the same
    assert model.score(S, A, S_next) > 0.99
    # N of the last refit: the weights' sum (1 - lambda^400) / (1 - lambda)
    lam = np.exp(-0.04 / 8.0)
    assert ok[-1].weight == pytest.approx((1 - lam ** 400) / (1 - lam), rel=1e-12)
    assert ok[-1].rows == 400


def test_a_window_holds_the_newest_samples():
    S, A, S_next = planted_transitions(300)
    learner = cml.OnlineLearner(STATE, ACTION, memory="window", seconds=4.0, window_blocks=4,
                                refit_hz=0.1, threaded=False)
    learner.add_samples(S, A, S_next)
    record = learner.refit_now()
    assert record.ok, record.reason
    # 4 blocks of 25 samples: 75 + 1 + 299 mod 25 = 100
    assert record.samples_held == 100
    assert record.rows == 100 and record.weight == 100.0


def test_non_finite_samples_are_rejected():
    S, A, S_next = planted_transitions(100)
    learner = cml.OnlineLearner(STATE, ACTION, refit_hz=0.1, threaded=False)
    assert learner.add_sample(S[0], A[0], S_next[0])
    s = S[1].copy()
    s[2] = np.nan
    assert not learner.add_sample(s, A[1], S_next[1])
    assert learner.rejected == 1 and learner.samples == 2


def test_install_hands_the_new_model_to_a_controller():
    S, A, S_next = planted_transitions(600)
    # Refits only when asked (due every 2500 samples)
    learner = cml.OnlineLearner(STATE, ACTION, refit_hz=0.01, threaded=False)
    learner.add_samples(S[:300], A[:300], S_next[:300])
    assert learner.refit_now().ok
    assert learner.update()
    # The controller starts on a copy of the model; install gives it the learner's own, once
    controller = cml.Controller(learner.model, "wheel_left_vel=0,wheel_right_vel=0")
    assert learner.install(controller)
    assert not learner.install(controller)
    learner.add_samples(S[300:], A[300:], S_next[300:])
    assert learner.refit_now().ok
    assert learner.install(controller)
    assert learner.version == 2
    out = controller.step(S[0], A[0])
    assert np.all(np.isfinite(out.action))


def test_the_worker_refits_while_samples_arrive():
    S, A, S_next = planted_transitions(2000)
    learner = cml.OnlineLearner(STATE, ACTION, memory="window", seconds=8.0, refit_hz=5.0)
    for i in range(2000):
        learner.add_sample(S[i], A[i], S_next[i])
    deadline = time.monotonic() + 20.0
    while not any(r.ok for r in learner.log) and time.monotonic() < deadline:
        time.sleep(0.01)
    assert any(r.ok for r in learner.log)
    while not learner.update() and time.monotonic() < deadline:
        time.sleep(0.001)
    assert learner.version >= 1
    assert learner.model.score(S, A, S_next) > 0.99


def test_bad_options_name_the_field():
    with pytest.raises(ValueError, match=r"^memory.forgetting_s: "):
        cml.OnlineLearner(STATE, ACTION, seconds=0.0)
    with pytest.raises(ValueError, match=r"^memory.window_s: "):
        cml.OnlineLearner(STATE, ACTION, memory="window", seconds=-1.0)
    with pytest.raises(ValueError, match=r"^memory kind: expected one of all, forgetting, window"):
        cml.OnlineLearner(STATE, ACTION, memory="forget")
    with pytest.raises(ValueError, match=r"^refit_hz: "):
        cml.OnlineLearner(STATE, ACTION, refit_hz=100.0)
    # 27 features need 28 samples' weight: a memory of 0.5 s at 25 Hz settles at 13
    with pytest.raises(ValueError, match=r"^memory.forgetting_s: a memory of 0.5 s.*fewer than the 28"):
        cml.OnlineLearner(STATE, ACTION, seconds=0.5)
    with pytest.raises(ValueError, match="unknown parameter 'keep_constant_inputs'"):
        cml.OnlineLearner(STATE, ACTION, keep_constant_inputs=False)
    learner = cml.OnlineLearner(STATE, ACTION, threaded=False)
    with pytest.raises(ValueError, match="expected 6 inputs"):
        learner.add_sample(np.zeros(3), np.zeros(2), np.zeros(4))
    with pytest.raises(ValueError, match="weight"):
        learner.add_sample(np.zeros(4), np.zeros(2), np.zeros(4), weight=-1.0)
    assert cml.MEMORY_KINDS == ["all", "forgetting", "window"]
