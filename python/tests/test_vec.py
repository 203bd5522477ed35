"""The batched NumPy API: shapes and dtypes, views without copies, determinism and independence from
the batch size, the step semantics of src/env.rs, and outcome counts against `mrs eval`."""

import collections
import json
import subprocess

import numpy as np
import pytest
from conftest import SCENARIOS

import mrs

SCENARIO4 = SCENARIOS[0].parent / "scenario4.ron"


def test_spec_shapes_and_dtypes():
    env = mrs.VecEnv(SCENARIO4, num_envs=32, seed=1)
    assert env.agents == ("predator#0", "predator#1", "predator#2", "predator#3", "prey#0", "jammer#0")
    assert env.roles == ("predator",) * 4 + ("prey", "jammer")
    assert env.teams == ("predators",) * 4 + ("opponents",) * 2
    assert env.reward_terms[0] == ("task", "communication", "patrol", "obstacle", "group_obstacle")
    assert env.reward_terms[5] == ("jamming", "obstacle")
    assert env.max_terms == max(len(t) for t in env.reward_terms)
    assert env.outcomes == ("capture", "intrusion", "timeout")
    assert env.outcome_winners == ("predators", "opponents", None)
    # The observation row of src/compile/layout.rs: a self block of 6, a block of 6 per agent slot.
    assert (env.obs_dim, env.act_dim) == (6 + 6 * 6, 2)
    b, n, d, t = 32, 6, env.obs_dim, env.max_terms
    assert env.obs.shape == (b, n, d) and env.obs.dtype == np.float32
    assert env.mask.shape == (b, n) and (env.mask == 1).all()
    step = env.step(env.random_actions(np.random.default_rng(0)))
    shapes = {k: (v.shape, v.dtype) for k, v in step._asdict().items()}
    assert shapes == {
        "obs": ((b, n, d), np.float32),
        "final_obs": ((b, n, d), np.float32),
        "rewards": ((b, n), np.float32),
        "term_rewards": ((b, n, t), np.float32),
        "step_mask": ((b, n), np.float32),
        "mask": ((b, n), np.float32),
        "terminated": ((b,), np.bool_),
        "truncated": ((b,), np.bool_),
        "outcome": ((b,), np.int32),
    }


def test_arrays_are_read_only_views_of_fixed_buffers():
    env = mrs.VecEnv(SCENARIO4, num_envs=8, seed=1)
    rng = np.random.default_rng(0)
    first = env.step(env.random_actions(rng))
    addresses = {k: v.__array_interface__["data"][0] for k, v in first._asdict().items()}
    for _ in range(3):
        step = env.step(env.random_actions(rng))
        assert {k: v.__array_interface__["data"][0] for k, v in step._asdict().items()} == addresses
        for v in step:
            assert not v.flags.writeable and not v.flags.owndata
    with pytest.raises(ValueError):
        step.obs[0, 0, 0] = 1.0
    kept = first.obs
    del env, first, step
    assert np.isfinite(kept).all(), "a view keeps the simulator's buffers alive"


def rollout(env, steps, seed):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(steps):
        s = env.step(env.random_actions(rng))
        out.append({k: v.copy() for k, v in s._asdict().items()})
    return out


def test_same_seed_same_trajectories_whatever_the_batch_size_or_threads():
    runs = [
        rollout(mrs.VecEnv(SCENARIO4, num_envs=4, seed=9, threads=1), 120, seed=3),
        rollout(mrs.VecEnv(SCENARIO4, num_envs=4, seed=9, threads=2), 120, seed=3),
    ]
    for a, b in zip(*runs):
        for k in a:
            np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    # Env b of a larger batch plays the same episodes when it gets the same actions.
    small = mrs.VecEnv(SCENARIO4, num_envs=2, seed=9)
    large = mrs.VecEnv(SCENARIO4, num_envs=300, seed=9)
    np.testing.assert_array_equal(small.obs, large.obs[:2])
    rng = np.random.default_rng(5)
    for _ in range(150):
        acts = large.random_actions(rng)
        s_large = large.step(acts)
        s_small = small.step(acts[:2])
        for k, v in s_small._asdict().items():
            np.testing.assert_array_equal(v, getattr(s_large, k)[:2], err_msg=k)
    # Another seed, other trajectories; reset(seed) replays.
    other = mrs.VecEnv(SCENARIO4, num_envs=4, seed=10)
    assert not np.array_equal(other.obs, mrs.VecEnv(SCENARIO4, num_envs=4, seed=9).obs)
    env = mrs.VecEnv(SCENARIO4, num_envs=4, seed=9)
    first = env.obs.copy()
    env.step(env.random_actions(np.random.default_rng(0)))
    np.testing.assert_array_equal(env.reset(9), first)


