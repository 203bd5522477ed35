"""The batched API: B environments of one scenario stepped together, as NumPy arrays.

Arrays returned by `reset`, `mask` and `step` are read-only views of the simulator's own buffers (no copy):
the next `step` or `reset` overwrites them in place, so copy what you keep (`step.obs.copy()`).
"""

from __future__ import annotations

import os
from typing import NamedTuple

import numpy as np

from . import _mrs


class Step(NamedTuple):
    """What `VecEnv.step` returns (src/env.rs `Step`); B environments, N agent slots, T = max_terms."""

    obs: np.ndarray
    """[B, N, obs_dim] float32: observations to act on next; a finished env's first of its new episode."""
    final_obs: np.ndarray
    """[B, N, obs_dim] float32: for envs that finished this step, their last observation (before the
    automatic reset); other rows equal `obs`. The S' of a TD target."""
    rewards: np.ndarray
    """[B, N] float32: total reward per agent this step (sum of its terms plus terminal rewards)."""
    term_rewards: np.ndarray
    """[B, N, T] float32: reward per term; agent i's term k is `reward_terms[i][k]`, unused ones 0."""
    step_mask: np.ndarray
    """[B, N] float32: 1.0 where the agent was live (present, not destroyed) at the start of this step."""
    mask: np.ndarray
    """[B, N] float32: 1.0 where the agent is live for `obs` (a finished env: in its new episode)."""
    terminated: np.ndarray
    """[B] bool: the episode ended in a terminal state (capture, intrusion) this step."""
    truncated: np.ndarray
    """[B] bool: the episode was cut by the horizon this step (bootstrap from `final_obs`)."""
    outcome: np.ndarray
    """[B] int32: index into `outcomes` of the outcome that ended the episode this step, or -1."""


def _array(view, dtype, shape) -> np.ndarray:
    return np.frombuffer(view, dtype=dtype).reshape(shape)


class VecEnv:
    """`num_envs` environments of the scenario at `path`, stepped together; environment b of seed s is
    seeded from (s, b) only, so its trajectory does not depend on `num_envs` or `threads`.

    Finished environments reset themselves (the next episode of env b is seeded from (s, b, episode)).
    `threads`: worker threads stepping the environments (default: `MRS_SIM_THREADS`, else every core).
    A bad scenario raises `mrs.ScenarioError` with the file:line:column diagnostic.
    """

    def __init__(self, path: str | os.PathLike, num_envs: int = 1024, seed: int = 0, threads: int | None = None):
        self._sim = _mrs.Sim(os.fspath(path), num_envs, threads)
        spec = self._sim.spec_dict()
        self.scenario: str = spec["scenario"]
        self.num_envs: int = spec["num_envs"]
        self.agents: tuple[str, ...] = tuple(a["id"] for a in spec["agents"])
        """Agent ids (`role#index`), role by role: the N agent slots."""
        self.roles: tuple[str, ...] = tuple(a["role"] for a in spec["agents"])
        self.teams: tuple[str, ...] = tuple(a["team"] for a in spec["agents"])
        self.reward_terms: tuple[tuple[str, ...], ...] = tuple(tuple(a["reward_terms"]) for a in spec["agents"])
        """Per agent: its reward terms' names, in the order of `term_rewards`' last axis."""
        self.num_agents: int = len(self.agents)
        self.obs_dim: int = spec["obs_dim"]
        self.act_dim: int = spec["act_dim"]
        self.max_terms: int = spec["max_terms"]
        self.outcomes: tuple[str, ...] = tuple(spec["outcomes"])
        self.outcome_winners: tuple[str | None, ...] = tuple(spec["outcome_winners"])
        """Per outcome: the winning team, or None for a draw."""
        self.horizon: int = spec["horizon"]
        self.threads: int = spec["threads"]
        self._obs_shape = (self.num_envs, self.num_agents, self.obs_dim)
        self._agent_shape = (self.num_envs, self.num_agents)
        self._terms_shape = (self.num_envs, self.num_agents, self.max_terms)
        self._act_shape = (self.num_envs, self.num_agents, self.act_dim)
        self.seed = seed
        self.obs = self.reset(seed)

    def reset(self, seed: int | None = None) -> np.ndarray:
        """Resets every environment (with `seed`, else the last seed used); returns obs [B, N, obs_dim]."""
        if seed is not None:
            self.seed = seed
        self.obs = _array(self._sim.reset(self.seed), np.float32, self._obs_shape)
        return self.obs

    @property
    def mask(self) -> np.ndarray:
        """[B, N] float32: 1.0 where the agent is live for the current observations."""
        return _array(self._sim.mask(), np.float32, self._agent_shape)

    def step(self, actions: np.ndarray) -> Step:
        """Steps every environment with actions [B, N, act_dim] in -1..1 (clamped; float32 is used as is,
        anything else converted); masked agents' actions are ignored. Finished envs reset themselves."""
        actions = np.ascontiguousarray(actions, dtype=np.float32)
        (obs, final_obs, rewards, terms, step_mask, mask, terminated, truncated, outcome) = self._sim.step(actions)
        self.obs = _array(obs, np.float32, self._obs_shape)
        return Step(
            obs=self.obs,
            final_obs=_array(final_obs, np.float32, self._obs_shape),
            rewards=_array(rewards, np.float32, self._agent_shape),
            term_rewards=_array(terms, np.float32, self._terms_shape),
            step_mask=_array(step_mask, np.float32, self._agent_shape),
            mask=_array(mask, np.float32, self._agent_shape),
            terminated=_array(terminated, np.bool_, (self.num_envs,)),
            truncated=_array(truncated, np.bool_, (self.num_envs,)),
            outcome=_array(outcome, np.int32, (self.num_envs,)),
        )

    def scripted_actions(self, out: np.ndarray | None = None) -> np.ndarray:
        """The simulator's scripted policy for every agent at the current states, [B, N, act_dim] float32
        (`SimEnv::scripted_actions`: prey head for the area they must reach, jammers for the largest
        predator group, predators hold a guard line and intercept); written into `out` when given."""
        if out is None:
            out = np.empty(self._act_shape, dtype=np.float32)
        self._sim.scripted_actions(out)
        return out

    def random_actions(self, rng: np.random.Generator, out: np.ndarray | None = None) -> np.ndarray:
        """Uniform random actions in -1..1, [B, N, act_dim] float32 (into `out` when given)."""
        if out is None:
            out = np.empty(self._act_shape, dtype=np.float32)
        rng.random(out=out, dtype=np.float32)
        out *= 2.0
        out -= 1.0
        return out

    def render(self, env: int = 0, mode: str = "rgb_array", plot_px: int = 600) -> np.ndarray | str:
        """Environment `env`'s state after the last step's move (before any automatic reset), drawn as
        `mrs render` draws a state: an RGB array [H, W, 3] uint8 (`mode="rgb_array"`) or SVG text
        (`mode="svg"`)."""
        if mode == "svg":
            return self._sim.render_svg(env, plot_px)
        if mode == "rgb_array":
            h, w, rgb = self._sim.render_rgb(env, plot_px)
            return np.frombuffer(rgb, dtype=np.uint8).reshape(h, w, 3)
        raise ValueError(f"render mode {mode!r}: expected 'rgb_array' or 'svg'")

    def live_after_move(self, env: int) -> np.ndarray:
        """[N] bool: agents live in env `env`'s state after the last step's move (before a reset)."""
        return np.array(self._sim.live_after_move(env), dtype=bool)
