//! `--on local`: a bounded pool of child processes of this same binary, each running one task
//! (`mrs sweep FILE --out DIR --task INDEX`), with its output in `DIR/logs/<task id>.log`. Finished
//! tasks (`task.json`) are not started again; a task whose process was killed resumes from its
//! checkpoint when the sweep is run again.

use super::{Plan, PlanTask, TaskDone};
use crate::run::sweep::{LOGS, task_dir};
use anyhow::{Context, Result};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::Duration;

/// How the pool runs tasks.
#[derive(Debug, Clone)]
pub struct Pool {
    /// The program to run (`std::env::current_exe()`).
    pub exe: PathBuf,
    /// The sweep file and directory, as the children get them.
    pub file: PathBuf,
    pub out: PathBuf,
    /// Tasks run at once (at least 1).
    pub jobs: usize,
    /// Further arguments of every child (`--budget-scale`, `--device`).
    pub extra: Vec<String>,
    /// Draw an indicatif progress bar (hidden anyway when stderr is not a terminal).
    pub progress: bool,
}

/// What [`run`] did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Summary {
    /// Tasks run (started or resumed) now.
    pub ran: Vec<String>,
    /// Tasks that had finished before.
    pub skipped: Vec<String>,
    /// Tasks whose process failed: id, exit status and log file.
    pub failed: Vec<(String, String, PathBuf)>,
}

/// The log file of a task.
pub fn log_path(out: &Path, task: &PlanTask) -> PathBuf {
    out.join(LOGS).join(format!("{}.log", task.id))
}

impl Pool {
    /// The child process command of one task.
    pub fn command(&self, task: &PlanTask) -> Command {
        let mut c = Command::new(&self.exe);
        c.arg("sweep").arg(&self.file).arg("--out").arg(&self.out).arg("--task").arg(task.index.to_string());
        c.args(&self.extra);
        c
    }

    /// Runs every unfinished task of `plan`, at most [`Pool::jobs`] at a time, and waits for all.
    pub fn run(&self, plan: &Plan) -> Result<Summary> {
        let mut summary = Summary::default();
        let mut queue: Vec<&PlanTask> = Vec::new();
        for t in &plan.tasks {
            if TaskDone::read(&task_dir(&self.out, t))?.is_some() {
                summary.skipped.push(t.id.clone());
            } else {
                queue.push(t);
            }
        }
        std::fs::create_dir_all(self.out.join(LOGS))?;
        let bar = crate::run::progress::Progress::new(self.progress, plan.tasks.len() as u64, "tasks");
        let mut done = summary.skipped.len() as u64;
        let status_line = |running: &[(&PlanTask, Child)], failed: usize| {
            let ids: Vec<&str> = running.iter().map(|(t, _)| t.id.as_str()).collect();
            format!("{failed} failed · running {}", ids.join(", "))
        };
        let mut running: Vec<(&PlanTask, Child)> = Vec::new();
        let mut next = queue.into_iter();
        loop {
            while running.len() < self.jobs.max(1) {
                let Some(t) = next.next() else { break };
                let log = log_path(&self.out, t);
                let file = std::fs::OpenOptions::new()
                    .create(true)
                    .append(true)
                    .open(&log)
                    .with_context(|| format!("opening {}", log.display()))?;
                let child = self
                    .command(t)
                    .stdin(Stdio::null())
                    .stdout(file.try_clone()?)
                    .stderr(file)
                    .spawn()
                    .with_context(|| format!("starting {}", self.exe.display()))?;
                running.push((t, child));
                bar.set(done, status_line(&running, summary.failed.len()));
            }
            if running.is_empty() {
                break;
            }
            let mut finished: Option<(usize, ExitStatus)> = None;
            for (k, (_, child)) in running.iter_mut().enumerate() {
                if let Some(status) = child.try_wait()? {
                    finished = Some((k, status));
                    break;
                }
            }
            let Some((k, status)) = finished else {
                bar.set(done, status_line(&running, summary.failed.len()));
                std::thread::sleep(Duration::from_millis(50));
                continue;
            };
            let (t, _) = running.swap_remove(k);
            if status.success() {
                summary.ran.push(t.id.clone());
            } else {
                summary.failed.push((t.id.clone(), status.to_string(), log_path(&self.out, t)));
            }
            done += 1;
            bar.set(done, status_line(&running, summary.failed.len()));
        }
        bar.finish(&format!(
            "{} ran, {} failed, {} skipped",
            summary.ran.len(),
            summary.failed.len(),
            summary.skipped.len()
        ));
        Ok(summary)
    }
}
