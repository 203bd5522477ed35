"""PPO for the predators of a scenario on `mrs.VecEnv`, against the simulator's scripted (or random) opponents.

A CleanRL-style single file in PyTorch: one actor-critic shared by every predator (independent PPO with
parameter sharing: each predator acts on its own observation row), Gaussian actions clipped to -1..1,
GAE, the clipped surrogate objective. The opponents (prey, jammer) play `VecEnv.scripted_actions()` or
uniform random actions. Episodes the horizon cuts bootstrap from `final_obs`; masked (dead) agents' samples
are dropped. At the end the greedy policy plays evaluation rounds the way `mrs eval` counts them (env b
plays its own share of the rounds), beside random predators on the same rounds.

    source scripts/env.sh && pip install ./python          # once (README, "Python")
    python examples/ppo_predators.py --scenario scenarios/scenario1.ron --total-steps 300000
"""

from __future__ import annotations

import argparse
import collections
import json
import time

import numpy as np
import torch
from torch import nn

import mrs


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default="scenarios/scenario1.ron")
    p.add_argument("--opponents", choices=["scripted", "random"], default="scripted")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--num-envs", type=int, default=64)
    p.add_argument("--num-steps", type=int, default=32, help="rollout length per environment")
    p.add_argument("--total-steps", type=int, default=300_000, help="env steps, summed over environments")
    p.add_argument("--lr", type=float, default=3e-4)
    p.add_argument("--gamma", type=float, default=0.99)
    p.add_argument("--gae-lambda", type=float, default=0.95)
    p.add_argument("--update-epochs", type=int, default=4)
    p.add_argument("--num-minibatches", type=int, default=4)
    p.add_argument("--clip-coef", type=float, default=0.2)
    p.add_argument("--ent-coef", type=float, default=0.0)
    p.add_argument("--vf-coef", type=float, default=0.5)
    p.add_argument("--max-grad-norm", type=float, default=0.5)
    p.add_argument("--hidden", type=int, default=64)
    p.add_argument("--eval-rounds", type=int, default=200)
    p.add_argument("--eval-seed", type=int, default=12_345)
    p.add_argument("--torch-threads", type=int, default=1)
    p.add_argument("--json", action="store_true", help="print the summary as one JSON line")
    return p.parse_args(argv)


def layer(i, o, std=np.sqrt(2)):
    lin = nn.Linear(i, o)
    nn.init.orthogonal_(lin.weight, std)
    nn.init.constant_(lin.bias, 0.0)
    return lin


class Agent(nn.Module):
    """The shared predator actor-critic: tanh MLPs, a state-independent log std."""

    def __init__(self, obs_dim, act_dim, hidden):
        super().__init__()
        self.critic = nn.Sequential(
            layer(obs_dim, hidden), nn.Tanh(), layer(hidden, hidden), nn.Tanh(), layer(hidden, 1, std=1.0)
        )
        self.actor_mean = nn.Sequential(
            layer(obs_dim, hidden), nn.Tanh(), layer(hidden, hidden), nn.Tanh(), layer(hidden, act_dim, std=0.01)
        )
        self.actor_logstd = nn.Parameter(torch.full((act_dim,), -0.5))

    def value(self, x):
        return self.critic(x).squeeze(-1)

    def act(self, x, action=None):
        mean = self.actor_mean(x)
        dist = torch.distributions.Normal(mean, self.actor_logstd.exp().expand_as(mean))
        if action is None:
            action = dist.sample()
        return action, dist.log_prob(action).sum(-1), dist.entropy().sum(-1), self.value(x)


def winner(env, outcome):
    """The team that won an episode ended by outcome index `outcome` (-1: cut by the horizon without a
    declared outcome), None for a draw."""
    return env.outcome_winners[outcome] if outcome >= 0 else None


def opponent_actions(env, rng, kind, out):
    return env.scripted_actions(out) if kind == "scripted" else env.random_actions(rng, out)


