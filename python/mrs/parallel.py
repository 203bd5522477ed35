"""A scenario file as a PettingZoo ParallelEnv: one environment of the simulator, agents by name.

Agents are the scenario's robot slots, named as the layout names them (`predator#0`, ..., `prey#0`,
`jammer#0`). An agent leaves `agents` when it is done: terminated when the episode reaches a terminal
outcome (capture, intrusion) or when its robot is destroyed (a captured prey), truncated when the horizon
cuts the episode. Rewards, terms, observations and outcomes are the simulator's (see docs/PYTHON.md).
"""

from __future__ import annotations

import os

import numpy as np
from gymnasium import logger, spaces
from pettingzoo import ParallelEnv

from .vec import VecEnv


def parallel_env(path: str | os.PathLike, seed: int | None = None, render_mode: str | None = None):
    """The scenario at `path` as a PettingZoo ParallelEnv (`MrsParallelEnv`)."""
    return MrsParallelEnv(path, seed=seed, render_mode=render_mode)


class MrsParallelEnv(ParallelEnv):
    """One environment of a scenario, stepped by the simulator (a one-env `mrs.VecEnv`).

    `reset(seed=s)` starts an episode seeded from s (the same episode `VecEnv(path, seed=s)` plays in
    environment 0); `reset()` without a seed starts the episode of the previous seed plus one, the first
    one the constructor's `seed` (random when None).
    """

    metadata = {"render_modes": ["rgb_array", "svg"], "name": "mrs_v0", "is_parallelizable": True}

    def __init__(self, path: str | os.PathLike, seed: int | None = None, render_mode: str | None = None):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode {render_mode!r}: expected one of {self.metadata['render_modes']}")
        self.render_mode = render_mode
        self._env = VecEnv(path, num_envs=1, seed=0, threads=1)
        self.metadata = dict(self.metadata, name=f"mrs_{self._env.scenario}_v0")
        self.possible_agents = list(self._env.agents)
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        d, n = self._env.obs_dim, self._env.act_dim
        self._obs_spaces = {a: spaces.Box(-np.inf, np.inf, (d,), np.float32) for a in self.possible_agents}
        self._act_spaces = {a: spaces.Box(-1.0, 1.0, (n,), np.float32) for a in self.possible_agents}
        if seed is None:
            seed = int(np.random.SeedSequence().generate_state(1, dtype=np.uint64)[0])
        self._next_seed = seed
        self._actions = np.zeros((1, self._env.num_agents, self._env.act_dim), dtype=np.float32)
        self.agents: list[str] = []

    def observation_space(self, agent: str) -> spaces.Box:
        """The agent's observation row: `obs_dim` floats (the layout's self block, then one block per slot;
        `mrs compile` lists them); the layout declares no bounds, so the Box is unbounded. The same object
        on every call (PettingZoo seeds spaces through it)."""
        return self._obs_spaces[agent]

    def action_space(self, agent: str) -> spaces.Box:
        """The policy outputs the role's action space maps onto `[v, θ]` (`act_dim` floats in -1..1)."""
        return self._act_spaces[agent]

    @property
    def reward_terms(self) -> dict[str, tuple[str, ...]]:
        """Per agent: the names of its reward terms (the keys of `infos[agent]["reward_terms"]`)."""
        return dict(zip(self.possible_agents, self._env.reward_terms))

    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is None:
            seed = self._next_seed
        seed %= 2**64
        self._next_seed = (seed + 1) % 2**64
        obs = self._env.reset(seed)[0]
        mask = self._env.mask[0]
        self.agents = [a for a in self.possible_agents if mask[self._index[a]] > 0]
        observations = {a: obs[self._index[a]].copy() for a in self.agents}
        return observations, {a: {} for a in self.agents}

    def step(self, actions: dict):
        if not self.agents:
            raise RuntimeError("every agent is done: call reset() before step()")
        acting = self.agents
        unknown = set(actions) - set(acting)
        if unknown:
            raise ValueError(f"actions for agents that are not acting: {sorted(unknown)} (acting: {acting})")
        missing = [a for a in acting if a not in actions]
        if missing:
            raise ValueError(f"no action for {missing}")
        self._actions.fill(0.0)
        for a in acting:
            self._actions[0, self._index[a]] = actions[a]
        step = self._env.step(self._actions)
        terminated, truncated = bool(step.terminated[0]), bool(step.truncated[0])
        finished = terminated or truncated
        # A finished env has already reset itself: its last state is in final_obs and live_after_move.
        live = self._env.live_after_move(0) if finished else step.mask[0] > 0
        obs = step.final_obs[0]
        k = int(step.outcome[0])
        outcome = self._env.outcomes[k] if k >= 0 else None
        winner = self._env.outcome_winners[k] if k >= 0 else None
        observations, rewards, terminations, truncations, infos = {}, {}, {}, {}, {}
        for a in acting:
            i = self._index[a]
            observations[a] = obs[i].copy()
            rewards[a] = float(step.rewards[0, i])
            destroyed = not live[i]
            terminations[a] = terminated or destroyed
            truncations[a] = truncated and not terminations[a]
            terms = self._env.reward_terms[i]
            infos[a] = {
                "reward_terms": {t: float(step.term_rewards[0, i, j]) for j, t in enumerate(terms)},
                "outcome": outcome,
                "winner": winner,
            }
        self.agents = [a for a in acting if not (terminations[a] or truncations[a])]
        return observations, rewards, terminations, truncations, infos

    def scripted_actions(self) -> dict[str, np.ndarray]:
        """The simulator's scripted policy (`SimEnv::scripted_actions`) for every acting agent at the
        current state: prey head for the area they must reach, jammers for the largest predator group,
        predators hold a guard line and intercept."""
        rows = self._env.scripted_actions()[0]
        return {a: rows[self._index[a]].copy() for a in self.agents}

    def render(self):
        """The state after the last step (before any automatic reset): an RGB array [H, W, 3] uint8 with
        render_mode="rgb_array", SVG text with render_mode="svg"."""
        if self.render_mode is None:
            logger.warn("render() called without a render_mode (use 'rgb_array' or 'svg')")
            return None
        return self._env.render(0, mode=self.render_mode)

    def close(self):
        pass
