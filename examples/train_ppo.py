"""Train PPO or SAC (Stable-Baselines3) on a VppWalker task, log gait and task metrics, score the
trained policy against the reflex controller on held-out seeds, plot the learning curve.

Typical usage (after scripts/python-env.sh):

    .venv/bin/python examples/train_ppo.py --task speed --minutes 30 --out runs/speed
    tensorboard --logdir runs/speed        # gait/*, episodes/*, task/*, rollout/* scalars

Tasks: ``walk`` (``VppWalker-v0``, residual mode), ``speed``, ``stepdown``, ``push``, ``ip``
(``VppWalkerSpeed-v0``, ...: reflex mode, scaled observations, the task block). The
hyperparameters of each task are in ``HPARAMS`` (PPO with gSDE exploration after the RL Zoo's
settings for the PyBullet walkers: small initial noise, ReLU [256, 256] actor and critic, reward
normalisation); ``--set key=value`` overrides one.

The run stops at ``--timesteps`` or after ``--minutes`` of wall time, whichever comes first, and
checkpoints every ``--checkpoint-steps``: ``--resume`` continues a stopped run from its
checkpoint. Writes into ``--out``: ``progress.csv`` (SB3's log), ``learning_curve.csv`` (per
rollout: timesteps, wall seconds, mean training return, the task metric and fall rate of the
training episodes, and at every validation the deterministic policy's metric and falls on
``--val-seeds``), ``learning_curve.png``, ``model.zip``, ``checkpoint.zip`` (+
``vecnormalize.pkl``), and ``score.json``: the task metric and falls of the learned policy and of
the zero action (the reflex controller) on ``--test-seeds`` seeds from 10000, with the command;
``--summary results/rl/summary.json`` also puts the task's entry (the issue's keys) into that list.
``--keep-best`` scores (and saves as ``model.zip``) the policy of the best validation, fewest
falls then lowest metric, instead of the last (``best.zip``/``best.json``; the last is
``final.zip``). ``--set "reward={'fall': 100.0}"`` overrides reward weights of the task; ``--init DIR`` fine-tunes the policy saved
in ``DIR`` (``model.zip``, ``vecnormalize.pkl``, e.g. a committed ``results/rl/<task>``) instead of starting anew.
"""

from __future__ import annotations

import argparse
import ast
import csv
import json
import shlex
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.logger import configure
from stable_baselines3.common.vec_env import VecNormalize

import vppwalker
from vppwalker._spec import task_defaults
from vppwalker.evaluate import evaluate, sb3_policy
from vppwalker.sb3 import GaitMetricsCallback, make_vec_env

ENV_IDS = {task: env_id for env_id, task in vppwalker.TASK_IDS.items()}

#: PPO settings per task. Shared: gSDE exploration resampled every 4 steps with a small initial
#: std (the reflex gait tolerates noise of std 0.3 on its hip parameters, not 1: see the action
#: sensitivity table), separate ReLU [256, 256] networks, normalised rewards. Orthogonal init (SB3's
#: default) scales the action head by 0.01, so the untrained policy is the reflex controller: the
#: default init's mean action of ~0.3 on every reflex parameter falls within 2 s.
PPO_COMMON: dict[str, Any] = dict(n_envs=16, n_steps=256, batch_size=512, n_epochs=10, learning_rate=1e-4,
                                  gamma=0.99, gae_lambda=0.92, clip_range=0.2, ent_coef=0.0, vf_coef=0.5,
                                  max_grad_norm=0.5, use_sde=True, sde_sample_freq=4, log_std_init=-2.0, net=256,
                                  ortho_init=True, norm_reward=True, reward={}, env_kwargs={})
#: SAC settings: gSDE exploration with a small initial std, automatic entropy tuning.
SAC_COMMON: dict[str, Any] = dict(n_envs=8, buffer_size=300_000, batch_size=256, learning_rate=3e-4, gamma=0.95,
                                  tau=0.02, train_freq=1, gradient_steps=2, learning_starts=2_000, ent_coef="auto",
                                  use_sde=True, sde_sample_freq=8, log_std_init=-3.0, net=256, norm_reward=False,
                                  reward={}, env_kwargs={})
