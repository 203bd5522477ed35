//! The training loop: collect from all environments with one batched actor forward per step, store,
//! update every `update_every` env steps, record episodes, checkpoint atomically, resume.

use super::learner::{AgentKind, Learner};
use super::policy::{AgentPolicy, Explore, fill_actions, scripted_rows};
use super::pool::OpponentPool;
use super::replay::{Replay, Transition};
use super::stop::{EarlyStop, StopWatch};
use super::{Algo, Budget, RolePolicy, TrainEnv, TrainJob, TrainSummary};
use crate::diagnostic::UserError;
use crate::env::EnvSpec;
use crate::run::log::ScalarLog;
use crate::run::progress::Progress;
use crate::run::record::{CheckpointMeta, JobRecord, load_checkpoint};
use crate::run::{self, EpisodeRecord};
use anyhow::Context;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::Normal;
use std::collections::{BTreeMap, BTreeSet, HashMap, VecDeque};
use std::path::{Path, PathBuf};
use std::time::Instant;
use tch::{Device, Tensor};

/// Trained actors read back from a checkpoint: deterministic actions for evaluation and checks.
#[derive(Debug)]
pub struct Policy {
    pub meta: CheckpointMeta,
    actor: super::nets::BatchedMlp,
    device: Device,
}

impl Policy {
    /// Loads the actors from a run directory or a `.safetensors` checkpoint.
    pub fn load(path: &Path, device: Device) -> anyhow::Result<Policy> {
        let (state, meta) = load_checkpoint(path)?;
        let layers = meta.hidden.len() + 1;
        let get = |name: String| -> anyhow::Result<Tensor> {
            Ok(state.get(&name).with_context(|| format!("checkpoint lacks `{name}`"))?.to(device))
        };
        let mut w = Vec::new();
        let mut b = Vec::new();
        let groups = meta.group_of.iter().max().map_or(0, |&g| g as i64 + 1);
        let mut width = meta.obs_dim as i64;
        for l in 0..layers {
            let out = meta.hidden.get(l).map_or(meta.act_dim, |&h| h) as i64;
            let (wl, bl) = (get(format!("actor.w{l}"))?, get(format!("actor.b{l}"))?);
            if wl.size() != [groups, width, out] || bl.size() != [groups, 1, out] {
                return Err(UserError::plain(format!(
                    "{}: damaged checkpoint: actor layer {l} has shapes {:?} and {:?}, its meta says [{groups}, {width}, {out}]",
                    path.display(),
                    wl.size(),
                    bl.size()
                ))
                .into());
            }
            w.push(wl);
            b.push(bl);
            width = out;
        }
        let index =
            Some(Tensor::from_slice(&meta.group_of.iter().map(|&g| g as i64).collect::<Vec<_>>()).to(device));
        Ok(Policy { meta, actor: super::nets::BatchedMlp::from_layers(&w, &b, index, device), device })
    }

    /// Actions `[B][N][act_dim]` in −1..1 for observations `[B][N][obs_dim]` (all of the checkpoint's agents).
    pub fn act(&self, obs: &[f32]) -> anyhow::Result<Vec<f32>> {
        let (n, o) = (self.meta.agents.len() as i64, self.meta.obs_dim as i64);
        anyhow::ensure!(
            obs.len() as i64 % (n * o) == 0,
            "observation buffer does not match {n} agents × {o}"
        );
        let x = Tensor::from_slice(obs).reshape([-1, n, o]).to(self.device);
        let a = tch::no_grad(|| self.actor.forward(&x.transpose(0, 1)).tanh().transpose(0, 1));
        Ok(Vec::try_from(&a.contiguous().view(-1).to(Device::Cpu))?)
    }

    /// Index of agent `id` in this policy.
    pub fn agent(&self, id: &str) -> Option<usize> {
        self.meta.agents.iter().position(|a| a == id)
    }
}

/// Running statistics of one environment's current episode (training and evaluation).
#[derive(Debug, Clone)]
pub(crate) struct EpisodeAcc {
    returns: Vec<f64>,
    term_returns: Vec<f64>,
    ever_live: Vec<bool>,
}

impl EpisodeAcc {
    /// An empty episode of `n` agents with up to `max_terms` reward terms each.
    pub(crate) fn new(n: usize, max_terms: usize) -> EpisodeAcc {
        EpisodeAcc {
            returns: vec![0.0; n],
            term_returns: vec![0.0; n * max_terms],
            ever_live: vec![false; n],
        }
    }

    /// Adds environment `b`'s share of one step: `rewards` and `mask` are `[B][N]`, `term_rewards`
    /// `[B][N][max_terms]`; an agent counts as live when its mask during the step was set.
    pub(crate) fn add(&mut self, b: usize, rewards: &[f32], term_rewards: &[f32], mask: &[f32]) {
        let (n, tw) = (self.returns.len(), self.term_returns.len());
        for i in 0..n {
            self.returns[i] += f64::from(rewards[b * n + i]);
            self.ever_live[i] |= mask[b * n + i] > 0.0;
        }
        for (x, r) in self.term_returns.iter_mut().zip(&term_rewards[b * tw..(b + 1) * tw]) {
            *x += f64::from(*r);
        }
    }
}

/// Trains on any [`TrainEnv`]; see the module docs of [`crate::rl`] for what is saved and resumed.
///
/// The loop, one env step of every environment per pass: act → step → store → update → checkpoint →
/// log. Opening the run (fresh, resumed, initialised from another run, frozen roles) is
/// [`Trainer::open`].
pub fn train_env(job: &TrainJob, env: &mut dyn TrainEnv) -> anyhow::Result<TrainSummary> {
    let mut t = Trainer::open(job, env)?;
    while !t.finished() {
        t.act()?;
        let step = t.step()?;
        t.store(step);
        t.update()?;
        if job.abort_after_steps.is_some_and(|s| t.meta.env_steps >= s) {
            return t.abort();
        }
        if t.meta.env_steps >= t.next_ckpt {
            t.next_ckpt += t.cfg.checkpoint_every.max(1);
            t.checkpoint()?;
        }
        t.log()?;
    }
    t.finish()
}

/// One training run in progress: the networks and their learner, the replay buffer, the environments
/// and what collection carries between steps, and the run's records.
struct Trainer<'a> {
    job: &'a TrainJob,
    cfg: &'a super::Config,
    env: &'a mut dyn TrainEnv,
    spec: EnvSpec,
    shape: Shape,
    /// How each agent acts.
    actors: Vec<AgentPolicy>,
    learner: Learner,
    replay: Replay,
    /// The trainer's random stream: exploration, guided episodes, minibatches.
    rng: ChaCha8Rng,
    /// Counters and everything else the checkpoint records.
    meta: CheckpointMeta,
    /// Observations, masks, open episodes and transitions carried from one step to the next.
    c: Collection,
    /// Actions of the step being taken, the scripted policy's, and the actors' raw outputs (`[B][N][A]`).
    actions: Vec<f32>,
    scripted: Vec<f32>,
    net_out: Vec<f32>,
    /// Whether a step needs the scripted actions (scripted roles, the guide, or labels) / an actor forward.
    any_scripted: bool,
    /// Per agent: whether it takes demonstrations and cloning ([`super::Config::guide_roles`]).
    guide_agents: Vec<bool>,
    /// Past actors that play a share of the pooled teams' episodes ([`super::Config::pool_teams`]).
    pool: Option<OpponentPool>,
    /// Per agent: whether it holds its weights over the run's last stretch, its team not among
    /// [`super::Config::finish_teams`] (used only when that is set); and whether the stretch has begun.
    finish_hold: Vec<bool>,
    finishing: bool,
    any_net: bool,
    /// The team whose win rate the run tracks, and its last episodes.
    team: String,
    window: VecDeque<EpisodeRecord>,
    /// Finished episodes not yet appended to `metrics.jsonl`.
    pending_records: Vec<EpisodeRecord>,
    last_ckpt: Option<PathBuf>,
    next_ckpt: u64,
    last_flush: Instant,
    stop_watch: Option<StopWatch>,
    stopped: Option<EarlyStop>,
    /// Wall seconds and env steps of the run before this invocation (resumes), and when it started.
    wall_before: f64,
    steps_before: u64,
    started: Instant,
    bar: Progress,
    /// TensorBoard / CSV scalars (`--log`).
    logs: ScalarLog,
    /// Names of the actor networks (the role with parameter sharing, else the agent), for the logs.
    nets: Vec<String>,
    /// Environments of the periodic greedy evaluation (`eval_every`), the env step of the next one, and
    /// the last result (win rate) for the progress line.
    eval_env: Option<crate::sim::SimEnv>,
    next_eval: u64,
    last_eval: Option<f64>,
    _lock: run::RunLock,
}

