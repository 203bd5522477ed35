//! Opponent sampling from past policies (fictitious self-play): snapshots of the trained actors taken
//! during a run, and per environment and pooled team which snapshot, if any, plays its open episode.
//!
//! Co-training two learning teams against each other's latest policy chases a moving target: each
//! side learns to beat the other's current behaviour and forgets how to beat its earlier ones, so the
//! outcome of a short run cycles with the seed (docs/LEARNING.md, session 11). With `pool_teams`, a
//! share of each pooled team's episodes (`pool_share`) is played by one of its own past actors, drawn
//! uniformly from the last `pool_size` snapshots (one every `pool_every` env steps), so the teams that
//! learn against it see the whole recent history of its strategies (Heinrich & Silver 2016, fictitious
//! self-play; Bansal et al. 2018, opponent sampling). The pooled team's own critic and actor still
//! learn from those transitions (off-policy, as every DDPG transition is). A team is pooled only while
//! some trained agent outside it learns against it: a best response trained against frozen predators
//! does not play its own past selves.
//!
//! `pool_scripted` hands a share of a pooled team's episodes to the scenario's scripted policy instead:
//! the scripted prey and jammer attack head on, which a co-trained prey facing a line it cannot break
//! stops doing, so predators trained against it alone forget to defend (docs/LEARNING.md, row 20e).
//!
//! The same snapshots let a run end on the policy that holds up best against the other side's history
//! rather than on whichever point of the cycle its budget stops at ([`OpponentPool::select`],
//! `select_teams`): every candidate of a team (each snapshot and the latest actors) plays greedy rounds
//! against every candidate of the other teams, and the team keeps the one with the best mean score.

use super::TrainEnv;
use super::learner::Learner;
use super::nets::BatchedMlp;
use super::policy::AgentPolicy;
use crate::env::EnvSpec;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeSet, HashMap};
use tch::{Device, Tensor};

/// How a team's final actors were chosen among its candidates ([`OpponentPool::select`]); a run's
/// `selection.json` holds one per selected team.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Selection {
    pub team: String,
    /// The run's env steps when the choice was made (the end of its budget).
    pub env_steps: u64,
    /// Greedy rounds played by each pair of candidates (the same environments' seeds for every pair);
    /// other teams' actors that several candidates share are played once (`same_as`, `rounds_against`).
    pub rounds_per_pair: u64,
    /// Candidates, oldest first: `snapshot J` (the J-th snapshot of the run, taken at the first step at
    /// or after env step J × `pool_every`), then `latest` (the actors as the budget ended).
    pub candidates: Vec<String>,
    /// `scores[c][o]`: the team's win rate (wins per round; a draw is nobody's win, as in evaluation)
    /// with its candidate `c` against the other teams' candidate `o` (the same list); the same for every
    /// `o` that shares its other teams' actors (`same_as`).
    pub scores: Vec<Vec<f64>>,
    /// Per candidate `o`, the first candidate whose other teams' actors are the very same networks (`o`
    /// itself when no earlier one is): snapshots taken while those teams held their weights (a
    /// `finish_teams` stretch). Replaying identical networks from the same seeds would repeat identical
    /// rounds, so each set of identical opponents is played once. Empty in a `selection.json` written
    /// before it was recorded.
    #[serde(default)]
    pub same_as: Vec<usize>,
    /// Per candidate `o`, the rounds played against its other teams' actors: `rounds_per_pair`, or with
    /// `select_pool_rounds` that many times the candidates that share them (one match of their pooled
    /// rounds: a sharper score for what the replays would have cost).
    #[serde(default)]
    pub rounds_against: Vec<u64>,
    /// Per candidate, its win rate against the scripted policy of the other pooled teams that
    /// `pool_scripted` hands episodes to (every other team not so played acting through its latest
    /// actors), over `rounds_per_pair` rounds; empty when no other team's episodes go to the scripted
    /// policy (or in a `selection.json` written before it was recorded).
    #[serde(default)]
    pub scripted: Vec<f64>,
    /// The share of the other teams' training episodes the scripted policy plays (`pool_scripted`), the
    /// weight of `scripted` in `mean`; 0 when `scripted` is empty.
    #[serde(default)]
    pub scripted_share: f64,
    /// Per candidate, its win rate over `rounds_per_pair` rounds against the other pooled teams'
    /// scripted policy with the prey holding back until a step drawn per round (`select_hold`); empty
    /// when `select_hold` is 0 (or in a `selection.json` written before it was recorded).
    #[serde(default)]
    pub held: Vec<f64>,
    /// The weight of `held` in `mean` (`select_hold`); 0 when `held` is empty.
    #[serde(default)]
    pub held_share: f64,
    /// Per candidate, its expected win rate over the other side's training mixture: `scripted` weighted
    /// by `scripted_share`, and the mean over every opponent candidate (`scores[c]`) by the rest; with
    /// `select_hold`, that figure weighted by `1 − held_share` and `held` by `held_share`.
    pub mean: Vec<f64>,
    /// The candidate kept: the best mean win rate, the newest on a tie.
    pub chosen: usize,
}