HPARAMS: dict[str, dict[str, dict[str, Any]]] = {
    "ppo": {
        "walk": dict(PPO_COMMON, env_kwargs=dict(max_episode_seconds=5.0)),
        # Speed: three hip parameters that move the steady speed without a fall (the probe of the
        # README: theta_ref and g_ham down slow the gait, k_d up speeds it), decisions every 50 ms
        # through a 0.1 s action filter (the hip reflexes act over a step, not within 10 ms), so a
        # rollout covers more walking per update; gamma 0.98 looks ~2.5 s ahead, past the 1 s
        # speed window the reward reads; plain Gaussian noise of std 0.22 (gSDE's state-dependent
        # noise on 64 features is ~5x its log_std and falls).
        "speed": dict(PPO_COMMON, n_envs=8, n_steps=64, batch_size=128, learning_rate=3e-4, gamma=0.98,
                      gae_lambda=0.95, net=64, use_sde=False, log_std_init=-1.5,
                      env_kwargs=dict(dt_ctrl=0.05, action_filter=0.1, reflex_params=["theta_ref", "k_d", "g_ham"])),
        "stepdown": dict(PPO_COMMON),
        "push": dict(PPO_COMMON),
        # IP: the same recipe on k_p, g_ham and theta_ref (a probe: k_p + 0.5 alone takes the
        # reflex gait's r2_error from 0.13 to 0.075, g_ham - 0.5 to 0.09); the speed term's
        # weight is cut to 0.1 so that at 20 decisions per second it does not outweigh the
        # per-stride R² term.
        "ip": dict(PPO_COMMON, n_envs=8, n_steps=64, batch_size=128, learning_rate=3e-4, gamma=0.98,
                   gae_lambda=0.95, net=64, use_sde=False, log_std_init=-1.5,
                   env_kwargs=dict(dt_ctrl=0.05, action_filter=0.1, reflex_params=["k_p", "g_ham", "theta_ref"],
                                   reward=dict(alive=0.1, fall=10.0, speed=0.1, r2_target=50.0, action=0.05,
                                               action_rate=0.05))),
    },
    "sac": {task: dict(SAC_COMMON) for task in ("walk", "speed", "stepdown", "push", "ip")},
}


class Progress(BaseCallback):
    """Per rollout: a row of the learning curve; every ``val_every`` steps a deterministic
    validation; checkpoints; the wall-time budget."""

    def __init__(self, args: argparse.Namespace, gait: GaitMetricsCallback, venv: Any, t_offset: float) -> None:
        super().__init__()
        self.args, self.gait, self.venv = args, gait, venv
        self.t0 = time.time() - t_offset
        self.next_val = 0
        self.next_ckpt = args.checkpoint_steps
        self.csv = args.out / "learning_curve.csv"
        # --keep-best: the validation score (falls, then metric) of the policy in best.zip.
        self.best: tuple[int, float] | None = None
        self.stop = False
        self.rows = 0

    def _on_step(self) -> bool:
        return not self.stop

    def _on_rollout_end(self) -> None:
        # A row per row of the gait callback (every rollout for PPO; SAC's "rollouts" are
        # train_freq steps, which the gait callback gathers into rows of --log-every steps).
        if len(self.gait.history) > self.rows:
            self.rows = len(self.gait.history)
            self.row()

    def row(self) -> None:
        g = self.gait.history[-1] if self.gait.history else {}
        metric = next((v for k, v in g.items() if k.startswith("task/") and not k.endswith("_episodes")), np.nan)
        ep = self.model.ep_info_buffer
        row = {"timesteps": self.num_timesteps, "seconds": round(time.time() - self.t0, 1),
               "train_return": float(np.mean([e["r"] for e in ep])) if ep else np.nan,
               "train_metric": metric, "train_fall_rate": g.get("episodes/fall_rate", np.nan),
               "val_metric": np.nan, "val_falls": np.nan}
        if self.num_timesteps >= self.next_val:
            self.next_val += self.args.val_every
            s = evaluate(self.args.env_id, sb3_policy(self.model), seeds=range(20_000, 20_000 + self.args.val_seeds),
                         **self.args.env_kwargs)
            row["val_metric"], row["val_falls"] = s.mean, s.falls
            print(f"[val] {self.num_timesteps} steps: {s.metric} {s.mean:.4f}, falls {s.falls}/{s.episodes}", flush=True)
            if self.args.keep_best and (self.best is None or (s.falls, s.mean) < self.best):
                self.best = (s.falls, s.mean)
                self.model.save(self.args.out / "best.zip")
                (self.args.out / "best.json").write_text(json.dumps(
                    {"timesteps": self.num_timesteps, "val_falls": s.falls, "val_metric": s.mean}))
        new = not self.csv.exists()
        with open(self.csv, "a", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(row))
            if new:
                w.writeheader()
            w.writerow(row)
        if self.num_timesteps >= self.next_ckpt:
            self.next_ckpt += self.args.checkpoint_steps
            self.save_checkpoint()
        if time.time() - self.t0 > 60 * self.args.minutes:
            print(f"wall-time budget of {self.args.minutes} min reached at {self.num_timesteps} steps", flush=True)
            self.stop = True

    def save_checkpoint(self) -> None:
        self.model.save(self.args.out / "checkpoint.zip")
        if isinstance(self.model, SAC):
            self.model.save_replay_buffer(self.args.out / "replay.pkl")
        if isinstance(self.venv, VecNormalize):
            self.venv.save(str(self.args.out / "vecnormalize.pkl"))
        (self.args.out / "checkpoint.json").write_text(json.dumps(
            {"timesteps": self.num_timesteps, "seconds": time.time() - self.t0, "next_val": self.next_val}))


