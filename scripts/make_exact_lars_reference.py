#!/usr/bin/env python3
"""Writes tests/data/lars_exact/*.json: lasso paths computed in exact rational arithmetic.

A reference for the LARS-lasso path that leans on no floating-point implementation: the
same algorithm (Efron, Hastie, Johnstone, Tibshirani 2004, eq. 2.13 and section 3.1) run
on Python's fractions, where ties are exact and a step is zero or it is not. The designs
are the shapes where paths are hardest: as many or more features than samples, with and
without an intercept, so that the active set reaches the rank (n without an intercept,
n - 1 with one) and the path goes on through drops and re-entries to its least-squares
end. Each data set's path is checked here before it is written:
  - the lasso optimality (KKT) conditions hold exactly at every knot;
  - on the 5 x 5 design of scikit-learn's test_lasso_lars_vs_R_implementation, every knot
    equals R's lars(type="lasso", intercept=FALSE, normalize=FALSE) result printed in that
    test (sklearn/linear_model/tests/test_least_angle.py, scikit-learn 1.2.1) to 1e-12.

Usage: scripts/make_exact_lars_reference.py [--out tests/data/lars_exact]
Needs only the Python standard library.
"""

import argparse
import json
import random
from fractions import Fraction
from pathlib import Path

# scikit-learn's test_lasso_lars_vs_R_implementation: y, the design (X = x^T) and R's
# coefficients, one row per feature, one column per knot.
R_Y = [-6.45006793, -3.51251449, -8.52445396, 6.12277822, -19.42109366]
R_XT = [
    [0.47299829, 0, 0, 0, 0],
    [0.08239882, 0.85784863, 0, 0, 0],
    [0.30114139, -0.07501577, 0.80895216, 0, 0],
    [-0.01460346, -0.1015233, 0.0407278, 0.80338378, 0],
    [-0.69363927, 0.06754067, 0.18064514, -0.0803561, 0.40427291],
]
R_BETA = [
    [0, 0, 0, 0, 0, -79.810362809499026, -83.528788732782829, -83.777653739190711,
     -83.784156932888934, -84.033390591756657],
    [0, 0, 0, 0, -0.476624256777266, 0, 0, 0, 0, 0.025219751009936],
    [0, -3.577397088285891, -4.702795355871871, -7.016748621359461, -7.614898471899412,
     -0.336938391359179, 0, 0, 0.001213370600853, 0.048162321585148],
    [0, 0, 0, 2.231558436628169, 2.723267514525966, 2.811549786389614, 2.813766976061531,
     2.817462468949557, 2.817368178703816, 2.816221090636795],
    [0, 0, -1.218422599914637, -3.457726183014808, -4.021304522060710, -45.827461592423745,
     -47.776608869312305, -47.911561610746404, -47.914845922736234, -48.039562334265717],
]
R_TOLERANCE = 1e-12  # R prints 15 significant digits; relative to the largest coefficient


def solve(matrix, rhs):
    """x with matrix x = rhs by Gaussian elimination, or None when matrix is singular."""
    m = len(rhs)
    a = [row[:] + [rhs[i]] for i, row in enumerate(matrix)]
    for col in range(m):
        pivot = next((r for r in range(col, m) if a[r][col] != 0), None)
        if pivot is None:
            return None
        a[col], a[pivot] = a[pivot], a[col]
        for r in range(m):
            if r != col and a[r][col] != 0:
                f = a[r][col] / a[col][col]
                a[r] = [v - f * w for v, w in zip(a[r], a[col])]
    return [a[i][m] / a[i][i] for i in range(m)]


def sign(v):
    return 1 if v > 0 else -1


def lasso_path(x, y, intercept):
    """The exact LARS-lasso path of y on the columns of x (rows of Fractions)."""
    n, k = len(x), len(x[0])
    if intercept:
        means = [sum(row[j] for row in x) / n for j in range(k)]
        x = [[row[j] - means[j] for j in range(k)] for row in x]
        y_mean = sum(y) / n
        y = [v - y_mean for v in y]
    gram = [[sum(row[i] * row[j] for row in x) for j in range(k)] for i in range(k)]
    xty = [sum(row[j] * v for row, v in zip(x, y)) for j in range(k)]
    yty = sum(v * v for v in y)

    b = [Fraction(0)] * k
    c = xty[:]
    active, set_aside, knots, events = [], [], [], []

    def record(big_c):
        rss = yty - sum(b[j] * (xty[j] + c[j]) for j in range(k))
        knots.append({"alpha": big_c / n, "active": active[:], "coefficients": b[:], "rss": rss,
                      "df": sum(v != 0 for v in b)})

    big_c = max(abs(v) for v in c)
    record(big_c)
    entrants = [j for j in range(k) if abs(c[j]) == big_c]
    dropped = set()
    while big_c > 0:
        # Entrants join unless they make the active Gram singular (collinear: set aside).
        for j in entrants:
            trial = active + [j]
            if solve([[gram[p][q] for q in trial] for p in trial], [1] * len(trial)) is None:
                set_aside.append(j)
                continue
            active.append(j)
            events.append({"knot": len(knots) - 1, "kind": "add", "feature": j})
        knots[-1]["active"] = active[:]
        if not active:
            break
        s = [sign(c[j]) for j in active]
        d = solve([[gram[p][q] for q in active] for p in active], s)
        inactive = [j for j in range(k) if j not in active and j not in set_aside]
        a = {j: sum(gram[j][p] * d[i] for i, p in enumerate(active)) for j in inactive}
        # Entry (eq. 2.13): c_j - gamma a_j = +-(C - gamma); a feature dropped at this
        # knot leaves its own sign's boundary and may only come back on the other one.
        entry = {}
        for j in inactive:
            steps = []
            if (j not in dropped or c[j] < 0) and 1 - a[j] > 0:
                steps.append((big_c - c[j]) / (1 - a[j]))
            if (j not in dropped or c[j] > 0) and 1 + a[j] > 0:
                steps.append((big_c + c[j]) / (1 + a[j]))
            steps = [v for v in steps if v > 0]
            if steps:
                entry[j] = min(steps)
        # Drop (section 3.1): an active coefficient reaching zero.
        drop = {i: -b[p] / d[i] for i, p in enumerate(active) if b[p] * d[i] < 0}
        gamma = min(list(entry.values()) + list(drop.values()) + [big_c])
        for i, p in enumerate(active):
            b[p] += gamma * d[i]
        for j in range(k):
            c[j] = xty[j] - sum(gram[j][q] * b[q] for q in range(k))
        big_c -= gamma
        leaving = [p for i, p in enumerate(active) if drop.get(i) == gamma]
        for p in leaving:
            active.remove(p)
            events.append({"knot": len(knots), "kind": "drop", "feature": p})
        dropped = set(leaving)
        record(big_c)
        if big_c == 0:
            break
        entrants = sorted((j for j, v in entry.items() if v == gamma),
                          key=lambda j: (-abs(c[j]), j))
    return {"knots": knots, "events": events, "set_aside": set_aside, "gram": gram, "xty": xty}


