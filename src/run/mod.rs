//! Run directories: resolved scenario and config, metrics, atomic checkpoints, resume.
//!
//! CONTRACT (metrics): a run directory holds `metrics.jsonl`, one [`EpisodeRecord`] per line, appended
//! as episodes finish. Reports (`mrs report`) are computed from these records alone.
//!
//! Layout of `runs/<scenario>__<algo>__<seed>__<time>/`:
//! `scenario.json` (the resolved scenario), `config.ron` (the trainer [`crate::rl::Config`]),
//! `job.json` (algorithm, seed, budget, role policies, the scenario file's absolute path; the mrs version,
//! git commit and command line that started it), `metrics.jsonl`,
//! `checkpoint.safetensors` (the latest checkpoint, replaced atomically), `run.lock` (held by the process
//! training the run) and, once `mrs eval --save` has run, `evals.json` (evaluation results); with
//! `--log tensorboard,csv`, TensorBoard event files and `scalars.csv` ([`log`]).
//!
//! New run directories are created exclusively ([`create_run_dir`]: a suffix when two runs start in the
//! same second), scenario names become one safe file-name component ([`safe_component`]), and a write
//! that fails leaves no temporary file.

pub mod budget;
pub mod curriculum;
pub mod log;
pub mod progress;
pub mod record;
pub mod stop;
pub mod sweep;

pub use budget::Budget;
pub use record::{Algo, CheckpointMeta, JobRecord, RolePolicy};

use anyhow::Context;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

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

/// File names inside a run directory.
pub const METRICS: &str = "metrics.jsonl";
pub const CONFIG: &str = "config.ron";
pub const SCENARIO: &str = "scenario.json";
pub const JOB: &str = "job.json";
pub const CHECKPOINT: &str = "checkpoint.safetensors";
/// Evaluation results kept by `mrs eval --save` (a JSON array of [`crate::rl::eval::SavedEval`]).
pub const EVALS: &str = "evals.json";

/// How a run's final actors were chosen among its snapshots (`select_teams`; a JSON array of
/// [`crate::rl::pool::Selection`]).
pub const SELECTION: &str = "selection.json";

/// Lock file of a run directory, held (`flock`) by the one process training or resuming it.
pub const LOCK: &str = "run.lock";

/// `runs/<scenario>__<algo>__<seed>__<time>` under `root`, `time` as UTC `YYYYMMDDTHHMMSSZ`; the
/// scenario name made a safe file-name component ([`safe_component`]).
pub fn run_dir_name(root: &Path, scenario: &str, algo: &str, seed: u64) -> PathBuf {
    let secs = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs());
    root.join(format!("{}__{algo}__{seed}__{}", safe_component(scenario), utc_stamp(secs)))
}

/// `name` as one safe file-name component: ASCII letters, digits, `-`, `_` and `.` kept, anything else
/// (`/`, `\`, spaces, control characters, non-ASCII) replaced by `_`, leading dots replaced too (no
/// `..`, no hidden files), at most 100 bytes; never empty. Joined under a directory it stays there.
pub fn safe_component(name: &str) -> String {
    let mut out: String = name
        .chars()
        .take(100)
        .map(|c| if c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.') { c } else { '_' })
        .collect();
    let dots = out.len() - out.trim_start_matches('.').len();
    out.replace_range(..dots, &"_".repeat(dots));
    if out.is_empty() { "_".into() } else { out }
}

/// Creates `base` as a new directory atomically (its parent first); when another run already has
/// that name (two runs started in the same second), `base-2`, `base-3`, ... instead. Returns the
/// directory created, which no other process created.
pub fn create_run_dir(base: &Path) -> anyhow::Result<PathBuf> {
    if let Some(parent) = base.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).with_context(|| format!("creating {}", parent.display()))?;
    }
    let name = base.file_name().map_or_else(|| "run".into(), |n| n.to_string_lossy().into_owned());
    for k in 1..=1000u32 {
        let dir = if k == 1 { base.to_path_buf() } else { base.with_file_name(format!("{name}-{k}")) };
        match std::fs::create_dir(&dir) {
            Ok(()) => return Ok(dir),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(e).with_context(|| format!("creating {}", dir.display())),
        }
    }
    anyhow::bail!("{}: 1000 run directories of this name exist already", base.display())
}

