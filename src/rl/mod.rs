//! MADDPG / DDPG on tch: config, networks, replay, update, evaluation. Knows `env`, never sim internals.
//!
//! # Library API (used by `mrs train`, `mrs eval` and the curriculum)
//!
//! - [`train`]`(&`[`TrainJob`]`) -> Result<`[`TrainSummary`]`>` trains on a scenario (it builds the
//!   [`crate::sim::SimEnv`] with [`Config::num_envs`] environments and the job's optional
//!   [`SlotLayout`]); [`train_env`] does the same on any [`TrainEnv`] (tests use [`toy::Pursuit`]).
//! - A job names the scenario, [`Algo`], [`Budget`] (episodes or env steps), seed, [`Config`] (replay
//!   size is [`Config::buffer_size`]), the exact run directory, a [`RolePolicy`] per role (trained by
//!   default; frozen from a checkpoint, random or scripted), optional initial weights [`InitFrom`] with an
//!   agent map (slot `i` takes source agent `j`'s actor, critic, targets and optimiser state; `None` =
//!   fresh), whether to resume, and an optional [`stop::StopRule`] that ends the run early once a
//!   smoothed metric reaches a threshold (a curriculum stage's `until`); the summary says where
//!   ([`stop::EarlyStop`]).
//! - The summary names the final checkpoint; [`Policy::load`] reads the actors back from it (or from a run
//!   directory) for checks and evaluation; [`eval::evaluate`] plays rounds without exploration.
//!
//! # What a checkpoint holds, and resume
//! `checkpoint.safetensors` holds everything the run needs to continue as if it had never stopped:
//! all actors, critics, their targets, both Adam states (moments and per-network step counts); the
//! replay buffer (`replay.*`: its rows, capacity, fill and write position); every environment's state
//! (`env.state`, [`TrainEnv::save_state`]: for the simulator each environment's positions, obstacles,
//! step and episode counters, from which its episode seeds follow); the collection state (`collect.*`:
//! the observations and masks to act on next; `pending.*`: each environment's transition waiting for the
//! action at its `S'`; `episode.*`: each open episode's returns so far); and a JSON `meta` tensor with
//! the counters (episodes, env steps, update rounds, update debt, wall time), the trainer RNG and a
//! SHA-256 checksum of every other tensor. Reading a checkpoint verifies the checksum, that every float
//! is finite and (for actors) the shapes; a damaged file is an error, never a silently wrong policy.
//!
//! `--resume` restores all of that and steps on, so a run killed at any moment (SIGKILL included) and
//! resumed ends with the same tensors and the same metrics lines (all but `wall_s`) as a run never
//! stopped (`tests/cli/rl_cli.rs`: five random kills; `tests/train/rl_train.rs`). Metrics written after the last
//! checkpoint are dropped on resume (the resumed run writes them again, identically). A run killed before
//! its first checkpoint starts over in its own directory. The statistics window (summary, progress bar)
//! and an early-stop rule see the whole run's episodes, read back from `metrics.jsonl`. `num_envs` and
//! `buffer_size` must not change on resume (an error says so). Checkpoints of older versions, without
//! the collection state, still resume, with an empty buffer and fresh environments (a warning says so).
//! The cost: a checkpoint grows with the replay buffer (`buffer_size` rows of all agents' observations).
//!
//! A run directory is trained by one process at a time: `run.lock` is held with `flock` for the run's
//! life, so a second `mrs train --resume` (or a curriculum on the same directory) fails with exit 2.

//! # Semantics
//! - TD target (Eq. 16): `y = r + γ (1 − terminated) m' Q'(S', a')`; truncation (horizon) bootstraps;
//!   `m'` (live mask at `S'`) cuts the bootstrap of an agent destroyed during the step ([`learner::td_target`]).
//! - `a'` comes from target actors for agents that act through an actor (trained or frozen); for scripted
//!   and random agents it is the action they actually took at `S'` (stored in the buffer; zero after a
//!   truncation, where no action was taken).
//! - Masked (absent or destroyed) agents: their actions are zeroed before stepping and in the buffer, and
//!   they contribute nothing to any loss.
//! - Exploration: Gaussian noise on trained agents' actions, std decaying linearly
//!   ([`Config::noise_at`]), clamped to −1..1. Evaluation uses no noise.