def check_kkt(path):
    """Exact lasso optimality at every knot: |c_j| = C on A, <= C off A, signs agree."""
    gram, xty = path["gram"], path["xty"]
    k = len(xty)
    for t, knot in enumerate(path["knots"]):
        b = knot["coefficients"]
        c = [xty[j] - sum(gram[j][q] * b[q] for q in range(k)) for j in range(k)]
        big_c = max(abs(v) for v in c)
        for j in range(k):
            on = j in knot["active"]
            assert abs(c[j]) <= big_c, (t, j)
            assert not on or abs(c[j]) == big_c, (t, j)
            assert b[j] == 0 or (on and (big_c == 0 or sign(b[j]) == sign(c[j]))), (t, j)
        if t > 0:
            assert knot["alpha"] <= path["knots"][t - 1]["alpha"], t


def check_against_r(path):
    knots = path["knots"]
    assert len(knots) == len(R_BETA[0]), (len(knots), len(R_BETA[0]))
    scale = max(abs(v) for row in R_BETA for v in row)
    for t, knot in enumerate(knots):
        for j, row in enumerate(R_BETA):
            assert abs(float(knot["coefficients"][j]) - row[t]) <= R_TOLERANCE * scale, (t, j)


def random_design(rng, n, k):
    x = [[Fraction(rng.randint(-4, 4)) for _ in range(k)] for _ in range(n)]
    y = [Fraction(rng.randint(-9, 9)) for _ in range(n)]
    return x, y


def cases():
    """(name, description, x, y, intercept): the R design and seeded random integer ones."""
    x = [[Fraction(v) for v in row] for row in zip(*R_XT)]
    yield ("r_5x5", "scikit-learn's R comparison design, 5 x 5, no intercept", x,
           [Fraction(v) for v in R_Y], False)
    rng = random.Random(11)
    for n, k, intercept in [(5, 5, False), (6, 6, False), (4, 9, False), (5, 12, False),
                            (5, 3, False), (7, 21, False), (8, 30, False), (6, 6, True),
                            (5, 9, True), (6, 4, True), (7, 7, True), (7, 20, True)]:
        x, y = random_design(rng, n, k)
        kind = "intercept" if intercept else "no intercept"
        yield (f"int_{n}x{k}_{'c' if intercept else 'u'}",
               f"{n} x {k} integers in [-4, 4], {kind}", x, y, intercept)


def to_json(name, description, x, y, intercept, path):
    return {
        "name": name,
        "description": description,
        "generator": "scripts/make_exact_lars_reference.py (exact rational arithmetic)",
        "intercept": intercept,
        "x": [[float(v) for v in row] for row in x],
        "y": [float(v) for v in y],
        "set_aside": path["set_aside"],
        "events": path["events"],
        "knots": [{"alpha": float(kn["alpha"]), "active": kn["active"],
                   "coefficients": [float(v) for v in kn["coefficients"]],
                   "rss": float(kn["rss"]), "df": kn["df"]} for kn in path["knots"]],
    }


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="tests/data/lars_exact")
    out = Path(parser.parse_args().out)
    out.mkdir(parents=True, exist_ok=True)
    for name, description, x, y, intercept in cases():
        path = lasso_path(x, y, intercept)
        check_kkt(path)
        if name == "r_5x5":
            check_against_r(path)
        drops = sum(e["kind"] == "drop" for e in path["events"])
        adds = [e["feature"] for e in path["events"] if e["kind"] == "add"]
        (out / f"{name}.json").write_text(
            json.dumps(to_json(name, description, x, y, intercept, path), indent=1) + "\n")
        print(f"{name}: {len(path['knots'])} knots, {drops} drops, "
              f"{len(adds) - len(set(adds))} re-entries, "
              f"{len(path['knots'][-1]['active'])} active at the end, "
              f"final rss {float(path['knots'][-1]['rss']):.3g}")


if __name__ == "__main__":
    main()