/// The lock on a run directory; released when dropped (or when the process dies, killed or not).
#[derive(Debug)]
pub struct RunLock {
    _file: std::fs::File,
}

/// Locks run directory `dir` for this process (an exclusive `flock` on `dir/run.lock`, which records
/// the holder's pid). A directory another live process trains or resumes is a [`crate::diagnostic::UserError`].
pub fn lock_run_dir(dir: &Path) -> anyhow::Result<RunLock> {
    let path = dir.join(LOCK);
    let mut file = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .read(true)
        .write(true)
        .open(&path)
        .with_context(|| format!("opening {}", path.display()))?;
    match file.try_lock() {
        Ok(()) => {}
        Err(std::fs::TryLockError::WouldBlock) => {
            let holder = std::fs::read_to_string(&path).unwrap_or_default();
            let holder = holder.trim();
            let by = if holder.is_empty() { String::new() } else { format!(" (pid {holder})") };
            return Err(crate::diagnostic::UserError::plain(format!(
                "{}: another mrs process{by} is training or resuming this run directory",
                dir.display()
            ))
            .with_help("wait for it to finish, or train into another directory")
            .into());
        }
        Err(std::fs::TryLockError::Error(e)) => {
            return Err(e).with_context(|| format!("locking {}", path.display()));
        }
    }
    file.set_len(0)?;
    write!(file, "{}", std::process::id())?;
    // Temporary files a killed writer left behind: no one else writes here while the lock is held.
    for entry in std::fs::read_dir(dir)?.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        if name.starts_with('.') && name.ends_with(".tmp") && entry.path().is_file() {
            let _ = std::fs::remove_file(entry.path());
        }
    }
    Ok(RunLock { _file: file })
}

/// `YYYYMMDDTHHMMSSZ` for seconds since the Unix epoch (civil-from-days, proleptic Gregorian).
pub fn utc_stamp(secs: u64) -> String {
    let days = (secs / 86_400) as i64;
    let rem = secs % 86_400;
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!("{y:04}{m:02}{d:02}T{:02}{:02}{:02}Z", rem / 3600, rem % 3600 / 60, rem % 60)
}

/// Writes `bytes` to `path` atomically: a temporary file in the same directory, synced, then renamed.
/// Writes `bytes` to `path` atomically: a temporary file in the same directory, synced, then renamed.
/// A write that fails removes its temporary file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    let tmp = temp_path(path);
    let written = (|| {
        let mut f = std::fs::File::create(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
        f.write_all(bytes).with_context(|| format!("writing {}", tmp.display()))?;
        f.sync_all().with_context(|| format!("syncing {}", tmp.display()))?;
        std::fs::rename(&tmp, path)
            .with_context(|| format!("renaming {} to {}", tmp.display(), path.display()))
    })();
    if written.is_err() && tmp.is_file() {
        let _ = std::fs::remove_file(&tmp);
    }
    written
}

/// The temporary sibling a file is written to before its atomic rename.
pub fn temp_path(path: &Path) -> PathBuf {
    let name = path.file_name().map_or_else(|| "file".into(), |n| n.to_string_lossy().into_owned());
    path.with_file_name(format!(".{name}.tmp"))
}

/// The `__metadata__` of a checkpoint: safetensors' own string → string header map.
pub type Metadata = std::collections::HashMap<String, String>;

/// Writes named tensors as `.safetensors` atomically (temp file + rename), so a kill mid-write leaves
/// the previous checkpoint intact, with `metadata` as the file's `__metadata__` (none when empty). A
/// write that fails removes its temporary file.
pub fn write_checkpoint(
    path: &Path,
    tensors: &[(String, tch::Tensor)],
    metadata: &Metadata,
) -> anyhow::Result<()> {
    let tmp = temp_path(path);
    let written = (|| {
        let views = tensors
            .iter()
            .map(|(name, t)| Ok((name.as_str(), Bytes::of(t)?)))
            .collect::<anyhow::Result<Vec<_>>>()?;
        let info = (!metadata.is_empty()).then(|| metadata.clone());
        safetensors::serialize_to_file(views, &info, &tmp)
            .with_context(|| format!("writing {}", tmp.display()))?;
        std::fs::File::open(&tmp)?.sync_all()?;
        std::fs::rename(&tmp, path)
            .with_context(|| format!("renaming {} to {}", tmp.display(), path.display()))
    })();
    if written.is_err() && tmp.is_file() {
        let _ = std::fs::remove_file(&tmp);
    }
    written
}

