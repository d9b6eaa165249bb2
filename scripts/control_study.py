"""The controller's defaults on small plants that are not the uBot (docs/control.md).

Each plant is explored with random actions held for 5 to 25 steps (seeded), fitted with
cml.ForwardModel (its action kinds given), and driven with the default options from rest to
the point `frac` up its explored range; the table gives the largest error over the last
fifth of the run, in % of that range: with the defaults, without the disturbance estimate,
and with the defaults on sensors with Gaussian noise of 1 % of each state's explored range.

    PYTHONPATH=build/python /usr/bin/python3 scripts/control_study.py
"""

import numpy as np

import cml

DT = 0.02


def explore(step, n_s, n_a, amplitude, steps=3000, seed=3, noise=1e-4):
    rng = np.random.default_rng(seed)
    s, a, hold = np.zeros(n_s), np.zeros(n_a), 0
    S, A, S_next = [], [], []
    for _ in range(steps):
        if hold == 0:
            a, hold = rng.uniform(-amplitude, amplitude, n_a), int(rng.integers(5, 26))
        hold -= 1
        s_next = step(s, a)
        S.append(s), A.append(a), S_next.append(s_next + noise * rng.normal(size=n_s))
        s = s_next
    return np.array(S), np.array(A), np.array(S_next)


def error(step, model, variable, frac, steps, sensor_noise=0.0, **options):
    lo, hi = model.model_.input_min[variable], model.model_.input_max[variable]
    target = lo + frac * (hi - lo)
    controller = cml.Controller(model, f"s{variable}={target}", **options)
    s, a, xs = np.zeros(len(model.state_names_)), np.zeros(len(model.action_names_)), []
    rng = np.random.default_rng(5)
    for _ in range(steps):
        a = controller.step(s + sensor_noise * rng.normal(size=s.size), a).action
        s = step(s, a)
        xs.append(s[variable])
    return controller.horizon, 100 * np.abs(np.array(xs[-steps // 5:]) - target).max() / (hi - lo)


def pendulum(s, a):  # torque on a pendulum under gravity, damped
    th, w = s
    w = w + DT * (-9.81 * np.sin(th) - 1.0 * w + a[0])
    return np.array([th + DT * w, w])


def heater(s, a):  # a slow first-order lag (100 steps)
    return np.array([0.99 * s[0] + 0.01 * a[0]])


def integrator(s, a):  # a velocity reference, integrated
    return np.array([s[0] + 0.04 * a[0]])


def light_spring(s, a):  # torque on a spring, damping ratio 0.1
    q, w = s
    w = w + DT * (-4.0 * q - 0.4 * w + a[0])
    return np.array([q + DT * w, w])


def servo_pair(s, a):  # two velocity servos, the second dragged by the first
    p0, p1, v0, v1 = s
    v0, v1 = 0.7 * v0 + 0.3 * a[0], 0.7 * v1 + 0.3 * a[1] + 0.1 * v0
    return np.array([p0 + 0.04 * v0, p1 + 0.04 * v1, v0, v1])


def mixed(s, a):  # a torque on a spring, and a velocity reference it feels
    q, w, p = s
    w = w + DT * (-5.0 * q - 2.0 * w + a[0] + 0.5 * p)
    return np.array([q + DT * w, w, p + 0.04 * a[1]])


# name, plant, n_s, n_a, amplitude, kinds, objective variable, frac, steps
PLANTS = [
    ("torque pendulum, 30 s", pendulum, 2, 1, 8.0, "torque", 0, 0.7, 1500),
    ("slow heater (torque kind), 30 s", heater, 1, 1, 1.0, "torque", 0, 0.7, 1500),
    ("velocity integrator, 10 s", integrator, 1, 1, 1.0, "velocity", 0, 0.7, 500),
    ("torque on a light spring, 30 s", light_spring, 2, 1, 2.0, "torque", 0, 0.7, 1500),
    ("velocity servo pair, 10 s", servo_pair, 4, 2, 1.0, "velocity", 0, 0.7, 250),
    ("mixed, torque joint, 10 s", mixed, 3, 2, 2.0, ["torque", "velocity"], 0, 0.7, 500),
    ("mixed, velocity joint, 10 s", mixed, 3, 2, 2.0, ["torque", "velocity"], 2, 0.7, 500),
]

if __name__ == "__main__":
    print("| plant | h | defaults | without the disturbance estimate | defaults, noisy sensors |")
    print("|---|---|---|---|---|")
    for name, step, n_s, n_a, amplitude, kinds, variable, frac, steps in PLANTS:
        S, A, S_next = explore(step, n_s, n_a, amplitude)
        model = cml.ForwardModel().fit(S, A, S_next, action_kinds=kinds)
        h, with_estimate = error(step, model, variable, frac, steps)
        _, without = error(step, model, variable, frac, steps, estimate_disturbance=False)
        noise = 0.01 * (model.model_.input_max[:n_s] - model.model_.input_min[:n_s])
        _, noisy = error(step, model, variable, frac, steps, sensor_noise=noise)
        print(f"| {name} | {h} | {with_estimate:.3f} % | {without:.3f} % | {noisy:.3f} % |")
