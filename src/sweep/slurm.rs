//! `--on slurm`: one `sbatch --array=0-(K-1)%T` script whose array task `i` runs
//! `mrs sweep FILE --out DIR --task i` (per-task resources from the sweep file, one log per task under
//! `DIR/logs/`, `--requeue` so a preempted task starts again and resumes from its checkpoint), and a
//! second job, submitted with `--dependency=afterany:<array job>`, that evaluates the cross-play
//! pairings and writes the report (`mrs sweep FILE --out DIR --pairings`).

use super::{Plan, Resources};
use crate::diagnostic::UserError;
use crate::run::sweep::LOGS;
use anyhow::{Context, Result};
use std::path::{Path, PathBuf};
use std::process::Command;

/// Directory of the written job scripts inside a sweep directory.
pub const SCRIPTS: &str = "slurm";
/// Placeholder of the array job's id in the printed (dry-run) dependency.
pub const ARRAY_JOB: &str = "<ARRAY_JOB_ID>";

/// What the job scripts run.
#[derive(Debug, Clone)]
pub struct Jobs {
    /// The `mrs` binary, the sweep file, the sweep directory (absolute: jobs run elsewhere) and the
    /// directory jobs start in.
    pub exe: PathBuf,
    pub file: PathBuf,
    pub out: PathBuf,
    pub workdir: PathBuf,
    /// Array tasks running at once (the `%` throttle).
    pub throttle: usize,
    /// Further arguments of every `mrs sweep` run (`--budget-scale`, `--device`).
    pub extra: Vec<String>,
}

/// `s` quoted for a POSIX shell.
pub fn quote(s: &str) -> String {
    if !s.is_empty() && s.bytes().all(|b| b.is_ascii_alphanumeric() || b"/._-=:,+%".contains(&b)) {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', r"'\''"))
    }
}

fn path(p: &Path) -> String {
    quote(&p.display().to_string())
}

impl Jobs {
    fn header(&self, name: &str, r: &Resources, gpu: bool) -> String {
        let mut s = String::from("#!/bin/bash\n");
        s.push_str(&format!("#SBATCH --job-name={}\n", quote(name)));
        s.push_str(&format!("#SBATCH --chdir={}\n", path(&self.workdir)));
        s.push_str(&format!("#SBATCH --cpus-per-task={}\n", r.cpus));
        s.push_str(&format!("#SBATCH --mem={}\n", r.mem));
        s.push_str(&format!("#SBATCH --time={}\n", r.time));
        if gpu {
            s.push_str("#SBATCH --gres=gpu:1\n");
        }
        s
    }

    fn mrs(&self, tail: &str) -> String {
        let mut words =
            vec![path(&self.exe), "sweep".into(), path(&self.file), "--out".into(), path(&self.out)];
        words.extend(self.extra.iter().map(|a| quote(a)));
        format!("{} {tail}", words.join(" "))
    }

    /// The array job's script: one array task per plan task.
    pub fn array_script(&self, plan: &Plan, r: &Resources) -> String {
        let logs = self.out.join(LOGS);
        let mut s = self.header(&format!("mrs-{}", plan.name), r, r.gpu);
        let last = plan.tasks.len().saturating_sub(1);
        s.push_str(&format!("#SBATCH --array=0-{last}%{}\n", self.throttle.max(1)));
        s.push_str(&format!("#SBATCH --output={}\n", path(&logs.join("task-%a.log"))));
        s.push_str("#SBATCH --open-mode=append\n#SBATCH --requeue\n");
        s.push_str("set -euo pipefail\n");
        s.push_str(&format!("exec {}\n", self.mrs("--task \"$SLURM_ARRAY_TASK_ID\"")));
        s
    }

    /// The pairings job's script (cross-play once every array task ended, then the report).
    pub fn pairings_script(&self, plan: &Plan, r: &Resources) -> String {
        let logs = self.out.join(LOGS);
        let mut s = self.header(&format!("mrs-{}-pairings", plan.name), r, r.gpu);
        s.push_str(&format!("#SBATCH --output={}\n", path(&logs.join("pairings.log"))));
        s.push_str("#SBATCH --open-mode=append\n");
        s.push_str("set -euo pipefail\n");
        s.push_str(&format!("exec {}\n", self.mrs("--pairings")));
        s
    }

    /// The `sbatch` command lines that submit the two scripts (`array` and `pairings` paths), the
    /// second depending on the first's job id.
    pub fn submit_lines(array: &Path, pairings: &Path, array_id: &str) -> [String; 2] {
        [
            format!("sbatch --parsable {}", path(array)),
            format!("sbatch --parsable --dependency=afterany:{array_id} {}", path(pairings)),
        ]
    }

    /// Writes both scripts under `DIR/slurm/` and submits them; returns the two job ids.
    pub fn submit(&self, plan: &Plan, r: &Resources) -> Result<(String, String)> {
        let dir = self.out.join(SCRIPTS);
        std::fs::create_dir_all(&dir)?;
        std::fs::create_dir_all(self.out.join(LOGS))?;
        let array = dir.join("array.sbatch");
        let pairings = dir.join("pairings.sbatch");
        crate::run::write_atomic(&array, self.array_script(plan, r).as_bytes())?;
        crate::run::write_atomic(&pairings, self.pairings_script(plan, r).as_bytes())?;
        let array_id = sbatch(&["--parsable".into(), array.display().to_string()])?;
        let pairings_id = sbatch(&[
            "--parsable".into(),
            format!("--dependency=afterany:{array_id}"),
            pairings.display().to_string(),
        ])?;
        Ok((array_id, pairings_id))
    }
}

/// Runs `sbatch ARGS` and returns the job id it printed (`--parsable`: `ID` or `ID;CLUSTER`).
fn sbatch(args: &[String]) -> Result<String> {
    let out = Command::new("sbatch").args(args).output().map_err(|e| {
        UserError::plain(format!("cannot run sbatch ({e}): is Slurm installed on this machine?"))
            .with_help("`mrs sweep FILE --on slurm --dry-run` prints the job scripts instead")
    })?;
    let stdout = String::from_utf8_lossy(&out.stdout);
    if !out.status.success() {
        anyhow::bail!(
            "sbatch {} failed ({}): {}",
            args.join(" "),
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    let id = stdout.trim().split(';').next().unwrap_or("").trim().to_string();
    anyhow::ensure!(
        !id.is_empty() && id.bytes().all(|b| b.is_ascii_digit()),
        "sbatch printed no job id: {:?}",
        stdout.trim()
    );
    Ok(id)
}

/// The absolute form of `p` (against the current directory), for scripts that run elsewhere.
pub fn absolute(p: &Path) -> Result<PathBuf> {
    std::path::absolute(p).with_context(|| format!("the absolute path of {}", p.display()))
}