pub mod backprop;
pub mod bench;
pub mod config;
pub mod eval;
pub mod learnbench;
pub mod learner;
pub mod nets;
pub mod policy;
pub mod pool;
pub mod replay;
/// Stop rules judged from run records (defined with them).
pub use crate::run::stop;
pub mod toy;
mod trainer;

pub use crate::run::record::{
    Acting, Algo, CheckpointMeta, InitFrom, JobRecord as JobRecordFile, RolePolicy, read_job_record,
};
pub use config::{Config, ConfigFlags};
pub use trainer::{Policy, train_env};

use crate::compile::SlotLayout;
use crate::diagnostic::UserError;
use crate::env::VecEnv;
use crate::scenario::ir::Scenario;
use anyhow::Context;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::PathBuf;

/// The budget of `mrs train` and of the learning benchmark when none is given.
pub const DEFAULT_BUDGET: Budget = Budget::Steps(60_000);

/// How long to train (defined with the run records that hold it).
pub use crate::run::Budget;

/// Everything a training run needs.
#[derive(Debug, Clone)]
pub struct TrainJob {
    /// The resolved scenario (written to the run directory as `scenario.json`); required by [`train`],
    /// optional for [`train_env`] on a hand-made environment.
    pub scenario: Option<Scenario>,
    pub algo: Algo,
    pub budget: Budget,
    pub seed: u64,
    pub config: Config,
    /// The run directory itself (see [`crate::run::run_dir_name`] for the conventional name).
    pub run_dir: PathBuf,
    /// Fixed agent slots shared across scenarios (curricula); `None`: the scenario's own counts.
    pub slots: Option<SlotLayout>,
    /// Policy per role name; roles not listed are trained.
    pub policies: BTreeMap<String, RolePolicy>,
    /// Initial weights (ignored when resuming).
    pub init: Option<InitFrom>,
    /// Per role, a run (directory or checkpoint) whose agents of the same ids this run's agents of that
    /// role start from (actor, critic, targets, optimiser state), applied after `init`, so that one run
    /// can start from several: a curriculum's hardening run takes its predators from the arm's final
    /// run and its opponents from the best response trained against them. Ignored when resuming.
    pub init_roles: BTreeMap<String, PathBuf>,
    /// Continue the run in `run_dir` from its checkpoint (counters, networks, optimiser, RNG).
    pub resume: bool,
    pub device: tch::Device,
    /// Draw an indicatif progress bar (hidden anyway when stderr is not a terminal).
    pub progress: bool,
    /// Stop abruptly after this many env steps without a final checkpoint, like a kill (for tests).
    pub abort_after_steps: Option<u64>,
    /// End before the budget once this rule holds after a finished episode ([`stop`]).
    pub stop: Option<stop::StopRule>,
    /// Logs for other tools (`--log tensorboard,csv`, [`crate::run::log`]).
    pub log: Vec<crate::run::log::LogFormat>,
}

impl TrainJob {
    /// A job with default config, all roles trained, on the CPU.
    pub fn new(
        scenario: Option<Scenario>,
        algo: Algo,
        budget: Budget,
        seed: u64,
        run_dir: PathBuf,
    ) -> TrainJob {
        TrainJob {
            scenario,
            algo,
            budget,
            seed,
            config: Config::default(),
            run_dir,
            slots: None,
            policies: BTreeMap::new(),
            init: None,
            init_roles: BTreeMap::new(),
            resume: false,
            device: tch::Device::Cpu,
            progress: false,
            abort_after_steps: None,
            stop: None,
            log: Vec::new(),
        }
    }
}

/// What a finished (or aborted) run reports.
#[derive(Debug, Clone, Serialize)]
pub struct TrainSummary {
    pub run_dir: PathBuf,
    /// The last checkpoint written (after an abort: the last periodic one, if any).
    pub checkpoint: Option<PathBuf>,
    pub episodes: u64,
    pub env_steps: u64,
    pub update_rounds: u64,
    /// Wall seconds, accumulated across resumes.
    pub wall_s: f64,
    /// Env steps per second of this invocation (collection and updates together).
    pub env_steps_per_s: f64,
    /// The team whose win rate is tracked (the first trained role's team).
    pub team: String,
    /// Its win rate over the last [`Config::stats_window`] episodes of the whole run (resumes included).
    pub win_rate: f64,
    /// The episodes that window holds: `stats_window`, or fewer when fewer have finished.
    pub window_episodes: usize,
    /// Mean return per role over the last window.
    pub returns: BTreeMap<String, f64>,
    /// Where [`TrainJob::stop`] ended the run before its budget; `None`: it ran its budget (or was
    /// aborted).
    pub stopped_early: Option<stop::EarlyStop>,
}

