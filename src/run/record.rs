//! The records of a run directory: `job.json` ([`JobRecord`]: algorithm, budget, seed, how each role
//! acts) and the checkpoint's meta ([`CheckpointMeta`]), with the types they hold and their readers.

use super::{Budget, stop};
use crate::diagnostic::UserError;
use anyhow::Context;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use tch::Tensor;

/// Which critic the agents get.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Algo {
    /// Centralised critic on all observations and actions (Sect. 3.2).
    Maddpg,
    /// Critic on the agent's own observation and action only.
    Ddpg,
}

impl Algo {
    /// `maddpg` or `ddpg`.
    pub fn name(self) -> &'static str {
        match self {
            Algo::Maddpg => "maddpg",
            Algo::Ddpg => "ddpg",
        }
    }
}

/// How the agents of one role act.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RolePolicy {
    /// Trained by this run.
    Trained,
    /// The actors of a previous run (run directory or checkpoint file), never updated.
    Frozen(PathBuf),
    /// Uniform random actions in −1..1.
    Random,
    /// The simulator's scripted policy (`rl::TrainEnv::scripted_actions`).
    Scripted,
}

impl std::str::FromStr for RolePolicy {
    type Err = String;
    /// `trained`, `random`, `scripted`, or a path to a run directory / checkpoint (frozen).
    fn from_str(s: &str) -> Result<Self, String> {
        Ok(match s {
            "trained" => RolePolicy::Trained,
            "random" => RolePolicy::Random,
            "scripted" => RolePolicy::Scripted,
            path => RolePolicy::Frozen(PathBuf::from(path)),
        })
    }
}

/// How one role of a finished run acts when the run is replayed (`mrs eval`, `mrs render`): as it acted
/// in training. See [`JobRecord::acting`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Acting {
    /// Through the checkpoint's actor (the role was trained, or frozen from another run's actors).
    Actor,
    /// Uniform random actions in −1..1.
    Random,
    /// The simulator's scripted policy.
    Scripted,
}

/// Initial weights from a previous run (Eq. 20 transfer).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct InitFrom {
    /// Run directory or checkpoint file.
    pub checkpoint: PathBuf,
    /// `agent_map[i] = Some(j)`: this run's agent `i` starts from the source's agent `j` (actor, critic,
    /// targets, optimiser state); `None`: fresh. `None` for the whole map: match agents by id (`role#k`).
    pub agent_map: Option<Vec<Option<usize>>>,
}

/// What `job.json` in a run directory records (enough for `--resume` to rebuild the job).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct JobRecord {
    pub scenario: String,
    /// Scenario file the run was started from: absolute ([`recorded_scenario_path`]); older files kept it
    /// as given, often relative. Read through [`JobRecord::scenario_file`].
    pub scenario_path: PathBuf,
    pub algo: Algo,
    pub budget: Budget,
    pub seed: u64,
    pub policies: BTreeMap<String, RolePolicy>,
    pub init: Option<InitFrom>,
    /// Roles whose agents start from another run's agents of the same ids (actor, critic, targets and
    /// optimiser state) instead of `init`'s ([`crate::rl::TrainJob::init_roles`]); absent when none.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub init_roles: BTreeMap<String, PathBuf>,
    /// The early-stop rule, if any (absent in older files).
    #[serde(default)]
    pub stop: Option<stop::StopRule>,
    /// The `mrs` version that started the run (empty in older files).
    #[serde(default)]
    pub mrs_version: String,
    /// The git commit that `mrs` was built from (empty in older files and builds outside git).
    #[serde(default)]
    pub git_commit: String,
    /// The command line that started the run (empty in older files).
    #[serde(default)]
    pub command: Vec<String>,
    /// Logs for other tools the run writes (`--log`; a resume keeps them).
    #[serde(default)]
    pub log: Vec<super::log::LogFormat>,
}

impl JobRecord {
    /// How `role` acts when this run is replayed: the roles it trained or froze through the checkpoint's
    /// actors, its random and scripted opponents as random and scripted (what it trained against).
    pub fn acting(&self, role: &str) -> Acting {
        match self.policies.get(role) {
            Some(RolePolicy::Random) => Acting::Random,
            Some(RolePolicy::Scripted) => Acting::Scripted,
            Some(RolePolicy::Trained | RolePolicy::Frozen(_)) | None => Acting::Actor,
        }
    }
}

