//! Run directories: resolved scenario and config, metrics, atomic checkpoints, resume.
//!
//! CONTRACT (metrics): a run directory holds `metrics.jsonl`, one [`EpisodeRecord`] per line, appended
//! as episodes finish. Reports (`mrs report`) are computed from these records alone.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// One finished training episode (one environment's episode; with B envs several finish per step).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRecord {
    /// 1-based count of finished episodes in this run.
    pub episode: u64,
    /// Environment steps taken in this run so far (summed over all environments).
    pub env_steps: u64,
    /// Wall-clock seconds since the run started (accumulated across resumes).
    pub wall_s: f64,
    /// Undiscounted episode return per role (mean over the role's agents).
    pub returns: BTreeMap<String, f64>,
    /// Undiscounted episode return per `role/term` (mean over the role's agents).
    pub term_returns: BTreeMap<String, f64>,
    /// Outcome name (`capture`, `intrusion`, `timeout`, ...).
    pub outcome: String,
    /// Winning team, `None` for a draw.
    pub winner: Option<String>,
}
