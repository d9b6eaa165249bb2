#!/usr/bin/python3
"""cml's ridge fit (GCV from the Gram's eigendecomposition) beside scikit-learn on a log.

Usage: PYTHONPATH=build/python /usr/bin/python3 scripts/compare_ridge_sklearn.py LOG.csv
(LOG: the paper's exploration log, e.g. from `build/cml reproduce --out /tmp/r`: /tmp/r/log.csv)

Per output: cml's penalty alpha (scikit-learn's Ridge alpha on standardized features) and
degrees of freedom; the GCV minimum computed here from the SVD of the standardized rows;
the largest difference between cml's coefficients and scikit-learn's Ridge(alpha) at cml's
alpha (relative to the largest coefficient) and between their predictions on the log
(relative to the output's standard deviation); and the alpha scikit-learn's RidgeCV picks on a
grid of 50 a decade as cml's (its "gcv" mode is exact leave-one-out, which needs the rows). Then the
time of each fit of all outputs.
"""
import sys
import time

import numpy as np
from scipy.optimize import minimize_scalar
from sklearn.linear_model import Ridge, RidgeCV
from sklearn.preprocessing import PolynomialFeatures

import cml

STATE = ["pitch", "pitch_rate", "wheel_left_pos", "wheel_right_pos", "wheel_left_vel",
         "wheel_right_vel", "shoulder_left_pos", "shoulder_right_pos", "shoulder_left_vel",
         "shoulder_right_vel"]
ACTION = ["shoulder_left_vel_ref", "shoulder_right_vel_ref"]


def transitions(path):
    """Inputs z = [s, a] and next states of consecutive rows of one episode."""
    data = np.genfromtxt(path, delimiter=",", names=True)
    same = data["episode"][1:] == data["episode"][:-1]
    z = np.column_stack([data[n] for n in STATE + ACTION])[:-1][same]
    y = np.column_stack([data[n] for n in STATE])[1:][same]
    return z, y


def main():
    z, y = transitions(sys.argv[1])
    start = time.perf_counter()
    model = cml.ForwardModel(method="ridge").fit(z[:, :10], z[:, 10:], y, state_names=STATE,
                                                 action_names=ACTION)
    cml_seconds = time.perf_counter() - start

    psi = PolynomialFeatures(2, include_bias=False).fit_transform(z)
    mean, sd = psi.mean(axis=0), psi.std(axis=0)
    xs = (psi - mean) / sd
    n = xs.shape[0]
    u_mat, s, _ = np.linalg.svd(xs, full_matrices=False)
    # cml's rank tolerance: k eps of the largest eigenvalue.
    spanned = s ** 2 > xs.shape[1] * np.finfo(float).eps * s.max() ** 2
    u_mat, s = u_mat[:, spanned], s[spanned]

    start = time.perf_counter()
    # cml's grid: 50 a decade from d_max 10^4 down to d_min 10^-6.
    top, bottom = np.log10(s.max() ** 2) + 4.0, np.log10(s.min() ** 2) - 6.0
    grid = 10.0 ** (top - np.arange(int(np.floor((top - bottom) * 50)) + 1) / 50.0)
    loo = RidgeCV(alphas=grid, alpha_per_target=True).fit(xs, y)
    sklearn_seconds = time.perf_counter() - start

    print(f"{n} transitions, {xs.shape[1]} features, rank {len(s)}; cml ridge fit "
          f"{cml_seconds * 1e3:.1f} ms, scikit-learn RidgeCV {sklearn_seconds * 1e3:.0f} ms")
    print(f"eigenvalues of the standardized Gram: largest {s.max() ** 2:.4g}, smallest kept "
          f"{s.min() ** 2:.3g}")
    print("| output | cml alpha | df | GCV argmin (rows) | rel. diff | max coef diff vs Ridge | "
          "max prediction diff / sd(y) | RidgeCV (LOO) alpha |")
    print("|---|---|---|---|---|---|---|---|")
    for i, name in enumerate(STATE):
        yc = y[:, i] - y[:, i].mean()
        ut_y = u_mat.T @ yc
        rss_perp = max(yc @ yc - ut_y @ ut_y, 0.0)

        def gcv(u):
            lam = 10.0 ** u
            rss = rss_perp + ((lam / (s ** 2 + lam) * ut_y) ** 2).sum()
            residual_df = (n - 1.0 - len(s)) + (lam / (s ** 2 + lam)).sum()
            return n * rss / residual_df ** 2

        u0 = np.log10(model.alpha_[i])
        ref = 10.0 ** minimize_scalar(gcv, bounds=(u0 - 0.05, u0 + 0.05), method="bounded",
                                      options={"xatol": 1e-12}).x
        ridge = Ridge(alpha=model.alpha_[i]).fit(xs, y[:, i])
        coef = ridge.coef_ / sd
        diff = np.abs(model.coef_[i] - coef).max() / np.abs(coef).max()
        fitted = psi @ model.coef_[i] + model.intercept_[i]
        prediction = np.abs(fitted - ridge.predict(xs)).max() / y[:, i].std()
        print(f"| {name} | {model.alpha_[i]:.5g} | {model.df_[i]:.2f} | {ref:.5g} | "
              f"{abs(ref - model.alpha_[i]) / ref:.1e} | {diff:.1e} | {prediction:.1e} | "
              f"{loo.alpha_[i]:.3g} |")


if __name__ == "__main__":
    main()