/// One tensor as safetensors stores it: dtype, shape and its elements' little-endian bytes.
struct Bytes {
    dtype: safetensors::Dtype,
    shape: Vec<usize>,
    data: Vec<u8>,
}

impl Bytes {
    fn of(t: &tch::Tensor) -> anyhow::Result<Bytes> {
        let dtype = safetensors::Dtype::try_from(t.kind())?;
        Ok(Bytes { dtype, shape: t.size().iter().map(|&d| d as usize).collect(), data: tensor_bytes(t)? })
    }
}

impl safetensors::View for Bytes {
    fn dtype(&self) -> safetensors::Dtype {
        self.dtype
    }
    fn shape(&self) -> &[usize] {
        &self.shape
    }
    fn data(&self) -> std::borrow::Cow<'_, [u8]> {
        std::borrow::Cow::Borrowed(&self.data)
    }
    fn data_len(&self) -> usize {
        self.data.len()
    }
}

/// A tensor's elements in row-major order as little-endian bytes, copied to the CPU.
fn tensor_bytes(t: &tch::Tensor) -> anyhow::Result<Vec<u8>> {
    let flat = t.to_device(tch::Device::Cpu).contiguous().reshape([-1]);
    if flat.numel() == 0 {
        return Ok(Vec::new());
    }
    Ok(Vec::<u8>::try_from(&flat.view_dtype(tch::Kind::Uint8))?)
}

/// SHA-256 (hex) over `tensors` in name order: each name, dtype, shape and little-endian bytes. A
/// checkpoint records it in its meta and is verified against it when read.
pub fn tensor_digest<'a>(
    tensors: impl IntoIterator<Item = (&'a str, &'a tch::Tensor)>,
) -> anyhow::Result<String> {
    use sha2::{Digest, Sha256};
    let mut sorted: Vec<(&str, &tch::Tensor)> = tensors.into_iter().collect();
    sorted.sort_by(|a, b| a.0.cmp(b.0));
    let mut h = Sha256::new();
    for (name, t) in sorted {
        h.update((name.len() as u64).to_le_bytes());
        h.update(name.as_bytes());
        h.update(format!("{:?}{:?}", t.kind(), t.size()).as_bytes());
        let bytes = tensor_bytes(t)?;
        h.update((bytes.len() as u64).to_le_bytes());
        h.update(&bytes);
    }
    Ok(h.finalize().iter().map(|b| format!("{b:02x}")).collect())
}

/// Reads a `.safetensors` checkpoint into a name → tensor map.
pub fn read_checkpoint(path: &Path) -> anyhow::Result<std::collections::HashMap<String, tch::Tensor>> {
    Ok(read_checkpoint_with_metadata(path)?.0)
}

/// Reads a `.safetensors` checkpoint: its tensors by name and its `__metadata__` (empty when it has none,
/// as checkpoints written before the metadata moved there).
pub fn read_checkpoint_with_metadata(
    path: &Path,
) -> anyhow::Result<(std::collections::HashMap<String, tch::Tensor>, Metadata)> {
    let context = || format!("reading checkpoint {}", path.display());
    let bytes = std::fs::read(path).with_context(context)?;
    let (_, header) = safetensors::SafeTensors::read_metadata(&bytes).with_context(context)?;
    let file = safetensors::SafeTensors::deserialize(&bytes).with_context(context)?;
    let tensors = file
        .tensors()
        .into_iter()
        .map(|(name, view)| Ok((name, tch::Tensor::try_from(view)?)))
        .collect::<anyhow::Result<_>>()
        .with_context(context)?;
    Ok((tensors, header.metadata().clone().unwrap_or_default()))
}

/// Appends records to `metrics.jsonl`, one JSON object per line.
pub fn append_metrics(dir: &Path, records: &[EpisodeRecord]) -> anyhow::Result<()> {
    if records.is_empty() {
        return Ok(());
    }
    let path = dir.join(METRICS);
    let mut f = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&path)
        .with_context(|| format!("opening {}", path.display()))?;
    let mut text = String::new();
    for r in records {
        let finite =
            r.wall_s.is_finite() && r.returns.values().chain(r.term_returns.values()).all(|v| v.is_finite());
        anyhow::ensure!(
            finite,
            "episode {} has a return that is not a finite number; not written",
            r.episode
        );
        text.push_str(&serde_json::to_string(r)?);
        text.push('\n');
    }
    f.write_all(text.as_bytes())?;
    Ok(())
}

