#!/usr/bin/python3
"""scikit-learn's script for the job of `cml fit --criterion bic`, timed as a whole process.

The job (docs/benchmarks.md, "cml fit against scikit-learn's script"): read the log CSV with
numpy, pair each row with the next row of its episode (inputs: the 10 paper states and the 2
actions of row t; targets: the 10 states of row t + 1), make degree-2 `PolynomialFeatures`
(90 features, no bias column), scale them with `StandardScaler`, and fit ten
`LassoLarsIC(criterion="bic")`, one per next-state target. It prints the number of selected
features per target, like `cml fit` does.

The same job in cml, on the same log:

  build/cml explore --no-safety-filter --seconds 240 --seed 1 --out log.csv -q        # 6000 rows, 1 episode
  build/cml fit --data log.csv --state pitch,...,shoulder_right_vel \\
      --action shoulder_left_vel_ref,shoulder_right_vel_ref --criterion bic --out m.json -q
  /usr/bin/python3 scripts/bench_fit_vs_sklearn.py --data log.csv

Time the two whole processes against each other, alternately (e.g. `/usr/bin/time -f %e`
around each, five times). numpy should use OpenBLAS (Debian: `apt-get install
libopenblas0-pthread`; `--blas` prints what numpy loaded). cml splits an episode at a gap of
the t column longer than 1.5 nominal steps; this script splits on the episode column only, so
a log with such gaps is not the same job (the script refuses a log whose t steps vary).
"""
import argparse
import sys

import numpy as np

# The paper's state: the first 10 state names of the uBot plant (plants/ubot5.json).
STATE = [
    "pitch", "pitch_rate", "wheel_left_pos", "wheel_right_pos", "wheel_left_vel",
    "wheel_right_vel", "shoulder_left_pos", "shoulder_right_pos", "shoulder_left_vel",
    "shoulder_right_vel",
]
ACTION = ["shoulder_left_vel_ref", "shoulder_right_vel_ref"]


def transitions(table, header, state, action):
    """Inputs (state and action of row t) and targets (state of row t + 1), per episode."""
    col = {name: i for i, name in enumerate(header)}
    missing = [n for n in state + action if n not in col]
    if missing:
        sys.exit(f"bench_fit_vs_sklearn: columns not in the log: {', '.join(missing)}")
    inputs = table[:, [col[n] for n in state + action]]
    states = table[:, [col[n] for n in state]]
    episode = table[:, col["episode"]] if "episode" in col else np.zeros(len(table))
    same = episode[1:] == episode[:-1]
    if "t" in col:
        dt = np.diff(table[:, col["t"]])[same]
        if dt.size and np.max(dt) > 1.5 * np.median(dt[:32]):
            sys.exit("bench_fit_vs_sklearn: the log's t column has gaps; cml would split there")
    return inputs[:-1][same], states[1:][same]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", required=True, help="log CSV (e.g. of cml explore)")
    parser.add_argument("--state", default=",".join(STATE), help="state columns, comma separated")
    parser.add_argument("--action", default=",".join(ACTION), help="action columns")
    parser.add_argument("--blas", action="store_true", help="print the BLAS numpy uses and exit")
    parser.add_argument("-q", "--quiet", action="store_true", help="print nothing")
    args = parser.parse_args()

    if args.blas:
        from threadpoolctl import threadpool_info
        for lib in threadpool_info():
            print(lib["internal_api"], lib.get("version"), lib.get("architecture"), lib["filepath"])
        return

    from sklearn.linear_model import LassoLarsIC
    from sklearn.preprocessing import PolynomialFeatures, StandardScaler

    # Read the log: header line, then numbers.
    with open(args.data) as f:
        header = f.readline().strip().split(",")
    table = np.loadtxt(args.data, delimiter=",", skiprows=1, ndmin=2)
    state, action = args.state.split(","), args.action.split(",")
    x, y = transitions(table, header, state, action)

    # Features, scaling, one LassoLarsIC per target.
    features = PolynomialFeatures(degree=2, include_bias=False).fit_transform(x)
    features = StandardScaler().fit_transform(features)
    selected = []
    for j in range(y.shape[1]):
        model = LassoLarsIC(criterion="bic").fit(features, y[:, j])
        selected.append(int(np.count_nonzero(model.coef_)))

    if not args.quiet:
        print(f"sklearn: {args.data}: {len(table)} rows, {len(x)} transitions; "
              f"{x.shape[1]} inputs, {features.shape[1]} features, {y.shape[1]} outputs")
        for name, count in zip(state, selected):
            print(f"{name:28s} {count:3d} / {features.shape[1]}")


if __name__ == "__main__":
    main()
