"""Remote (Zenoh) benchmarks on loopback: step round trip vs the local batched call, rollout
streaming throughput, distributed eval speed-up with two local servers.

Typical usage (after `cargo build --release -p zenoh-bridge` and scripts/python-env.sh):

    .venv/bin/python py-gym/benches/remote_bench.py --envs 16 --steps 2000

Servers are started here on free tcp/127.0.0.1 ports (no scouting, loopback only) and killed at
the end. Prints one line per measurement and a JSON summary last.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import threading
import time
from pathlib import Path

import numpy as np

from vppwalker import VppWalkerVectorEnv
from vppwalker.remote import RemoteEvaluator, RemoteServer, RemoteVectorEnv, connect, discover, subscribe_rollouts
from vppwalker import wire

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(os.environ.get("VPP_BRIDGE_BIN", ROOT / "target" / "release" / "vpp-bridge"))


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start(name: str, envs: int, extra: list[str], env: dict | None = None) -> tuple[subprocess.Popen, str]:
    ep = f"tcp/127.0.0.1:{free_port()}"
    p = subprocess.Popen([str(BIN), "serve", "--envs", str(envs), "--name", name, "--namespace", "bench",
                          "--listen", ep, *extra], stderr=subprocess.DEVNULL, env=env)
    return p, ep


def wait(sess, names: list[str]) -> None:
    deadline = time.monotonic() + 20
    while set(discover(sess, "bench", timeout=0.3)) < set(names):
        if time.monotonic() > deadline:
            raise TimeoutError(names)
        time.sleep(0.05)


def pct(x: list[float]) -> dict[str, float]:
    a = np.array(x) * 1e6
    return {"p50_us": float(np.percentile(a, 50)), "p99_us": float(np.percentile(a, 99)), "mean_us": float(a.mean())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--envs", type=int, default=16)
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--chunk-steps", type=int, default=10)
    ap.add_argument("--eval-candidates", type=int, default=8)
    ap.add_argument("--eval-seconds", type=float, default=6.0)
    args = ap.parse_args()
    res: dict[str, object] = {}
    procs: list[subprocess.Popen] = []
    try:
        # 1. step round trip, batch N, rollouts off
        p, ep = start("rtt", args.envs, ["--chunk-steps", "0"])
        procs.append(p)
        sess = connect([ep])
        wait(sess, ["rtt"])
        # Interleaved, so every path sees the same machine load: local, step queryable, step
        # stream. "wire" = round trip - the server's own time (server_ns of the reply).
        local = VppWalkerVectorEnv(num_envs=args.envs, num_threads=1, info_terms=False)
        remotes = {path: RemoteVectorEnv(["rtt"], namespace="bench", session=sess, info_terms=False,
                                         step_stream=path == "stream") for path in ("query", "stream")}
        a = np.zeros((args.envs, local.single_action_space.shape[0]), np.float32)
        for env in (local, *remotes.values()):
            env.reset(seed=0)
        times: dict[str, list[float]] = {k: [] for k in ("local", "query", "stream", "query_wire", "stream_wire")}
        for i in range(50 + args.steps):
            t0 = time.perf_counter()
            local.step(a)
            dt = {"local": time.perf_counter() - t0}
            for path, env in remotes.items():
                t0 = time.perf_counter()
                env.step(a)
                dt[path] = time.perf_counter() - t0
                dt[f"{path}_wire"] = dt[path] - env.servers[0].last_server_ns * 1e-9
            if i >= 50:
                for k, v in dt.items():
                    times[k].append(v)
        res["local_step"] = pct(times["local"])
        res["remote_step"] = pct(times["stream"])
        res["remote_step_queryable"] = pct(times["query"])
        res["remote_wire_stream"] = pct(times["stream_wire"])
        res["remote_wire_queryable"] = pct(times["query_wire"])
        for env in remotes.values():
            env.close()
        srv = RemoteServer(sess, "rtt", "bench")
        info_t = []
        for i in range(args.steps):
            t0 = time.perf_counter()
            srv.call("info", wire.KIND["InfoRequest"], {})
            info_t.append(time.perf_counter() - t0)
        res["remote_info_rtt"] = pct(info_t[50:])
        for k in ("local_step", "remote_step", "remote_step_queryable", "remote_wire_stream", "remote_wire_queryable",
                  "remote_info_rtt"):
            print(f"step batch {args.envs}: {k} {res[k]}")

        # 2. rollout throughput: a client steps, a subscriber counts
        p, ep2 = start("roll", args.envs, ["--chunk-steps", str(args.chunk_steps)])
        procs.append(p)
        sess2 = connect([ep2])
        wait(sess2, ["roll"])
        got = {"chunks": 0, "bytes": 0, "lost": 0, "t_first": 0.0, "t_last": 0.0}
        stop = threading.Event()

        def consume() -> None:
            for item in subscribe_rollouts("bench", "roll", session=sess2, timeout=3.0):
                if type(item).__name__ == "Chunk":
                    now = time.perf_counter()
                    if got["chunks"] == 0:
                        got["t_first"] = now
                    got["chunks"] += 1
                    got["bytes"] += item.nbytes
                    got["t_last"] = now
                got["lost"] = item.lost
                if stop.is_set():
                    return

        t = threading.Thread(target=consume)
        t.start()
        env = RemoteVectorEnv(["roll"], namespace="bench", session=sess2, info_terms=False)
        env.reset(seed=0)
        a = np.zeros((args.envs, env.act_dim), np.float32)
        while got["chunks"] == 0:
            env.step(a)
        for _ in range(args.steps):
            env.step(a)
        time.sleep(0.5)
        stop.set()
        t.join(timeout=10)
        span = max(got["t_last"] - got["t_first"], 1e-9)
        res["rollouts"] = {"chunks": got["chunks"], "lost": got["lost"], "chunk_bytes": got["bytes"] / max(got["chunks"], 1),
                           "chunks_per_s": (got["chunks"] - 1) / span, "MB_per_s": got["bytes"] / span / 1e6,
                           "steps_per_chunk": args.chunk_steps}
        print(f"rollouts: {res['rollouts']}")
        env.close()

        # 3. distributed eval: 1 vs 2 servers; each server limited to one rayon thread
        one_core = dict(os.environ, RAYON_NUM_THREADS="1")
        eps = []
        for name in ("e0", "e1"):
            p, e = start(name, 1, ["--chunk-steps", "0"], env=one_core)
            procs.append(p)
            eps.append(e)
        sess3 = connect(eps)
        wait(sess3, ["e0", "e1"])
        ev1 = RemoteEvaluator(["e0"], namespace="bench", session=sess3)
        ev2 = RemoteEvaluator(["e0", "e1"], namespace="bench", session=sess3)
        rng = np.random.default_rng(0)
        params = ev1.defaults * (1 + 0.02 * rng.standard_normal((args.eval_candidates, len(ev1.defaults))))
        t0 = time.perf_counter()
        c1, _ = ev1.evaluate(params, seconds=args.eval_seconds)
        t1 = time.perf_counter() - t0
        t0 = time.perf_counter()
        c2, _ = ev2.evaluate(params, seconds=args.eval_seconds)
        t2 = time.perf_counter() - t0
        res["eval"] = {"candidates": args.eval_candidates, "seconds_each": args.eval_seconds, "one_server_s": t1,
                       "two_servers_s": t2, "speedup": t1 / t2, "identical": bool(np.array_equal(c1, c2)),
                       "rayon_threads_per_server": 1, "cores": os.cpu_count()}
        print(f"eval: {res['eval']}")
    finally:
        for p in procs:
            p.kill()
            p.wait()
    print(json.dumps(res))


if __name__ == "__main__":
    main()