/// The agents' data of one env step, copied out of the environment.
struct StepData {
    obs: Vec<f32>,
    final_obs: Vec<f32>,
    rewards: Vec<f32>,
    term_rewards: Vec<f32>,
    /// Live agents during the step, and in the state after it.
    mask: Vec<f32>,
    next_mask: Vec<f32>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    outcome: Vec<i32>,
}

impl<'a> Trainer<'a> {
    /// Validates the job, builds the networks, and opens its run directory: locked, then resumed from
    /// its checkpoint ([`resume`]) or started fresh ([`start`], with [`TrainJob::init`]'s weights), frozen
    /// roles loaded ([`freeze_roles`]), and the collection restored or the environments reset.
    fn open(job: &'a TrainJob, env: &'a mut dyn TrainEnv) -> anyhow::Result<Trainer<'a>> {
        let started = Instant::now();
        let cfg = &job.config;
        cfg.validate().map_err(UserError::plain)?;
        let spec = env.spec().clone();
        if let Some(threads) = cfg.intra_op_threads(spec.agents.len()) {
            tch::set_num_threads(threads);
        }
        let (nb, n, o, a) = (spec.num_envs, spec.agents.len(), spec.obs_dim, spec.act_dim);
        let roles: Vec<String> = spec.agents.iter().map(|s| s.role.clone()).collect();
        for role in job.policies.keys() {
            if !roles.contains(role) {
                return Err(UserError::plain(format!(
                    "policy given for role `{role}`, which this scenario does not have (roles: {})",
                    unique(&roles).join(", ")
                ))
                .into());
            }
        }
        // One actor output buffer for all agents (the learner's batched forward): every actor is net 0.
        let actors: Vec<AgentPolicy> = roles
            .iter()
            .map(|r| match job.policies.get(r).unwrap_or(&RolePolicy::Trained) {
                RolePolicy::Trained => AgentPolicy::Actor { net: 0, trained: true },
                RolePolicy::Frozen(_) => AgentPolicy::Actor { net: 0, trained: false },
                RolePolicy::Random => AgentPolicy::Random,
                RolePolicy::Scripted => AgentPolicy::Scripted,
            })
            .collect();
        let kinds: Vec<AgentKind> = actors
            .iter()
            .map(|k| match k {
                _ if k.trained() => AgentKind::Trained,
                _ if k.uses_actor() => AgentKind::Frozen,
                _ => AgentKind::External,
            })
            .collect();
        let group_of: Vec<usize> = if cfg.share_params {
            let names = unique(&roles);
            roles.iter().map(|r| names.iter().position(|x| x == r).unwrap_or(0)).collect()
        } else {
            (0..n).collect()
        };

        check_memory(job.algo, cfg, &group_of, o, a)?;
        let mut rng = ChaCha8Rng::seed_from_u64(job.seed);
        let mut learner = Learner::new(job.algo, cfg, o, a, group_of.clone(), &kinds, &mut rng, job.device);
        let guide_agents = guide_agents(cfg, &roles)?;
        learner.clone_only(&guide_agents, cfg.guide_bc);
        let mut meta = CheckpointMeta {
            algo: job.algo,
            agents: spec.agents.iter().map(|s| s.id.clone()).collect(),
            roles: roles.clone(),
            group_of: group_of.clone(),
            obs_dim: o,
            act_dim: a,
            hidden: cfg.hidden.clone(),
            seed: job.seed,
            episodes: 0,
            env_steps: 0,
            update_rounds: 0,
            wall_s: 0.0,
            update_debt: 0,
            resets: 0,
            rng_seed: [0; 32],
            rng_stream: 0,
            rng_word_pos: "0".into(),
            exact: true,
            checksum: String::new(),
            selected_at: None,
        };

        // One process at a time trains or resumes a run directory; the lock lasts as long as the run.
        std::fs::create_dir_all(&job.run_dir)
            .with_context(|| format!("creating {}", job.run_dir.display()))?;
        let lock = run::lock_run_dir(&job.run_dir)?;
        let ckpt_path = job.run_dir.join(run::CHECKPOINT);
        // A run killed before its first checkpoint has nothing to continue from: it starts over in its
        // own directory (metrics truncated to nothing), which is what continuing it means.
        let resumed = job.resume && ckpt_path.exists();
        let restored = if resumed {
            resume(&ckpt_path, &job.run_dir, &mut learner, &mut meta, &mut rng)?
        } else {
            start(job, &ckpt_path, &mut learner, &meta)?;
            None
        };
        freeze_roles(job, &mut learner, &meta.agents, &roles, &group_of)?;

        // Behaviour cloning needs demonstrations: guided episodes, or every transition labelled by the
        // script.
        let demos = cfg.guide_bc > 0.0 && (cfg.guide_scripted > 0.0 || cfg.guide_label);
        let mut replay = Replay::with_columns(cfg.buffer_size, n, o, a, cfg.n_step > 1, demos);
        let shape = Shape { nb, n, o, a, max_terms: spec.max_terms, slots: cfg.n_step, demos };
        let c = match &restored {
            Some(state) => Collection::restore(state, shape, &mut replay, env)
                .with_context(|| format!("{}: resuming the collection state", ckpt_path.display()))?,
            None => {
                let reset_seed = job.seed ^ meta.resets.wrapping_mul(0x9E37_79B9_7F4A_7C15);
                meta.resets += 1;
                Collection {
                    obs: env.reset(reset_seed).to_vec(),
                    mask: env.mask().to_vec(),
                    accs: vec![EpisodeAcc::new(n, spec.max_terms); nb],
                    pending: (0..nb).map(|_| VecDeque::new()).collect(),
                    guided: (0..nb).map(|_| draw_guided(cfg, &mut rng, meta.env_steps)).collect(),
                }
            }
        };
        let teams = spec.teams();
        known_teams("select_teams", &cfg.select_teams, &teams)?;
        known_teams("finish_teams", &cfg.finish_teams, &teams)?;
        let finish_hold: Vec<bool> = teams.iter().map(|t| !cfg.finish_teams.contains(t)).collect();
        let mut pool = OpponentPool::new(cfg, &spec, &actors, nb)?;
        if let Some(p) = &mut pool {
            match &restored {
                Some(state) => p
                    .restore(state, &learner, nb)
                    .with_context(|| format!("{}: resuming the opponent pool", ckpt_path.display()))?,
                None if !resumed => {
                    p.maybe_snapshot(&learner, meta.env_steps);
                    (0..nb).for_each(|b| p.draw(b, &mut rng));
                }
                None => {}
            }
        }
        drop(restored);