def make_model(algo: str, hp: dict[str, Any], venv: Any, seed: int) -> Any:
    """A new PPO or SAC model with the settings ``hp``."""
    if algo == "ppo":
        return PPO("MlpPolicy", venv, n_steps=hp["n_steps"], batch_size=hp["batch_size"], n_epochs=hp["n_epochs"],
                   learning_rate=hp["learning_rate"], gamma=hp["gamma"], gae_lambda=hp["gae_lambda"],
                   clip_range=hp["clip_range"], ent_coef=hp["ent_coef"], vf_coef=hp["vf_coef"],
                   max_grad_norm=hp["max_grad_norm"], use_sde=hp["use_sde"], sde_sample_freq=hp["sde_sample_freq"],
                   policy_kwargs=dict(log_std_init=hp["log_std_init"], ortho_init=hp["ortho_init"],
                                      activation_fn=torch.nn.ReLU,
                                      net_arch=dict(pi=[hp["net"]] * 2, vf=[hp["net"]] * 2)),
                   device="cpu", seed=seed, verbose=0)
    return SAC("MlpPolicy", venv, buffer_size=hp["buffer_size"], batch_size=hp["batch_size"],
               learning_rate=hp["learning_rate"], gamma=hp["gamma"], tau=hp["tau"], train_freq=hp["train_freq"],
               gradient_steps=hp["gradient_steps"], learning_starts=hp["learning_starts"], ent_coef=hp["ent_coef"],
               use_sde=hp["use_sde"], sde_sample_freq=hp["sde_sample_freq"],
               policy_kwargs=dict(log_std_init=hp["log_std_init"], activation_fn=torch.nn.ReLU,
                                  net_arch=[hp["net"]] * 2),
               device="cpu", seed=seed, verbose=0)


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", choices=sorted(ENV_IDS), default="speed")
    ap.add_argument("--algo", choices=sorted(HPARAMS), default="ppo")
    ap.add_argument("--timesteps", type=int, default=5_000_000, help="stop after this many env steps")
    ap.add_argument("--minutes", type=float, default=30.0, help="stop after this much wall time")
    ap.add_argument("--n-envs", type=int, help="parallel envs (default: the task's HPARAMS)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a hyperparameter")
    ap.add_argument("--val-every", type=int, default=100_000, help="validate every this many steps")
    ap.add_argument("--val-seeds", type=int, default=8, help="validation episodes (seeds 20000...)")
    ap.add_argument("--test-seeds", type=int, default=100, help="held-out test episodes (seeds 10000...)")
    ap.add_argument("--checkpoint-steps", type=int, default=200_000)
    ap.add_argument("--log-every", type=int, default=4096, help="SAC: a learning-curve row every this many steps")
    ap.add_argument("--resume", action="store_true", help="continue from OUT/checkpoint.zip")
    ap.add_argument("--keep-best", action="store_true",
                    help="score and save as model.zip the policy of the best validation (fewest falls, then the "
                         "lowest metric on --val-seeds, seeds 20000... disjoint from the test seeds) instead of "
                         "the last one, which is kept as final.zip (SB3's EvalCallback convention)")
    ap.add_argument("--init", type=Path, metavar="DIR",
                    help="fine-tune: start from the policy in DIR/model.zip (and DIR/vecnormalize.pkl), "
                         "e.g. a committed results/rl/<task>, instead of a new one")
    ap.add_argument("--score-only", action="store_true",
                    help="with --init: no training, score that policy on the held-out seeds under the engine as "
                         "built now (its command and training time carry over from DIR/score.json)")
    ap.add_argument("--threads", type=int, default=None, help="physics threads (default: all cores)")
    ap.add_argument("--out", type=Path, default=Path("runs/ppo"))
    ap.add_argument("--summary", type=Path, help="also put the task's entry into this summary.json (a list)")
    args = ap.parse_args(argv)
    if args.score_only and not args.init:
        ap.error("--score-only scores the policy of --init DIR: give --init")
    hp = dict(HPARAMS[args.algo][args.task])
    for kv in args.set:
        k, _, v = kv.partition("=")
        if k not in hp:
            ap.error(f"--set {kv}: {k!r} is not one of {sorted(hp)}")
        hp[k] = ast.literal_eval(v)
    if args.n_envs:
        hp["n_envs"] = args.n_envs
    args.hp = hp
    args.env_id = ENV_IDS[args.task]
    args.env_kwargs = dict(hp.get("env_kwargs", {}))
    if hp.get("reward"):
        # Weight overrides on top of the task's reward (e.g. --set "reward={'fall': 100.0}").
        base = args.env_kwargs.get("reward") or task_defaults(args.task)["reward"]
        args.env_kwargs["reward"] = {**base, **hp["reward"]}
    return args


