//! The schema of a sweep directory: `plan.json` (the [`Plan`]: every task with its stable id and run
//! directory), one run directory per task holding `task.json` ([`TaskDone`]) once the task and its
//! self-play evaluation finished, and `logs/`. Written by `sweep`, read by `report`.

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// File name of the plan in a sweep directory.
pub const PLAN: &str = "plan.json";
/// Marker written atomically into a task's run directory once the task finished.
pub const TASK_DONE: &str = "task.json";
/// Directory of the per-task logs inside a sweep directory.
pub const LOGS: &str = "logs";

/// What a sweep directory holds: written when the sweep is first run, checked by every later run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    /// The sweep's name (the file stem unless the file names it).
    pub name: String,
    /// The sweep file it was expanded from.
    pub source: String,
    /// `train` or `curriculum`.
    pub kind: String,
    /// The factor `--budget-scale` put on every budget (1 when not given).
    pub budget_scale: f64,
    /// Whether the cells of one seed are evaluated against each other after all tasks.
    pub cross_play: bool,
    /// Evaluation rounds per pairing, the evaluation environments' seed and count, and the episodes
    /// averaged for a task's final returns.
    pub rounds: u64,
    pub eval_seed: u64,
    pub eval_envs: usize,
    pub window: usize,
    /// The budget of every `train` task before scaling (`None` for a curriculum: its stages').
    pub budget: Option<super::Budget>,
    /// The trainer settings of every task, `(field, RON value)`, before the grid's.
    pub trainer: Vec<(String, String)>,
    pub tasks: Vec<PlanTask>,
}

/// One task of a [`Plan`]: one grid cell trained with one seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanTask {
    /// Position in the plan: the Slurm array index.
    pub index: usize,
    /// Stable id, also the run directory's name under the sweep directory.
    pub id: String,
    /// The grid cell: every grid value but the seed, as `name=value` words (`algo=maddpg`, …).
    pub cell: String,
    pub seed: u64,
    /// `maddpg` or `ddpg`.
    pub algo: String,
    /// The cell's budget factor (the grid's `budget_scale`, times `--budget-scale`).
    pub budget_scale: f64,
    /// The cell's trainer settings from the grid: `(field, RON value)`.
    pub config: Vec<(String, String)>,
}

/// One evaluated side of a finished task: the trained policy in self-play, or for a curriculum the
/// curriculum's (`SCL`) and straight training's final policies.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Arm {
    /// `self`, `SCL` or `straight`.
    pub name: String,
    /// The primary team (`predators`) whose wins are counted.
    pub team: String,
    pub wins: u64,
    pub rounds: u64,
    /// Further indicators of the arm (final smoothed return per role, wall seconds, …).
    pub indicators: BTreeMap<String, f64>,
}

/// `task.json`: what a finished task recorded.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TaskDone {
    pub id: String,
    pub cell: String,
    pub seed: u64,
    pub arms: Vec<Arm>,
}

impl Plan {
    /// The plan of a sweep directory.
    pub fn read(dir: &Path) -> Result<Plan> {
        let path = dir.join(PLAN);
        let text = std::fs::read_to_string(&path).map_err(|e| {
            crate::diagnostic::UserError::plain(format!("{}: not a sweep directory ({e})", dir.display()))
        })?;
        serde_json::from_str(&text)
            .map_err(|e| crate::diagnostic::json_error(&path, &text, &e, "sweep plan").into())
    }

    /// Writes the plan atomically.
    pub fn write(&self, dir: &Path) -> Result<()> {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        super::write_atomic(&dir.join(PLAN), serde_json::to_string_pretty(self)?.as_bytes())
    }
}

impl TaskDone {
    /// The `task.json` of a task's run directory; `None` while the task is unfinished.
    pub fn read(dir: &Path) -> Result<Option<TaskDone>> {
        let path = dir.join(TASK_DONE);
        match std::fs::read_to_string(&path) {
            Ok(text) => serde_json::from_str(&text)
                .map(Some)
                .map_err(|e| crate::diagnostic::json_error(&path, &text, &e, "task record").into()),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(e).with_context(|| format!("cannot read {}", path.display())),
        }
    }

    /// Writes the marker atomically (the last thing a task does).
    pub fn write(&self, dir: &Path) -> Result<()> {
        super::write_atomic(&dir.join(TASK_DONE), serde_json::to_string_pretty(self)?.as_bytes())
    }
}

/// The run directory of a task.
pub fn task_dir(sweep: &Path, task: &PlanTask) -> PathBuf {
    sweep.join(&task.id)
}
