#!/usr/bin/python3
"""A seeded humanoid-sized exploration log, to fit at the sizes of docs/scale.md.

Usage: /usr/bin/python3 scripts/make_large_log.py --out big.csv [--states 60] [--actions 30]
           [--rows 100000] [--episode-steps 500] [--seed 1]

Writes a CSV log in cml's format (t, episode, the states s0.., the actions a0..) of a
system whose next states are sparse in the degree-2 library of its inputs:

  s_i' = 0.9 s_i + 0.1 a_(i mod A) + 0.05 s_((i + 7) mod S) + 0.05 s_((i + 7) mod S) a_(i mod A)
         - 0.02 s_i^2 + N(0, 0.01^2)

with actions a random walk in [-1, 1] (steps of 0.1) and each episode starting from
N(0, 0.1^2) states: 60 states and 30 actions make 90 inputs and 4185 degree-2 features, as
issue 19's humanoid. It prints the `cml fit` command for the log. The same seed writes the
same file.
"""
import argparse

import numpy as np


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", required=True, help="CSV log to write")
    parser.add_argument("--states", type=int, default=60)
    parser.add_argument("--actions", type=int, default=30)
    parser.add_argument("--rows", type=int, default=100000)
    parser.add_argument("--episode-steps", type=int, default=500)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    if min(args.states, args.actions, args.rows, args.episode_steps) < 1:
        parser.error("--states, --actions, --rows and --episode-steps must be at least 1")

    rng = np.random.default_rng(args.seed)
    n_s, n_a = args.states, args.actions
    action_of = np.arange(n_s) % n_a
    neighbour = (np.arange(n_s) + 7) % n_s
    states = np.empty((args.rows, n_s))
    actions = np.empty((args.rows, n_a))
    episode = np.arange(args.rows) // args.episode_steps
    for row in range(args.rows):
        if row % args.episode_steps == 0:
            s = 0.1 * rng.standard_normal(n_s)
            a = np.zeros(n_a)
        a = np.clip(a + 0.1 * rng.uniform(-1.0, 1.0, n_a), -1.0, 1.0)
        states[row], actions[row] = s, a
        u = a[action_of]
        s = (0.9 * s + 0.1 * u + 0.05 * s[neighbour] + 0.05 * s[neighbour] * u - 0.02 * s * s +
             0.01 * rng.standard_normal(n_s))

    t = 0.04 * (np.arange(args.rows) % args.episode_steps)
    state_names = [f"s{i}" for i in range(n_s)]
    action_names = [f"a{i}" for i in range(n_a)]
    header = ",".join(["t", "episode"] + state_names + action_names)
    np.savetxt(args.out, np.column_stack([t, episode, states, actions]), delimiter=",",
               header=header, comments="", fmt="%.9g")
    print(f"wrote {args.out}: {args.rows} rows, {n_s} states, {n_a} actions")
    print(f"cml fit --data {args.out} --state {','.join(state_names)} "
          f"--action {','.join(action_names)} --out model.json")


if __name__ == "__main__":
    main()
