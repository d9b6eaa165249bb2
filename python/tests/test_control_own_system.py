"""The worked example of docs/control.md, "Control your own system": a torque-driven arm
simulated in numpy, logged as CSV, fitted with `cml fit`, controlled from Python."""

import importlib.util
import os

import numpy as np

EXAMPLE = os.path.join(os.path.dirname(__file__), "..", "..", "examples",
                       "control_your_own_system.py")

# The measure: within 2 % of the joint's explored range, held over the last 2 s.
REACHED_FRACTION = 0.02


def load_example():
    spec = importlib.util.spec_from_file_location("control_your_own_system", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_arm_reaches_and_holds_the_target_with_default_options(cml_binary, tmp_path):
    example = load_example()
    model, angles, statuses = example.main(cml_binary, str(tmp_path))
    assert model.action_kinds_ == ["torque", "torque"]
    explored = model.model_.input_max[0] - model.model_.input_min[0]
    last_2s = angles[-int(2.0 / example.DT):, 0]
    assert np.abs(last_2s - 0.5).max() < REACHED_FRACTION * explored
    assert statuses[-1] == "ok"
