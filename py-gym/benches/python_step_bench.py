"""Env steps per second through the native vector env vs Gymnasium's SyncVectorEnv, and the
per-step Python overhead of the native path. One run, same machine, same env config.

Typical usage (release build in the venv; the machine should be otherwise idle):

    .venv/bin/python py-gym/benches/python_step_bench.py            # 1, 16, 64 envs
    .venv/bin/python py-gym/benches/python_step_bench.py --sizes 1 8 --seconds 1
"""

from __future__ import annotations

import argparse
import json
import os
import time

import gymnasium as gym
import numpy as np

import vppwalker
from vppwalker import VppWalkerEnv, _core

try:
    from vppwalker import sb3
except ImportError:  # SB3 is optional: its rows are left out
    sb3 = None  # type: ignore[assignment]


def bench_sizes(sizes: list[int], seconds: float) -> None:
    """Native and SyncVectorEnv steps alternate in one loop, so load drift from other processes
    hits both alike; steps/s = envs / mean seconds per batched step. "overhead" is the median of
    (Python wall time of ``native.step`` - the Rust step's own timer): everything outside the
    physics, with default settings."""
    kw = dict(max_episode_seconds=1e6)  # falls still reset (same in both)
    print(f"{'envs':>5} {'native steps/s':>15} {'sync steps/s':>13} {'speed-up':>9} {'native ms/batch':>16} "
          f"{'overhead us':>12} {'batches':>8}")
    for n in sizes:
        rng = np.random.default_rng(0)
        acts = (rng.uniform(-0.1, 0.1, size=(n, 14))).astype(np.float32)
        native = gym.make_vec("VppWalker-v0", num_envs=n, vectorization_mode="vector_entry_point", **kw)
        sync = gym.vector.SyncVectorEnv([lambda: VppWalkerEnv(**kw) for _ in range(n)])
        native.reset(seed=0)
        sync.reset(seed=0)
        for _ in range(2):
            native.step(acts)
            sync.step(acts)
        t_nat = t_sync = 0.0
        k = 0
        over: list[float] = []
        clock = time.perf_counter
        while t_nat + t_sync < seconds or k < 3:
            t0 = clock()
            native.step(acts)
            t1 = clock()
            sync.step(acts)
            t2 = clock()
            t_nat += t1 - t0
            t_sync += t2 - t1
            over.append(t1 - t0 - native._core.last_step_seconds)
            k += 1
        r_nat, r_sync = k * n / t_nat, k * n / t_sync
        print(f"{n:5d} {r_nat:15.1f} {r_sync:13.1f} {r_nat / r_sync:9.2f} {t_nat / k * 1e3:16.2f} "
              f"{np.median(over) * 1e6:12.2f} {k:8d}")


def bench_overhead(sizes: list[int], reps: int) -> None:
    """Per batched step with almost no physics (dt_ctrl = one integration step): fresh arrays
    (the default) against views (``copy=False``), side by side. The calls are interleaved and
    the median taken, so load from other processes cancels out."""
    step = json.loads(_core.default_spec_json())["sim"]["step"]
    kw = dict(dt_ctrl=step, max_episode_seconds=1e6)
    print(f"\nper-step cost, dt_ctrl = 1 integration step ({step * 1e6:.0f} us), median of {reps} interleaved calls:")
    for n, threads in ((n, t) for n in sizes for t in (1, None)):
        core = _core.BatchEnv(vppwalker._spec.spec_json(kw), n, "next_step", threads)
        core.reset(seed=0)
        a = np.zeros((n, 14), np.float32)
        vec = vppwalker.VppWalkerVectorEnv(num_envs=n, num_threads=threads, **kw)
        vec.reset(seed=0)
        vec_views = vppwalker.VppWalkerVectorEnv(num_envs=n, num_threads=threads, copy=False, **kw)
        vec_views.reset(seed=0)
        vec_terms = vppwalker.VppWalkerVectorEnv(num_envs=n, num_threads=threads, info_terms=True, **kw)
        vec_terms.reset(seed=0)
        # (callable, the core whose last_step_seconds it sets)
        calls = {
            "_core.BatchEnv.step (views)": (lambda: core.step(a), core),
            "VppWalkerVectorEnv.step, copy=True (default)": (lambda: vec.step(a), vec._core),
            "VppWalkerVectorEnv.step, copy=False (views)": (lambda: vec_views.step(a), vec_views._core),
            "VppWalkerVectorEnv.step, info_terms=True": (lambda: vec_terms.step(a), vec_terms._core),
        }
        if sb3 is not None:
            for copy in (True, False):
                venv = sb3.VppWalkerVecEnv(n, num_threads=threads, copy=copy, **kw)
                venv.seed(0)
                venv.reset()
                mode = "copy=True (default)" if copy else "copy=False (views)"
                calls[f"sb3 VppWalkerVecEnv.step, {mode}"] = ((lambda v=venv: v.step(a)), venv._core)
        total: dict[str, list[float]] = {k: [] for k in calls}
        outside: dict[str, list[float]] = {k: [] for k in calls}
        clock = time.perf_counter
        for _ in range(reps):
            for k, (f, c) in calls.items():
                t0 = clock()
                f()
                t = clock() - t0
                total[k].append(t)
                outside[k].append(t - c.last_step_seconds)
        label = f"{n} envs, " + ("num_threads=1" if threads == 1 else f"num_threads=None ({os.cpu_count()} cores)")
        print(f"  {label}:{'call':>28} {'outside the Rust step':>22}")
        for k in calls:
            print(f"    {k:48s} {np.median(total[k]) * 1e6:8.2f} us {np.median(outside[k]) * 1e6:12.2f} us")


def bench_render(reps: int = 50) -> None:
    """Milliseconds per ``render()`` of the rgb_array stick figure (what RecordVideo pays per
    frame); median of ``reps`` frames of a walking env."""
    env = VppWalkerEnv(render_mode="rgb_array")
    env.reset(seed=0)
    times = []
    for _ in range(reps):
        env.step(np.zeros(env.action_space.shape, np.float32))
        t0 = time.perf_counter()
        env.render()
        times.append(time.perf_counter() - t0)
    print(f"render rgb_array {env.render().shape}: {np.median(times) * 1e3:.2f} ms per frame (median of {reps})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1, 16, 64])
    ap.add_argument("--seconds", type=float, default=2.0, help="measurement time per cell")
    ap.add_argument("--reps", type=int, default=2000)
    args = ap.parse_args()
    print(f"vppwalker {vppwalker.__version__} ({vppwalker.build_profile} build), {os.cpu_count()} cores, "
          f"load average {os.getloadavg()[0]:.2f}")
    bench_sizes(args.sizes, args.seconds)
    bench_overhead(args.sizes, args.reps)
    bench_render()


if __name__ == "__main__":
    main()
