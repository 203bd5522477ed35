//! Evaluation rounds of a stage's final policy (no exploration), recorded as [`EpisodeRecord`]s in
//! the stage's `eval.jsonl`, so the report computes win rates from records alone.
//!
//! Every agent acts through the checkpoint's actors, deterministically; masked slots' actions are
//! ignored by the environment. Rounds are the first `rounds` episodes to finish over `num_envs`
//! environments (ties in env order), so the result depends on the seed only.

use crate::compile::SlotLayout;
use crate::env::VecEnv;
use crate::rl::Policy;
use crate::run::EpisodeRecord;
use crate::scenario::ir::Scenario;
use anyhow::{Context, Result};
use std::collections::BTreeMap;
use std::path::Path;

/// Plays `rounds` evaluation episodes of the policy in `run_dir` on `scenario` laid out by `slots`.
pub fn evaluate(
    scenario: &Scenario,
    slots: &SlotLayout,
    run_dir: &Path,
    rounds: u64,
    seed: u64,
    num_envs: usize,
    device: tch::Device,
) -> Result<Vec<EpisodeRecord>> {
    let policy = Policy::load(run_dir, device)?;
    let mut env = crate::sim::SimEnv::new(scenario, Some(slots), num_envs.max(1))?;
    let spec = env.spec().clone();
    anyhow::ensure!(
        policy.meta.agents == spec.agents.iter().map(|a| a.id.clone()).collect::<Vec<_>>(),
        "{}: the checkpoint's agents do not match the evaluation layout",
        run_dir.display()
    );
    let (nb, n) = (spec.num_envs, spec.agents.len());
    let mut obs = env.reset(seed ^ 0x5eed_e7a1).to_vec();
    let mut returns = vec![0.0f64; nb * n];
    let mut ever_live = vec![false; nb * n];
    for (l, m) in ever_live.iter_mut().zip(env.mask()) {
        *l = *m > 0.0;
    }
    let mut out = Vec::new();
    let mut steps = 0u64;
    let max_steps = (rounds + nb as u64) * (spec.horizon as u64 + 1);
    while (out.len() as u64) < rounds {
        anyhow::ensure!(steps < max_steps, "evaluation did not finish {rounds} rounds in {max_steps} steps");
        let actions = policy.act(&obs).context("evaluation actions")?;
        let step = env.step(&actions);
        steps += 1;
        for b in 0..nb {
            for i in 0..n {
                if step.mask[b * n + i] > 0.0 {
                    returns[b * n + i] += step.rewards[b * n + i] as f64;
                }
            }
            if step.terminated[b] || step.truncated[b] {
                let mut per_role: BTreeMap<String, (f64, usize)> = BTreeMap::new();
                for (i, agent) in spec.agents.iter().enumerate() {
                    if ever_live[b * n + i] {
                        let e = per_role.entry(agent.role.clone()).or_default();
                        e.0 += returns[b * n + i];
                        e.1 += 1;
                    }
                }
                let k = usize::try_from(step.outcome[b]).ok();
                out.push(EpisodeRecord {
                    episode: out.len() as u64 + 1,
                    env_steps: steps * nb as u64,
                    wall_s: 0.0,
                    returns: per_role.into_iter().map(|(r, (s, c))| (r, s / c as f64)).collect(),
                    term_returns: BTreeMap::new(),
                    outcome: k
                        .and_then(|k| spec.outcomes.get(k).cloned())
                        .unwrap_or_else(|| "timeout".into()),
                    winner: k.and_then(|k| spec.outcome_winners.get(k).cloned().flatten()),
                });
                returns[b * n..(b + 1) * n].fill(0.0);
                ever_live[b * n..(b + 1) * n].fill(false);
            }
        }
        obs.copy_from_slice(step.obs);
        for (l, m) in ever_live.iter_mut().zip(env.mask()) {
            *l |= *m > 0.0;
        }
    }
    out.truncate(rounds as usize);
    Ok(out)
}
