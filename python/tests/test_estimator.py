"""The estimator against the model it wraps: predictions, Jacobians, paths, parameters."""

import pickle

import numpy as np
import pytest

import cml
from conftest import ACTION, STATE, planted_transitions

# Predictions are W psi + b evaluated in another order of operations: rounding only.
ROUNDING = 1e-12
# Central differences of a polynomial with step 1e-6: truncation ~1e-12, rounding ~1e-10.
FINITE_DIFFERENCE = 1e-7


@pytest.fixture(scope="module")
def fitted():
    S, A, S_next = planted_transitions(3000)
    model = cml.ForwardModel(degree=2, criterion="bic").fit(
        S, A, S_next, state_names=STATE, action_names=ACTION)
    return model, S, A, S_next


def test_fitted_attributes_have_the_documented_shapes(fitted):
    model, S, A, _ = fitted
    k = 6 + 21
    assert model.coef_.shape == (4, k)
    assert model.intercept_.shape == (4,)
    assert model.noise_covariance_.shape == (4, 4)
    assert model.powers_.shape == (k, 6)
    assert len(model.feature_names_) == k
    assert model.feature_names_[0] == "pitch"
    assert model.feature_names_[6] == "pitch^2"
    assert model.feature_names_[7] == "pitch*pitch_rate"
    assert model.output_names_ == STATE
    assert model.n_samples_ == S.shape[0]
    for i, selected in enumerate(model.selected_):
        np.testing.assert_array_equal(selected, np.flatnonzero(model.coef_[i]))


def test_coef_is_a_read_only_view_of_the_model_without_a_copy(fitted):
    model, *_ = fitted
    assert np.shares_memory(model.coef_, model.model_.W)
    assert not model.coef_.flags.writeable


def test_predict_is_w_psi_plus_b(fitted):
    model, S, A, _ = fitted
    basis = cml.PolynomialBasis(STATE + ACTION, 2)
    psi = basis.evaluate(np.hstack([S, A]))
    expected = psi @ model.coef_.T + model.intercept_
    np.testing.assert_allclose(model.predict(S, A), expected, rtol=0, atol=ROUNDING * np.abs(expected).max())
    np.testing.assert_allclose(model.predict(S[5], A[5]), expected[5], rtol=0, atol=1e-12)


def test_planted_support_is_found_and_predictions_are_noise_sized(fitted):
    model, S, A, S_next = fitted
    residual = S_next - model.predict(S, A)
    # Planted noise sd 0.01: residual sd within 10 % of it, covariance close to 1e-4 I.
    np.testing.assert_allclose(residual.std(axis=0), 0.01, rtol=0.1)
    np.testing.assert_allclose(np.diag(model.noise_covariance_), 1e-4, rtol=0.2)
    names = model.feature_names_
    assert "pitch*shoulder_left_ref" in [names[j] for j in model.selected_[2]]
    assert "pitch_rate^2" in [names[j] for j in model.selected_[3]]


def test_layouts_give_the_same_predictions(fitted):
    model, S, A, _ = fitted
    reference = model.predict(S, A)
    np.testing.assert_array_equal(model.predict(np.asfortranarray(S), np.asfortranarray(A)), reference)
    # A strided view (every other row) is read in place.
    wide = np.zeros((2 * S.shape[0], S.shape[1] + 3))
    wide[::2, 1:1 + S.shape[1]] = S
    np.testing.assert_array_equal(model.predict(wide[::2, 1:1 + S.shape[1]], A), reference)
    # Other dtypes are converted (a copy) to the same doubles.
    single = S.astype(np.float32)
    np.testing.assert_array_equal(model.predict(single, A), model.predict(single.astype(np.float64), A))


def test_jacobians_match_finite_differences(fitted):
    model, S, A, _ = fitted
    s, a, h = S[3], A[3], 1e-6
    J_a = model.jacobian_action(s, a)
    J_s = model.jacobian_state(s, a)
    assert J_a.shape == (4, 2) and J_s.shape == (4, 4)
    for j in range(2):
        e = np.eye(2)[j] * h
        fd = (model.predict(s, a + e) - model.predict(s, a - e)) / (2 * h)
        np.testing.assert_allclose(J_a[:, j], fd, rtol=0, atol=FINITE_DIFFERENCE)
    for j in range(4):
        e = np.eye(4)[j] * h
        fd = (model.predict(s + e, a) - model.predict(s - e, a)) / (2 * h)
        np.testing.assert_allclose(J_s[:, j], fd, rtol=0, atol=FINITE_DIFFERENCE)
    batched = model.jacobian_action(S[:10], A[:10])
    assert batched.shape == (10, 4, 2)
    np.testing.assert_array_equal(batched[3], J_a)