        // The stop rule sees every episode of the run; on resume, those the checkpoint covers, so a run
        // that had stopped early (killed before its caller recorded that) stops again without training.
        // The statistics window likewise holds the run's last episodes, not only this invocation's.
        let mut window = VecDeque::new();
        let mut stop_watch = job.stop.clone().map(StopWatch::new);
        let mut stopped = None;
        if resumed {
            let records = run::read_metrics(&job.run_dir)?;
            let skip = records.len().saturating_sub(cfg.stats_window.max(1));
            window.extend(records[skip..].iter().cloned());
            if let Some(w) = &mut stop_watch {
                let last = records.iter().map(|r| w.push(r)).last().flatten();
                if let (Some(value), Some(r)) = (last, records.last()) {
                    stopped = Some(EarlyStop { episode: r.episode, env_steps: r.env_steps, value });
                }
            }
        }
        let every = cfg.checkpoint_every.max(1);
        let logs = ScalarLog::open(&job.run_dir, &job.log, resumed.then_some((meta.env_steps, meta.wall_s)))?;
        let nets: Vec<String> = (0..=group_of.iter().copied().max().unwrap_or(0))
            .map(|g| {
                let i = group_of.iter().position(|&x| x == g).unwrap_or(0);
                if cfg.share_params { roles[i].clone() } else { meta.agents[i].clone() }
            })
            .collect();
        let eval_env = match (&job.scenario, cfg.eval_every) {
            (Some(sc), e) if e > 0 => Some(crate::sim::SimEnv::new(sc, job.slots.as_ref(), cfg.num_envs)?),
            _ => None,
        };
        let next_eval = cfg.eval_every.max(1) * (meta.env_steps / cfg.eval_every.max(1) + 1);
        Ok(Trainer {
            job,
            cfg,
            team: trained_team(&spec, &actors),
            any_scripted: actors.contains(&AgentPolicy::Scripted)
                || cfg.guide_scripted > 0.0
                || demos
                || pool.as_ref().is_some_and(OpponentPool::plays_scripted),
            any_net: actors.iter().any(|k| k.uses_actor()),
            guide_agents,
            pool,
            finish_hold,
            finishing: false,
            actions: vec![0f32; nb * n * a],
            scripted: vec![0f32; nb * n * a],
            net_out: vec![0f32; nb * n * a],
            env,
            spec,
            shape,
            actors,
            learner,
            replay,
            rng,
            c,
            window,
            pending_records: Vec::new(),
            last_ckpt: resumed.then(|| ckpt_path.clone()),
            next_ckpt: (meta.env_steps / every + 1) * every,
            last_flush: Instant::now(),
            stop_watch,
            stopped,
            wall_before: meta.wall_s,
            steps_before: meta.env_steps,
            meta,
            started,
            bar: Progress::new(job.progress, job.budget.amount(), &format!("{}s", job.budget.unit())),
            logs,
            nets,
            eval_env,
            next_eval,
            last_eval: None,
            _lock: lock,
        })
    }

    /// The budget is used up or the stop rule held.
    fn finished(&self) -> bool {
        self.budget_done() || self.stopped.is_some()
    }

    fn budget_done(&self) -> bool {
        self.job.budget.reached(self.meta.episodes, self.meta.env_steps)
    }

    /// Whether the run's last `finish_share` of its budget has begun (`finish_teams`).
    fn finish_begun(&self) -> bool {
        let amount = self.job.budget.amount() as f64;
        let at = self.job.budget.progress(self.meta.episodes, self.meta.env_steps) as f64;
        !self.cfg.finish_teams.is_empty()
            && self.cfg.finish_share > 0.0
            && at >= amount * (1.0 - self.cfg.finish_share)
    }

    /// Whether a transition of an environment whose episode is (not) guided is cloned (`guide_bc`).
    fn labelled(&self, guided: bool) -> bool {
        self.shape.demos && (guided || self.cfg.guide_label)
    }

    /// Act: one batched actor forward for all environments and agents, then each agent's own policy
    /// ([`fill_actions`]) with exploration; the n-step transitions whose `S'` is this state are stored,
    /// now that the actions taken there are known.
    fn act(&mut self) -> anyhow::Result<()> {
        let Shape { nb, n, o, a, .. } = self.shape;
        if let Some(p) = &mut self.pool {
            p.maybe_snapshot(&self.learner, self.meta.env_steps);
        }
        // Scripted actions first: a pooled team's episode may be played by them (`pool_scripted`).
        if self.any_scripted {
            match &self.pool {
                Some(p) if p.holds() => {
                    self.env.scripted_actions_holding(&p.hold_steps(), &mut self.scripted)?
                }
                _ => self.env.scripted_actions(&mut self.scripted)?,
            }
        }
        if self.any_net {
            let x =
                Tensor::from_slice(&self.c.obs).reshape([nb as i64, n as i64, o as i64]).to(self.job.device);
            let out = self.learner.act(&x).contiguous().view(-1).to(Device::Cpu);
            self.net_out.copy_from_slice(&Vec::<f32>::try_from(&out)?);
            if let Some(p) = &self.pool {
                p.overwrite(&self.learner, &x, &self.scripted, &mut self.net_out, n, a)?;
            }
        }
        let sigma = self.cfg.noise_at(self.meta.env_steps);
        let noise = Normal::new(0.0f32, sigma.max(0.0) as f32).context("exploration noise")?;
        let explore = Explore { noise, guided: &self.c.guided, guide_agents: &self.guide_agents };
        let nets: [&[f32]; 1] = [&self.net_out];
        let mask = &self.c.mask;
        fill_actions(
            &self.actors,
            &nets,
            &self.scripted,
            mask,
            a,
            Some(&explore),
            &mut self.rng,
            &mut self.actions,
        );
        for b in 0..nb {
            if self.c.pending[b].len() == self.cfg.n_step {
                let w = &self.c.pending[b];
                let t = PendingTransition::n_step(w, self.cfg.gamma);
                let act_next = &self.actions[b * n * a..(b + 1) * n * a];
                let demo = self.labelled(self.c.guided[b]);
                self.replay.push(&t.as_transition(act_next, discount(self.cfg, w.len()), demo));
                self.c.pending[b].pop_front();
            }
        }
        Ok(())
    }

    /// Steps every environment with the actions; a reward that is not a number stops the run.
    fn step(&mut self) -> anyhow::Result<StepData> {
        let step = self.env.step(&self.actions);
        let data = StepData {
            obs: step.obs.to_vec(),
            final_obs: step.final_obs.to_vec(),
            rewards: step.rewards.to_vec(),
            term_rewards: step.term_rewards.to_vec(),
            mask: step.mask.to_vec(),
            terminated: step.terminated.to_vec(),
            truncated: step.truncated.to_vec(),
            outcome: step.outcome.to_vec(),
            next_mask: self.env.mask().to_vec(),
        };
        if let Some(k) = data.rewards.iter().position(|r| !r.is_finite()) {
            let (value, at) = (data.rewards[k], self.meta.env_steps);
            return Err(
                non_finite_reward(&self.spec, k, value, &data.term_rewards, at, &self.last_ckpt).into()
            );
        }
        let nb = self.shape.nb as u64;
        self.meta.env_steps += nb;
        self.meta.update_debt += nb;
        Ok(data)
    }

    /// Store: each environment's one-step transition joins its open n-step window (labelled with the
    /// scripted action at `S` for behaviour cloning); an episode that ended flushes its window into the
    /// buffer, draws whether its successor is guided, and becomes an [`EpisodeRecord`].
    fn store(&mut self, s: StepData) {
        let Shape { nb, n, o, a, .. } = self.shape;
        let cfg = self.cfg;
        let zeros_act = vec![0f32; n * a];
        for b in 0..nb {
            self.c.accs[b].add(b, &s.rewards, &s.term_rewards, &s.mask);
            let done = s.terminated[b] || s.truncated[b];
            let rows = |v: &[f32], w: usize| v[b * n * w..(b + 1) * n * w].to_vec();
            let mut mask = rows(&s.mask, 1);
            // A held-back scripted prey's team does not learn from its waiting (`pool_scripted_hold_learn`).
            if let Some(p) = self.pool.as_ref().filter(|p| p.holds() && !cfg.pool_scripted_hold_learn) {
                for i in p.held_agents(b) {
                    mask[i] = 0.0;
                }
            }
            let t = PendingTransition {
                obs: rows(&self.c.obs, o),
                act: rows(&self.actions, a),
                rew: s.rewards[b * n..(b + 1) * n].iter().map(|r| r * cfg.reward_scale as f32).collect(),
                next_obs: rows(&s.final_obs, o),
                mask,
                next_mask: if done { rows(&s.mask, 1) } else { rows(&s.next_mask, 1) },
                terminated: s.terminated[b],
                expert: match (self.shape.demos, cfg.guide_label) {
                    (false, _) => Vec::new(),
                    (true, false) => rows(&self.actions, a),
                    (true, true) => scripted_rows(&self.scripted, &self.c.mask, n, a, b),
                },
            };
            self.c.pending[b].push_back(t);
            if !done {
                continue;
            }
            // The episode's last transitions reach its end in fewer than n steps.
            let demo = self.labelled(self.c.guided[b]);
            let w = &mut self.c.pending[b];
            while !w.is_empty() {
                let t = PendingTransition::n_step(w, cfg.gamma);
                self.replay.push(&t.as_transition(&zeros_act, discount(cfg, w.len()), demo));
                w.pop_front();
            }
            self.c.guided[b] = draw_guided(cfg, &mut self.rng, self.meta.env_steps);
            if let Some(p) = &mut self.pool {
                p.draw(b, &mut self.rng);
            }
            let finished = std::mem::replace(&mut self.c.accs[b], EpisodeAcc::new(n, self.spec.max_terms));
            // Episodes finishing in the step that used the budget up (episode budgets) or after the stop
            // rule held are not counted.
            if self.stopped.is_none() && (!self.budget_done() || matches!(self.job.budget, Budget::Steps(_)))
            {
                self.meta.episodes += 1;
                let wall = self.wall_before + self.started.elapsed().as_secs_f64();
                let rec = episode_record(
                    &self.spec,
                    &finished,
                    s.outcome[b],
                    self.meta.episodes,
                    self.meta.env_steps,
                    wall,
                );
                if let Some(value) = self.stop_watch.as_mut().and_then(|w| w.push(&rec)) {
                    self.stopped = Some(EarlyStop { episode: rec.episode, env_steps: rec.env_steps, value });
                }
                self.window.push_back(rec.clone());
                if self.window.len() > cfg.stats_window.max(1) {
                    self.window.pop_front();
                }
                self.log_episode(&rec);
                self.pending_records.push(rec);
            }
        }
        self.c.obs = s.obs;
        self.c.mask = s.next_mask;
    }

    /// Update: one round (every trained agent, Eqs. 15–16) per `update_every` env steps once the buffer
    /// holds `learning_starts` transitions.
    fn update(&mut self) -> anyhow::Result<()> {
        if !self.finishing && self.finish_begun() {
            self.finishing = true;
            self.learner.hold(&self.finish_hold);
        }
        let every = self.cfg.update_every as u64;
        let ready = self.replay.len() >= self.cfg.learning_starts.max(self.cfg.batch_size);
        if !ready {
            self.meta.update_debt %= every;
        }
        while ready && self.meta.update_debt >= every {
            self.meta.update_debt -= every;
            let batch = self.replay.sample(self.cfg.batch_size, &mut self.rng, self.job.device);
            let meta = &self.meta;
            let last = &self.last_ckpt;
            let actor_step = (self.meta.update_rounds + 1).is_multiple_of(self.cfg.actor_every as u64);
            let stats = self.learner.update_with(&batch, actor_step).map_err(|e| {
                anyhow::anyhow!(
                    "{} loss of agent `{}` is {} at env step {} (update round {}); last good checkpoint kept{}",
                    e.network,
                    meta.agents[e.agent],
                    e.value,
                    meta.env_steps,
                    meta.update_rounds + 1,
                    last.as_ref().map_or(String::new(), |p| format!(": {}", p.display()))
                )
            })?;
            self.meta.update_rounds += 1;
            if self.logs.active() && self.meta.update_rounds.is_multiple_of(self.cfg.log_every.max(1)) {
                self.log_update(&stats)?;
            }
        }
        if self.eval_env.is_some() && self.meta.env_steps >= self.next_eval {
            self.next_eval += self.cfg.eval_every;
            self.greedy_eval()?;
        }
        Ok(())
    }

    /// Logs a finished episode: returns per role and per term, and over the last `stats_window` episodes
    /// the trained team's win rate and each outcome's share.
    fn log_episode(&mut self, rec: &EpisodeRecord) {
        if !self.logs.active() {
            return;
        }
        let step = rec.env_steps;
        let mut values: Vec<(String, f64)> = Vec::new();
        values.extend(rec.returns.iter().map(|(k, v)| (format!("return/{k}"), *v)));
        values.extend(rec.term_returns.iter().map(|(k, v)| (format!("term/{k}"), *v)));
        let (win, _) = window_stats(&self.window, &self.team);
        values.push((format!("win_rate/{}", self.team), win));
        let n = self.window.len().max(1) as f64;
        for name in &self.spec.outcomes {
            let k = self.window.iter().filter(|r| &r.outcome == name).count();
            values.push((format!("outcome/{name}"), k as f64 / n));
        }
        for (tag, v) in values {
            // A failed write shows at the next flush (`log`), which returns the error.
            let _ = self.logs.scalar(&tag, step, v);
        }
    }

    /// Logs one update round's statistics, per role (mean over its trained agents): critic and actor
    /// losses, mean Q, gradient norms before clipping; and the exploration noise, the guide's share,
    /// update rounds and throughput.
    fn log_update(&mut self, stats: &super::learner::UpdateStats) -> anyhow::Result<()> {
        let step = self.meta.env_steps;
        let roles = &self.meta.roles;
        let trained: Vec<bool> = self.actors.iter().map(|k| k.trained()).collect();
        let mut by_role: BTreeMap<String, Vec<usize>> = BTreeMap::new();
        for (i, r) in roles.iter().enumerate().filter(|(i, _)| trained[*i]) {
            by_role.entry(r.clone()).or_default().push(i);
        }
        let (critic_norm, actor_norm) = stats.grad_norms();
        // A role's agents that the round computed (none while it is held: `finish_teams`).
        let computed = |idx: &[usize]| idx.iter().copied().filter(|&i| stats.computed[i]).collect();
        let mean =
            |v: &[f32], idx: &[usize]| idx.iter().map(|&i| f64::from(v[i])).sum::<f64>() / idx.len() as f64;
        for (role, idx) in &by_role {
            let idx: Vec<usize> = computed(idx);
            if idx.is_empty() {
                continue;
            }
            self.logs.scalar(&format!("loss/critic/{role}"), step, mean(&stats.critic_loss, &idx))?;
            if !stats.actor_loss.is_empty() {
                self.logs.scalar(&format!("loss/actor/{role}"), step, mean(&stats.actor_loss, &idx))?;
            }
            self.logs.scalar(&format!("q/{role}"), step, mean(&stats.q, &idx))?;
            self.logs.scalar(&format!("grad_norm/critic/{role}"), step, mean(&critic_norm, &idx))?;
        }
        let group_of = &self.meta.group_of;
        for (g, name) in self.nets.iter().enumerate() {
            let computed = |(i, &x): (usize, &usize)| x == g && trained[i] && stats.computed[i];
            if !stats.actor_loss.is_empty() && group_of.iter().enumerate().any(computed) {
                self.logs.scalar(&format!("grad_norm/actor/{name}"), step, f64::from(actor_norm[g]))?;
            }
        }
        let elapsed = self.started.elapsed().as_secs_f64().max(1e-9);
        self.logs.scalar("train/noise", step, self.cfg.noise_at(step))?;
        self.logs.scalar("train/guide_share", step, self.cfg.guide_at(step))?;
        self.logs.scalar("train/update_rounds", step, self.meta.update_rounds as f64)?;
        self.logs.scalar("train/env_steps_per_s", step, (step - self.steps_before) as f64 / elapsed)?;
        Ok(())
    }

    /// Plays `eval_rounds` greedy rounds on the evaluation environments: every agent acts as in training
    /// but without exploration or the guide (trained and frozen roles by their current actors).
    fn greedy_eval(&mut self) -> anyhow::Result<()> {
        let Some(env) = self.eval_env.as_mut() else { return Ok(()) };
        let (n, o) = (self.shape.n, self.shape.o);
        let (learner, device) = (&self.learner, self.job.device);
        let nets = |obs: &[f32]| -> anyhow::Result<Vec<Vec<f32>>> {
            let x = Tensor::from_slice(obs).reshape([-1, n as i64, o as i64]).to(device);
            let out = learner.act(&x).contiguous().view(-1).to(Device::Cpu);
            Ok(vec![Vec::<f32>::try_from(&out)?])
        };
        let seed = self.job.seed ^ GREEDY_EVAL_SEED;
        let rounds = self.cfg.eval_rounds.max(1);
        let played =
            super::eval::play_rounds(env, &self.team, &self.actors, nets, rounds, seed, false, None)?;
        let step = self.meta.env_steps;
        let win = played.wins as f64 / rounds as f64;
        self.logs.scalar(&format!("eval/win_rate/{}", self.team), step, win)?;
        for name in &self.spec.outcomes {
            let k = played.outcomes.get(name).copied().unwrap_or(0);
            self.logs.scalar(&format!("eval/outcome/{name}"), step, k as f64 / rounds as f64)?;
        }
        self.last_eval = Some(win);
        Ok(())
    }

    /// Flushes metrics, then writes the checkpoint atomically (so metrics never lag a checkpoint): the
    /// learner, the replay buffer, the environments' states, the collection state and the meta.
    fn checkpoint(&mut self) -> anyhow::Result<()> {
        self.meta.wall_s = self.wall_before + self.started.elapsed().as_secs_f64();
        run::append_metrics(&self.job.run_dir, &std::mem::take(&mut self.pending_records))?;
        self.meta.rng_seed = self.rng.get_seed();
        self.meta.rng_stream = self.rng.get_stream();
        self.meta.rng_word_pos = self.rng.get_word_pos().to_string();
        let mut tensors = self.learner.state();
        tensors.iter_mut().for_each(|(_, t)| *t = t.to(Device::Cpu));
        tensors.extend(self.replay.to_tensors());
        tensors.push(("env.state".into(), Tensor::from_slice(&self.env.save_state()?)));
        tensors.extend(self.c.to_tensors(self.cfg.n_step));
        if let Some(p) = &self.pool {
            tensors.extend(p.to_tensors());
        }
        self.meta.checksum = run::tensor_digest(tensors.iter().map(|(k, t)| (k.as_str(), t)))?;
        let path = self.job.run_dir.join(run::CHECKPOINT);
        run::write_checkpoint(&path, &tensors, &self.meta.to_metadata()?)?;
        self.last_ckpt = Some(path);
        Ok(())
    }

    /// Log: metrics appended every two seconds, the progress bar every step.
    fn log(&mut self) -> anyhow::Result<()> {
        if self.last_flush.elapsed().as_secs_f64() > 2.0 {
            run::append_metrics(&self.job.run_dir, &std::mem::take(&mut self.pending_records))?;
            self.logs.flush()?;
            self.last_flush = Instant::now();
        }
        if self.bar.shown() {
            let (pos, mut msg) = progress_line(
                self.job,
                &self.meta,
                &self.team,
                &self.window,
                self.started,
                self.steps_before,
            );
            if let Some(w) = self.last_eval {
                msg.push_str(&format!(" | greedy win {:.0}%", w * 100.0));
            }
            self.bar.set(pos, msg);
        }
        Ok(())
    }

    /// Ends like a kill (for tests): metrics flushed, no final checkpoint, nothing reported as finished.
    fn abort(mut self) -> anyhow::Result<TrainSummary> {
        run::append_metrics(&self.job.run_dir, &self.pending_records)?;
        self.pending_records.clear();
        self.logs.flush()?;
        self.bar.abandon("aborted");
        Ok(self.summary(self.last_ckpt.clone(), None))
    }

    /// The final actors chosen (`select_teams`), the final checkpoint and the summary.
    fn finish(mut self) -> anyhow::Result<TrainSummary> {
        if self.meta.selected_at != Some(self.meta.env_steps) {
            self.select_final()?;
        }
        self.checkpoint()?;
        self.logs.flush()?;
        self.bar.finish("done");
        // A rule that holds just as the budget runs out did not end the run early.
        let stopped = self.stopped.filter(|_| !self.budget_done());
        Ok(self.summary(self.last_ckpt.clone(), stopped))
    }

    /// Chooses each of `select_teams`' final actors among the pool's snapshots and its latest actors
    /// ([`OpponentPool::select`], on the training environments, all choices against the latest actors of
    /// the others), copies the chosen networks into the actors and their targets, and writes
    /// `selection.json`. Nothing to choose when the run has no pool (a best response against frozen
    /// actors) or the team trains no agent; unknown team names were refused when the run opened.
    fn select_final(&mut self) -> anyhow::Result<()> {
        let Some(pool) = &self.pool else { return Ok(()) };
        if self.cfg.select_teams.is_empty() {
            return Ok(());
        }
        let teams = self.spec.teams();
        // The rounds are played on the training environments, whose state is put back afterwards.
        let state = self.env.save_state()?;
        let seed = self.job.seed ^ SELECT_SEED;
        let mut chosen = Vec::new();
        for team in &self.cfg.select_teams {
            let own: BTreeSet<usize> = (0..teams.len())
                .filter(|&i| teams[i] == *team && self.actors[i].trained())
                .map(|i| self.meta.group_of[i])
                .collect();
            if own.is_empty() {
                continue;
            }
            let mut sel = pool.select(
                team,
                &self.learner,
                &self.actors,
                &teams,
                &mut *self.env,
                self.cfg.select_rounds,
                self.cfg.select_pool_rounds,
                self.cfg.select_hold,
                seed,
                self.job.device,
            )?;
            sel.env_steps = self.meta.env_steps;
            let net = pool.candidate(sel.chosen).map(|s| s.detached_copy());
            chosen.push((sel, own, net));
        }
        self.env.load_state(&state)?;
        for (_, own, net) in &chosen {
            if let Some(net) = net {
                for &g in own {
                    self.learner.actor.copy_group(g as i64, net, g as i64);
                    self.learner.target_actor.copy_group(g as i64, net, g as i64);
                }
            }
        }
        let record: Vec<&super::pool::Selection> = chosen.iter().map(|(s, _, _)| s).collect();
        run::write_atomic(
            &self.job.run_dir.join(run::SELECTION),
            serde_json::to_string_pretty(&record)?.as_bytes(),
        )?;
        self.meta.selected_at = Some(self.meta.env_steps);
        Ok(())
    }

    fn summary(&self, checkpoint: Option<PathBuf>, stopped_early: Option<EarlyStop>) -> TrainSummary {
        let elapsed = self.started.elapsed().as_secs_f64();
        let (win_rate, returns) = window_stats(&self.window, &self.team);
        TrainSummary {
            run_dir: self.job.run_dir.clone(),
            checkpoint,
            episodes: self.meta.episodes,
            env_steps: self.meta.env_steps,
            update_rounds: self.meta.update_rounds,
            wall_s: self.meta.wall_s.max(elapsed),
            env_steps_per_s: (self.meta.env_steps - self.steps_before) as f64 / elapsed.max(1e-9),
            team: self.team.clone(),
            win_rate,
            window_episodes: self.window.len(),
            returns,
            stopped_early,
        }
    }
}