/// An environment the trainer can drive: a [`VecEnv`] that can also write scripted actions.
pub trait TrainEnv: VecEnv {
    /// Scripted actions `[B][N][act_dim]` for every agent (the trainer uses those of scripted roles).
    fn scripted_actions(&self, out: &mut [f32]) -> anyhow::Result<()>;
    /// [`TrainEnv::scripted_actions`] with environment `b`'s prey holding back until step `hold[b]` of
    /// its episode (`pool_scripted_hold`); an environment without a scripted prey ignores it.
    fn scripted_actions_holding(&self, hold: &[u32], out: &mut [f32]) -> anyhow::Result<()> {
        let _ = hold;
        self.scripted_actions(out)
    }
    /// Every environment's state (positions, step counts, RNGs: whatever the next [`VecEnv::step`]
    /// reads) as bytes for a checkpoint.
    fn save_state(&self) -> anyhow::Result<Vec<u8>>;
    /// Restores what [`TrainEnv::save_state`] wrote, so the next step continues exactly; an error when
    /// the bytes are not a state of this environment.
    fn load_state(&mut self, bytes: &[u8]) -> anyhow::Result<()>;
}

impl TrainEnv for crate::sim::SimEnv {
    fn scripted_actions(&self, out: &mut [f32]) -> anyhow::Result<()> {
        crate::sim::SimEnv::scripted_actions(self, out);
        Ok(())
    }
    fn scripted_actions_holding(&self, hold: &[u32], out: &mut [f32]) -> anyhow::Result<()> {
        crate::sim::SimEnv::scripted_actions_holding(self, hold, out);
        Ok(())
    }
    fn save_state(&self) -> anyhow::Result<Vec<u8>> {
        crate::sim::SimEnv::save_state(self)
    }
    fn load_state(&mut self, bytes: &[u8]) -> anyhow::Result<()> {
        crate::sim::SimEnv::load_state(self, bytes)
    }
}

/// Trains on `job.scenario` in the simulator ([`crate::sim::SimEnv`], `config.num_envs` environments).
pub fn train(job: &TrainJob) -> anyhow::Result<TrainSummary> {
    let scenario = job.scenario.as_ref().context("train: the job has no scenario")?;
    let mut env = crate::sim::SimEnv::new(scenario, job.slots.as_ref(), job.config.num_envs)?;
    train_env(job, &mut env)
}

/// Parses `cpu`, `cuda` or `cuda:N`; CUDA must be available.
pub fn parse_device(s: &str) -> Result<tch::Device, UserError> {
    let device = match s {
        "cpu" => tch::Device::Cpu,
        "cuda" => tch::Device::Cuda(0),
        other => match other.strip_prefix("cuda:").and_then(|i| i.parse().ok()) {
            Some(i) => tch::Device::Cuda(i),
            None => {
                return Err(UserError::plain(format!("unknown device `{s}`: expected cpu, cuda or cuda:N")));
            }
        },
    };
    if device != tch::Device::Cpu && !tch::Cuda::is_available() {
        return Err(UserError::plain(format!("device `{s}` requested but CUDA is not available")));
    }
    Ok(device)
}

#[cfg(test)]
mod tests {
    use super::Budget;

    /// One budget type for runs and curricula: curriculum files write `Episodes(300)`, and `job.json`
    /// files written before the types were merged (`{"episodes": 300}`) still read.
    #[test]
    fn budget_spellings() {
        assert_eq!(serde_json::to_string(&Budget::Steps(5)).unwrap(), r#"{"Steps":5}"#);
        assert_eq!(serde_json::from_str::<Budget>(r#"{"episodes":7}"#).unwrap(), Budget::Episodes(7));
        assert_eq!(serde_json::from_str::<Budget>(r#"{"Steps":7}"#).unwrap(), Budget::Steps(7));
        assert_eq!(ron::from_str::<Budget>("Episodes(300)").unwrap(), Budget::Episodes(300));
        assert_eq!(Budget::Episodes(10).scaled(0.25), Budget::Episodes(3));
        assert!(Budget::Steps(100).reached(0, 100) && !Budget::Episodes(2).reached(1, 1000));
        assert_eq!(Budget::Episodes(150).to_string(), "150 episodes");
    }
}
