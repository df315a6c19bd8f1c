"""Train PPO (Stable-Baselines3) on VppWalker-v0 in residual mode, log gait metrics, plot the
learning curve.

Typical usage (after scripts/python-env.sh):

    .venv/bin/python examples/train_ppo.py --timesteps 20000 --n-envs 4 --out runs/ppo
    tensorboard --logdir runs/ppo        # gait/* and rollout/* scalars

Writes runs/ppo/progress.csv, runs/ppo/learning_curve.png (if matplotlib is installed, else
learning_curve.csv only) and the model runs/ppo/model.zip.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

from stable_baselines3 import PPO
from stable_baselines3.common.logger import configure

from vppwalker.sb3 import GaitMetricsCallback, make_vec_env


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--timesteps", type=int, default=20_000)
    ap.add_argument("--n-envs", type=int, default=4)
    ap.add_argument("--episode-seconds", type=float, default=5.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=Path("runs/ppo"))
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)

    venv = make_vec_env(args.n_envs, action_mode="residual", max_episode_seconds=args.episode_seconds)
    venv.seed(args.seed)
    model = PPO("MlpPolicy", venv, n_steps=256, batch_size=256, n_epochs=5, learning_rate=3e-4,
                device="cpu", seed=args.seed, verbose=1)
    formats = ["stdout", "csv"]
    try:
        import tensorboard  # noqa: F401

        formats.append("tensorboard")
    except ImportError:
        pass
    model.set_logger(configure(str(args.out), formats))
    cb = GaitMetricsCallback()
    model.learn(total_timesteps=args.timesteps, callback=cb)
    model.save(args.out / "model.zip")

    rows = []
    with open(args.out / "progress.csv") as f:
        for r in csv.DictReader(f):
            if r.get("rollout/ep_rew_mean"):
                rows.append((int(float(r["time/total_timesteps"])), float(r["rollout/ep_rew_mean"])))
    with open(args.out / "learning_curve.csv", "w") as f:
        f.write("timesteps,ep_rew_mean\n" + "".join(f"{t},{r}\n" for t, r in rows))
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(6, 3.5))
        ax.plot([t for t, _ in rows], [r for _, r in rows])
        ax.set_xlabel("timesteps")
        ax.set_ylabel("mean episode return")
        ax.set_title("PPO on VppWalker-v0 (residual)")
        fig.tight_layout()
        fig.savefig(args.out / "learning_curve.png", dpi=120)
        print(f"wrote {args.out / 'learning_curve.png'}")
    except ImportError:
        print("matplotlib not installed: wrote learning_curve.csv only")
    if cb.history:
        print("last rollout gait metrics:", cb.history[-1])


if __name__ == "__main__":
    main()