/// γᵐ, the bootstrap discount of an m-step transition.
fn discount(cfg: &super::Config, m: usize) -> f32 {
    cfg.gamma.powi(m as i32) as f32
}

/// Per agent (`roles[i]` its role): whether it takes demonstrations and cloning ([`super::Config::guide_roles`],
/// empty: every agent). A role the scenario does not have is a user error.
fn guide_agents(cfg: &super::Config, roles: &[String]) -> anyhow::Result<Vec<bool>> {
    if let Some(r) = cfg.guide_roles.iter().find(|r| !roles.contains(r)) {
        return Err(UserError::plain(format!(
            "guide_roles: the scenario has no role `{r}` (its roles: {})",
            unique(roles).join(", ")
        ))
        .into());
    }
    Ok(roles.iter().map(|r| cfg.guide_roles.is_empty() || cfg.guide_roles.contains(r)).collect())
}

/// Whether a newly started episode is played by the scripted guide (`guide_scripted`); no draw at all
/// without a guide, so such runs keep their random streams.
fn draw_guided(cfg: &super::Config, rng: &mut ChaCha8Rng, env_steps: u64) -> bool {
    cfg.guide_scripted > 0.0 && rng.random::<f64>() < cfg.guide_at(env_steps)
}

/// Resumes from the checkpoint at `ckpt_path`: networks, optimisers, counters and the RNG, metrics cut
/// back to the episodes it covers. Returns the checkpoint's tensors when it also holds the collection
/// state (an exact resume), `None` for an older checkpoint without it.
fn resume(
    ckpt_path: &Path,
    run_dir: &Path,
    learner: &mut Learner,
    meta: &mut CheckpointMeta,
    rng: &mut ChaCha8Rng,
) -> anyhow::Result<Option<HashMap<String, Tensor>>> {
    let (state, saved) = load_checkpoint(ckpt_path)?;
    anyhow::ensure!(
        saved.agents == meta.agents && saved.algo == meta.algo && saved.obs_dim == meta.obs_dim,
        "{}: checkpoint was made for another layout or algorithm",
        ckpt_path.display()
    );
    learner.load_state(&state)?;
    *rng = saved.rng()?;
    *meta = saved;
    run::truncate_metrics(run_dir, meta.episodes)?;
    if meta.exact {
        return Ok(Some(state));
    }
    eprintln!(
        "warning: {}: an older checkpoint without replay buffer and environment states; the run \
         continues with an empty buffer and fresh environments",
        ckpt_path.display()
    );
    meta.exact = true;
    Ok(None)
}

