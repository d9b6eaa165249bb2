#!/usr/bin/env python3
"""Feature libraries compared (docs/learning.md, "Feature libraries: evidence").

    PYTHONPATH=build/python /usr/bin/python3 scripts/basis_study.py [--out DIR] [--cml build/cml]
        [--rows 20000] [--no-ubot] [--no-degree4-ubot]

For a pendulum, a geared two-joint arm and a double pendulum (the systems of
tests/core/systems.h, simulated here with numpy), and for the uBot's exploration log (the
paper's: `cml reproduce` writes it; a second exploration with seed 2 is the held-out log), it
fits degree 2, degree 4, a library with sin and cos of the angles, and a library grown from
poly:1 + trig(angles):1, all by lasso + BIC, and prints Markdown tables: held-out one-step and
25-step nMSE, features selected, fit time, and for the first two systems whether the selected
terms are the true ones. On the uBot each library's controller model (the state without the
wheel angles, as `cml reproduce` fits it) runs the paper's ramp (`cml ramp --model`): distance
rolled and settle time, beside `cml reproduce`'s own run. A last table sets the RSS the fit
computes from the moments beside that of its predictions, for degree 2 and one trigonometric
feature added. Everything is seeded; results also go to DIR/basis_study.json.
"""

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np

import cml

DT = 0.02
EPISODE = 50  # steps of a toy system's episode (1 s)
HORIZON = 25  # steps of the multi-step prediction


# ---- The toy systems (as tests/core/systems.h)

def pendulum_step(s, a):
    w = s[1] + DT * (-9.81 * np.sin(s[0]) - 0.5 * s[1] + 2.0 * a[0])
    return np.array([s[0] + DT * w, w])


def arm_step(s, u):
    q1, q2, w1, w2 = s
    g12 = 3.0 * np.cos(q1 + q2)
    v1 = w1 + DT * (u[0] - 0.8 * w1 - 6.0 * np.cos(q1) - g12) / 1.5
    v2 = w2 + DT * (u[1] - 0.8 * w2 - g12) / 0.8
    return np.array([q1 + DT * v1, q2 + DT * v2, v1, v2])


def double_pendulum_rate(s, u):
    m1, m2, g, b = 2.0, 1.0, 9.81, 0.2
    q1, q2, w1, w2 = s
    d = q1 - q2
    den = 2 * m1 + m2 - m2 * np.cos(2 * d)
    a1 = (-g * (2 * m1 + m2) * np.sin(q1) - m2 * g * np.sin(q1 - 2 * q2)
          - 2 * np.sin(d) * m2 * (w2 * w2 + w1 * w1 * np.cos(d))) / den + u - b * w1
    a2 = (2 * np.sin(d) * (w1 * w1 * (m1 + m2) + g * (m1 + m2) * np.cos(q1)
                           + w2 * w2 * m2 * np.cos(d))) / den - b * w2
    return np.array([w1, w2, a1, a2])


def double_pendulum_step(s, a):
    h = DT / 4
    x = np.array(s, dtype=float)
    for _ in range(4):
        k1 = double_pendulum_rate(x, a[0])
        k2 = double_pendulum_rate(x + h / 2 * k1, a[0])
        k3 = double_pendulum_rate(x + h / 2 * k2, a[0])
        k4 = double_pendulum_rate(x + h * k3, a[0])
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


SYSTEMS = {
    # name: state, action, step, start box, keep box, torque, angles, true terms per output
    "pendulum": (["q", "w"], ["u"], pendulum_step, [3.0, 4.0], [3.5, 10.0], 3.0, ["q"],
                 {"q": {"q", "w", "sin(q)", "u"}, "w": {"w", "sin(q)", "u"}}),
    "geared arm": (["q1", "q2", "w1", "w2"], ["u1", "u2"], arm_step, [3.0] * 4,
                   [3.5, 3.5, 8.0, 8.0], 8.0, ["q1", "q2"],
                   {"q1": {"q1", "w1", "u1", "cos(q1)", "cos(q1)*cos(q2)", "sin(q1)*sin(q2)"},
                    "q2": {"q2", "w2", "u2", "cos(q1)*cos(q2)", "sin(q1)*sin(q2)"},
                    "w1": {"w1", "u1", "cos(q1)", "cos(q1)*cos(q2)", "sin(q1)*sin(q2)"},
                    "w2": {"w2", "u2", "cos(q1)*cos(q2)", "sin(q1)*sin(q2)"}}),
    "double pendulum": (["q1", "q2", "w1", "w2"], ["u"], double_pendulum_step, [2.0] * 4,
                        [3.0, 3.0, 10.0, 10.0], 4.0, ["q1", "q2"], None),
}