def main(argv: list[str] | None = None) -> None:
    args = parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(1)  # the physics has the cores; a small MLP gains nothing from threads
    hp = args.hp
    command = "examples/train_ppo.py " + " ".join(shlex.quote(a) for a in (argv if argv is not None else sys.argv[1:]))
    venv: Any = make_vec_env(hp["n_envs"], env_id=args.env_id, num_threads=args.threads, **args.env_kwargs)
    venv.seed(args.seed)
    ckpt = args.out / "checkpoint.zip"
    t_offset = 0.0
    state: dict[str, Any] = {}  # checkpoint.json of the run resumed
    if hp["norm_reward"]:
        if args.resume and (args.out / "vecnormalize.pkl").exists():
            venv = VecNormalize.load(str(args.out / "vecnormalize.pkl"), venv)
        elif args.init and not args.resume and (args.init / "vecnormalize.pkl").exists():
            venv = VecNormalize.load(str(args.init / "vecnormalize.pkl"), venv)
        else:
            venv = VecNormalize(venv, norm_obs=False, norm_reward=True, gamma=hp["gamma"])
    algo = PPO if args.algo == "ppo" else SAC
    if args.resume and ckpt.exists():
        model = algo.load(ckpt, env=venv, device="cpu")
        if args.algo == "sac" and (args.out / "replay.pkl").exists():
            model.load_replay_buffer(args.out / "replay.pkl")
        state = json.loads((args.out / "checkpoint.json").read_text())
        t_offset = state["seconds"]
        print(f"resumed at {model.num_timesteps} steps, {t_offset:.0f} s", flush=True)
    else:
        for stale in ("learning_curve.csv", "progress.csv", "best.zip", "best.json", "final.zip"):
            (args.out / stale).unlink(missing_ok=True)
        if args.init:
            model = algo.load(args.init / "model.zip", env=venv, device="cpu")
            print(f"{'scoring' if args.score_only else 'fine-tuning'} the policy of {args.init / 'model.zip'}", flush=True)
        else:
            model = make_model(args.algo, hp, venv, args.seed)
    formats = ["csv"]
    try:
        import tensorboard  # noqa: F401

        formats.append("tensorboard")
    except ImportError:
        pass
    model.set_logger(configure(str(args.out), formats))
    gait = GaitMetricsCallback(min_steps=args.log_every if args.algo == "sac" else 0)
    progress = Progress(args, gait, venv, t_offset)
    if state:
        progress.next_val = state["next_val"]
        # best.json describes best.zip, which may be newer than the checkpoint resumed from.
        if args.keep_best and (args.out / "best.json").exists():
            kept = json.loads((args.out / "best.json").read_text())
            progress.best = (kept["val_falls"], kept["val_metric"])
    if args.score_only:
        made = json.loads((args.init / "score.json").read_text())
        train_seconds = made["train_seconds"]
        # The command that trained the policy, then this scoring: an earlier re-scoring of the
        # same policy is replaced, not chained (a policy re-scored twice was trained once).
        trained = [part for part in made["command"].split(" && ") if "--score-only" not in shlex.split(part)]
        command = " && ".join([*trained, command])
    else:
        remaining = max(args.timesteps - model.num_timesteps, 0)
        model.learn(total_timesteps=remaining, callback=CallbackList([gait, progress]),
                    reset_num_timesteps=not (args.resume and ckpt.exists()))
        progress.save_checkpoint()
        train_seconds = time.time() - progress.t0
        if args.keep_best and (args.out / "best.zip").exists():
            model.save(args.out / "final.zip")
            model = algo.load(args.out / "best.zip", env=venv, device="cpu")
            print(f"keeping the best validated policy: {(args.out / 'best.json').read_text()}", flush=True)
        model.save(args.out / "model.zip")

    seeds = range(10_000, 10_000 + args.test_seeds)
    learned = evaluate(args.env_id, sb3_policy(model), seeds=seeds, **args.env_kwargs)
    reflex = evaluate(args.env_id, None, seeds=seeds, **args.env_kwargs)
    score = {"task": args.task, "env_id": args.env_id, "metric": learned.metric, "lower_is_better": True,
             "reflex": reflex.mean, "learned": learned.mean, "reflex_falls": reflex.falls,
             "learned_falls": learned.falls, "episodes": learned.episodes,
             "reflex_metric_episodes": reflex.metric_episodes, "learned_metric_episodes": learned.metric_episodes,
             "improvement": (reflex.mean - learned.mean) / reflex.mean if reflex.mean else float("nan"),
             "timesteps": int(model.num_timesteps), "train_seconds": round(train_seconds),
             "test_seeds": [seeds.start, seeds.stop - 1], "hyperparameters": hp, "command": command,
             "learned_rows": learned.as_dict()["rows"], "reflex_rows": reflex.as_dict()["rows"]}
    (args.out / "score.json").write_text(json.dumps(score, indent=1))
    if args.summary:
        upsert_summary(score, args.summary)
    print(f"{args.task}: {learned.metric} learned {learned.mean:.4f} (falls {learned.falls}/{learned.episodes}) "
          f"vs reflex {reflex.mean:.4f} (falls {reflex.falls}/{reflex.episodes}); "
          f"{model.num_timesteps} steps in {train_seconds:.0f} s", flush=True)
    if not args.score_only:
        plot(args.out, args.task, learned.metric, reflex.mean)
    if gait.history:
        print("last rollout metrics:", gait.history[-1])


