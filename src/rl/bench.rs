//! `mrs bench --train`: MADDPG update rounds per second at the trainer config's batch (`mrs train`'s
//! defaults unless `--config` gives a file: batch 256), and env steps/s of a training run.
//!
//! One update round = every agent's critic and actor update plus soft target updates
//! ([`crate::rl::learner::Learner::update`]). The scenario `toy` benches on the built-in
//! [`crate::rl::toy::Pursuit`] (5 predators + 1 prey = 6 agents) instead of a scenario file. With
//! `--profile` a further 5-second run times every phase of the round ([`UPDATE_PHASES`]) and prints µs per
//! round and the share of each (JSON: `profile.seconds`, summed over `profile.rounds`).

use super::learner::{AgentKind, Learner, UPDATE_PHASES, UpdatePhases};
use super::replay::{Replay, Transition};
use super::toy::{Pursuit, PursuitConfig};
use super::{Algo, Budget, Config, RolePolicy, TrainEnv, TrainJob};
use crate::env::{EnvSpec, VecEnv};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::time::Instant;

/// Update rounds per second of `algo` for `n` agents on random transitions, after a short warm-up.
pub fn update_rounds_per_s(
    algo: Algo,
    cfg: &Config,
    n: usize,
    obs_dim: usize,
    act_dim: usize,
    seconds: f64,
) -> f64 {
    update_rounds(algo, cfg, n, obs_dim, act_dim, seconds, false).0
}

/// [`update_rounds_per_s`], and with `profile` the time of every phase of the timed rounds.
fn update_rounds(
    algo: Algo,
    cfg: &Config,
    n: usize,
    obs_dim: usize,
    act_dim: usize,
    seconds: f64,
    profile: bool,
) -> (f64, Option<UpdatePhases>) {
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let kinds = vec![AgentKind::Trained; n];
    let mut learner =
        Learner::new(algo, cfg, obs_dim, act_dim, (0..n).collect(), &kinds, &mut rng, tch::Device::Cpu);
    let mut replay = Replay::new(cfg.batch_size * 4, n, obs_dim, act_dim);
    let v = |len: usize, rng: &mut ChaCha8Rng| {
        (0..len).map(|_| rng.random_range(-1.0f32..1.0)).collect::<Vec<_>>()
    };
    for _ in 0..cfg.batch_size * 4 {
        let (obs, act, rew, next_obs, next_act) = (
            v(n * obs_dim, &mut rng),
            v(n * act_dim, &mut rng),
            v(n, &mut rng),
            v(n * obs_dim, &mut rng),
            v(n * act_dim, &mut rng),
        );
        let ones = vec![1.0; n];
        replay.push(&Transition {
            obs: &obs,
            act: &act,
            rew: &rew,
            next_obs: &next_obs,
            next_act: &next_act,
            mask: &ones,
            next_mask: &ones,
            terminated: rng.random_bool(0.05),
            discount: cfg.gamma as f32,
            demo: false,
            expert: &[],
        });
    }
    let device = tch::Device::Cpu;
    for _ in 0..5 {
        let b = replay.sample(cfg.batch_size, &mut rng, device);
        let _ = learner.update(&b);
    }
    learner.set_profiling(profile);
    let start = Instant::now();
    let mut rounds = 0u64;
    while start.elapsed().as_secs_f64() < seconds {
        let b = replay.sample(cfg.batch_size, &mut rng, device);
        let _ = learner.update(&b);
        rounds += 1;
    }
    (rounds as f64 / start.elapsed().as_secs_f64(), learner.phases())
}

/// What the training benchmark measured (`mrs bench --train --json` prints it as one object).
#[derive(Debug, Clone, serde::Serialize)]
pub struct TrainBench {
    pub scenario: String,
    pub agents: usize,
    pub obs_dim: usize,
    pub act_dim: usize,
    pub batch_size: usize,
    pub hidden: Vec<usize>,
    /// Environments of the training run (printed in the text only).
    #[serde(skip)]
    pub num_envs: usize,
    pub torch_threads: i32,
    pub update_rounds_per_s: f64,
    pub update_rounds_per_s_one_thread: f64,
    pub update_parts: usize,
    pub update_rounds_per_s_parts: f64,
    pub train_env_steps: u64,
    pub train_update_rounds: u64,
    pub env_steps_per_s: f64,
    /// With `--profile`: wall seconds per update phase over a further timed run at the default threads.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub profile: Option<UpdatePhases>,
}

