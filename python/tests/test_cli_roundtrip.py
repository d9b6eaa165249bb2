"""Round trips with the command line: a model fitted in one is read by the other and
predicts the same numbers (model files keep every double exactly)."""

import subprocess

import numpy as np

import cml
from conftest import ACTION, STATE


def run(binary, *args):
    result = subprocess.run([binary, *args], capture_output=True, text=True, check=False)
    assert result.returncode == 0, result.stderr
    return result.stdout


def cli_predictions(binary, model_path, data_path, tmp_path):
    out = tmp_path / "pred.csv"
    run(binary, "predict", "--model", str(model_path), "--data", str(data_path), "--out", str(out))
    table = np.genfromtxt(out, delimiter=",", names=True)
    return table


def log_arrays(log_path):
    data = np.genfromtxt(log_path, delimiter=",", names=True)
    return data, np.column_stack([data[n] for n in STATE]), np.column_stack([data[n] for n in ACTION])


def test_python_model_is_read_by_cml_inspect_and_predict(cml_binary, log_path, tmp_path):
    model = cml.ForwardModel().fit_log(log_path, state=STATE, action=ACTION)
    model_path = tmp_path / "model.json"
    model.save(model_path)
    summary = run(cml_binary, "inspect", str(model_path))
    assert "state (4): pitch, pitch_rate, wheel_left_vel, wheel_right_vel" in summary
    for i, name in enumerate(STATE):
        assert f"output {name}: {len(model.selected_[i])} of 27 features" in summary
    table = cli_predictions(cml_binary, model_path, log_path, tmp_path)
    _, S, A = log_arrays(log_path)
    expected = model.predict(S, A)
    for i, name in enumerate(STATE):
        np.testing.assert_array_equal(table[f"{name}_pred"], expected[:, i])


def test_cml_fit_model_loaded_in_python_predicts_the_same(cml_binary, log_path, tmp_path):
    model_path = tmp_path / "cli_model.json"
    run(cml_binary, "fit", "--data", log_path, "--state", ",".join(STATE), "--action", ",".join(ACTION),
        "--out", str(model_path), "--quiet")
    loaded = cml.load(model_path)
    table = cli_predictions(cml_binary, model_path, log_path, tmp_path)
    _, S, A = log_arrays(log_path)
    predicted = loaded.predict(S, A)
    for i, name in enumerate(STATE):
        np.testing.assert_array_equal(table[f"{name}_pred"], predicted[:, i])
    # The same log fitted in Python by the same reader gives the same model.
    in_python = cml.ForwardModel().fit_log(log_path, state=STATE, action=ACTION)
    np.testing.assert_array_equal(in_python.coef_, loaded.coef_)
    np.testing.assert_array_equal(in_python.intercept_, loaded.intercept_)
    np.testing.assert_array_equal(in_python.noise_covariance_, loaded.noise_covariance_)


def test_python_path_matches_cml_path(cml_binary, log_path, tmp_path):
    import json
    out = tmp_path / "path.json"
    inputs = STATE + ACTION
    # cml path regresses a column of the same row: the next pitch is not in the log, so
    # regress pitch_rate on the other columns of the row, in Python the same way.
    features = [n for n in inputs if n != "pitch_rate"]
    run(cml_binary, "path", "--data", log_path, "--features", ",".join(features), "--target", "pitch_rate",
        "--out", str(out), "--quiet")
    cli = json.loads(out.read_text())
    model = cml.ForwardModel().fit_log(log_path, state=features, targets=["pitch_rate"])
    path = model.paths_[0]
    assert cli["features"] == path.features
    assert len(cli["knots"]) == len(path.alphas)
    np.testing.assert_array_equal([k["alpha"] for k in cli["knots"]], path.alphas)
    np.testing.assert_array_equal(np.array([k["coefficients"] for k in cli["knots"]]).T, path.coefs)
