"""The PettingZoo ParallelEnv: PettingZoo's own API and seed tests on every scenario, spaces, agents
leaving when done, infos, rendering, and one scripted episode against `mrs render --episode`."""

import re
import subprocess
import warnings

import numpy as np
import pytest
from conftest import SCENARIOS
from pettingzoo.test import parallel_api_test, parallel_seed_test

import mrs


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_pettingzoo_parallel_api(path):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # PettingZoo reports API problems as warnings
        parallel_api_test(mrs.parallel_env(path, seed=3), num_cycles=1000)


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_pettingzoo_parallel_seed(path):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        parallel_seed_test(lambda: mrs.parallel_env(path))


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_agents_spaces_and_episode_end(path):
    env = mrs.parallel_env(path, seed=11)
    vec = mrs.VecEnv(path, num_envs=1)
    assert env.possible_agents == list(vec.agents)
    assert all(re.fullmatch(r"[a-z_]+#\d+", a) for a in env.possible_agents)
    obs, infos = env.reset(seed=11)
    assert env.agents == env.possible_agents and set(obs) == set(infos) == set(env.agents)
    for a in env.agents:
        assert env.observation_space(a).shape == (vec.obs_dim,)
        assert env.action_space(a).shape == (vec.act_dim,)
        assert env.observation_space(a).contains(obs[a])
    rng = np.random.default_rng(0)
    steps, left = 0, {}
    while env.agents:
        acting = list(env.agents)
        actions = {a: rng.uniform(-1, 1, vec.act_dim).astype(np.float32) for a in acting}
        obs, rewards, term, trunc, infos = env.step(actions)
        steps += 1
        assert set(obs) == set(rewards) == set(term) == set(trunc) == set(infos) == set(acting)
        for a in acting:
            assert env.observation_space(a).contains(obs[a])
            assert np.isfinite(rewards[a])
            terms = infos[a]["reward_terms"]
            assert list(terms) == list(env.reward_terms[a])
            assert not (term[a] and trunc[a])
            if term[a] or trunc[a]:
                left[a] = steps
        assert env.agents == [a for a in acting if not (term[a] or trunc[a])]
    # The episode ended: by a terminal outcome (every agent terminated) or the horizon (truncated).
    outcome = infos[acting[0]]["outcome"]
    assert outcome in vec.outcomes
    if any(trunc.values()):
        assert outcome == "timeout" and steps == vec.horizon
    else:
        assert all(term.values()) and infos[acting[0]]["winner"] is not None
    assert set(left) == set(env.possible_agents)
    with pytest.raises(RuntimeError, match="reset"):
        env.step({})


def test_a_captured_prey_terminates_and_leaves(tmp_path):
    """Two prey: a captured prey leaves `agents` (terminated, its robot destroyed) while the other plays
    on; the episode's outcome comes later."""
    base = SCENARIOS[0].parent / "scenario1.ron"
    path = tmp_path / "two_prey.ron"
    path.write_text(f'Scenario(extends: "{base}", roles: [(name: "prey", count: 2)])')
    seen = 0
    for seed in range(20):
        env = mrs.parallel_env(path)
        env.reset(seed=seed)
        assert env.agents[-2:] == ["prey#0", "prey#1"]
        while env.agents:
            acting = list(env.agents)
            _, _, term, trunc, infos = env.step(env.scripted_actions())
            done = [a for a in acting if term[a] or trunc[a]]
            if done and len(done) < len(acting):
                assert len(done) == 1 and done[0].startswith("prey#") and term[done[0]]
                assert infos[done[0]]["outcome"] is None and env.agents == [a for a in acting if a != done[0]]
                seen += 1
    assert seen >= 5, f"a prey was captured before the episode's end in only {seen} of 20 episodes"


def test_bad_actions_are_errors():
    env = mrs.parallel_env(SCENARIOS[0], seed=0)
    env.reset()
    with pytest.raises(ValueError, match="no action for"):
        env.step({})
    with pytest.raises(ValueError, match="not acting"):
        env.step({**env.scripted_actions(), "nobody#0": np.zeros(2)})
    actions = env.scripted_actions()
    actions[env.agents[0]] = np.array([np.nan, 0.0])
    with pytest.raises(ValueError, match="finite"):
        env.step(actions)


def test_render_rgb_and_svg():
    path = SCENARIOS[-1]
    rgb_env = mrs.parallel_env(path, seed=2, render_mode="rgb_array")
    svg_env = mrs.parallel_env(path, seed=2, render_mode="svg")
    for env in (rgb_env, svg_env):
        env.reset(seed=2)
        env.step(env.scripted_actions())
    rgb, svg = rgb_env.render(), svg_env.render()
    assert rgb.dtype == np.uint8 and rgb.ndim == 3 and rgb.shape[2] == 3
    m = re.search(r'<svg[^>]*width="(\d+)"[^>]*height="(\d+)"', svg)
    assert m and (int(m.group(2)), int(m.group(1))) == rgb.shape[:2], "the bitmap has the SVG's size"
    assert "predator#0" in svg and "running" in svg
    assert len(np.unique(rgb.reshape(-1, 3), axis=0)) > 20, "a picture, not a blank"
    with pytest.warns(UserWarning, match="render_mode"):
        assert mrs.parallel_env(path).render() is None  # no render_mode: a warning, nothing drawn
    with pytest.raises(ValueError, match="render_mode"):
        mrs.parallel_env(path, render_mode="human")


@pytest.mark.parametrize("name,seed", [("scenario3.ron", 4), ("scenario4.ron", 7), ("iras.ron", 1)])
def test_scripted_episode_matches_mrs_render(mrs_bin, tmp_path, name, seed):
    """The same scripted episode through the Python API and through `mrs render --episode`: every
    frame's outcome and the returns per role it prints (2 decimals) agree."""
    path = SCENARIOS[0].parent / name
    out = tmp_path / "episode.html"
    subprocess.run(
        [mrs_bin, "render", str(path), "--episode", "--policy", "scripted", "--seed", str(seed), "-o", str(out)],
        check=True,
        capture_output=True,
    )
    html = out.read_text()
    rust_outcomes = re.findall(r'class="frame" data-step="\d+" data-outcome="([^"]*)"', html)
    rust_returns = [r.strip() for r in re.findall(r"returns: ([^<]*)</text>", html)]
    assert len(rust_outcomes) == len(rust_returns) > 1

    env = mrs.parallel_env(path)
    env.reset(seed=seed)
    roles = list(dict.fromkeys(a.split("#")[0] for a in env.possible_agents))
    totals = {a: 0.0 for a in env.possible_agents}

    def line():
        means = []
        for role in roles:
            members = [totals[a] for a in env.possible_agents if a.startswith(role + "#")]
            means.append(f"{role} {sum(members) / len(members):+.2f}")
        return " · ".join(means)

    outcomes, returns = ["running"], [line()]
    while env.agents:
        _, rewards, _, _, infos = env.step(env.scripted_actions())
        for a, r in rewards.items():
            totals[a] += r
        outcomes.append(next(iter(infos.values()))["outcome"] or "running")
        returns.append(line())
    assert outcomes == rust_outcomes
    assert returns == rust_returns