def simulate(name, rows, seed, noise=1e-4):
    """Episodes of EPISODE steps from random starts (ending early where a state leaves its
    box), random torques held 5 steps: S, A, the noisy next states Y, the exact ones, and each
    row's episode."""
    _, _, step, start, keep, torque, _, _ = SYSTEMS[name]
    rng = np.random.default_rng(seed)
    start, keep = np.array(start), np.array(keep)
    n_s, n_a = len(SYSTEMS[name][0]), len(SYSTEMS[name][1])
    S, A, X = np.empty((rows, n_s)), np.empty((rows, n_a)), np.empty((rows, n_s))
    episode = np.empty(rows, dtype=int)
    s, a, e = start * rng.uniform(-1, 1, n_s), np.zeros(n_a), 0
    for t in range(rows):
        if t % 5 == 0:
            a = torque * rng.uniform(-1, 1, n_a)
        nxt = step(s, a)
        S[t], A[t], X[t], episode[t] = s, a, nxt, e
        if np.any(np.abs(nxt) > keep) or (t + 1) % EPISODE == 0:
            s, e = start * rng.uniform(-1, 1, n_s), e + 1
        else:
            s = nxt
    return S, A, X + noise * rng.normal(size=X.shape), X, episode


# ---- Measures

def nmse(P, Y, scale):
    """Mean over outputs of the mean squared error over each output's variance."""
    with np.errstate(over="ignore", invalid="ignore"):
        mse = np.mean((P - Y) ** 2, axis=0)
    return float(np.mean(mse / scale))


def rollout_nmse(model, S, A, X, episode, state_index, scale):
    """HORIZON-step predictions from every start in an episode that has HORIZON more
    transitions, the actions as logged; the error at the last step against the true state."""
    starts = [t for t in range(len(S) - HORIZON + 1)
              if episode[t] == episode[t + HORIZON - 1]]
    if not starts:
        return float("nan")
    starts = np.array(starts)
    s = S[starts][:, state_index]
    for h in range(HORIZON):
        a = A[starts + h]
        with np.errstate(over="ignore", invalid="ignore"):
            s = model.predict(s, a)
        # A diverged prediction stays diverged (and finite, for the next step's input).
        s = np.where(np.isfinite(s), np.clip(s, -1e150, 1e150), 1e150)
    return nmse(s, X[starts + HORIZON - 1][:, state_index], scale)


def selected_terms(model):
    return {out: {model.feature_names_[m] for m in sel}
            for out, sel in zip(model.output_names_, model.selected_)}


def true_terms_report(model, truth, Z, noise):
    """Whether every true term is selected, and how many others move an output by more than
    the noise (|w| sd(psi) > noise)."""
    psi = model.model_.library.evaluate(Z)
    sd = psi.std(axis=0)
    found, extra = True, 0
    for i, out in enumerate(model.output_names_):
        chosen = {model.feature_names_[m] for m in model.selected_[i]}
        found = found and truth[out] <= chosen
        for m in model.selected_[i]:
            if model.feature_names_[m] not in truth[out] and abs(model.coef_[i, m]) * sd[m] > noise:
                extra += 1
    return found, extra


def kept_rounds(model):
    """' (r of t rounds kept)' for a grown library: rounds after the starting one."""
    if not model.growth_:
        return ""
    tried = len(model.growth_) - 1
    kept = sum(1 for r in model.growth_[1:] if r.accepted)
    return f" ({kept} of {tried} rounds kept, stopped: {model.fit_summary_.growth_stop})"


def rounds_of(model):
    """The growth rounds as the results record them (None for a fixed library)."""
    if not model.growth_:
        return None
    return [dict(features=r.features, added=r.added, criterion=r.criterion, accepted=r.accepted)
            for r in model.growth_]


