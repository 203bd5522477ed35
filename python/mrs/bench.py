"""Throughput of the batched API, as `mrs bench` measures the simulator: random actions, env-steps/s.

    python -m mrs.bench scenarios/scenario4.ron --num-envs 1024 --steps 200

Each step draws fresh uniform actions in -1..1 (as `mrs bench` does) and goes through `VecEnv.step`, so
the figure includes the Python side: drawing the actions and wrapping the step buffers as arrays.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from .vec import VecEnv


def run(path: str, envs: int, steps: int, seed: int, threads: int | None = None) -> dict:
    env = VecEnv(path, num_envs=envs, seed=seed, threads=threads)
    rng = np.random.default_rng(seed ^ 0x5EED)
    actions = np.empty((env.num_envs, env.num_agents, env.act_dim), dtype=np.float32)
    episodes = 0
    start = time.perf_counter()
    for _ in range(steps):
        step = env.step(env.random_actions(rng, out=actions))
        episodes += int(np.count_nonzero(step.terminated | step.truncated))
    seconds = time.perf_counter() - start
    return {
        "scenario": env.scenario,
        "envs": envs,
        "steps": steps,
        "threads": env.threads,
        "seconds": seconds,
        "episodes": episodes,
        "env_steps_per_s": envs * steps / seconds,
    }


def main() -> None:
    p = argparse.ArgumentParser(prog="python -m mrs.bench", description=__doc__.splitlines()[0])
    p.add_argument("scenario")
    p.add_argument("--num-envs", "--envs", dest="envs", type=int, default=1024)
    p.add_argument("--steps", type=int, default=1000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=None)
    p.add_argument("--format", choices=["text", "json"], default="text")
    a = p.parse_args()
    r = run(a.scenario, a.envs, a.steps, a.seed, a.threads)
    if a.format == "json":
        print(json.dumps(r, sort_keys=True))
    else:
        print(
            f"{r['scenario']}: {r['envs']} envs × {r['steps']} steps on {r['threads']} thread(s) in "
            f"{r['seconds']:.3f} s ({r['episodes']} episodes): {r['env_steps_per_s']:.0f} env-steps/s (Python)"
        )


if __name__ == "__main__":
    main()
