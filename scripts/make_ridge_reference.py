#!/usr/bin/python3
"""Writes reference results for cml's ridge fit (GCV) into tests/data/sklearn/ridge_*.json.

Usage: /usr/bin/python3 scripts/make_ridge_reference.py [OUT_DIR]
(default OUT_DIR: tests/data/sklearn next to this script's repository root).

Needs Debian's python3-sklearn (1.2.1), numpy and scipy. For each data set the raw inputs
Z and targets Y are written; cml's test fits them with ModelBuilder (method ridge), this
script with an independent implementation on the rows:
  - features: sklearn's PolynomialFeatures(degree, include_bias=False) (cml's order),
    standardized with the population standard deviation (cml's default);
  - GCV(lambda) = N RSS / (N - 1 - df)^2 from the SVD of the standardized, centred rows
    (not the Gram's eigendecomposition cml uses), minimized over log10(lambda) by a grid
    and scipy's bounded scalar minimizer;
  - coefficients: sklearn's Ridge(alpha=lambda) at that penalty, in original units;
  - for the record, sklearn's RidgeCV(alphas=grid, alpha_per_target=True): its "gcv" mode
    is exact leave-one-out (the hat matrix's diagonal, which needs the rows), not GCV.
"""
import json
import pathlib
import sys

import numpy as np
import scipy
import sklearn
from scipy.optimize import minimize_scalar
from sklearn.linear_model import Ridge, RidgeCV
from sklearn.preprocessing import PolynomialFeatures


def datasets():
    """(name, description, degree, Z, Y)."""
    rng = np.random.default_rng(7)
    z = rng.uniform(-1.0, 1.0, (200, 3))
    y = np.column_stack([
        z[:, 0] + 0.5 * z[:, 1] * z[:, 2] + 0.1 * rng.standard_normal(200),
        -0.3 * z[:, 2] ** 2 + 0.8 * z[:, 1] + 0.3 * rng.standard_normal(200),
    ])
    yield ("ridge_planted", "200 x 3 uniform inputs, degree 2 (9 features), two noisy "
           "quadratic targets", 2, z, y)

    rng = np.random.default_rng(8)
    z = rng.standard_normal((8, 4))
    y = (z[:, :1] - 2.0 * z[:, 1:2] * z[:, 3:4] + 0.2 * rng.standard_normal((8, 1)))
    yield ("ridge_wide", "8 x 4 inputs, degree 2: 14 features, more than the samples", 2, z, y)

    rng = np.random.default_rng(9)
    z = rng.standard_normal((40, 3))
    z[:, 2] = z[:, 0] - 0.5 * z[:, 1]
    y = (z @ np.array([1.0, 2.0, 0.5]) + 0.1 * rng.standard_normal(40))[:, None]
    yield ("ridge_collinear", "40 x 3 inputs, degree 1, z2 = z0 - 0.5 z1 exactly", 1, z, y)


def gcv_curve(u, s, ut_y, rss_perp, n):
    """GCV at penalties 10^u from the SVD of the centred rows (singular values s)."""
    lam = 10.0 ** u
    shrink = s ** 2 / (s ** 2 + lam)
    df = shrink.sum()
    # N - 1 - df summed from its parts: the difference cancels as lambda -> 0.
    residual_df = (n - 1.0 - len(s)) + (lam / (s ** 2 + lam)).sum()
    rss = rss_perp + ((lam / (s ** 2 + lam) * ut_y) ** 2).sum()
    return n * rss / residual_df ** 2, df, rss


def reference(degree, z, y):
    psi = PolynomialFeatures(degree, include_bias=False).fit_transform(z)
    mean, sd = psi.mean(axis=0), psi.std(axis=0)
    xs = (psi - mean) / sd
    n = xs.shape[0]
    u_mat, s, _ = np.linalg.svd(xs, full_matrices=False)
    s_max = s.max()
    # Directions the rows do not span (s^2 <= k eps s_max^2, cml's tolerance) are left out.
    spanned = s ** 2 > xs.shape[1] * np.finfo(float).eps * s_max ** 2
    u_mat, s = u_mat[:, spanned], s[spanned]
    # cml's grid: log10(lambda) from log10(d_max) + 4 down to log10(d_min) - 6, 50 a decade.
    top, bottom = np.log10(s.max() ** 2) + 4.0, np.log10(s.min() ** 2) - 6.0
    grid = top - np.arange(int(np.floor((top - bottom) * 50)) + 1) / 50.0
    outputs = []
    loo = RidgeCV(alphas=10.0 ** grid, alpha_per_target=True).fit(xs, y)
    loo_alphas = np.atleast_1d(loo.alpha_)
    for i in range(y.shape[1]):
        yc = y[:, i] - y[:, i].mean()
        ut_y = u_mat.T @ yc
        # With rank N - 1 least squares interpolates: the RSS there is 0, not rounding.
        rss_perp = 0.0 if len(s) >= n - 1 else max(yc @ yc - ut_y @ ut_y, 0.0)
        values = [gcv_curve(v, s, ut_y, rss_perp, n)[0] for v in grid]
        best = int(np.argmin(values))
        lo, hi = sorted((grid[max(best - 1, 0)], grid[min(best + 1, len(grid) - 1)]))
        res = minimize_scalar(lambda v: gcv_curve(v, s, ut_y, rss_perp, n)[0],
                              bounds=(lo, hi), method="bounded",
                              options={"xatol": 1e-12})
        alpha = 10.0 ** res.x
        gcv, df, rss = gcv_curve(res.x, s, ut_y, rss_perp, n)
        # Whether the minimum is sharp enough to pin alpha down: GCV a tenth of a decade
        # away on either side larger by more than rounding.
        rise = min(gcv_curve(res.x + d, s, ut_y, rss_perp, n)[0] for d in (-0.1, 0.1)) - gcv
        ridge = Ridge(alpha=alpha).fit(xs, y[:, i])
        coef = ridge.coef_ / sd
        outputs.append({
            "alpha": alpha, "alpha_determined": bool(rise > 1e-9 * gcv),
            "gcv": gcv, "df": df, "rss": rss,
            "coefficients": coef.tolist(),
            "intercept": float(y[:, i].mean() - coef @ mean),
            "sklearn_loo_alpha": float(loo_alphas[i]),
        })
    return outputs


def main():
    root = pathlib.Path(__file__).resolve().parent.parent
    out_dir = pathlib.Path(sys.argv[1]) if len(sys.argv) > 1 else root / "tests/data/sklearn"
    for name, description, degree, z, y in datasets():
        record = {
            "name": name, "description": description,
            "sklearn_version": sklearn.__version__, "scipy_version": scipy.__version__,
            "degree": degree, "Z": z.tolist(), "Y": y.tolist(),
            "outputs": reference(degree, z, y),
        }
        path = out_dir / (name + ".json")
        path.write_text(json.dumps(record, indent=1) + "\n")
        for i, o in enumerate(record["outputs"]):
            print(f"{name} y{i}: GCV alpha {o['alpha']:.6g} (df {o['df']:.6g}, "
                  f"{'' if o['alpha_determined'] else 'not '}determined), "
                  f"sklearn RidgeCV (leave-one-out) alpha {o['sklearn_loo_alpha']:.6g}")


if __name__ == "__main__":
    main()
