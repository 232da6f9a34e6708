"""Random search of a linear policy on rnmujoco/RoughneckArc-v0: the loop of a learned
controller, nothing heavy (about half a minute).

The policy is a per-cylinder PD law on the observation (the signals a controller reads),
u_i = kp_i e_i + kd_i de_i with e = r - y [m] and de = v_ref - dy/dt [m/s], dy/dt the measured
rod position differenced over the policy period (no transducer measures the velocity); each
candidate's gains are drawn log-uniformly around a hand-picked start, and the best return
(minus the IAE of both cylinders, mm s) wins.

    .venv/bin/python examples/random_search.py --candidates 8 --episodes 1 [--max-time-s S]
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import rnmujoco  # noqa: F401  (registers rnmujoco/RoughneckArc-v0)


def episode(env, gains, seed):
    kp, kd = gains[:2], gains[2:]
    names = env.unwrapped.observation_names()
    pick = lambda obs, q: np.array([obs[names.index(f"{q}_{c}")] for c in ("ac", "de")])  # noqa: E731
    period = env.unwrapped.frame_skip * 1e-3
    obs, _ = env.reset(seed=seed)
    y_prev = pick(obs, "meas_m")
    total, done = 0.0, False
    while not done:
        y = pick(obs, "meas_m")
        e = pick(obs, "ref_m") - y
        de = pick(obs, "ref_vel_m_s") - (y - y_prev) / period
        y_prev = y
        obs, r, done, truncated, _ = env.step(np.clip(kp * e + kd * de, -333.3, 333.3))
        total += r
        done = done or truncated
    return total


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--candidates", type=int, default=8)
    ap.add_argument("--episodes", type=int, default=1)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--max-time-s", type=float, default=None,
                    help="end each episode after this much simulated time (default: the arc)")
    args = ap.parse_args()
    env = gym.make("rnmujoco/RoughneckArc-v0", frame_skip=10,   # a 10 ms policy period
                   max_time_s=args.max_time_s)
    rng = np.random.default_rng(args.seed)
    start = np.array([1.5e4, 1.5e4, 50.0, 50.0])   # V/m, V/(m/s)
    best, best_gains = -np.inf, start
    for i in range(args.candidates):
        gains = start * np.exp(rng.uniform(-1.0, 1.0, 4)) if i else start
        ret = np.mean([episode(env, gains, s) for s in range(args.episodes)])
        print(f"candidate {i}: kp {gains[0]:.3g} / {gains[1]:.3g} V/m, kd {gains[2]:.3g} / "
              f"{gains[3]:.3g} V s/m: return {ret:,.1f} (minus the IAE, mm s)")
        if ret > best:
            best, best_gains = ret, gains
    print(f"best: return {best:,.1f}, gains {np.array2string(best_gains, precision=3)}")
    env.close()


if __name__ == "__main__":
    main()