/// Starts a fresh run: writes `config.ron`, `scenario.json` and `job.json`, and loads the weights of
/// [`TrainJob::init`] (Eq. 20 transfer: agents matched by id unless a map is given; actors only when the
/// source's algorithm or agents differ).
fn start(
    job: &TrainJob,
    ckpt_path: &Path,
    learner: &mut Learner,
    meta: &CheckpointMeta,
) -> anyhow::Result<()> {
    if ckpt_path.exists() {
        return Err(UserError::plain(format!(
            "{} already holds a checkpoint; resume it with --resume or choose another run directory",
            job.run_dir.display()
        ))
        .into());
    }
    run::write_atomic(&job.run_dir.join(run::CONFIG), job.config.to_ron()?.as_bytes())?;
    if let Some(scenario) = &job.scenario {
        run::write_atomic(
            &job.run_dir.join(run::SCENARIO),
            serde_json::to_string_pretty(scenario)?.as_bytes(),
        )?;
    }
    let record = job_record(job);
    run::write_atomic(&job.run_dir.join(run::JOB), serde_json::to_string_pretty(&record)?.as_bytes())?;
    let _ = std::fs::remove_file(job.run_dir.join(run::METRICS));
    if let Some(init) = &job.init {
        let (state, src) = load_checkpoint(&init.checkpoint)?;
        let map = match &init.agent_map {
            Some(m) => m.clone(),
            None => meta.agents.iter().map(|id| src.agents.iter().position(|s| s == id)).collect(),
        };
        let only_actor = src.algo != job.algo || src.agents.len() != meta.agents.len();
        learner.transfer(&state, &src.group_of, &map, only_actor)?;
    }
    for (role, path) in &job.init_roles {
        let (state, src) = load_checkpoint(path)?;
        let map: Vec<Option<usize>> = meta
            .agents
            .iter()
            .zip(&meta.roles)
            .map(|(id, r)| if r == role { src.agents.iter().position(|s| s == id) } else { None })
            .collect();
        if !map.iter().any(Option::is_some) {
            return Err(UserError::plain(format!(
                "{}: has no agent of role `{role}` to start it from",
                path.display()
            ))
            .into());
        }
        let only_actor = src.algo != job.algo || src.agents.len() != meta.agents.len();
        learner.transfer(&state, &src.group_of, &map, only_actor)?;
    }
    Ok(())
}