/// Reads `job.json` of a run directory (algorithm, seed, budget, policies, scenario file); a malformed
/// file is a [`UserError`] at its line and column.
pub fn read_job_record(dir: &Path) -> anyhow::Result<JobRecord> {
    let path = dir.join(super::JOB);
    let text = std::fs::read_to_string(&path).map_err(|e| {
        UserError::plain(format!("{}: not a run directory ({e})", dir.display()))
            .with_help("expected a directory `mrs train` wrote (holding job.json), or its checkpoint")
    })?;
    serde_json::from_str(&text)
        .map_err(|e| crate::diagnostic::json_error(&path, &text, &e, "job record").into())
}

/// The scenario file a run recorded, as `job.json` keeps it for a new run: absolute (canonicalized when
/// the run starts), so that `mrs eval`, `mrs render` and `mrs train --resume` find it from any directory.
/// A path that cannot be canonicalized (a run without a scenario file keeps an empty one) is kept as it
/// is.
pub fn recorded_scenario_path(source: &Path) -> PathBuf {
    std::fs::canonicalize(source).unwrap_or_else(|_| source.to_path_buf())
}

impl JobRecord {
    /// The scenario file of the run in `dir`, for `mrs eval`, `mrs render` and `mrs train --resume`: the
    /// path `job.json` kept, absolute in new runs; a relative one (older runs kept it as given) is tried
    /// as it was, relative to the current directory. A missing file is a [`UserError`] naming the run and
    /// the path, with `--scenario FILE` as the way out.
    pub fn scenario_file(&self, dir: &Path) -> Result<PathBuf, UserError> {
        let path = &self.scenario_path;
        let trained = dir.join(super::SCENARIO);
        let help = if trained.is_file() {
            format!(
                "pass --scenario FILE to name the scenario file (the scenario the run was trained on is \
                 kept, resolved, in {})",
                trained.display()
            )
        } else {
            "pass --scenario FILE to name the scenario file".to_string()
        };
        if path.as_os_str().is_empty() {
            return Err(UserError::plain(format!("{}: its job.json names no scenario file", dir.display()))
                .with_help(help));
        }
        if path.is_file() {
            return Ok(path.clone());
        }
        let relative = if path.is_absolute() {
            String::new()
        } else {
            let cwd = std::env::current_dir().map_or_else(|_| "?".into(), |d| d.display().to_string());
            format!(" (relative to the current directory, {cwd}: the run kept the path as it was given)")
        };
        Err(UserError::plain(format!(
            "{}: the run's scenario file {} was not found{relative}",
            dir.display(),
            path.display()
        ))
        .with_help(help))
    }
}

/// Loads the scenario of the run in `dir` for `mrs eval`, `mrs render` and `mrs train --resume`, the one
/// place they compute it: `given` (their `--scenario FILE`) when there is one, and then no run needs to
/// exist (`mrs eval - --scenario FILE` plays scripted sides alone); else the run's own file, read from
/// its `job.json` ([`JobRecord::scenario_file`]). The run's own file may have been edited since the run
/// was trained, so it is compared with the run's `scenario.json` ([`scenario_change`]) and a difference
/// is a warning on stderr, not an error; a scenario given on purpose is not compared.
pub fn load_run_scenario(dir: &Path, given: Option<&Path>) -> anyhow::Result<crate::scenario::ir::Scenario> {
    if let Some(file) = given {
        return Ok(crate::scenario::load(file)?);
    }
    let file = read_job_record(dir)?.scenario_file(dir)?;
    let scenario = crate::scenario::load(&file)?;
    if let Some(change) = scenario_change(dir, &scenario)? {
        eprintln!(
            "warning: scenario file changed since the run was trained: {} differs from {} ({change}); \
             using the file as it is now",
            file.display(),
            dir.join(super::SCENARIO).display()
        );
    }
    Ok(scenario)
}