/// Runs the training benchmark with trainer config `cfg`: `update_rounds_per_s` (three ways) and
/// `env_steps_per_s` of a short run.
/// With `profile`, a further timed run at the default threads reports the time of every update phase.
pub fn run(path: &std::path::Path, seed: u64, cfg: &Config, profile: bool) -> anyhow::Result<TrainBench> {
    let cfg = cfg.clone();
    let toy = path.as_os_str() == "toy";
    let (spec, scenario): (EnvSpec, Option<crate::scenario::ir::Scenario>) = if toy {
        (
            Pursuit::new(PursuitConfig { num_envs: cfg.num_envs, predators: 5, ..Default::default() })
                .spec()
                .clone(),
            None,
        )
    } else {
        let scenario = crate::scenario::load(path)?;
        let env = crate::sim::SimEnv::new(&scenario, None, cfg.num_envs)?;
        (env.spec().clone(), Some(scenario))
    };
    let (n, o, a) = (spec.agents.len(), spec.obs_dim, spec.act_dim);
    // The default (one batched computation for all agents on libtorch's default threads, one per core)
    // against the same on one thread and against parallel parts (one thread each, `update_threads: 0`).
    let default_threads = tch::get_num_threads();
    let rounds = update_rounds_per_s(Algo::Maddpg, &cfg, n, o, a, 5.0);
    tch::set_num_threads(1);
    let rounds_single = update_rounds_per_s(Algo::Maddpg, &cfg, n, o, a, 5.0);
    let parts_cfg = Config { update_threads: 0, ..cfg.clone() };
    let parts = parts_cfg.update_parts(n);
    let rounds_parts = update_rounds_per_s(Algo::Maddpg, &parts_cfg, n, o, a, 5.0);
    tch::set_num_threads(default_threads);
    let phases = if profile { update_rounds(Algo::Maddpg, &cfg, n, o, a, 5.0, true).1 } else { None };

    // A whole training run (collection + updates) with the config, scripted opponents if present.
    let steps = 8_192u64;
    let dir = std::env::temp_dir().join(format!("mrs-bench-train-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let mut job = TrainJob::new(scenario.clone(), Algo::Maddpg, Budget::Steps(steps), seed, dir.clone());
    job.config = cfg.clone();
    job.config.learning_starts = 2_048;
    job.config.checkpoint_every = u64::MAX;
    let summary = if toy {
        job.policies.insert("prey".into(), RolePolicy::Scripted);
        let mut env =
            Pursuit::new(PursuitConfig { num_envs: cfg.num_envs, predators: 5, ..Default::default() });
        super::train_env(&job, &mut env as &mut dyn TrainEnv)?
    } else {
        super::train(&job)?
    };
    let _ = std::fs::remove_dir_all(&dir);
    Ok(TrainBench {
        scenario: path.display().to_string(),
        agents: n,
        obs_dim: o,
        act_dim: a,
        batch_size: cfg.batch_size,
        hidden: cfg.hidden.clone(),
        num_envs: cfg.num_envs,
        torch_threads: default_threads,
        update_rounds_per_s: rounds,
        update_rounds_per_s_one_thread: rounds_single,
        update_parts: parts,
        update_rounds_per_s_parts: rounds_parts,
        train_env_steps: summary.env_steps,
        train_update_rounds: summary.update_rounds,
        env_steps_per_s: summary.env_steps_per_s,
        profile: phases,
    })
}

impl std::fmt::Display for TrainBench {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "MADDPG update rounds/s: {:.1} ({} agents, obs {}, batch {}, hidden {:?}, {} torch threads; \
             {:.1} on 1 thread; {:.1} in {} parallel parts)",
            self.update_rounds_per_s,
            self.agents,
            self.obs_dim,
            self.batch_size,
            self.hidden,
            self.torch_threads,
            self.update_rounds_per_s_one_thread,
            self.update_rounds_per_s_parts,
            self.update_parts
        )?;
        write!(
            f,
            "training run: {} env steps, {} update rounds, {:.0} env steps/s ({} envs)",
            self.train_env_steps, self.train_update_rounds, self.env_steps_per_s, self.num_envs
        )?;
        if let Some(p) = &self.profile {
            let total: f64 = p.seconds.iter().sum();
            let rounds = p.rounds.max(1) as f64;
            write!(f, "\nupdate phases ({} rounds, {} torch threads):", p.rounds, self.torch_threads)?;
            write!(f, "\n{:<68} {:>10} {:>7}", "phase", "µs/round", "share")?;
            for (name, s) in UPDATE_PHASES.iter().zip(&p.seconds) {
                let share = if total > 0.0 { 100.0 * s / total } else { 0.0 };
                write!(f, "\n{name:<68} {:>10.1} {share:>6.1}%", 1e6 * s / rounds)?;
            }
            write!(f, "\n{:<68} {:>10.1}", "round", 1e6 * total / rounds)?;
        }
        Ok(())
    }
}