/// Loads every frozen role's actors from its source run (also on resume, where they are in the state),
/// targets included, matched by agent id.
fn freeze_roles(
    job: &TrainJob,
    learner: &mut Learner,
    agents: &[String],
    roles: &[String],
    group_of: &[usize],
) -> anyhow::Result<()> {
    for (role, policy) in &job.policies {
        let RolePolicy::Frozen(path) = policy else { continue };
        let (state, src) = load_checkpoint(path)?;
        let mut map = vec![None; agents.len()];
        for (i, id) in agents.iter().enumerate() {
            if &roles[i] == role {
                map[i] = Some(src.agents.iter().position(|s| s == id).ok_or_else(|| {
                    UserError::plain(format!(
                        "{}: has no agent `{id}` for frozen role `{role}`",
                        path.display()
                    ))
                })?);
            }
        }
        learner.transfer(&state, &src.group_of, &map, true)?;
        for (i, m) in map.iter().enumerate() {
            if m.is_some() {
                let g = group_of[i] as i64;
                let actor = learner.actor.detached_copy();
                learner.target_actor.copy_group(g, &actor, g);
            }
        }
    }
    Ok(())
}

/// One environment's one-step transition, kept until the n-step transition starting at it can be
/// formed (its `S'` n steps on reached, and the action taken there known) or the episode ends.
#[derive(Debug, Clone)]
struct PendingTransition {
    obs: Vec<f32>,
    act: Vec<f32>,
    rew: Vec<f32>,
    next_obs: Vec<f32>,
    mask: Vec<f32>,
    next_mask: Vec<f32>,
    terminated: bool,
    /// The demonstrated actions at `S` for behaviour cloning (empty when the run clones nothing).
    expert: Vec<f32>,
}

