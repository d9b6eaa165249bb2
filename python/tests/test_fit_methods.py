"""cml.fit with each method (lasso, ridge, lwpr) on the same C++ code as `cml fit`: the
models predict, drive the controller, save and load; LWPR's learner and its bad input."""

import numpy as np
import pytest

import cml
from conftest import ACTION, STATE, planted_transitions


@pytest.fixture(scope="module")
def data():
    return planted_transitions(800)


def names():
    return dict(state_names=STATE, action_names=ACTION)


def test_ridge_keeps_every_feature_shrunk_by_a_penalty_per_output(data):
    S, A, S_next = data
    ridge = cml.fit(S, A, S_next, method="ridge", **names())
    lasso = cml.fit(S, A, S_next, method="lasso", **names())
    assert isinstance(ridge, cml.ForwardModel) and ridge.method == "ridge"
    summary = ridge.fit_summary_
    assert (summary.method, summary.criterion) == ("ridge", "gcv")
    k = ridge.coef_.shape[1]
    assert all(len(s) == k for s in ridge.selected_)
    assert np.all(ridge.alpha_ > 0) and np.all((ridge.df_ > 0) & (ridge.df_ < k))
    assert ridge.paths_ is None and np.all(np.isnan(lasso.df_))
    # The planted dynamics at noise 0.01: both predict to the noise.
    for model in (ridge, lasso):
        assert np.sqrt(np.mean((model.predict(S, A) - S_next) ** 2)) < 0.012
    with pytest.raises(ValueError, match="criterion applies to method lasso only, not to "
                                         "method ridge"):
        cml.fit(S, A, S_next, method="ridge", criterion="aic")
    with pytest.raises(ValueError, match="method: expected one of lasso, ridge, lwpr"):
        cml.fit(S, A, S_next, method="elastic-net")


def test_ridge_penalty_is_the_minimum_of_gcv_computed_from_the_rows(data):
    S, A, S_next = data
    ridge = cml.fit(S, A, S_next, method="ridge", **names())
    psi = cml.PolynomialBasis(STATE + ACTION, 2).evaluate(np.hstack([S, A]))
    X = (psi - psi.mean(axis=0)) / psi.std(axis=0)
    n = X.shape[0]
    U, s, _ = np.linalg.svd(X, full_matrices=False)
    for i in range(len(STATE)):
        y = S_next[:, i] - S_next[:, i].mean()
        uy = U.T @ y

        def gcv(lam):
            shrink = s ** 2 / (s ** 2 + lam)
            rss = np.sum((y - U @ (shrink * uy)) ** 2)
            return n * rss / (n - 1 - shrink.sum()) ** 2

        alpha = ridge.alpha_[i]
        assert gcv(alpha) == pytest.approx(ridge.criterion_value_[i], rel=1e-9)
        assert gcv(alpha) <= min(gcv(alpha * 1.01), gcv(alpha / 1.01))
        assert ridge.df_[i] == pytest.approx(np.sum(s ** 2 / (s ** 2 + alpha)), rel=1e-9)


def test_every_method_predicts_drives_the_controller_and_round_trips(data, tmp_path):
    S, A, S_next = data
    models = {
        "lasso": cml.fit(S, A, S_next, **names()),
        "ridge": cml.fit(S, A, S_next, method="ridge", **names()),
        "lwpr": cml.fit(S, A, S_next, method="lwpr", init_D=0.5, update_D=False, epochs=2,
                        seed=3, **names()),
    }
    assert isinstance(models["lwpr"], cml.LwprModel) and isinstance(models["lwpr"], cml.Model)
    for method, model in models.items():
        path = tmp_path / f"{method}.json"
        model.save(path)
        loaded = cml.load(path)
        np.testing.assert_array_equal(loaded.predict(S, A), model.predict(S, A))
        np.testing.assert_array_equal(loaded.jacobian_action(S[:5], A[:5]),
                                      model.jacobian_action(S[:5], A[:5]))
        controller = cml.Controller(model, "wheel_left_vel=0,wheel_right_vel=0")
        out = controller.step(S[0], A[0])
        assert np.all(np.isfinite(out.action)), method
    lwpr = models["lwpr"]
    assert lwpr.kind == "lwpr" and lwpr.num_fields >= len(STATE)
    assert np.all(np.isfinite(lwpr.confidence(S[:3], A[:3])))
    # The same seed learns the same model, another seed another.
    again = cml.fit(S, A, S_next, method="lwpr", init_D=0.5, update_D=False, epochs=2, seed=3,
                    **names())
    other = cml.fit(S, A, S_next, method="lwpr", init_D=0.5, update_D=False, epochs=2, seed=4,
                    **names())
    assert again.to_json() == lwpr.to_json() and other.to_json() != lwpr.to_json()


def test_lwpr_learner_updates_one_sample_and_refuses_bad_input_unchanged():
    options = cml.LwprOptions()
    options.init_D = 4.0
    options.w_gen = 0.2
    lwpr = cml.Lwpr(2, 1, options)
    rng = np.random.default_rng(5)
    X = rng.uniform(-1, 1, (300, 2))
    Y = np.sin(2 * X[:, :1]) * X[:, 1:]
    summary = lwpr.fit(X, Y, epochs=2, seed=1)
    assert summary["updates"] == 600 and summary["fields"] == lwpr.fields_per_output
    lwpr.update(X[0], Y[0])
    model = cml.make_lwpr_model(lwpr, X, Y, ["x0", "x1"], [], ["y"], [])
    before = model.to_json()
    with pytest.raises(ValueError, match="lwpr update: expected 2 inputs and 1 targets, got 3"):
        lwpr.update(np.zeros(3), np.zeros(1))
    with pytest.raises(ValueError, match="lwpr update: inputs and targets must be finite"):
        lwpr.update(np.array([0.0, np.nan]), np.zeros(1))
    with pytest.raises(ValueError, match="lwpr fit: inputs and targets must be finite"):
        lwpr.fit(np.where(X > 0.99, np.inf, X), Y)
    assert cml.make_lwpr_model(lwpr, X, Y, ["x0", "x1"], [], ["y"], []).to_json() == before
    # The model's learner is a copy: learning on from it leaves the model as it is.
    learner = model.lwpr
    learner.update(X[1], Y[1])
    assert model.to_json() == before
    # Parameters out of range name the parameter and its range.
    for name, value, message in [("w_gen", 1.5, "w_gen: expected a number in (0, 1), got 1.5"),
                                 ("w_gen", 0.0, "w_gen: expected a number in (0, 1), got 0"),
                                 ("init_D", -1.0, "init_D: expected a positive definite matrix")]:
        bad = cml.LwprOptions()
        setattr(bad, name, value)
        with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
            cml.Lwpr(2, 1, bad)
    with pytest.raises(ValueError, match="unknown parameter 'initD'; known: init_D"):
        cml.fit(X, None, Y, method="lwpr", initD=1.0, target_names=["y"])
