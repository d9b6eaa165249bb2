"""Shared data for the cml Python tests: planted dynamics with a seeded local RNG."""

import os
import shutil

import numpy as np
import pytest

STATE = ["pitch", "pitch_rate", "wheel_left_vel", "wheel_right_vel"]
ACTION = ["shoulder_left_ref", "shoulder_right_ref"]


def planted_transitions(n, seed=7, noise=0.01):
    """S (n x 4), A (n x 2), S_next: a linear map plus two quadratic terms plus noise."""
    rng = np.random.default_rng(seed)
    S = rng.normal(size=(n, len(STATE)))
    A = rng.uniform(-1.0, 1.0, size=(n, len(ACTION)))
    transition = np.array([[0.9, 0.1, 0.0, 0.0],
                           [-0.2, 0.8, 0.05, 0.05],
                           [0.0, 0.3, 0.95, 0.0],
                           [0.0, 0.3, 0.0, 0.95]])
    action_gain = np.array([[0.0, 0.0], [0.4, 0.4], [0.5, -0.1], [-0.1, 0.5]])
    S_next = S @ transition.T + A @ action_gain.T
    S_next[:, 2] += 0.2 * S[:, 0] * A[:, 0]
    S_next[:, 3] += 0.1 * S[:, 1] ** 2
    S_next += noise * rng.normal(size=S_next.shape)
    return S, A, S_next


def write_log(path, episodes=3, steps=400, seed=11):
    """A CSV log of consecutive rows (t, episode, state, action) from the planted dynamics."""
    rng = np.random.default_rng(seed)
    rows = []
    for episode in range(episodes):
        s = rng.normal(scale=0.1, size=len(STATE))
        for t in range(steps):
            a = rng.uniform(-1.0, 1.0, size=len(ACTION))
            rows.append([t * 0.04, episode, *s, *a])
            s_next = 0.9 * s + 0.02 * np.array([s[1], s[0], -s[3], s[2]])
            s_next[1:] += 0.3 * a[0] - 0.1 * a[1]
            s_next[2] += 0.2 * s[0] * a[0]
            s = s_next + 0.01 * rng.normal(size=len(STATE))
    np.savetxt(path, np.array(rows), delimiter=",", header=",".join(["t", "episode", *STATE, *ACTION]),
               comments="", fmt="%.17g")
    return path


@pytest.fixture
def log_path(tmp_path):
    return str(write_log(tmp_path / "log.csv"))


@pytest.fixture
def cml_binary():
    """The built command line tool (CML_BINARY, set by CMake), or skip when it is not built."""
    path = os.environ.get("CML_BINARY") or shutil.which("cml")
    if not path or not os.path.exists(path):
        pytest.skip("the cml command line tool is not built (CML_BINARY unset)")
    return path