SUMMARY_KEYS = ("task", "metric", "lower_is_better", "reflex", "learned", "reflex_falls", "learned_falls", "episodes",
                "command")


def upsert_summary(score: dict[str, Any], path: Path) -> None:
    """Put the task's entry (the issue's keys, plus the improvement, steps and wall time) into
    the list in ``path``, replacing an earlier entry of the same task."""
    entries = json.loads(path.read_text()) if path.exists() else []
    entry = {k: score[k] for k in SUMMARY_KEYS}
    entry.update(improvement=round(score["improvement"], 4), timesteps=score["timesteps"],
                 train_seconds=score["train_seconds"])
    entries = [e for e in entries if e.get("task") != score["task"]] + [entry]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(sorted(entries, key=lambda e: e["task"]), indent=1) + "\n")


def plot(out: Path, task: str, metric: str, reflex: float) -> None:
    """learning_curve.png from learning_curve.csv (if matplotlib is installed)."""
    rows = list(csv.DictReader(open(out / "learning_curve.csv")))
    if not rows:
        return
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib not installed: learning_curve.csv only")
        return
    t = np.array([float(r["timesteps"]) for r in rows])
    train = np.array([float(r["train_metric"]) for r in rows])
    val = np.array([float(r["val_metric"]) for r in rows])
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.plot(t, train, lw=0.8, alpha=0.6, label="training episodes (stochastic)")
    v = np.isfinite(val)
    ax.plot(t[v], val[v], "o-", label="validation (deterministic)")
    ax.axhline(reflex, color="k", ls="--", lw=1, label="reflex controller (test seeds)")
    if np.isfinite(reflex) and reflex > 0:
        # A stochastic episode can score far off (an R² of -3 early on): keep the scale of the
        # reflex controller's score readable; such outliers are in the CSV.
        finite = np.concatenate([train[np.isfinite(train)], val[v]])
        ax.set_ylim(0, min(float(finite.max()) * 1.05 if finite.size else 3 * reflex, 3 * reflex))
    ax.set_xlabel("timesteps")
    ax.set_ylabel(f"{metric} (lower is better)")
    ax.set_title(f"PPO on {ENV_IDS[task]}")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "learning_curve.png", dpi=120)
    print(f"wrote {out / 'learning_curve.png'}")


if __name__ == "__main__":
    main()