def print_rounds(label, rounds):
    """One line per grown fit: each round's library size, criterion summed over the outputs,
    and whether it was kept."""
    if rounds:
        steps = ", ".join(f"{r['features']} features {r['criterion']:.7g}"
                          f"{'' if r['accepted'] else ' (not kept)'}" for r in rounds)
        print(f"\n{label}: rounds {steps}")


def fmt(x):
    if x is None or (isinstance(x, float) and np.isnan(x)):
        return "n/a"
    if isinstance(x, float) and (np.isinf(x) or x > 1e6):
        return "diverged"
    return f"{x:.3g}"


def libraries(angles):
    trig = f"trig({','.join(angles)}):1"
    return [
        ("degree 2", dict(basis="poly:2")),
        ("degree 4", dict(basis="poly:4")),
        ("trig", dict(basis=f"poly:2 + {trig} + {trig} * (poly:1 + {trig})")),
        ("grown", dict(basis=f"poly:1 + {trig}", grow=True)),
    ]


def study_system(name, rows, results):
    state, action, _, _, _, _, angles, truth = SYSTEMS[name]
    S, A, Y, X, _ = simulate(name, rows, seed=1)
    St, At, Yt, Xt, et = simulate(name, rows // 4, seed=2)
    scale = Xt.var(axis=0)
    print(f"\n### {name} ({rows} training transitions, {len(St)} held out)\n")
    print("| library | features | selected (sum over outputs) | one-step nMSE | "
          f"{HORIZON}-step nMSE | fit (s) | true terms |")
    print("|---|---|---|---|---|---|---|")
    grown_rounds = None
    for label, params in libraries(angles):
        start = time.perf_counter()
        model = cml.fit(S, A, Y, state_names=state, action_names=action, **params)
        seconds = time.perf_counter() - start
        one = nmse(model.predict(St, At), Xt, scale)
        many = rollout_nmse(model, St, At, Xt, et, list(range(len(state))), scale)
        selected = int(sum(len(s) for s in model.selected_))
        report = "n/a"
        if truth is not None:
            found, extra = true_terms_report(model, truth, np.hstack([S, A]), 1e-4)
            report = ("all" if found else "not all") + f", {extra} others above the noise"
        print(f"| {label}{kept_rounds(model)} | "
              f"{model.model_.num_features} | {selected} | {fmt(one)} | {fmt(many)} | "
              f"{seconds:.3f} | {report} |")
        results.setdefault(name, {})[label] = dict(
            basis=model.basis_, features=model.model_.num_features, selected=selected,
            one_step_nmse=one, multi_step_nmse=many, fit_s=seconds, true_terms=report,
            rounds=rounds_of(model))
        grown_rounds = rounds_of(model) or grown_rounds
    print_rounds(f"{name}, grown", grown_rounds)


# ---- The uBot

UBOT_STATE = ["pitch", "pitch_rate", "wheel_left_pos", "wheel_right_pos", "wheel_left_vel",
              "wheel_right_vel", "shoulder_left_pos", "shoulder_right_pos", "shoulder_left_vel",
              "shoulder_right_vel"]
UBOT_CONTROL_STATE = [n for n in UBOT_STATE if n not in ("wheel_left_pos", "wheel_right_pos")]
UBOT_ACTION = ["shoulder_left_vel_ref", "shoulder_right_vel_ref"]
UBOT_ANGLES = ["pitch", "shoulder_left_pos", "shoulder_right_pos"]


def read_log(path):
    """Transitions of a log: S, A, the next S, and each row's episode."""
    data = np.genfromtxt(path, delimiter=",", names=True)
    S = np.column_stack([data[n] for n in UBOT_STATE])
    A = np.column_stack([data[n] for n in UBOT_ACTION])
    episode = data["episode"].astype(int)
    same = episode[:-1] == episode[1:]
    rows = np.nonzero(same)[0]
    return S[rows], A[rows], S[rows + 1], episode[rows]


def run(command):
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL)