/// How `scenario` differs from the resolved scenario the run in `dir` was trained on (its
/// `scenario.json`, written when the run started): the first differing field with both values, e.g.
/// `` `world.horizon`: 100 in the run, 200 now ``, or `None` when they are the same or the run has no
/// `scenario.json`. Both sides are compared as the same JSON serialization, read back from text (so
/// that `f32` values match as written); a field only one side holds (written by another `mrs` version:
/// the serialization writes every field, `None` as `null`) is not compared, and neither is the file's
/// own path, which the serialization leaves out. An unreadable `scenario.json` is a difference that says
/// so.
pub fn scenario_change(
    dir: &Path,
    scenario: &crate::scenario::ir::Scenario,
) -> anyhow::Result<Option<String>> {
    let path = dir.join(super::SCENARIO);
    let text = match std::fs::read_to_string(&path) {
        Ok(text) => text,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Ok(Some(format!("cannot read {}: {e}", path.display()))),
    };
    let trained: serde_json::Value = match serde_json::from_str(&text) {
        Ok(v) => v,
        Err(e) => return Ok(Some(format!("{} is not readable JSON: {e}", path.display()))),
    };
    let now: serde_json::Value = serde_json::from_str(&serde_json::to_string(scenario)?)?;
    Ok(first_difference(&trained, &now, "").map(|(at, was, is)| {
        let at = if at.is_empty() { "the whole scenario".to_string() } else { format!("`{at}`") };
        format!("{at}: {was} in the run, {is} now")
    }))
}

/// The first place (a dotted path, `[i]` for array items) where `now` differs from `trained`, with both
/// values as short JSON text; keys only one side has are skipped (see [`scenario_change`]).
fn first_difference(
    trained: &serde_json::Value,
    now: &serde_json::Value,
    at: &str,
) -> Option<(String, String, String)> {
    use serde_json::Value;
    let short = |v: &Value| {
        let text = v.to_string();
        if text.chars().count() > 60 {
            format!("{}…", text.chars().take(60).collect::<String>())
        } else {
            text
        }
    };
    let field = |key: &str| if at.is_empty() { key.to_string() } else { format!("{at}.{key}") };
    match (trained, now) {
        (Value::Object(a), Value::Object(b)) => {
            a.iter().find_map(|(k, va)| first_difference(va, b.get(k)?, &field(k)))
        }
        (Value::Array(a), Value::Array(b)) => {
            let mut items = a.iter().zip(b).enumerate();
            items.find_map(|(i, (va, vb))| first_difference(va, vb, &format!("{at}[{i}]"))).or_else(|| {
                (a.len() != b.len())
                    .then(|| (at.to_string(), format!("{} items", a.len()), format!("{} items", b.len())))
            })
        }
        _ => (trained != now).then(|| (at.to_string(), short(trained), short(now))),
    }
}

/// What a checkpoint records besides tensors: its `__metadata__`, one key per field with the field's JSON
/// as the value (docs/CHECKPOINTS.md); older checkpoints hold it as the JSON bytes of a `meta` tensor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CheckpointMeta {
    pub algo: Algo,
    /// Agent ids (`role#k`) in slot order.
    pub agents: Vec<String>,
    /// Role of each agent.
    pub roles: Vec<String>,
    /// Agent → network index (parameter sharing).
    pub group_of: Vec<usize>,
    pub obs_dim: usize,
    pub act_dim: usize,
    pub hidden: Vec<usize>,
    pub seed: u64,
    pub episodes: u64,
    pub env_steps: u64,
    pub update_rounds: u64,
    pub wall_s: f64,
    /// Env steps collected since the last update round.
    pub update_debt: u64,
    /// Environment resets so far (each reset uses a fresh seed derived from it).
    pub resets: u64,
    /// The trainer RNG: ChaCha8 seed, stream and word position.
    pub rng_seed: [u8; 32],
    pub rng_stream: u64,
    pub rng_word_pos: String,
    /// The checkpoint also holds the collection state (replay buffer, environments, pending transitions,
    /// episode accumulators) and resumes exactly; `false` in checkpoints written before it did.
    #[serde(default)]
    pub exact: bool,
    /// SHA-256 of every other tensor ([`super::tensor_digest`]), verified when the checkpoint is read;
    /// empty in checkpoints written before it was recorded.
    #[serde(default)]
    pub checksum: String,
    /// The env step at which the final actors were chosen among the snapshots (`select_teams`), so that
    /// reopening a finished run does not choose again; `None` before any choice.
    #[serde(default)]
    pub selected_at: Option<u64>,
}