def test_step_semantics_of_the_vec_env_door():
    """src/env.rs: rewards are the sum of the terms (plus terminal rewards at the end), final_obs equals
    obs except where an episode ended, a finished env restarts at step 0, horizon truncates."""
    env = mrs.VecEnv(SCENARIO4, num_envs=64, seed=2)
    rng = np.random.default_rng(1)
    t = 0
    ended = collections.Counter()
    while t < env.horizon + 5:
        s = env.step(env.scripted_actions() if t % 2 else env.random_actions(rng))
        t += 1
        done = s.terminated | s.truncated
        assert not (s.terminated & s.truncated).any()
        np.testing.assert_array_equal(s.final_obs[~done], s.obs[~done])
        running = ~done[:, None]
        np.testing.assert_allclose((s.term_rewards.sum(-1) * s.step_mask)[running[:, 0]], s.rewards[~done], atol=1e-5)
        assert (s.outcome[~done] == -1).all() and (s.outcome[done] >= 0).all()
        for k in s.outcome[done]:
            ended[env.outcomes[k]] += 1
        if done.any():
            # self.time (steps / horizon) restarts at 0 in the new episode's first observation; the
            # final one is the last step's (predator#0 is never destroyed; a destroyed robot's row is 0).
            time = 5
            assert (s.obs[done][:, :, time] == 0).all()
            assert (s.final_obs[done][:, 0, time] > 0).all()
        truncated_at_horizon = s.truncated & (env.outcomes.index("timeout") == s.outcome)
        np.testing.assert_array_equal(s.truncated, truncated_at_horizon)
    assert ended["capture"] > 0 and ended["timeout"] + ended["capture"] + ended["intrusion"] >= 64


def test_bad_inputs_are_python_errors():
    env = mrs.VecEnv(SCENARIO4, num_envs=4)
    with pytest.raises(ValueError, match=r"shape \[4, 6, 2\]|\[4, 6, 2\]"):
        env.step(np.zeros((4, 5, 2)))
    bad = np.zeros((4, 6, 2), dtype=np.float32)
    bad[2, 3, 1] = np.inf
    with pytest.raises(ValueError, match=r"actions\[2, 3, 1\] is inf"):
        env.step(bad)
    with pytest.raises(ValueError, match="num_envs"):
        mrs.VecEnv(SCENARIO4, num_envs=0)
    with pytest.raises(mrs.ScenarioError, match="65536"):
        mrs.VecEnv(SCENARIO4, num_envs=70_000)
    with pytest.raises(IndexError):
        env.render(4)
    with pytest.raises(BufferError, match="f32"):
        env.scripted_actions(np.zeros((4, 6, 2), dtype=np.float64))
    with pytest.raises(ValueError, match="shape"):
        env.scripted_actions(np.zeros((4, 6, 3), dtype=np.float32))


def eval_counts(path, rounds, envs, seed):
    """`mrs eval`'s loop for scripted predators and opponents: env b plays its own share of the rounds."""
    env = mrs.VecEnv(path, num_envs=envs, seed=seed)
    quota = [rounds // envs + (b < rounds % envs) for b in range(envs)]
    played = [0] * envs
    outcomes = collections.Counter()
    while any(p < q for p, q in zip(played, quota)):
        s = env.step(env.scripted_actions())
        for b in np.flatnonzero(s.terminated | s.truncated):
            if played[b] < quota[b]:
                played[b] += 1
                outcomes[env.outcomes[s.outcome[b]] if s.outcome[b] >= 0 else "timeout"] += 1
    return dict(outcomes)


@pytest.mark.parametrize("name", ["scenario1.ron", "scenario3.ron", "scenario4.ron", "iras.ron"])
def test_scripted_outcomes_match_mrs_eval(mrs_bin, name):
    path = SCENARIO4.parent / name
    rounds, envs, seed = 48, 8, 5
    out = subprocess.run(
        [mrs_bin, "eval", "-", "--scenario", str(path), "--predators", "scripted", "--opponents", "scripted"]
        + ["--rounds", str(rounds), "--num-envs", str(envs), "--seed", str(seed), "--format", "json"],
        check=True,
        capture_output=True,
        text=True,
    )
    rust = json.loads(out.stdout)
    assert sum(rust["outcomes"].values()) == rounds
    assert eval_counts(path, rounds, envs, seed) == rust["outcomes"]


def test_render_is_the_state_after_the_move():
    env = mrs.VecEnv(SCENARIO4, num_envs=3, seed=4)
    env.step(env.scripted_actions())
    rgb = env.render(2)
    svg = env.render(2, mode="svg")
    assert rgb.shape[2] == 3 and rgb.dtype == np.uint8
    assert svg.startswith("<svg") and "scenario4" in svg
    assert env.render(1, mode="svg") != svg, "each environment is drawn from its own state"
    with pytest.raises(ValueError, match="mode"):
        env.render(0, mode="png")