def study_ubot(cml_binary, folder, degree4, results):
    log = os.path.join(folder, "reproduce", "log.csv")
    if not os.path.exists(log):
        run([cml_binary, "reproduce", "--out", os.path.join(folder, "reproduce"), "--force", "-q"])
    test_log = os.path.join(folder, "test_log.csv")
    if not os.path.exists(test_log):
        run([cml_binary, "explore", "--no-safety-filter", "--seed", "2", "--out", test_log, "-q"])
    St, At, Xt, et = read_log(test_log)
    S, A, Y, _ = read_log(log)
    scale = Xt.var(axis=0)
    print(f"\n### uBot (log of `cml reproduce`, seed 1; held out: `cml explore --seed 2`, "
          f"{len(St)} transitions)\n")
    print("| library | features | selected (sum over outputs) | one-step nMSE | "
          "wheel velocities' one-step nMSE | "
          f"{HORIZON}-step nMSE | fit (s) | controller model features | rolled (m) | "
          "max rolled (m) | settle (s) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    wheels = [UBOT_STATE.index("wheel_left_vel"), UBOT_STATE.index("wheel_right_vel")]
    grown_rounds, notes = {}, []
    for label, params in libraries(UBOT_ANGLES):
        if label == "degree 4" and not degree4:
            continue
        start = time.perf_counter()
        model = cml.ForwardModel(**params).fit_log(log, UBOT_STATE, UBOT_ACTION)
        seconds = time.perf_counter() - start
        predicted = model.predict(St, At)
        one = nmse(predicted, Xt, scale)
        one_wheels = nmse(predicted[:, wheels], Xt[:, wheels], scale[wheels])
        many = rollout_nmse(model, St, At, Xt, et, list(range(len(UBOT_STATE))), scale)
        selected = int(sum(len(s) for s in model.selected_))
        # The controller's model and the ramp.
        control = cml.ForwardModel(**params).fit_log(log, UBOT_CONTROL_STATE, UBOT_ACTION)
        model_file = os.path.join(folder, f"control_{label.replace(' ', '_')}.json")
        control.save(model_file)
        ramp_folder = os.path.join(folder, f"ramp_{label.replace(' ', '_')}")
        run([cml_binary, "ramp", "--model", model_file, "--out", ramp_folder, "--force", "-q"])
        with open(os.path.join(ramp_folder, "ramp.json")) as f:
            arms = json.load(f)["conditions"]["learned_arms"]
        settle = arms["settle_time_s"]
        print(f"| {label}{kept_rounds(model)} | "
              f"{model.model_.num_features} | {selected} | {fmt(one)} | {fmt(one_wheels)} | "
              f"{fmt(many)} | {seconds:.2f} | {control.model_.num_features} | "
              f"{arms['rolled_m']:.3f} | "
              f"{arms['max_rolled_m']:.3f} | {'never' if settle is None else f'{settle:.2f}'}"
              f"{' (fell)' if arms['fell'] else ''} |")
        results.setdefault("ubot", {})[label] = dict(
            basis=model.basis_, features=model.model_.num_features, selected=selected,
            one_step_nmse=one, one_step_nmse_wheel_velocities=one_wheels,
            multi_step_nmse=many, fit_s=seconds, control_basis=control.basis_,
            control_features=control.model_.num_features,
            rolled_m=arms["rolled_m"], max_rolled_m=arms["max_rolled_m"], settle_time_s=settle,
            fell=arms["fell"], controller_status_steps=arms["controller_status_steps"],
            rounds=rounds_of(model), control_rounds=rounds_of(control))
        if model.growth_:
            grown_rounds = {"the model": rounds_of(model), "the controller's": rounds_of(control)}
        # Outputs whose fit reports RSS 0 (from the moments) while the predictions on the
        # training rows leave a residual.
        realized = np.sum((model.predict(S, A) - Y) ** 2, axis=0)
        zero = [f"{n} ({r:.3g})" for n, f, r in zip(model.output_names_, model.rss_, realized)
                if f == 0 and r > 0]
        if zero:
            notes.append(f"{label}: the fit's RSS is 0 for {len(zero)} of "
                         f"{len(model.output_names_)} outputs, whose predictions on the training "
                         f"rows leave: {', '.join(zero)}")
        if arms["controller_status_steps"].get("ok", 0) != arms["samples"]:
            notes.append(f"{label}: the controller's statuses over the {arms['samples']} steps: "
                         f"{arms['controller_status_steps']}")
    for note in notes:
        print(f"\n{note}")
    for which, rounds in grown_rounds.items():
        print_rounds(f"uBot, grown, {which}", rounds)
    # The same ramp as `cml reproduce` ran it with its own control model (degree 2).
    with open(os.path.join(folder, "reproduce", "ramp.json")) as f:
        arms = json.load(f)["conditions"]["learned_arms"]
    print(f"\n`cml reproduce`'s own control_model.json: rolled {arms['rolled_m']:.3f} m, "
          f"settle {arms['settle_time_s']:.2f} s")


def study_collinear(folder, results):
    """sin and cos of an angle that stays small are nearly its low powers (cos(pitch) is 1 -
    pitch^2/2 to 1e-5 over +-0.13 rad): the residual sums of squares of two outputs whose RSS
    the degree-2 fit reports as 0, with one such feature added; beside each, the RSS of the
    model's predictions on the same rows."""
    log = os.path.join(folder, "reproduce", "log.csv")
    S, A, Y, _ = read_log(log)
    print("\n| library | features | RSS of pitch: the fit's (its predictions') | "
          "RSS of shoulder_right_pos: the fit's (its predictions') | "
          "criterion summed over outputs | shoulder_right_pos path: knots, end, chosen knot, "
          "RSS at the end, least RSS on the path | condition number of the standardized Gram |")
    print("|---|---|---|---|---|---|---|")
    for basis in ("poly:2", "poly:2 + sin(pitch)", "poly:2 + cos(pitch)",
                  "poly:2 + trig(shoulder_left_pos):1"):
        model = cml.ForwardModel(basis=basis).fit_log(log, UBOT_STATE, UBOT_ACTION)
        pitch = model.output_names_.index("pitch")
        shoulder = model.output_names_.index("shoulder_right_pos")
        total = float(np.sum(model.criterion_value_))
        path = model.paths_[shoulder]
        # The RSS of the model's own predictions on its training rows: the fit's is computed
        # from the moments (yty - b^T (X^T y + c)) and can lose its digits.
        realized = np.sum((model.predict(S, A) - Y) ** 2, axis=0)
        # The Gram of the standardized features (what the paths see): its extreme eigenvalues.
        psi = model.model_.library.evaluate(np.hstack([S, A]))
        psi = (psi - psi.mean(axis=0)) / psi.std(axis=0)
        eig = np.linalg.eigvalsh(psi.T @ psi / len(psi))
        condition = eig[-1] / eig[0]
        print(f"| `{basis}` | {model.model_.num_features} | {model.rss_[pitch]:.3g} "
              f"({realized[pitch]:.3g}) | {model.rss_[shoulder]:.3g} ({realized[shoulder]:.3g}) | "
              f"{total:.6g} | {len(path.alphas)}, "
              f"{path.lars.termination}, {path.chosen}, {path.rss[-1]:.3g}, "
              f"{min(path.rss):.3g} | {condition:.2g} |")
        results.setdefault("collinear", {})[basis] = dict(
            rss_pitch=float(model.rss_[pitch]), rss_shoulder_right_pos=float(model.rss_[shoulder]),
            realized_rss_pitch=float(realized[pitch]),
            realized_rss_shoulder_right_pos=float(realized[shoulder]), criterion=total,
            gram_condition=float(condition))


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default="basis_study", help="folder for logs, models, results")
    parser.add_argument("--cml", default=os.path.join("build", "cml"), help="the cml binary")
    parser.add_argument("--rows", type=int, default=20000, help="training transitions per system")
    parser.add_argument("--no-ubot", action="store_true", help="the toy systems only")
    parser.add_argument("--no-degree4-ubot", action="store_true",
                        help="leave out the uBot's degree-4 fit (1819 features, about 1.5 min)")
    args = parser.parse_args()
    os.makedirs(args.out, exist_ok=True)
    results = {"load_average_start": os.getloadavg()}
    print(f"load average at the start: {', '.join(f'{x:.2f}' for x in os.getloadavg())}")
    for name in SYSTEMS:
        study_system(name, args.rows, results)
    if not args.no_ubot:
        study_ubot(args.cml, args.out, not args.no_degree4_ubot, results)
        study_collinear(args.out, results)
    results["load_average_end"] = os.getloadavg()
    print(f"\nload average at the end: {', '.join(f'{x:.2f}' for x in os.getloadavg())}")
    with open(os.path.join(args.out, "basis_study.json"), "w") as f:
        json.dump(results, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