impl CheckpointMeta {
    /// The meta as a checkpoint's `__metadata__`: one key per field, each value the field's JSON text.
    pub(crate) fn to_metadata(&self) -> anyhow::Result<super::Metadata> {
        let serde_json::Value::Object(fields) = serde_json::to_value(self)? else {
            anyhow::bail!("checkpoint meta is not a JSON object")
        };
        Ok(fields.into_iter().map(|(k, v)| (k, v.to_string())).collect())
    }

    /// The meta of a checkpoint read from `path`: from its `__metadata__`, or, in checkpoints written
    /// before the meta moved there, from the JSON bytes of its `meta` tensor.
    pub(crate) fn from_checkpoint(
        state: &HashMap<String, Tensor>,
        metadata: &super::Metadata,
        path: &Path,
    ) -> anyhow::Result<CheckpointMeta> {
        let damaged =
            |what: String| UserError::plain(format!("{}: damaged checkpoint: {what}", path.display()));
        let json = if metadata.is_empty() {
            let t = state.get("meta").ok_or_else(|| {
                UserError::plain(format!("{}: not an mrs checkpoint (no metadata)", path.display()))
            })?;
            let bytes: Vec<u8> = Vec::try_from(t).map_err(|e| damaged(format!("meta ({e})")))?;
            serde_json::from_slice(&bytes).map_err(|e| damaged(format!("unreadable meta ({e})")))?
        } else {
            let fields = metadata
                .iter()
                .map(|(k, v)| Ok((k.clone(), serde_json::from_str(v)?)))
                .collect::<Result<serde_json::Map<_, _>, serde_json::Error>>()
                .map_err(|e| damaged(format!("unreadable metadata ({e})")))?;
            serde_json::Value::Object(fields)
        };
        serde_json::from_value(json).map_err(|e| damaged(format!("unreadable meta ({e})")).into())
    }

    pub(crate) fn rng(&self) -> anyhow::Result<ChaCha8Rng> {
        let mut rng = ChaCha8Rng::from_seed(self.rng_seed);
        rng.set_stream(self.rng_stream);
        rng.set_word_pos(self.rng_word_pos.parse().context("checkpoint rng position")?);
        Ok(rng)
    }
}

/// Reads a checkpoint (file or run directory) and its meta.
pub fn load_checkpoint(path: &Path) -> anyhow::Result<(HashMap<String, Tensor>, CheckpointMeta)> {
    let file = super::checkpoint_of(path);
    if !file.exists() {
        return Err(UserError::plain(format!("{}: no checkpoint found", file.display())).into());
    }
    let (state, metadata) = super::read_checkpoint_with_metadata(&file)
        .map_err(|e| UserError::plain(format!("{}: not a readable checkpoint ({e:#})", file.display())))?;
    let meta = CheckpointMeta::from_checkpoint(&state, &metadata, &file)?;
    verify(&state, &meta, &file)?;
    Ok((state, meta))
}

/// Checks a checkpoint read from `file`: its checksum (when it records one) and that every float
/// tensor is finite. Either failure is a [`UserError`]: the file was damaged or edited.
fn verify(state: &HashMap<String, Tensor>, meta: &CheckpointMeta, file: &Path) -> anyhow::Result<()> {
    let damaged = |why: String| UserError::plain(format!("{}: damaged checkpoint: {why}", file.display()));
    if !meta.checksum.is_empty() {
        let digest =
            super::tensor_digest(state.iter().filter(|(k, _)| *k != "meta").map(|(k, t)| (k.as_str(), t)))?;
        if digest != meta.checksum {
            return Err(damaged("its tensors do not match the checksum it was written with".into()).into());
        }
    }
    let mut names: Vec<&String> = state.keys().collect();
    names.sort();
    for name in names {
        let t = &state[name];
        if matches!(t.kind(), tch::Kind::Float | tch::Kind::Double) && t.numel() > 0 {
            let finite = bool::try_from(t.isfinite().all())?;
            if !finite {
                return Err(damaged(format!("tensor `{name}` holds NaN or infinite values")).into());
            }
        }
    }
    Ok(())
}
