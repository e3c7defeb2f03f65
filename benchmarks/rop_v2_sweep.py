"""Where is the reward of DrillEnv/StickSlip-v2 maximised?  Constant actions on a grid.

Each grid point (surface rpm, WOB set point) is one episode of ``--episode-s`` seconds after
``--warmup-s`` seconds of warm-up at that point, on one formation (the default, or the
``--formation`` JSON of reset options), holding the action that commands the point.  Prints
one JSON line per point (mean reward per step, each reward term's mean, ROP, mean window SSI,
lateral shocks, peak contact force, whirl ratio, peak surface torque) and the best point.

    python benchmarks/rop_v2_sweep.py                       # 5 x 5 grid, 30 s each (about 1 min)
    python benchmarks/rop_v2_sweep.py --rpm 170 185 200 --wob 65e3 75e3 80e3 86e3 92e3
"""

from __future__ import annotations

import argparse
import json
import time

import gymnasium as gym
import numpy as np

import drill_env  # noqa: F401  (registers the ids)

TERMS = ("rop", "stick_slip", "lateral", "buckling", "torque", "action", "twist_off")


def run_point(env, rpm: float, wob_n: float, formation: dict) -> dict:
    env.reset(seed=0, options=dict(rpm=rpm, wob_n=wob_n, **formation))
    action = env.action_for(rpm, wob_n)
    totals = {k: 0.0 for k in TERMS}
    reward = rop = shocks = peak_force = 0.0
    ssi, whirl, torque = [], [], []
    n = 0
    while True:
        _, r, terminated, truncated, info = env.step(action)
        n += 1
        reward += r
        for k in TERMS:
            totals[k] += info["reward_" + k]
        rop += info["rop_m_s"]
        shocks += info["lateral_shock_count"]
        peak_force = max(peak_force, info["wall_contact_force_n"])
        ssi.append(info["stick_slip_severity"])
        whirl.append(info["whirl_ratio"])
        torque.append(info["surface_torque_n_m"])
        if terminated or truncated:
            break
    return dict(rpm=rpm, wob_kn=wob_n / 1e3, mean_reward=reward / n, steps=n, terminated=bool(terminated),
                rop_m_h=rop / n * 3600.0, ssi=float(np.mean(ssi)), shocks=shocks, peak_contact_kn=peak_force / 1e3,
                whirl_ratio=float(np.mean(whirl)), max_torque_knm=max(torque) / 1e3,
                **{"r_" + k: totals[k] / n for k in TERMS})


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rpm", type=float, nargs="+", default=[40.0, 80.0, 120.0, 160.0, 200.0])
    parser.add_argument("--wob", type=float, nargs="+", default=[50e3, 75e3, 100e3, 125e3, 150e3], help="N")
    parser.add_argument("--episode-s", type=float, default=30.0)
    parser.add_argument("--warmup-s", type=float, default=20.0)
    parser.add_argument("--formation", type=json.loads, default={}, help="reset options (DragBitConfig fields)")
    args = parser.parse_args(argv)
    env = gym.make("DrillEnv/StickSlip-v2", randomize=False, warmup_s=args.warmup_s,
                   episode_s=args.episode_s).unwrapped
    rows = []
    for rpm in args.rpm:
        for wob in args.wob:
            t0 = time.time()
            rows.append(run_point(env, rpm, wob, args.formation))
            print(json.dumps(rows[-1]), f"# {time.time() - t0:.1f} s", flush=True)
    print("BEST", json.dumps(max(rows, key=lambda r: r["mean_reward"])))


if __name__ == "__main__":
    main()
