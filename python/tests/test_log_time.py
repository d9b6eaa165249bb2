"""Time steps of a log: a gap in t splits the episode, in fit_log as in `cml fit`."""

import numpy as np

import cml


def test_a_dropped_second_splits_the_episode(tmp_path):
    t = np.arange(200) * 0.04
    t[120:] += 1.0  # one second lost before row 120
    x = np.sin(0.1 * np.arange(200))
    path = tmp_path / "log.csv"
    np.savetxt(path, np.column_stack([t, x]), delimiter=",", header="t,x", comments="")
    model = cml.ForwardModel(degree=1).fit_log(path, ["x"])
    info = model.log_info_
    assert info["transitions"] == 198 and info["episodes"] == 2
    steps = info["time_steps"]
    assert steps["gaps"] == 1 and steps["first_gap_line"] == 122
    np.testing.assert_allclose([steps["nominal"], steps["max"], steps["longest_gap"]],
                               [0.04, 0.04, 1.04], rtol=1e-9)
    # Without the split the pair across the gap is a transition.
    unsplit = cml.ForwardModel(degree=1).fit_log(path, ["x"], gap_ratio=0).log_info_
    assert unsplit["transitions"] == 199 and unsplit["time_steps"]["gaps"] == 0