def evaluate(scenario, policy, rounds, seed, opponents, num_envs=64):
    """Wins, draws and losses of the predators over `rounds` rounds: env b of `num_envs` plays its own
    share of the rounds (as `mrs eval` counts them); `policy(obs [B, P, D]) -> actions [B, P, A]`."""
    env = mrs.VecEnv(scenario, num_envs=min(num_envs, rounds), seed=seed)
    pred = [i for i, t in enumerate(env.teams) if t == "predators"]
    rng = np.random.default_rng(seed)
    b = env.num_envs
    quota = [rounds // b + (k < rounds % b) for k in range(b)]
    played = [0] * b
    counts = collections.Counter()
    actions = np.zeros((b, env.num_agents, env.act_dim), dtype=np.float32)
    while any(p < q for p, q in zip(played, quota)):
        opponent_actions(env, rng, opponents, actions)
        actions[:, pred] = policy(env.obs[:, pred], rng)
        step = env.step(actions)
        for k in np.flatnonzero(step.terminated | step.truncated):
            if played[k] < quota[k]:
                played[k] += 1
                won = winner(env, step.outcome[k])
                counts["wins" if won == "predators" else "draws" if won is None else "losses"] += 1
    return {k: counts[k] / rounds for k in ("wins", "draws", "losses")}


def train(args):
    torch.manual_seed(args.seed)
    torch.set_num_threads(args.torch_threads)
    rng = np.random.default_rng(args.seed)
    env = mrs.VecEnv(args.scenario, num_envs=args.num_envs, seed=args.seed)
    pred = np.array([i for i, t in enumerate(env.teams) if t == "predators"])
    B, P, T, D, A = env.num_envs, len(pred), args.num_steps, env.obs_dim, env.act_dim
    agent = Agent(D, A, args.hidden)
    optimizer = torch.optim.Adam(agent.parameters(), lr=args.lr, eps=1e-5)

    obs = torch.zeros((T, B, P, D))
    actions = torch.zeros((T, B, P, A))
    logprobs = torch.zeros((T, B, P))
    rewards = torch.zeros((T, B, P))
    values = torch.zeros((T, B, P))
    masks = torch.zeros((T, B, P))
    dones = torch.zeros((T, B))
    env_actions = np.zeros((B, env.num_agents, A), dtype=np.float32)

    next_obs = torch.from_numpy(env.obs[:, pred].copy())
    episode_return = np.zeros(B)
    recent = collections.deque(maxlen=100)  # (predator return, predators won) of the last episodes
    updates = max(1, args.total_steps // (B * T))
    start, stats = time.perf_counter(), {}
    for update in range(updates):
        optimizer.param_groups[0]["lr"] = args.lr * (1.0 - update / updates)
        for t in range(T):
            obs[t] = next_obs
            with torch.no_grad():
                action, logprob, _, value = agent.act(next_obs)
            actions[t], logprobs[t], values[t] = action, logprob, value
            opponent_actions(env, rng, args.opponents, env_actions)
            env_actions[:, pred] = action.clamp(-1.0, 1.0).numpy()
            step = env.step(env_actions)
            r = torch.from_numpy(step.rewards[:, pred].copy())
            if step.truncated.any():  # cut by the horizon, not ended: bootstrap from the last observation
                cut = np.flatnonzero(step.truncated)
                with torch.no_grad():
                    r[cut] += args.gamma * agent.value(torch.from_numpy(step.final_obs[cut][:, pred].copy()))
            rewards[t] = r
            masks[t] = torch.from_numpy(step.step_mask[:, pred].copy())
            done = step.terminated | step.truncated
            dones[t] = torch.from_numpy(done.astype(np.float32))
            episode_return += step.rewards[:, pred].mean(axis=1)
            for k in np.flatnonzero(done):
                recent.append((episode_return[k], winner(env, step.outcome[k]) == "predators"))
                episode_return[k] = 0.0
            next_obs = torch.from_numpy(step.obs[:, pred].copy())

        with torch.no_grad():  # generalised advantage estimation
            next_value = agent.value(next_obs)
            advantages = torch.zeros_like(rewards)
            last = torch.zeros((B, P))
            for t in reversed(range(T)):
                nonterminal = (1.0 - dones[t]).unsqueeze(-1)
                following = next_value if t == T - 1 else values[t + 1]
                delta = rewards[t] + args.gamma * following * nonterminal - values[t]
                last = delta + args.gamma * args.gae_lambda * nonterminal * last
                advantages[t] = last
            returns = advantages + values

        live = masks.reshape(-1) > 0
        b_obs, b_actions = obs.reshape(-1, D)[live], actions.reshape(-1, A)[live]
        b_logprobs, b_adv = logprobs.reshape(-1)[live], advantages.reshape(-1)[live]
        b_returns = returns.reshape(-1)[live]
        n = b_obs.shape[0]
        size = max(1, n // args.num_minibatches)
        for _ in range(args.update_epochs):
            for idx in torch.randperm(n).split(size):
                _, newlogprob, entropy, newvalue = agent.act(b_obs[idx], b_actions[idx])
                ratio = (newlogprob - b_logprobs[idx]).exp()
                adv = b_adv[idx]
                adv = (adv - adv.mean()) / (adv.std() + 1e-8)
                pg_loss = torch.max(-adv * ratio, -adv * ratio.clamp(1 - args.clip_coef, 1 + args.clip_coef)).mean()
                v_loss = 0.5 * ((newvalue - b_returns[idx]) ** 2).mean()
                loss = pg_loss - args.ent_coef * entropy.mean() + args.vf_coef * v_loss
                optimizer.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(agent.parameters(), args.max_grad_norm)
                optimizer.step()
        stats = {"pg_loss": pg_loss.item(), "v_loss": v_loss.item(), "entropy": entropy.mean().item()}

    seconds = time.perf_counter() - start

    def greedy(o, _rng):
        with torch.no_grad():
            return agent.actor_mean(torch.from_numpy(o.copy())).clamp(-1.0, 1.0).numpy()

    def uniform(o, r):
        return r.uniform(-1.0, 1.0, o.shape[:-1] + (A,)).astype(np.float32)

    rounds = args.eval_rounds
    return {
        "scenario": env.scenario,
        "opponents": args.opponents,
        "seed": args.seed,
        "env_steps": updates * B * T,
        "updates": updates,
        "train_seconds": round(seconds, 2),
        "env_steps_per_s": round(updates * B * T / seconds),
        "train_episodes_last": len(recent),
        "train_return_last": float(np.mean([r for r, _ in recent])) if recent else None,
        "train_win_rate_last": float(np.mean([w for _, w in recent])) if recent else None,
        **stats,
        "eval_rounds": rounds,
        "eval": evaluate(args.scenario, greedy, rounds, args.eval_seed, args.opponents),
        "eval_random_predators": evaluate(args.scenario, uniform, rounds, args.eval_seed, args.opponents),
    }


def main(argv=None):
    args = parse_args(argv)
    summary = train(args)
    if args.json:
        print(json.dumps(summary, sort_keys=True))
    else:
        for k, v in summary.items():
            print(f"{k}: {v}")
    return summary


if __name__ == "__main__":
    main()