def test_paths_hold_the_criterion_the_fit_minimized(fitted):
    model, *_ = fitted
    assert len(model.paths_) == 4
    for i, path in enumerate(model.paths_):
        assert path.target == STATE[i]
        assert path.coefs.shape == (27, len(path.alphas))
        assert np.all(np.diff(path.alphas) <= 0)
        assert path.chosen == int(np.argmin(path.criterion))
        np.testing.assert_allclose(path.criterion[path.chosen], model.criterion_value_[i], rtol=1e-12)
        np.testing.assert_allclose(path.coefs[:, path.chosen], model.coef_[i], rtol=0, atol=1e-12)
        np.testing.assert_allclose(path.intercepts[path.chosen], model.intercept_[i], rtol=0, atol=1e-12)
        assert path.alphas[path.chosen] == pytest.approx(model.alpha_[i], rel=1e-12)


def test_delta_mode_predicts_next_values():
    S, A, S_next = planted_transitions(3000)
    nxt = cml.ForwardModel(target_mode="next").fit(S, A, S_next)
    delta = cml.ForwardModel(target_mode="delta").fit(S, A, S_next)
    # Same data, a shifted target: the predictions agree to within the noise level.
    np.testing.assert_allclose(delta.predict(S, A), nxt.predict(S, A), rtol=0, atol=0.01)
    assert delta.model_.target_mode == "delta"


