//! Sweeps: one file declares a grid (seeds, algorithms, trainer settings, budget scales) over a training
//! run or a curriculum; `mrs sweep` expands it into tasks with stable ids, runs them on this machine or
//! as a Slurm job array, and evaluates the cells of one seed against each other (cross-play).
//!
//! - [`file`]: the sweep file (RON) and its located validation → [`Sweep`].
//! - [`expand`]: grid cells and tasks in a fixed order; the sweep directory's [`Plan`].
//! - [`task`]: one task (train or curriculum, then self-play evaluation, then `task.json`), and the
//!   cross-play pairings once tasks exist. Both resume: a finished task is skipped, a killed one
//!   continues from its checkpoint.
//! - [`local`]: a bounded pool of child processes (`mrs sweep FILE --task ID`).
//! - [`slurm`]: the `sbatch --array` script, the pairings job that waits for it, and their submission.
//!
//! The sweep directory's files are defined in [`crate::run::sweep`]; `mrs report --sweep` reads them
//! ([`crate::report::sweep`]).

pub mod expand;
pub mod file;
pub mod local;
pub mod slurm;
pub mod task;

use crate::rl::{Algo, Budget, Config, RolePolicy};
use std::collections::BTreeMap;
use std::path::PathBuf;

pub use crate::run::sweep::{Plan, PlanTask, TaskDone};
pub use file::{parse, parse_str};

/// A validated sweep file.
#[derive(Debug, Clone)]
pub struct Sweep {
    pub name: String,
    /// The sweep file.
    pub source: PathBuf,
    /// Its text.
    pub text: String,
    pub run: Run,
    pub seeds: Vec<u64>,
    pub algos: Vec<Algo>,
    /// Trainer config field → its values (RON text as written), fields sorted by name.
    pub config: Vec<(String, Vec<String>)>,
    pub budget_scale: Vec<f64>,
    /// Trainer settings of every task, `(field, RON value)`.
    pub trainer: Vec<(String, String)>,
    pub eval: EvalSettings,
    pub resources: Resources,
}

/// What every task of a sweep runs.
#[derive(Debug, Clone, PartialEq)]
pub enum Run {
    /// `mrs train` of a scenario file with a budget and role policies.
    Train { scenario: PathBuf, budget: Budget, policies: BTreeMap<String, RolePolicy> },
    /// `mrs curriculum` of a curriculum file, one seed per task.
    Curriculum { file: PathBuf },
}

/// How tasks are evaluated.
#[derive(Debug, Clone, PartialEq)]
pub struct EvalSettings {
    /// Rounds of the self-play evaluation and of each cross-play pairing.
    pub rounds: u64,
    /// After all tasks, the predators of each cell against the opponents of every other cell of the same
    /// seed.
    pub cross_play: bool,
    /// Seed of the evaluation environments (as `mrs eval --seed`).
    pub seed: u64,
    /// Evaluation environments played in parallel.
    pub envs: usize,
    /// Episodes averaged for a task's final return per role.
    pub window: usize,
}

impl Default for EvalSettings {
    fn default() -> Self {
        EvalSettings {
            rounds: 300,
            cross_play: false,
            seed: crate::rl::eval::EVAL_SEED,
            envs: 64,
            window: 50,
        }
    }
}

/// What one task asks of a cluster node.
#[derive(Debug, Clone, PartialEq)]
pub struct Resources {
    pub cpus: u32,
    /// Slurm `--mem` (e.g. `4G`).
    pub mem: String,
    /// Slurm `--time` (e.g. `02:00:00`).
    pub time: String,
    /// One GPU per task (`--gres=gpu:1`); tasks then train on `cuda`.
    pub gpu: bool,
}

impl Default for Resources {
    fn default() -> Self {
        Resources { cpus: 1, mem: "4G".into(), time: "04:00:00".into(), gpu: false }
    }
}

impl Sweep {
    /// The trainer settings of a cell: the file's `trainer`, then the cell's grid values (which win),
    /// and `torch_threads` = the task's declared `resources.cpus` where neither sets it. A task then
    /// computes with the same number of libtorch threads wherever it runs (the same bits locally and on
    /// Slurm), and `--jobs` tasks of one cpu each do not oversubscribe the cores (libtorch's default is
    /// one thread per core in every process, whose spinning threads slow two runs on two cores ~4×).
    pub fn settings(&self, cell: &[(String, String)]) -> Vec<(String, String)> {
        let mut out: Vec<(String, String)> =
            self.trainer.iter().filter(|(f, _)| !cell.iter().any(|(c, _)| c == f)).cloned().collect();
        out.extend(cell.iter().cloned());
        if !out.iter().any(|(f, _)| f == "torch_threads") {
            out.push(("torch_threads".into(), self.resources.cpus.to_string()));
        }
        out
    }

    /// `train` or `curriculum`.
    pub fn kind(&self) -> &'static str {
        match self.run {
            Run::Train { .. } => "train",
            Run::Curriculum { .. } => "curriculum",
        }
    }
}

/// The trainer config made of `settings` (`(field, RON value)`, defaults for the rest), read by the
/// config's own deserializer and validated; the message says what is wrong.
pub fn build_config(settings: &[(String, String)]) -> Result<Config, String> {
    let body: Vec<String> = settings.iter().map(|(f, v)| format!("{f}: {v}")).collect();
    let config: Config = ron::from_str(&format!("({})", body.join(", "))).map_err(|e| e.code.to_string())?;
    config.validate()?;
    Ok(config)
}

/// The settings as command-line style overrides (only the fields they set), for a curriculum's stages.
pub fn config_flags(settings: &[(String, String)]) -> anyhow::Result<crate::rl::ConfigFlags> {
    let config = build_config(settings).map_err(|m| anyhow::anyhow!(m))?;
    let serde_json::Value::Object(all) = serde_json::to_value(&config)? else {
        anyhow::bail!("the trainer config is not a JSON object")
    };
    let set: serde_json::Map<String, serde_json::Value> =
        all.into_iter().filter(|(k, _)| settings.iter().any(|(f, _)| f == k)).collect();
    Ok(serde_json::from_value(serde_json::Value::Object(set))?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settings_build_configs_and_flags() {
        let s = [("batch_size".to_string(), "64".to_string()), ("hidden".to_string(), "[32]".to_string())];
        let c = build_config(&s).unwrap();
        assert_eq!((c.batch_size, c.hidden.clone(), c.gamma), (64, vec![32], Config::default().gamma));
        let flags = config_flags(&s).unwrap();
        assert_eq!((flags.batch_size, flags.hidden, flags.gamma), (Some(64), Some(vec![32]), None));
        assert!(build_config(&[("batch_size".into(), "0".into())]).unwrap_err().contains("batch_size"));
    }
}