/// The records of a JSON-lines file of [`EpisodeRecord`]s, as [`load_records`] found them.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Records {
    pub records: Vec<EpisodeRecord>,
    /// The 1-based line number of a truncated last line that was skipped (a run killed mid-write).
    pub torn_line: Option<usize>,
}

/// Parses a JSON-lines file of [`EpisodeRecord`]s (`metrics.jsonl`, `eval_rounds.jsonl`): the one place that
/// decides what a damaged file means. A missing file is no records; blank lines are skipped. A last
/// line that does not parse and lacks its newline is a write cut short by a kill: it is skipped and
/// reported in [`Records::torn_line`]. Any other line that does not parse is an error naming
/// `file:line:column`.
pub fn load_records(path: &Path) -> anyhow::Result<Records> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Records::default()),
        Err(e) => return Err(e).with_context(|| format!("cannot read {}", path.display())),
    };
    let lines: Vec<&str> = text.lines().collect();
    let mut out = Records { records: Vec::with_capacity(lines.len()), torn_line: None };
    for (i, line) in lines.iter().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        match serde_json::from_str(line) {
            Ok(r) => out.records.push(r),
            Err(_) if i + 1 == lines.len() && !text.ends_with('\n') => out.torn_line = Some(i + 1),
            Err(e) => {
                // serde_json appends " at line 1 column N"; the position is given in front instead.
                let what = e.to_string();
                let what = what.rsplit_once(" at line ").map_or(what.as_str(), |(w, _)| w).to_string();
                return Err(crate::diagnostic::UserError::plain(format!(
                    "{}:{}:{}: malformed episode record: {what}",
                    path.display(),
                    i + 1,
                    e.column().max(1)
                ))
                .with_help("each line must be one JSON episode record as `mrs train` writes it")
                .into());
            }
        }
    }
    Ok(out)
}

/// [`load_records`], warning on stderr about a skipped truncated last line.
pub fn read_records(path: &Path) -> anyhow::Result<Vec<EpisodeRecord>> {
    let r = load_records(path)?;
    if let Some(line) = r.torn_line {
        eprintln!(
            "warning: {}:{line}: skipped a truncated last line (the run was killed while writing it)",
            path.display()
        );
    }
    Ok(r.records)
}

/// Every record of a run's `metrics.jsonl` ([`read_records`]).
pub fn read_metrics(dir: &Path) -> anyhow::Result<Vec<EpisodeRecord>> {
    read_records(&dir.join(METRICS))
}

/// Keeps only the records up to episode `episodes` (what the last checkpoint covers), rewriting the file
/// atomically; records a killed run wrote after its last checkpoint would otherwise be counted twice.
pub fn truncate_metrics(dir: &Path, episodes: u64) -> anyhow::Result<()> {
    let kept: Vec<EpisodeRecord> = read_metrics(dir)?.into_iter().filter(|r| r.episode <= episodes).collect();
    let mut text = String::new();
    for r in &kept {
        text.push_str(&serde_json::to_string(r)?);
        text.push('\n');
    }
    write_atomic(&dir.join(METRICS), text.as_bytes())
}

/// The run directory a path names: the directory itself, or the one holding a checkpoint file.
pub fn run_dir_of(path: &Path) -> PathBuf {
    if path.is_dir() { path.to_path_buf() } else { path.parent().unwrap_or(Path::new(".")).to_path_buf() }
}

/// The checkpoint a path names: a run directory's latest checkpoint, or the file itself.
pub fn checkpoint_of(path: &Path) -> PathBuf {
    if path.is_dir() { path.join(CHECKPOINT) } else { path.to_path_buf() }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn utc_stamps() {
        assert_eq!(utc_stamp(0), "19700101T000000Z");
        assert_eq!(utc_stamp(951_782_400), "20000229T000000Z");
        assert_eq!(utc_stamp(1_796_936_096), "20261210T205456Z");
    }
}
