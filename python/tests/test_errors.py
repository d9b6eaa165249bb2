"""Bad input raises ValueError with the library's message (a missing file,
FileNotFoundError), never a crash."""

import numpy as np
import pytest

import cml
from conftest import ACTION, STATE, planted_transitions


@pytest.fixture(scope="module")
def data():
    return planted_transitions(400)


@pytest.fixture(scope="module")
def model(data):
    return cml.ForwardModel().fit(*data)


def test_wrong_shapes_in_fit(data):
    S, A, S_next = data
    with pytest.raises(ValueError, match="fit: S and A: expected arrays with the same number of rows, got 400 and 399"):
        cml.ForwardModel().fit(S, A[:-1], S_next)
    with pytest.raises(ValueError, match=r"fit: Y: expected 4 columns \(one per target name\), got 3"):
        cml.ForwardModel().fit(S, A, S_next[:, :3])
    with pytest.raises(ValueError, match="expected a 2-D array"):
        cml.ForwardModel().fit(S[:, 0], A, S_next)
    with pytest.raises(ValueError, match="expected 4 state names"):
        cml.ForwardModel().fit(S, A, S_next, state_names=["a", "b"])


def test_non_finite_values(data, model):
    S, A, S_next = data
    bad = S.copy()
    bad[10, 2] = np.nan
    with pytest.raises(ValueError, match="fit: inputs and targets must be finite"):
        cml.ForwardModel().fit(bad, A, S_next)
    with pytest.raises(ValueError, match=r"predict: row 10 of S or A is not finite \(NaN or Inf\)"):
        model.predict(bad, A)
    with pytest.raises(ValueError, match="jacobian_action: row 0 of S or A is not finite"):
        model.jacobian_action(np.full(4, np.inf), A[0])
    with pytest.raises(ValueError, match="lars_path: X and y must be finite"):
        cml.lars_path(bad, S_next[:, 0])


def test_unknown_options(data):
    S, A, S_next = data
    with pytest.raises(ValueError, match="bic-fixed-variance"):
        cml.ForwardModel(criterion="cp").fit(S, A, S_next)
    with pytest.raises(ValueError, match="delta"):
        cml.ForwardModel(target_mode="diff").fit(S, A, S_next)
    with pytest.raises(ValueError, match="degree"):
        cml.ForwardModel(degree=0).fit(S, A, S_next)


def test_too_few_samples():
    S, A, S_next = planted_transitions(20)
    with pytest.raises(ValueError, match="20 samples are too few for 27 features: at least 28 are needed"):
        cml.ForwardModel().fit(S, A, S_next)


def test_predict_shapes_and_not_fitted(model, data):
    S, A, _ = data
    with pytest.raises(ValueError, match=r"predict: S: expected 4 columns \(the model's state inputs\), got 3"):
        model.predict(S[:, :3], A)
    with pytest.raises(ValueError, match="predict: S and A"):
        model.predict(S, A[:5])
    with pytest.raises(cml.NotFittedError):
        cml.ForwardModel().predict(S, A)
    with pytest.raises(ValueError, match="expected numbers"):
        model.predict([["a", "b", "c", "d"]], A[:1])


def test_corrupted_model_files(model, tmp_path):
    path = tmp_path / "model.json"
    model.save(path)
    text = path.read_text()
    truncated = tmp_path / "truncated.json"
    truncated.write_text(text[: len(text) // 2])
    with pytest.raises(ValueError, match="truncated.json"):
        cml.load(truncated)
    wrong = tmp_path / "wrong.json"
    wrong.write_text(text.replace('"cml-forward-model"', '"something-else"'))
    with pytest.raises(ValueError, match="format"):
        cml.load(wrong)
    with pytest.raises(FileNotFoundError, match="missing.json: cannot open"):
        cml.load(tmp_path / "missing.json")
    with pytest.raises(ValueError):
        cml.from_json("{}")


def test_bad_logs(log_path, tmp_path):
    with pytest.raises(ValueError, match="no_such_column"):
        cml.ForwardModel().fit_log(log_path, state=["no_such_column"], action=ACTION)
    bad = tmp_path / "bad.csv"
    bad.write_text("t,pitch\n0,1\n1,x\n")
    with pytest.raises(ValueError, match="bad.csv:3:"):
        cml.ForwardModel().fit_log(bad, state=["pitch"])
    with pytest.raises(ValueError, match="fit_log: expected a CSV path"):
        cml.ForwardModel().fit_log(42, state=STATE)
    with pytest.raises(FileNotFoundError, match="missing.csv"):
        cml.ForwardModel().fit_log(tmp_path / "missing.csv", state=STATE)


def test_errors_about_a_table_name_the_table_not_a_temporary_file():
    table = {"t": np.arange(50.0), "pitch": np.sin(np.arange(50.0))}
    with pytest.raises(ValueError) as error:
        cml.ForwardModel().fit_log(table, state=["pitch", "no_such_column"])
    message = str(error.value)
    assert message.startswith("<table>") and "no_such_column" in message, message
    assert "log.csv" not in message and "cml-" not in message, message


def test_controller_and_objective_errors(model, data):
    with pytest.raises(ValueError, match="unknown action 'elbow'"):
        cml.Controller(model, "s0=0", effectors=["elbow"])
    with pytest.raises(ValueError, match="column"):
        cml.parse_objective_spec("s0=zero")
    with pytest.raises(ValueError, match="unknown option"):
        cml.Controller(model, "s0=0", gian=0.5)
    with pytest.raises(ValueError, match="s9"):
        cml.Objective("s9=0", ["s0", "s1"])
    controller = cml.Controller(model, "s0=0")
    with pytest.raises(ValueError):
        controller.step(np.zeros(3), np.zeros(2))
