//! The schema of a curriculum run directory: `curriculum.json` (the [`Manifest`]), one run directory
//! per seed and stage ([`stage_dir`]), `eval_rounds.jsonl` of the evaluated stages (and, for each arm's
//! final run, `eval_scripted.jsonl`) and `stage.json` ([`StageDone`]) once a stage finished. Written by
//! `curriculum`, read by `report`.

use super::Budget;
use super::stop::{Criterion, EarlyStop};
use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// File name of the manifest in a curriculum run directory.
pub const MANIFEST: &str = "curriculum.json";
/// Training metrics of a run directory (the run module's contract).
pub const METRICS: &str = super::METRICS;
/// Evaluation rounds of a run directory's final policy, one [`super::EpisodeRecord`] per line (summaries
/// of evaluations are `evals.json`, [`super::EVALS`]: one file name per kind of record).
pub const EVAL_ROUNDS: &str = "eval_rounds.jsonl";
/// Evaluation rounds of an arm's final run (the target stage, the baseline) with its report team against
/// the simulator's scripted policies for every other team (in the shipped scenarios the scripted prey and jammer), on
/// the same starts as its [`EVAL_ROUNDS`]; one [`super::EpisodeRecord`] per line. Runs finished by an
/// older binary lack it: the report shows the row as missing.
pub const EVAL_SCRIPTED: &str = "eval_scripted.jsonl";

/// The name [`EVAL_ROUNDS`] had in curriculum runs written before it was renamed.
const EVAL_ROUNDS_BEFORE: &str = "eval.jsonl";

/// The evaluation rounds file of run directory `dir`: [`EVAL_ROUNDS`], or its older name where only
/// that exists (curriculum runs written before the rename still report).
pub fn eval_rounds(dir: &Path) -> PathBuf {
    let path = dir.join(EVAL_ROUNDS);
    let before = dir.join(EVAL_ROUNDS_BEFORE);
    if !path.exists() && before.exists() { before } else { path }
}

/// What a curriculum run is: written when it starts, read by the report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub name: String,
    /// The curriculum file it was started from.
    pub source: String,
    pub stages: Vec<ManifestStage>,
    /// Straight training, when the curriculum has one.
    pub baseline: Option<ManifestStage>,
    pub seeds: Vec<u64>,
    pub eval_rounds: u32,
    /// The role whose returns the indicators measure, and its team (for win rates).
    pub role: String,
    pub team: String,
    pub window: usize,
    pub threshold: Option<f64>,
    /// The best responses' training budget when the curriculum fixes one (else the target stage's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub best_response: Option<Budget>,
    /// Best responses per arm (each its own run, [`nth_best_response_name`]); 1 in older manifests.
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub best_responses: u32,
    /// The budget of each arm's hardening run, when the curriculum has one: the arm's final policy is
    /// then its hardening run's ([`hardened_name`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub harden: Option<Budget>,
    /// The curriculum file's `report.note`, when it has one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
}

/// One stage of a [`Manifest`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ManifestStage {
    /// Directory name (`1-scenario1`, ..., `baseline`).
    pub name: String,
    /// Scenario name.
    pub scenario: String,
    pub budget: Budget,
    pub replay: u64,
    /// The rule that ends the stage early, if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub until: Option<Criterion>,
}

/// Marker written atomically into a stage's run directory once it (and its evaluation) finished.
pub const STAGE_DONE: &str = "stage.json";

/// What a finished stage recorded (`stage.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StageDone {
    pub episodes: u64,
    pub env_steps: u64,
    pub wall_s: f64,
    /// Agent map it started from (`None`: fresh).
    pub agent_map: Option<Vec<Option<usize>>>,
    /// Where the stage's `until` criterion ended it before its budget; `None`: it trained its budget.
    #[serde(default)]
    pub advanced_early: Option<EarlyStop>,
}