impl PendingTransition {
    /// Field names in checkpoints (`pending.obs`, ...), in the order of [`PendingTransition::field`].
    const FIELDS: [&'static str; 8] =
        ["obs", "act", "rew", "next_obs", "mask", "next_mask", "terminated", "expert"];

    /// Field `k` of [`PendingTransition::FIELDS`] as floats.
    fn field(&self, k: usize) -> &[f32] {
        const ZERO: [f32; 1] = [0.0];
        const ONE: [f32; 1] = [1.0];
        match k {
            0 => &self.obs,
            1 => &self.act,
            2 => &self.rew,
            3 => &self.next_obs,
            4 => &self.mask,
            5 => &self.next_mask,
            7 => &self.expert,
            _ if self.terminated => &ONE,
            _ => &ZERO,
        }
    }

    /// The length of every field.
    fn widths(&self) -> [usize; 8] {
        std::array::from_fn(|k| self.field(k).len())
    }

    /// The transition from the first of `w`'s consecutive one-step transitions to the last one's `S'`:
    /// rewards summed with γʲ, `S'`, its mask and termination from the last (the caller discounts the
    /// bootstrap by γ^len). One transition is returned as it is.
    fn n_step(w: &VecDeque<PendingTransition>, gamma: f64) -> PendingTransition {
        let (first, last) = (&w[0], &w[w.len() - 1]);
        let mut rew = first.rew.clone();
        let mut g = 1.0f64;
        for t in w.iter().skip(1) {
            g *= gamma;
            for (sum, r) in rew.iter_mut().zip(&t.rew) {
                *sum += g as f32 * r;
            }
        }
        PendingTransition {
            obs: first.obs.clone(),
            act: first.act.clone(),
            rew,
            next_obs: last.next_obs.clone(),
            mask: first.mask.clone(),
            next_mask: last.next_mask.clone(),
            terminated: last.terminated,
            expert: first.expert.clone(),
        }
    }

    /// As a [`Transition`]; `demo`: behaviour cloning applies to it (its episode was played by the
    /// scripted guide, or every transition is labelled with the script's action, `guide_label`).
    fn as_transition<'a>(&'a self, next_act: &'a [f32], discount: f32, demo: bool) -> Transition<'a> {
        Transition {
            obs: &self.obs,
            act: &self.act,
            rew: &self.rew,
            next_obs: &self.next_obs,
            next_act,
            mask: &self.mask,
            next_mask: &self.next_mask,
            terminated: self.terminated,
            discount,
            demo,
            expert: &self.expert,
        }
    }
}

/// Sizes of the collection state: environments, agents, observation and action widths, reward terms.
#[derive(Debug, Clone, Copy)]
struct Shape {
    nb: usize,
    n: usize,
    o: usize,
    a: usize,
    max_terms: usize,
    /// Open one-step transitions kept per environment (`n_step`).
    slots: usize,
    /// Transitions carry demonstrated actions (behaviour cloning is on).
    demos: bool,
}

/// What collection carries from one step to the next besides the environments and the buffer: the
/// observations and masks to act on, each environment's open episode and its transition waiting for
/// the next action.
struct Collection {
    obs: Vec<f32>,
    mask: Vec<f32>,
    accs: Vec<EpisodeAcc>,
    /// Per environment, its last (up to `n_step`) one-step transitions, oldest first.
    pending: Vec<VecDeque<PendingTransition>>,
    /// Per environment: its open episode is played by the scripted guide.
    guided: Vec<bool>,
}

impl Collection {
    /// The collection state as flat tensors (`collect.*`, `episode.*`, `pending.*`: per environment
    /// `slots` rows (`n_step`), the open transitions first and zero rows after them, `pending.present`
    /// the count).
    fn to_tensors(&self, slots: usize) -> Vec<(String, Tensor)> {
        let f32s = |name: &str, v: &[f32]| (name.to_string(), Tensor::from_slice(v));
        let f64s = |name: &str, v: Vec<f64>| (name.to_string(), Tensor::from_slice(&v));
        let mut out = vec![f32s("collect.obs", &self.obs), f32s("collect.mask", &self.mask)];
        let guided: Vec<f32> = self.guided.iter().map(|&g| f32::from(u8::from(g))).collect();
        out.push(f32s("collect.guided", &guided));
        out.push(f64s("episode.returns", self.accs.iter().flat_map(|x| x.returns.clone()).collect()));
        out.push(f64s(
            "episode.term_returns",
            self.accs.iter().flat_map(|x| x.term_returns.clone()).collect(),
        ));
        let live: Vec<f32> =
            self.accs.iter().flat_map(|x| x.ever_live.iter().map(|&l| f32::from(u8::from(l)))).collect();
        out.push(f32s("episode.ever_live", &live));
        let present: Vec<f32> = self.pending.iter().map(|w| w.len() as f32).collect();
        out.push(f32s("pending.present", &present));
        let width = self.pending.iter().flatten().next().map(PendingTransition::widths);
        for (k, name) in PendingTransition::FIELDS.iter().enumerate() {
            let mut v = Vec::new();
            for w in &self.pending {
                for j in 0..slots {
                    match (w.get(j), width) {
                        (Some(t), _) => v.extend_from_slice(t.field(k)),
                        (None, Some(wd)) => v.extend(std::iter::repeat_n(0.0, wd[k])),
                        (None, None) => {}
                    }
                }
            }
            out.push(f32s(&format!("pending.{name}"), &v));
        }
        out
    }
}

impl Collection {
    /// Restores the replay buffer, the environments and the collection state from a checkpoint that
    /// [`Trainer::checkpoint`] wrote, checking every size against this run's.
    fn restore(
        state: &HashMap<String, Tensor>,
        sh: Shape,
        replay: &mut Replay,
        env: &mut dyn TrainEnv,
    ) -> anyhow::Result<Collection> {
        replay.load_tensors(state)?;
        let get =
            |name: &str| state.get(name).ok_or_else(|| anyhow::anyhow!("checkpoint lacks tensor `{name}`"));
        let bytes: Vec<u8> = Vec::try_from(get("env.state")?)?;
        env.load_state(&bytes)?;
        let read_f32 = |name: &str, len: usize| -> anyhow::Result<Vec<f32>> {
            let v: Vec<f32> = Vec::try_from(get(name)?)?;
            anyhow::ensure!(v.len() == len, "checkpoint `{name}` holds {} values, expected {len}", v.len());
            Ok(v)
        };
        let read_f64 = |name: &str, len: usize| -> anyhow::Result<Vec<f64>> {
            let v: Vec<f64> = Vec::try_from(get(name)?)?;
            anyhow::ensure!(v.len() == len, "checkpoint `{name}` holds {} values, expected {len}", v.len());
            Ok(v)
        };
        let Shape { nb, n, o, a, max_terms, .. } = sh;
        let obs = read_f32("collect.obs", nb * n * o)?;
        let mask = read_f32("collect.mask", nb * n)?;
        // Absent in checkpoints written before the scripted guide existed: no episode was guided.
        let guided = match state.get("collect.guided") {
            Some(_) => read_f32("collect.guided", nb)?.iter().map(|&g| g > 0.0).collect(),
            None => vec![false; nb],
        };
        let returns = read_f64("episode.returns", nb * n)?;
        let terms = read_f64("episode.term_returns", nb * n * max_terms)?;
        let live = read_f32("episode.ever_live", nb * n)?;
        let accs = (0..nb)
            .map(|b| EpisodeAcc {
                returns: returns[b * n..(b + 1) * n].to_vec(),
                term_returns: terms[b * n * max_terms..(b + 1) * n * max_terms].to_vec(),
                ever_live: live[b * n..(b + 1) * n].iter().map(|&x| x > 0.0).collect(),
            })
            .collect();
        let present = read_f32("pending.present", nb)?;
        anyhow::ensure!(
            present.iter().all(|&c| c >= 0.0 && c.fract() == 0.0 && c as usize <= sh.slots),
            "checkpoint `pending.present` counts are not within 0..={} (n_step must not change on resume)",
            sh.slots
        );
        let any = present.iter().any(|&p| p > 0.0);
        let widths = [n * o, n * a, n, n * o, n, n, 1, if sh.demos { n * a } else { 0 }];
        let rows = nb * sh.slots;
        let mut fields: Vec<Vec<f32>> = Vec::new();
        for (k, name) in PendingTransition::FIELDS.iter().enumerate() {
            let key = format!("pending.{name}");
            fields.push(match state.get(&key) {
                // Checkpoints from before `guide_label` cloned toward the action taken.
                None if *name == "expert" && sh.demos => fields[1].clone(),
                _ => read_f32(&key, if any { rows * widths[k] } else { 0 })?,
            });
        }
        let pending = (0..nb)
            .map(|b| {
                (0..present[b] as usize)
                    .map(|j| {
                        let row = b * sh.slots + j;
                        let f = |k: usize| fields[k][row * widths[k]..(row + 1) * widths[k]].to_vec();
                        PendingTransition {
                            obs: f(0),
                            act: f(1),
                            rew: f(2),
                            next_obs: f(3),
                            mask: f(4),
                            next_mask: f(5),
                            terminated: fields[6][row] > 0.0,
                            expert: f(7),
                        }
                    })
                    .collect()
            })
            .collect();
        Ok(Collection { obs, mask, accs, pending, guided })
    }
}

/// What `job.json` records of `job`.
fn job_record(job: &TrainJob) -> JobRecord {
    JobRecord {
        scenario: job.scenario.as_ref().map_or_else(|| "env".into(), |s| s.name.clone()),
        scenario_path: job
            .scenario
            .as_ref()
            .map(|s| crate::run::record::recorded_scenario_path(&s.source))
            .unwrap_or_default(),
        algo: job.algo,
        budget: job.budget,
        seed: job.seed,
        policies: job.policies.clone(),
        init: job.init.clone(),
        init_roles: job.init_roles.clone(),
        stop: job.stop.clone(),
        mrs_version: env!("CARGO_PKG_VERSION").into(),
        git_commit: env!("MRS_GIT_COMMIT").into(),
        command: std::env::args().collect(),
        log: job.log.clone(),
    }
}

/// Most memory the networks may take (weights, targets and both Adam moments, `f32`): 8 GiB.
const MAX_NETWORK_BYTES: u64 = 8 << 30;

/// Most memory a full replay buffer may take: 32 GiB.
const MAX_REPLAY_BYTES: u64 = 32 << 30;

/// Refuses a run whose networks or full replay buffer would not fit the bounds above, before anything
/// is allocated: `--hidden 4096,4096,...` with many agents, or a `buffer_size` of 10^8 transitions of
/// a large scenario, fail at once with the figure instead of exhausting memory hours later.
fn check_memory(
    algo: Algo,
    cfg: &super::Config,
    group_of: &[usize],
    o: usize,
    a: usize,
) -> anyhow::Result<()> {
    let (n, groups) = (group_of.len() as u64, group_of.iter().max().map_or(0, |&g| g as u64 + 1));
    let params = |input: u64, output: u64| {
        let widths: Vec<u64> =
            std::iter::once(input).chain(cfg.hidden.iter().map(|&h| h as u64)).chain([output]).collect();
        widths
            .windows(2)
            .map(|w| w[0].saturating_mul(w[1]).saturating_add(w[1]))
            .fold(0u64, u64::saturating_add)
    };
    let critic_in = super::learner::critic_width(algo, n as usize, o, a) as u64;
    let weights = groups
        .saturating_mul(params(o as u64, a as u64))
        .saturating_add(n.saturating_mul(params(critic_in, 1)));
    // Weights, targets and two Adam moments, four bytes each.
    let network_bytes = weights.saturating_mul(16);
    let transition = 4 * (2 * n * o as u64 + 2 * n * a as u64 + 3 * n + 1);
    let replay_bytes = (cfg.buffer_size as u64).saturating_mul(transition);
    let gib = |b: u64| b as f64 / f64::from(1u32 << 30);
    if network_bytes > MAX_NETWORK_BYTES {
        return Err(UserError::plain(format!(
            "the networks of {n} agents with hidden widths {:?} would take {:.1} GiB (at most {:.0} GiB)",
            cfg.hidden,
            gib(network_bytes),
            gib(MAX_NETWORK_BYTES)
        ))
        .with_help("narrow `hidden` or use fewer layers")
        .into());
    }
    if replay_bytes > MAX_REPLAY_BYTES {
        return Err(UserError::plain(format!(
            "a full replay buffer of {} transitions ({transition} bytes each) would take {:.1} GiB (at most {:.0} GiB)",
            cfg.buffer_size,
            gib(replay_bytes),
            gib(MAX_REPLAY_BYTES)
        ))
        .with_help("lower `buffer_size`")
        .into());
    }
    Ok(())
}

/// The error that stops a run whose environment returned a NaN or infinite reward (`rewards[k]`, row
/// `k` of `[B][N]`), naming the agent, the term and where: returns that are not numbers would make the
/// metrics unreadable and the learner's targets meaningless.
fn non_finite_reward(
    spec: &EnvSpec,
    k: usize,
    value: f32,
    term_rewards: &[f32],
    env_steps: u64,
    last_ckpt: &Option<PathBuf>,
) -> UserError {
    let (n, t) = (spec.agents.len(), spec.max_terms);
    let agent = &spec.agents[k % n];
    let term = (0..agent.reward_terms.len())
        .find(|&j| !term_rewards[k * t + j].is_finite())
        .map_or_else(|| "its terminal reward".to_string(), |j| format!("term `{}`", agent.reward_terms[j]));
    UserError::plain(format!(
        "reward of agent `{}` is {value} ({term}) in environment {} at env step {env_steps}; the run \
         stops{}",
        agent.id,
        k / n,
        last_ckpt.as_ref().map_or(String::new(), |p| format!(" (last good checkpoint: {})", p.display()))
    ))
    .with_help("a reward expression divides by zero or overflows; `mrs audit` shows every term of a state")
}

/// A user error naming `field` when one of `names` is not among the scenario's `teams` (per agent).
pub(super) fn known_teams(field: &str, names: &[String], teams: &[String]) -> Result<(), UserError> {
    match names.iter().find(|t| !teams.contains(t)) {
        Some(t) => Err(UserError::plain(format!(
            "{field}: the scenario has no team `{t}` (its teams: {})",
            unique(teams).join(", ")
        ))),
        None => Ok(()),
    }
}

pub(super) fn unique(v: &[String]) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for x in v {
        if !out.contains(x) {
            out.push(x.clone());
        }
    }
    out
}