/// Per candidate of [`OpponentPool::select`] (`nets`: its actors, one network set per candidate), the
/// first candidate whose actors of the teams other than `team` (agents acting through an actor,
/// `per_agent`) are the same networks, weight for weight: its own index when no earlier one is.
fn same_opponents(
    nets: &[&BatchedMlp],
    learner: &Learner,
    per_agent: &[AgentPolicy],
    teams: &[String],
    team: &str,
) -> Vec<usize> {
    let groups: BTreeSet<i64> = (0..per_agent.len())
        .filter(|&i| teams[i] != team && matches!(per_agent[i], AgentPolicy::Actor { .. }))
        .map(|i| learner.group_of[i] as i64)
        .collect();
    let groups: Vec<i64> = groups.into_iter().collect();
    let index = Tensor::from_slice(&groups).to(learner.actor.flat.device());
    let keys: Vec<Tensor> = nets.iter().map(|net| net.flat.index_select(0, &index)).collect();
    let mut same_as: Vec<usize> = Vec::with_capacity(nets.len());
    for k in 0..nets.len() {
        let first = (0..k).find(|&j| same_as[j] == j && keys[j].equal(&keys[k]));
        same_as.push(first.unwrap_or(k));
    }
    same_as
}

/// The snapshots of one run and which of them plays each environment's pooled teams.
pub struct OpponentPool {
    /// Per pooled team, the agents whose actions a snapshot replaces (trained actors of that team).
    agents: Vec<Vec<usize>>,
    /// Snapshots of every actor network, oldest first once the ring is full (see `taken`).
    snapshots: Vec<BatchedMlp>,
    /// Snapshots taken so far (the ring slot of the next one is `taken % pool_size`).
    taken: u64,
    /// The env step at which the next snapshot is taken.
    next: u64,
    /// `[B][T]`: the snapshot playing team `t` in environment `b`'s open episode, [`CURRENT`] for the
    /// current actors, [`SCRIPTED`] for the scenario's scripted policy, `SCRIPTED − w` for the scripted
    /// policy with the prey holding back until step `w` (`pool_scripted_hold`, [`held_until`]).
    playing: Vec<i64>,
    every: u64,
    size: usize,
    /// Per pooled team, the share of its episodes a snapshot plays (`pool_share`, `pool_share_teams`).
    share: Vec<f64>,
    /// Per pooled team, the share of its episodes the scripted policy plays (`pool_scripted`).
    scripted: Vec<f64>,
    /// Share of the scripted policy's episodes in which the prey holds back (`pool_scripted_hold`).
    hold: f64,
    /// The episodes' horizon: a held-back prey waits until a step drawn from `1..=horizon`.
    horizon: u32,
}

/// `playing`: the team's current actors play the episode.
const CURRENT: i64 = -1;
/// `playing`: the scenario's scripted policy plays the team's episode (`pool_scripted`); below it, the
/// scripted policy with the prey holding back ([`held_until`]).
const SCRIPTED: i64 = -2;

/// The step until which the prey of a `playing` entry's scripted policy holds back: `w` for
/// `SCRIPTED − w`, 0 for [`SCRIPTED`] itself and for the entries that are not the scripted policy.
fn held_until(playing: i64) -> u32 {
    if playing < SCRIPTED { (SCRIPTED - playing) as u32 } else { 0 }
}