impl StageDone {
    /// The `stage.json` of a stage's run directory; `None` while the stage is unfinished.
    pub fn read(dir: &Path) -> Result<Option<StageDone>> {
        let path = dir.join(STAGE_DONE);
        match std::fs::read_to_string(&path) {
            Ok(text) => serde_json::from_str(&text)
                .map(Some)
                .with_context(|| format!("{}: malformed stage record", path.display())),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(e).with_context(|| format!("cannot read {}", path.display())),
        }
    }
}

/// The run directory of one stage (or `baseline`) for one seed.
pub fn stage_dir(run: &Path, seed: u64, stage: &str) -> PathBuf {
    run.join(format!("seed-{seed}")).join(stage)
}

impl Manifest {
    pub fn read(run: &Path) -> Result<Manifest> {
        let path = run.join(MANIFEST);
        let text = std::fs::read_to_string(&path).map_err(|e| {
            let plain = run.join(super::JOB).exists();
            crate::diagnostic::UserError::plain(format!(
                "{}: not a curriculum run directory ({}: {e})",
                run.display(),
                path.display()
            ))
            .with_help(if plain {
                "it is a training run: compare training runs with `mrs report --compare RUN_DIR...`"
            } else {
                "`mrs report` takes the directory `mrs curriculum` wrote (holding curriculum.json)"
            })
        })?;
        serde_json::from_str(&text)
            .map_err(|e| crate::diagnostic::json_error(&path, &text, &e, "curriculum manifest").into())
    }

    /// Writes the manifest atomically (temp file + rename).
    pub fn write(&self, run: &Path) -> Result<()> {
        std::fs::create_dir_all(run)?;
        crate::run::write_atomic(&run.join(MANIFEST), serde_json::to_string_pretty(self)?.as_bytes())
    }
}

/// The run name of the best response trained against run `arm` (a stage or the baseline).
pub fn best_response_name(arm: &str) -> String {
    format!("br-{arm}")
}

/// The run name of the `k`-th (from 0) best response trained against run `arm`: `br-<arm>` for the
/// first ([`best_response_name`]), then `br2-<arm>`, `br3-<arm>`, ...
pub fn nth_best_response_name(arm: &str, k: u32) -> String {
    if k == 0 { best_response_name(arm) } else { format!("br{}-{arm}", k + 1) }
}

/// `best_responses` of a manifest written before it was recorded.
fn one() -> u32 {
    1
}

/// Whether `best_responses` is the default (left out of the manifest, as older files have it).
fn is_one(n: &u32) -> bool {
    *n == 1
}

/// The run name of arm `arm`'s hardening run (`harden-4-scenario4`, `harden-baseline`): the arm trained
/// on against opponents that start from [`harden_best_response_name`]'s best response.
pub fn hardened_name(arm: &str) -> String {
    format!("harden-{arm}")
}

/// The run name of the best response a hardening run's opponents start from (`harden-br-baseline`).
pub fn harden_best_response_name(arm: &str) -> String {
    format!("harden-br-{arm}")
}

impl Manifest {
    /// The run that holds arm `arm`'s final policy (its last stage or the baseline): the arm itself, or
    /// its hardening run when the curriculum hardens.
    pub fn final_name(&self, arm: &str) -> String {
        if self.harden.is_some() { hardened_name(arm) } else { arm.to_string() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A curriculum run written before the rename reports from its `eval.jsonl`; where the new file
    /// exists (or neither does) the new name is used.
    #[test]
    fn eval_rounds_reads_the_older_name_where_only_it_exists() {
        let dir = std::env::temp_dir().join(format!("mrs-eval-rounds-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        assert_eq!(eval_rounds(&dir), dir.join(EVAL_ROUNDS));
        std::fs::write(dir.join("eval.jsonl"), "").unwrap();
        assert_eq!(eval_rounds(&dir), dir.join("eval.jsonl"));
        std::fs::write(dir.join(EVAL_ROUNDS), "").unwrap();
        assert_eq!(eval_rounds(&dir), dir.join(EVAL_ROUNDS));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
