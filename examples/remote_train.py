"""Train SB3 PPO against walkers served by one or several `vpp-bridge` servers over Zenoh.

Typical usage (loopback; the pair of this example is a server):

    cargo build --release -p zenoh-bridge
    target/release/vpp-bridge serve --envs 8 --name s0 --listen tcp/127.0.0.1:7447 &
    .venv/bin/python examples/remote_train.py --connect tcp/127.0.0.1:7447 --timesteps 4096

Without --servers every server alive in the namespace (liveliness) is used; with several
--connect endpoints their walkers are aggregated into one VecEnv.
"""

from __future__ import annotations

import argparse
import time

from stable_baselines3 import PPO

from vppwalker.remote import RemoteVecEnv


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--connect", action="append", default=None, help="endpoint(s), default tcp/127.0.0.1:7447")
    ap.add_argument("--namespace", default="default")
    ap.add_argument("--servers", nargs="*", default=None, help="server names (default: discover)")
    ap.add_argument("--timesteps", type=int, default=4096)
    ap.add_argument("--n-steps", type=int, default=256)
    ap.add_argument("--out", default=None, help="save the model here (.zip)")
    args = ap.parse_args()

    env = RemoteVecEnv(args.servers, namespace=args.namespace, endpoints=args.connect or ["tcp/127.0.0.1:7447"])
    print(f"{env.num_envs} remote walkers on {[s.name for s in env._env.servers]}")
    model = PPO("MlpPolicy", env, n_steps=args.n_steps, batch_size=min(256, args.n_steps * env.num_envs),
                device="cpu", verbose=1, seed=0)
    t0 = time.perf_counter()
    model.learn(args.timesteps)
    dt = time.perf_counter() - t0
    print(f"{model.num_timesteps} steps in {dt:.1f} s ({model.num_timesteps / dt:.0f} steps/s)")
    if args.out:
        model.save(args.out)
    env.close()


if __name__ == "__main__":
    main()