impl OpponentPool {
    /// The pool of a run, `None` when `pool_teams` is empty or no pooled team has a trained agent that
    /// another team's trained agents learn against. Unknown team names are user errors.
    pub fn new(
        cfg: &super::Config,
        spec: &EnvSpec,
        actors: &[AgentPolicy],
        nb: usize,
    ) -> anyhow::Result<Option<OpponentPool>> {
        let teams = spec.teams();
        super::trainer::known_teams("pool_teams", &cfg.pool_teams, &teams)?;
        super::trainer::known_teams("pool_scripted_teams", &cfg.pool_scripted_teams, &teams)?;
        super::trainer::known_teams("pool_share_teams", &cfg.pool_share_teams, &teams)?;
        let mut agents = Vec::new();
        let mut scripted = Vec::new();
        let mut share = Vec::new();
        for team in &cfg.pool_teams {
            let own: Vec<usize> =
                (0..actors.len()).filter(|&i| &teams[i] == team && actors[i].trained()).collect();
            let learners_against = (0..actors.len()).any(|i| &teams[i] != team && actors[i].trained());
            if !own.is_empty() && learners_against {
                agents.push(own);
                let listed = cfg.pool_scripted_teams.is_empty() || cfg.pool_scripted_teams.contains(team);
                scripted.push(if listed { cfg.pool_scripted } else { 0.0 });
                let listed = cfg.pool_share_teams.is_empty() || cfg.pool_share_teams.contains(team);
                share.push(if listed { cfg.pool_share } else { 0.0 });
            }
        }
        if agents.is_empty() {
            return Ok(None);
        }
        let playing = vec![-1; nb * agents.len()];
        Ok(Some(OpponentPool {
            agents,
            snapshots: Vec::new(),
            taken: 0,
            next: 0,
            playing,
            every: cfg.pool_every.max(1),
            size: cfg.pool_size.max(1),
            share,
            scripted,
            hold: cfg.pool_scripted_hold,
            horizon: spec.horizon.max(1),
        }))
    }

    /// Pooled teams.
    fn teams(&self) -> usize {
        self.agents.len()
    }

    /// Takes a snapshot of `learner`'s actors when `env_steps` has reached the next one's step (the first
    /// at step 0, before any update: the weights the run starts from, e.g. a curriculum's previous stage).
    pub fn maybe_snapshot(&mut self, learner: &Learner, env_steps: u64) {
        if env_steps < self.next {
            return;
        }
        let snap = learner.actor.detached_copy();
        let slot = (self.taken % self.size as u64) as usize;
        if slot < self.snapshots.len() {
            self.snapshots[slot] = snap;
        } else {
            self.snapshots.push(snap);
        }
        self.taken += 1;
        self.next = (env_steps / self.every + 1) * self.every;
    }

    /// Draws, for a newly started episode in environment `b`, who plays each pooled team: with
    /// probability `pool_scripted` (for the teams it names) the scripted policy, else with probability
    /// `pool_share` a snapshot drawn uniformly, else the current actors. An episode whose snapshot's ring
    /// slot is overwritten before it ends goes on with the newer snapshot in that slot. With both shares
    /// 0 nothing is drawn (the trainer's random stream is untouched), so a run that only keeps snapshots
    /// for `select_teams` trains exactly as one without a pool.
    pub fn draw(&mut self, b: usize, rng: &mut ChaCha8Rng) {
        let t = self.teams();
        for k in 0..t {
            let scripted = self.scripted[k] > 0.0 && rng.random::<f64>() < self.scripted[k];
            let pooled = !scripted
                && self.share[k] > 0.0
                && !self.snapshots.is_empty()
                && rng.random::<f64>() < self.share[k];
            let held = scripted && self.hold > 0.0 && rng.random::<f64>() < self.hold;
            self.playing[b * t + k] = if held {
                SCRIPTED - i64::from(rng.random_range(1..=self.horizon))
            } else if scripted {
                SCRIPTED
            } else if pooled {
                rng.random_range(0..self.snapshots.len()) as i64
            } else {
                CURRENT
            };
        }
    }

