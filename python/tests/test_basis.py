"""Feature libraries from Python: cml.Basis, fits with basis= and grow=, the model's library
through save and load, and the errors that name the column of a specification."""

import numpy as np
import pytest

import cml

DT = 0.02


def pendulum(n, seed):
    """Episodes of 40 steps of a torque-driven pendulum, w+ = w + dt (-9.81 sin q - 0.5 w + 2 u),
    q+ = q + dt w+, from random starts; measurement noise 1e-4 on the next state."""
    rng = np.random.default_rng(seed)
    S, A, Y = np.empty((n, 2)), rng.uniform(-3, 3, size=(n, 1)), np.empty((n, 2))
    for t in range(n):
        if t % 40 == 0:
            q, w = rng.uniform(-3, 3), rng.uniform(-3, 3)
        S[t] = q, w
        w = w + DT * (-9.81 * np.sin(q) - 0.5 * w + 2.0 * A[t, 0])
        q = q + DT * w
        Y[t] = q, w
    return S, A, Y + 1e-4 * rng.normal(size=Y.shape)


def test_basis_names_evaluation_and_jacobian():
    basis = cml.Basis(["q", "w", "u"], "trig(q):1 * poly(u):1 + poly:1 + w*sin(q)")
    assert basis.spec == "trig(q):1*poly(u):1 + poly:1 + w*sin(q)"
    assert basis.feature_names == ["sin(q)*u", "cos(q)*u", "q", "w", "u", "sin(q)*w"]
    assert basis.degree is None and basis.num_features == 6
    assert cml.PolynomialBasis is cml.Basis
    assert cml.Basis(["a", "b"], 2).degree == 2
    assert cml.Basis(["a", "b"], 2).feature_names == ["a", "b", "a^2", "a*b", "b^2"]
    z = np.array([0.7, -0.4, 1.3])
    psi = basis.evaluate(z[np.newaxis, :])[0]
    q, w, u = z
    np.testing.assert_allclose(psi, [np.sin(q) * u, np.cos(q) * u, q, w, u, np.sin(q) * w],
                               rtol=1e-15)
    h = 1e-6
    numeric = np.column_stack([
        (basis.evaluate((z + h * e)[np.newaxis, :])[0] - basis.evaluate((z - h * e)[np.newaxis, :])[0])
        / (2 * h) for e in np.eye(3)])
    np.testing.assert_allclose(basis.jacobian(z), numeric, atol=1e-8)


def test_fit_with_a_library_finds_the_pendulums_terms_and_saves_it(tmp_path):
    S, A, Y = pendulum(1200, 1)
    model = cml.fit(S, A, Y, basis="poly:1 + trig(q):1", state_names=["q", "w"],
                    action_names=["u"])
    assert model.basis_ == "poly:1 + trig(q):1"
    assert model.feature_names_ == ["q", "w", "u", "sin(q)", "cos(q)"]
    w_row = model.coef_[1]
    assert w_row[3] == pytest.approx(-DT * 9.81, rel=5e-3)
    assert w_row[2] == pytest.approx(DT * 2.0, rel=5e-3)
    # Degree 2 has no sin and predicts worse on new data.
    S_test, A_test, Y_test = pendulum(400, 2)
    poly = cml.fit(S, A, Y, state_names=["q", "w"], action_names=["u"])
    assert poly.basis_ == "poly:2" and poly.model_.degree == 2
    assert model.score(S_test, A_test, Y_test) > poly.score(S_test, A_test, Y_test)
    # The file keeps the library; load rebuilds the same features and predictions.
    model.save(tmp_path / "trig.json")
    loaded = cml.load(tmp_path / "trig.json")
    assert loaded.basis == "poly:1 + trig(q):1" and loaded.degree == 2
    assert loaded.model_.degree is None
    assert loaded.feature_names_ == model.feature_names_
    np.testing.assert_array_equal(loaded.predict(S_test, A_test), model.predict(S_test, A_test))
    # Ridge takes any library.
    ridge = cml.fit(S, A, Y, method="ridge", basis="poly:1 + trig(s0):1")
    assert ridge.model_.num_features == 5


def test_grow_reports_its_rounds():
    S, A, Y = pendulum(1200, 3)
    model = cml.fit(S, A, Y, basis="poly:1", grow={"max_rounds": 3}, state_names=["q", "w"],
                    action_names=["u"])
    rounds = model.growth_
    assert 2 <= len(rounds) <= 4
    assert rounds[0].features == 3 and rounds[0].added == 0
    kept = [r for r in rounds if r.accepted]
    assert all(b.criterion < a.criterion for a, b in zip(kept, kept[1:]))
    assert model.basis_.startswith("poly:1 + ")
    assert model.fit_summary_.growth_stop in ("no-improvement", "max-rounds", "max-features",
                                              "no-candidates")
    assert model.paths_ is None
    # The same from a table, as cml fit --grow reads a log.
    table = {"t": np.arange(len(S)) * DT, "episode": np.arange(len(S)) // 40,
             "q": S[:, 0], "w": S[:, 1], "u": A[:, 0]}
    from_log = cml.ForwardModel(basis="poly:1", grow=True).fit_log(table, ["q", "w"], ["u"])
    assert from_log.growth_[0].features == 3


def test_bad_libraries_and_growth_options_are_value_errors():
    S, A, Y = pendulum(200, 4)
    with pytest.raises(ValueError, match=r"column 15: unknown variable 'q9' \(the inputs are q, w, u\)"):
        cml.fit(S, A, Y, basis="poly:2 + trig(q9):1", state_names=["q", "w"], action_names=["u"])
    with pytest.raises(ValueError, match=r"column 9: expected poly, trig"):
        cml.fit(S, A, Y, basis="poly:2 +")
    with pytest.raises(ValueError, match="grow applies to method lasso only"):
        cml.fit(S, A, Y, method="ridge", grow=True)
    with pytest.raises(ValueError, match="grow: unknown option 'rounds'"):
        cml.fit(S, A, Y, grow={"rounds": 2})
    with pytest.raises(ValueError, match="max_rounds >= 1"):
        cml.fit(S, A, Y, grow={"max_rounds": 0})