def test_constant_inputs_are_dropped_and_full_width_input_is_accepted():
    S, A, S_next = planted_transitions(2000)
    S = np.hstack([S, np.full((S.shape[0], 1), 3.0)])
    S_next = np.hstack([S_next, np.full((S.shape[0], 1), 3.0)])
    model = cml.ForwardModel().fit(S, A, S_next)
    assert model.dropped_ == [("s4", "constant")]
    assert model.state_names_ == ["s0", "s1", "s2", "s3"]
    assert model.output_names_ == ["s0", "s1", "s2", "s3"]
    np.testing.assert_array_equal(model.predict(S, A), model.predict(S[:, :4], A))
    # Kept, the constant input stays an input with zero coefficients, and its next value an
    # output predicted as the constant.
    kept = cml.ForwardModel(keep_constant_inputs=True).fit(S, A, S_next)
    assert kept.dropped_ == [] and kept.state_names_ == [f"s{i}" for i in range(5)]
    s4 = kept.feature_names_.index("s4")
    assert (kept.coef_[:, s4] == 0).all()
    np.testing.assert_allclose(kept.predict(S, A)[:, 4], 3.0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(kept.predict(S, A)[:, :4], model.predict(S, A), rtol=0, atol=1e-9)


def test_fit_options_are_the_cores():
    options = cml.FitOptions()
    assert (options.degree, options.criterion, options.target_mode) == (2, "bic", "next")
    options.criterion = "aic-fixed-variance"
    options.action_kinds = ["torque", "velocity"]
    assert options.action_kinds == ["torque", "velocity"]
    with pytest.raises(ValueError, match="criterion: expected one of bic, "):
        options.criterion = "cp"
    with pytest.raises(ValueError, match="action kind: expected one of velocity, torque"):
        options.action_kinds = ["thrust"]
    options.degree = 0
    with pytest.raises(ValueError, match="degree >= 1"):
        options.validate()
    assert cml.TARGET_MODES == ["next", "delta"] and cml.ACTION_KINDS == ["velocity", "torque"]
    assert cml.ACTION_SCHEMES == ["auto", "proportional", "incremental"]
    assert "outside_domain" in cml.CONTROL_STATUSES


def test_get_params_set_params_and_clone_protocol():
    model = cml.ForwardModel(degree=3, criterion="aic")
    assert model.get_params() == {"method": "lasso", "degree": 3, "basis": None, "grow": False,
                                  "criterion": "aic", "standardize": True,
                                  "target_mode": "next", "max_steps": 0, "compute_paths": True,
                                  "keep_constant_inputs": False}
    assert model.set_params(degree=1, standardize=False) is model
    assert model.degree == 1 and model.standardize is False
    with pytest.raises(ValueError, match="Invalid parameter 'alpha'"):
        model.set_params(alpha=1.0)
    sklearn_base = pytest.importorskip("sklearn.base")
    clone = sklearn_base.clone(model)
    assert clone.get_params() == model.get_params() and clone is not model


def test_pickle_round_trip_predicts_the_same(fitted):
    model, S, A, _ = fitted
    copy = pickle.loads(pickle.dumps(model))
    np.testing.assert_array_equal(copy.predict(S, A), model.predict(S, A))
    assert copy.get_params() == model.get_params()


def test_save_and_load_predict_bit_for_bit(fitted, tmp_path):
    model, S, A, _ = fitted
    path = tmp_path / "model.json"
    model.save(path)
    loaded = cml.load(path)
    np.testing.assert_array_equal(loaded.predict(S, A), model.predict(S, A))
    np.testing.assert_array_equal(loaded.coef_, model.coef_)
    assert loaded.paths_ is None
    assert loaded.get_params()["criterion"] == "bic"
    # The fit's summary travels with the model: alpha, R^2, samples, timing.
    np.testing.assert_array_equal(loaded.alpha_, model.alpha_)
    np.testing.assert_array_equal(loaded.r2_, model.r2_)
    assert loaded.n_samples_ == model.n_samples_
    assert loaded.timing_ == model.timing_


def test_the_model_interface_and_the_fit_summary(fitted):
    model, S, A, _ = fitted
    core, summary = model.model_, model.fit_summary_
    assert isinstance(core, cml.FeatureModel) and isinstance(core, cml.Model)
    assert core.kind == "linear-features"
    assert core.state == STATE and core.action == ACTION
    assert core.action_kinds == ["velocity"] * len(ACTION)
    assert isinstance(summary, cml.FitSummary)
    assert summary.criterion == "bic" and summary.samples == S.shape[0]
    assert [o.target for o in summary.outputs] == core.output_names
    assert [o.alpha for o in summary.outputs] == list(model.alpha_)
    assert set(summary.timing) == {"read", "features", "gram", "paths", "total"}


def test_a_model_file_without_a_fit_summary_loads(fitted):
    model, S, A, _ = fitted
    text = cml._cml.model_to_json(model.model_)
    assert '"fit"' not in text
    loaded = cml.from_json(text)
    np.testing.assert_array_equal(loaded.predict(S, A), model.predict(S, A))
    assert loaded.fit_summary_ is None and loaded.n_samples_ is None
    assert np.isnan(loaded.alpha_).all()


def test_fit_log_from_a_table_equals_the_array_fit(log_path):
    data = np.genfromtxt(log_path, delimiter=",", names=True)
    from_file = cml.ForwardModel().fit_log(log_path, state=STATE, action=ACTION)
    from_table = cml.ForwardModel().fit_log({n: data[n] for n in data.dtype.names}, state=STATE, action=ACTION)
    from_structured = cml.ForwardModel().fit_log(data, state=STATE, action=ACTION)
    # Transitions by hand: consecutive rows of one episode.
    same = data["episode"][1:] == data["episode"][:-1]
    S = np.column_stack([data[n] for n in STATE])
    A = np.column_stack([data[n] for n in ACTION])
    from_arrays = cml.ForwardModel().fit(S[:-1][same], A[:-1][same], S[1:][same],
                                         state_names=STATE, action_names=ACTION)
    assert from_file.log_info_["episodes"] == 3
    assert from_file.log_info_["transitions"] == same.sum()
    np.testing.assert_array_equal(from_table.coef_, from_file.coef_)
    np.testing.assert_array_equal(from_structured.coef_, from_file.coef_)
    # Same sums in another block order: equal to rounding.
    np.testing.assert_allclose(from_arrays.coef_, from_file.coef_, rtol=1e-9, atol=1e-12)
    assert [list(s) for s in from_arrays.selected_] == [list(s) for s in from_file.selected_]


def test_compute_paths_false_skips_paths():
    S, A, S_next = planted_transitions(500)
    assert cml.ForwardModel(compute_paths=False).fit(S, A, S_next).paths_ is None


def test_ols_criterion_keeps_every_feature():
    S, A, S_next = planted_transitions(500)
    model = cml.ForwardModel(criterion="ols").fit(S, A, S_next)
    assert all(len(s) == 27 for s in model.selected_)
    assert model.paths_[0].chosen == -1 and len(model.paths_[0].criterion) == 0


def test_score_is_the_r2_of_the_next_state_averaged_over_outputs(fitted):
    model, S, A, S_next = fitted
    P = model.predict(S, A)
    # R^2 per output by its definition, then the plain mean (scikit-learn's uniform average).
    residual = ((S_next - P) ** 2).sum(axis=0)
    by_output = 1 - residual / ((S_next - S_next.mean(axis=0)) ** 2).sum(axis=0)
    assert model.score(S, A, S_next) == pytest.approx(by_output.mean(), rel=ROUNDING)
    assert model.score(S, A, P) == 1.0
    # Targets in the wrong column order score lower.
    assert model.score(S, A, S_next[:, ::-1]) < model.score(S, A, S_next)
    with pytest.raises(ValueError, match="score: S_next: expected shape"):
        model.score(S, A, S_next[:, :2])
    sklearn_metrics = pytest.importorskip("sklearn.metrics")
    reference = sklearn_metrics.r2_score(S_next, P)
    assert model.score(S, A, S_next) == pytest.approx(reference, rel=ROUNDING)


def test_score_of_a_model_with_a_dropped_constant_state():
    S, A, S_next = planted_transitions(500)
    S = np.column_stack([S, np.full(len(S), 2.0)])
    S_next = np.column_stack([S_next, np.full(len(S), 2.0)])
    model = cml.ForwardModel().fit(S, A, S_next)
    assert len(model.output_names_) == 4
    # The full-width next state is accepted: the outputs' columns are scored.
    outputs_only = model.score(S, A, S_next[:, :4])
    assert model.score(S, A, S_next) == pytest.approx(outputs_only, rel=ROUNDING)