    /// Per environment, the step until which the prey of its scripted episode holds back (0: it does
    /// not), the `hold` of [`super::TrainEnv::scripted_actions_holding`].
    pub fn hold_steps(&self) -> Vec<u32> {
        self.playing
            .chunks(self.teams())
            .map(|row| row.iter().map(|&p| held_until(p)).max().unwrap_or(0))
            .collect()
    }

    /// The agents whose episode in environment `b` the scripted policy plays with the prey holding back
    /// (every agent of the pooled teams so played).
    pub fn held_agents(&self, b: usize) -> impl Iterator<Item = usize> + '_ {
        let t = self.teams();
        (0..t)
            .filter(move |&k| held_until(self.playing[b * t + k]) > 0)
            .flat_map(move |k| self.agents[k].iter().copied())
    }

    /// Whether a scripted prey may hold back (`pool_scripted_hold` > 0 with `pool_scripted` > 0).
    pub fn holds(&self) -> bool {
        self.hold > 0.0 && self.plays_scripted()
    }

    /// Whether the scripted policy may play a pooled team's episode (`pool_scripted` > 0): the trainer
    /// then computes scripted actions every step.
    pub fn plays_scripted(&self) -> bool {
        self.scripted.iter().any(|&s| s > 0.0)
    }

    /// Replaces, in `net_out` (`[B][N][A]`, the current actors' outputs for `obs` `[B, N, O]`), the rows
    /// of every pooled team's agents by the outputs of the snapshot playing it in that environment, or by
    /// `scripted` (`[B][N][A]`, the scripted actions of the step) where the scripted policy plays it.
    pub fn overwrite(
        &self,
        learner: &Learner,
        obs: &Tensor,
        scripted: &[f32],
        net_out: &mut [f32],
        n: usize,
        a: usize,
    ) -> anyhow::Result<()> {
        self.copy_rows(SCRIPTED, scripted, net_out, n, a);
        let used: BTreeSet<i64> = self.playing.iter().copied().filter(|&s| s >= 0).collect();
        for s in used {
            let out =
                learner.act_with(&self.snapshots[s as usize], obs).contiguous().view(-1).to(Device::Cpu);
            self.copy_rows(s, &Vec::<f32>::try_from(&out)?, net_out, n, a);
        }
        Ok(())
    }

    /// Copies, from `src` into `net_out` (both `[B][N][A]`), the rows of every pooled team's agents in
    /// the environments where `who` (a snapshot, or [`SCRIPTED`]) plays that team.
    fn copy_rows(&self, who: i64, src: &[f32], net_out: &mut [f32], n: usize, a: usize) {
        for (b, row) in self.playing.chunks(self.teams()).enumerate() {
            // Every scripted entry (held back or not) plays the scripted rows.
            let plays = |p: i64| p == who || (who == SCRIPTED && p < SCRIPTED);
            for (k, _) in row.iter().enumerate().filter(|&(_, &p)| plays(p)) {
                for &i in &self.agents[k] {
                    let j = (b * n + i) * a;
                    net_out[j..j + a].copy_from_slice(&src[j..j + a]);
                }
            }
        }
    }

    /// The snapshots in the order they were taken, oldest first, each with its number (0 for the first).
    fn in_order(&self) -> Vec<(u64, &BatchedMlp)> {
        let first = self.taken - self.snapshots.len() as u64;
        (first..self.taken).map(|j| (j, &self.snapshots[(j % self.size as u64) as usize])).collect()
    }

    /// Candidate `k` of a [`Selection`]: snapshot `k` in taken order, `None` for the latest actors.
    pub fn candidate(&self, k: usize) -> Option<&BatchedMlp> {
        self.in_order().get(k).map(|&(_, s)| s)
    }

    /// Chooses `team`'s final actors: each candidate (every snapshot, oldest first, then the latest
    /// actors of `learner`) plays `rounds` greedy rounds against each candidate of every other team on
    /// `env` (agents that do not act through an actor act as `actors` says), from the same `seed` for
    /// every pair, and counts `team`'s wins (draws count for nobody: a team that only holds the other
    /// side off is not chosen over one that wins). Opponent candidates whose actors are the same
    /// networks are played once ([`Selection::same_as`]), for `rounds` or, with `pool_rounds`, `rounds`
    /// times their count. Where `pool_scripted` hands a share of another pooled team's episodes to its
    /// scripted policy, each candidate also plays `rounds` rounds against that policy, which counts in the
    /// mean with that share ([`Selection::mean`]): the choice is scored against the mixture the other
    /// side trained with, so predators that beat the co-trained prey but let the scripted attack through
    /// are not kept over ones that stop both. With `hold` > 0 (`select_hold`) each candidate also plays
    /// `rounds` rounds against every other pooled team's scripted policy with the prey holding back until
    /// a step drawn per round, which count in the mean with weight `hold`: predators that only wait at
    /// their line are not kept over ones that find a prey that waits too. The best mean is kept; the
    /// newest on a tie, so the latest actors stay unless another does better.
    #[allow(clippy::too_many_arguments)]
    pub fn select(
        &self,
        team: &str,
        learner: &Learner,
        actors: &[AgentPolicy],
        teams: &[String],
        env: &mut dyn TrainEnv,
        rounds: u64,
        pool_rounds: bool,
        hold: f64,
        seed: u64,
        device: Device,
    ) -> anyhow::Result<Selection> {
        let snaps = self.in_order();
        let mut nets: Vec<&BatchedMlp> = snaps.iter().map(|&(_, s)| s).collect();
        nets.push(&learner.actor);
        let mut candidates: Vec<String> = snaps.iter().map(|(j, _)| format!("snapshot {j}")).collect();
        candidates.push("latest".into());
        let per_agent: Vec<AgentPolicy> = actors
            .iter()
            .zip(teams)
            .map(|(&p, t)| match p {
                AgentPolicy::Actor { .. } => {
                    AgentPolicy::Actor { net: usize::from(t != team), trained: false }
                }
                other => other,
            })
            .collect();
        let (n, o) = (learner.n as i64, learner.obs_dim as i64);
        let out = |net: &BatchedMlp, x: &Tensor| -> anyhow::Result<Vec<f32>> {
            Ok(Vec::<f32>::try_from(&learner.act_with(net, x).contiguous().view(-1).to(Device::Cpu))?)
        };
        let same_as = same_opponents(&nets, learner, &per_agent, teams, team);
        let shared = |k: usize| same_as.iter().filter(|&&j| j == k).count() as u64;
        let rounds_against: Vec<u64> =
            same_as.iter().map(|&j| if pool_rounds { rounds * shared(j) } else { rounds }).collect();
        // `team`'s win rate over `r` greedy rounds, its agents acting through `own`, the other teams'
        // actor-driven agents through `other` (the rest as `policies` says).
        // (`held`: the scripted prey holds back.)
        let mut win_rate = |own: &BatchedMlp,
                            other: &BatchedMlp,
                            policies: &[AgentPolicy],
                            r: u64,
                            held: bool|
         -> anyhow::Result<f64> {
            let act = |obs: &[f32]| -> anyhow::Result<Vec<Vec<f32>>> {
                let x = Tensor::from_slice(obs).reshape([-1, n, o]).to(device);
                Ok(vec![out(own, &x)?, out(other, &x)?])
            };
            let played = super::eval::play_rounds(env, team, policies, act, r, seed, held, None)?;
            Ok(played.wins as f64 / r as f64)
        };
        let mut scores = vec![vec![0.0; nets.len()]; nets.len()];
        for (c, own) in nets.iter().enumerate() {
            for (k, other) in nets.iter().enumerate().filter(|&(k, _)| same_as[k] == k) {
                scores[c][k] = win_rate(own, other, &per_agent, rounds_against[k], false)?;
            }
            for k in 0..nets.len() {
                scores[c][k] = scores[c][same_as[k]];
            }
        }
        // The other pooled teams, and the policies with their agents played by the scripted policy.
        let others: Vec<usize> = (0..self.teams())
            .filter(|&k| self.agents[k].first().is_some_and(|&i| teams[i] != team))
            .collect();
        let scripted_as = |ks: &[usize]| {
            let mut against = per_agent.clone();
            for &i in ks.iter().flat_map(|&k| &self.agents[k]) {
                against[i] = AgentPolicy::Scripted;
            }
            against
        };
        // Those whose episodes the scripted policy may play, and the share it plays.
        let by_script: Vec<usize> = others.iter().copied().filter(|&k| self.scripted[k] > 0.0).collect();
        let scripted_share = by_script.iter().map(|&k| self.scripted[k]).fold(0.0, f64::max);
        let mut scripted = Vec::new();
        if !by_script.is_empty() {
            let against_script = scripted_as(&by_script);
            for own in &nets {
                scripted.push(win_rate(own, &learner.actor, &against_script, rounds, false)?);
            }
        }
        // Every other pooled team played by its scripted policy, the prey holding back (`select_hold`).
        let mut held = Vec::new();
        if hold > 0.0 {
            let against_held = scripted_as(&others);
            for own in &nets {
                held.push(win_rate(own, &learner.actor, &against_held, rounds, true)?);
            }
        }
        let mean: Vec<f64> = scores
            .iter()
            .enumerate()
            .map(|(c, r)| {
                let history = r.iter().sum::<f64>() / r.len() as f64;
                let mixture = scripted
                    .get(c)
                    .map_or(history, |&w| scripted_share * w + (1.0 - scripted_share) * history);
                held.get(c).map_or(mixture, |&w| hold * w + (1.0 - hold) * mixture)
            })
            .collect();
        let chosen =
            (0..mean.len()).rev().fold(mean.len() - 1, |best, c| if mean[c] > mean[best] { c } else { best });
        Ok(Selection {
            team: team.to_string(),
            env_steps: 0,
            rounds_per_pair: rounds,
            candidates,
            scores,
            same_as,
            rounds_against,
            scripted_share: if scripted.is_empty() { 0.0 } else { scripted_share },
            scripted,
            held_share: if held.is_empty() { 0.0 } else { hold },
            held,
            mean,
            chosen,
        })
    }

    /// The pool as checkpoint tensors: `pool.meta` (`taken`, `next`), `pool.playing` and one `pool.K`
    /// per snapshot.
    pub fn to_tensors(&self) -> Vec<(String, Tensor)> {
        let mut out = vec![
            ("pool.meta".to_string(), Tensor::from_slice(&[self.taken as i64, self.next as i64])),
            ("pool.playing".to_string(), Tensor::from_slice(&self.playing)),
        ];
        for (k, s) in self.snapshots.iter().enumerate() {
            out.push((format!("pool.{k}"), s.flat.to(Device::Cpu)));
        }
        out
    }

    /// Restores the pool from a checkpoint that [`OpponentPool::to_tensors`] wrote (an older checkpoint
    /// without it leaves the pool empty, its first snapshot taken at the next step).
    pub fn restore(
        &mut self,
        state: &HashMap<String, Tensor>,
        learner: &Learner,
        nb: usize,
    ) -> anyhow::Result<()> {
        let Some(meta) = state.get("pool.meta") else { return Ok(()) };
        let meta: Vec<i64> = Vec::try_from(meta)?;
        anyhow::ensure!(meta.len() == 2, "checkpoint `pool.meta` holds {} values, expected 2", meta.len());
        self.taken = meta[0] as u64;
        self.next = meta[1] as u64;
        let held = (self.taken as usize).min(self.size);
        self.snapshots.clear();
        for k in 0..held {
            let flat = state.get(&format!("pool.{k}")).ok_or_else(|| {
                anyhow::anyhow!("checkpoint lacks tensor `pool.{k}` (pool_size must not change on resume)")
            })?;
            let mut snap = learner.actor.detached_copy();
            anyhow::ensure!(flat.size() == snap.flat.size(), "checkpoint `pool.{k}` has another shape");
            tch::no_grad(|| snap.flat.copy_(flat));
            self.snapshots.push(snap);
        }
        let playing: Vec<i64> = match state.get("pool.playing") {
            Some(p) => Vec::try_from(p)?,
            None => vec![-1; nb * self.teams()],
        };
        anyhow::ensure!(
            playing.len() == nb * self.teams()
                && playing.iter().all(|&p| p >= SCRIPTED - i64::from(self.horizon) && p < held as i64),
            "checkpoint `pool.playing` does not fit this run's environments and pool"
        );
        self.playing = playing;
        Ok(())
    }
}