fn trained_team(spec: &EnvSpec, actors: &[AgentPolicy]) -> String {
    let i = actors.iter().position(|k| k.trained()).unwrap_or(0);
    spec.agents.get(i).map_or_else(String::new, |s| s.team.clone())
}

/// The record of one finished episode: returns per role (mean over the role's agents that were live at
/// some point), per `role/term`, outcome and winner.
pub(crate) fn episode_record(
    spec: &EnvSpec,
    acc: &EpisodeAcc,
    outcome: i32,
    episode: u64,
    env_steps: u64,
    wall_s: f64,
) -> EpisodeRecord {
    let mut sums: BTreeMap<String, (f64, usize)> = BTreeMap::new();
    let mut terms: BTreeMap<String, (f64, usize)> = BTreeMap::new();
    for (i, agent) in spec.agents.iter().enumerate() {
        if !acc.ever_live[i] {
            continue;
        }
        let e = sums.entry(agent.role.clone()).or_default();
        e.0 += acc.returns[i];
        e.1 += 1;
        for (k, term) in agent.reward_terms.iter().enumerate() {
            let e = terms.entry(format!("{}/{term}", agent.role)).or_default();
            e.0 += acc.term_returns[i * spec.max_terms + k];
            e.1 += 1;
        }
    }
    let mean =
        |m: BTreeMap<String, (f64, usize)>| m.into_iter().map(|(k, (s, c))| (k, s / c as f64)).collect();
    let (name, winner) =
        match usize::try_from(outcome).ok().and_then(|o| spec.outcomes.get(o).map(|n| (o, n))) {
            Some((o, name)) => (name.clone(), spec.outcome_winners.get(o).cloned().flatten()),
            None => ("timeout".to_string(), None),
        };
    EpisodeRecord {
        episode,
        env_steps,
        wall_s,
        returns: mean(sums),
        term_returns: mean(terms),
        outcome: name,
        winner,
    }
}

fn window_stats(window: &VecDeque<EpisodeRecord>, team: &str) -> (f64, BTreeMap<String, f64>) {
    let wins = window.iter().filter(|r| r.winner.as_deref() == Some(team)).count();
    let mut returns: BTreeMap<String, f64> = BTreeMap::new();
    for r in window {
        for (k, v) in &r.returns {
            *returns.entry(k.clone()).or_default() += v / window.len() as f64;
        }
    }
    (wins as f64 / window.len().max(1) as f64, returns)
}

/// The progress position (episodes or env steps of the budget) and message: episodes, mean return
/// per role and the trained team's win rate over the last `stats_window` episodes, throughput.
fn progress_line(
    job: &TrainJob,
    meta: &CheckpointMeta,
    team: &str,
    window: &VecDeque<EpisodeRecord>,
    started: Instant,
    steps_before: u64,
) -> (u64, String) {
    let (win, returns) = window_stats(window, team);
    let rets: Vec<String> = returns.iter().map(|(k, v)| format!("{k} {v:.2}")).collect();
    let sps = (meta.env_steps - steps_before) as f64 / started.elapsed().as_secs_f64().max(1e-9);
    let msg = format!(
        "ep {} | {} | {team} win {:.0}% | {:.0} steps/s",
        meta.episodes,
        rets.join(" "),
        win * 100.0,
        sps
    );
    (job.budget.progress(meta.episodes, meta.env_steps), msg)
}

/// Mixed into the run's seed for the periodic greedy evaluation's environments.
const GREEDY_EVAL_SEED: u64 = 0x9ee_d1e5;

/// Mixed into the run's seed for the environments of the final choice among snapshots (`select_teams`).
const SELECT_SEED: u64 = 0x5e1_ec7;

#[cfg(test)]
mod tests {
    use super::*;

    /// `guide_roles` picks the agents that take demonstrations and cloning; empty is every agent, and a
    /// role the scenario lacks is named in the error with the roles it has.
    #[test]
    fn guide_roles_pick_agents_and_unknown_roles_are_errors() {
        let roles: Vec<String> = ["predator", "predator", "prey", "jammer"].map(String::from).to_vec();
        let cfg = |r: &[&str]| super::super::Config {
            guide_roles: r.iter().map(|s| s.to_string()).collect(),
            ..Default::default()
        };
        assert_eq!(guide_agents(&cfg(&[]), &roles).unwrap(), [true; 4]);
        assert_eq!(guide_agents(&cfg(&["predator"]), &roles).unwrap(), [true, true, false, false]);
        assert_eq!(guide_agents(&cfg(&["jammer", "prey"]), &roles).unwrap(), [false, false, true, true]);
        let err = guide_agents(&cfg(&["predators"]), &roles).unwrap_err().to_string();
        assert!(err.contains("`predators`") && err.contains("predator, prey, jammer"), "{err}");
    }

    fn one_step(k: f32, rew: [f32; 2], terminated: bool) -> PendingTransition {
        PendingTransition {
            obs: vec![k; 2],
            act: vec![k; 2],
            rew: rew.to_vec(),
            next_obs: vec![k + 1.0; 2],
            mask: vec![1.0, k],
            next_mask: vec![1.0, k + 1.0],
            terminated,
            expert: vec![k + 10.0; 2],
        }
    }

    /// Hand-computed with γ = 0.5: rewards (1, 2), (4, 0), (8, −8) sum to 1 + 2 + 2 = 5 and 2 + 0 − 2 = 0;
    /// `S`, its action, mask and demonstrated action from the first step, `S'`, its mask and termination
    /// from the last.
    #[test]
    fn n_step_transition_sums_discounted_rewards() {
        let w: VecDeque<_> = [
            one_step(0.0, [1.0, 2.0], false),
            one_step(1.0, [4.0, 0.0], false),
            one_step(2.0, [8.0, -8.0], true),
        ]
        .into_iter()
        .collect();
        let t = PendingTransition::n_step(&w, 0.5);
        assert_eq!(t.rew, vec![5.0, 0.0]);
        assert_eq!((t.obs, t.act, t.mask), (vec![0.0; 2], vec![0.0; 2], vec![1.0, 0.0]));
        assert_eq!(t.expert, vec![10.0; 2]);
        assert_eq!((t.next_obs, t.next_mask, t.terminated), (vec![3.0; 2], vec![1.0, 3.0], true));
        // One transition is returned as it is (one-step runs store exactly what they stored before).
        let single: VecDeque<_> = [one_step(4.0, [0.25, -1.0], false)].into_iter().collect();
        let t = PendingTransition::n_step(&single, 0.5);
        assert_eq!((t.rew, t.next_obs, t.terminated), (vec![0.25, -1.0], vec![5.0; 2], false));
    }
}
