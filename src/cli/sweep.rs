//! `mrs sweep`: expands a sweep file into tasks and runs them on this machine (`--on local`, a pool of
//! child processes) or as a Slurm job array (`--on slurm`); `--task ID` runs one task, `--pairings`
//! the cross-play pairings (see [`crate::sweep`]).

use crate::diagnostic::UserError;
use crate::sweep::{self, local, slurm, task};
use std::path::PathBuf;

/// Where the tasks run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum On {
    /// Child processes on this machine (`--jobs` at a time).
    Local,
    /// A Slurm job array submitted with `sbatch` (`--jobs` array tasks at a time).
    Slurm,
}

/// Arguments of `mrs sweep`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The sweep file (RON), e.g. sweeps/fig8.ron.
    pub file: PathBuf,
    /// Where the tasks run.
    #[arg(long, value_enum, default_value_t = On::Local)]
    pub on: On,
    /// The sweep directory (a directory; default: runs/sweeps/<file stem>).
    #[arg(short = 'o', long)]
    pub out: Option<PathBuf>,
    /// Tasks running at once (local processes, or the Slurm array's `%` throttle).
    #[arg(long, default_value_t = 1)]
    pub jobs: usize,
    /// Run only this task (its index, e.g. $SLURM_ARRAY_TASK_ID, or its id), here, in this process.
    #[arg(long, conflicts_with = "pairings")]
    pub task: Option<String>,
    /// Only evaluate the cross-play pairings of the finished tasks and write the report.
    #[arg(long)]
    pub pairings: bool,
    /// Print the tasks (local) or the job scripts (slurm) instead of running or submitting anything.
    #[arg(long)]
    pub dry_run: bool,
    /// Scale every budget by this factor (a quick trial of a large sweep; part of the sweep directory's plan).
    #[arg(long, default_value_t = 1.0)]
    pub budget_scale: f64,
    /// cpu, cuda or cuda:N (default: cuda when the sweep asks for a GPU, else cpu).
    #[arg(long)]
    pub device: Option<String>,
    /// Hide progress bars.
    #[arg(long)]
    pub quiet: bool,
}

impl Args {
    pub fn run(self) -> anyhow::Result<()> {
        if !(self.budget_scale.is_finite() && self.budget_scale > 0.0) {
            return Err(UserError::plain(format!(
                "--budget-scale {}: expected a positive factor such as 0.1",
                self.budget_scale
            ))
            .into());
        }
        if self.jobs == 0 {
            return Err(UserError::plain("--jobs 0: at least one task must run at a time").into());
        }
        let parsed = sweep::parse(&self.file)?;
        let plan = sweep::expand::plan(&parsed, self.budget_scale);
        let out = self.out.clone().unwrap_or_else(|| {
            let stem =
                self.file.file_stem().map_or_else(|| "sweep".into(), |s| s.to_string_lossy().into_owned());
            PathBuf::from("runs").join("sweeps").join(crate::run::safe_component(&stem))
        });
        let device_name =
            self.device.clone().unwrap_or_else(|| if parsed.resources.gpu { "cuda" } else { "cpu" }.into());
        let mut extra = Vec::new();
        if self.budget_scale != 1.0 {
            extra.extend(["--budget-scale".to_string(), self.budget_scale.to_string()]);
        }
        if let Some(d) = &self.device {
            extra.extend(["--device".to_string(), d.clone()]);
        }
        let topts = |device| task::Options { out: out.clone(), device, progress: !self.quiet };

        if let Some(id) = &self.task {
            let t = task::find(&plan, id)?;
            if self.dry_run {
                println!("{} {} (cell {}, seed {})", t.index, t.id, t.cell, t.seed);
                return Ok(());
            }
            task::ensure_plan(&out, &plan)?;
            let device = crate::rl::parse_device(&device_name)?;
            eprintln!("task {} {}", t.index, t.id);
            let done = match task::run(&parsed, t, &topts(device))? {
                task::Outcome::Skipped(d) => {
                    println!("{}: already finished (task.json), skipped", t.id);
                    d
                }
                task::Outcome::Finished(d) => d,
            };
            for a in &done.arms {
                println!("{} {}: {} wins {}/{}", done.id, a.name, a.team, a.wins, a.rounds);
            }
            return Ok(());
        }
        if self.pairings {
            task::ensure_plan(&out, &plan)?;
            let device = crate::rl::parse_device(&device_name)?;
            return pairings_and_report(&parsed, &plan, &topts(device));
        }
        match (self.on, self.dry_run) {
            (On::Local, true) => {
                println!("{} tasks into {}:", plan.tasks.len(), out.display());
                for t in &plan.tasks {
                    println!("{} {}", t.index, t.id);
                }
                Ok(())
            }
            (On::Local, false) => {
                task::ensure_plan(&out, &plan)?;
                let device = crate::rl::parse_device(&device_name)?;
                let pool = local::Pool {
                    exe: std::env::current_exe()?,
                    file: self.file.clone(),
                    out: out.clone(),
                    jobs: self.jobs,
                    extra,
                    progress: !self.quiet,
                };
                let summary = pool.run(&plan)?;
                eprintln!(
                    "{} tasks: {} run, {} already finished, {} failed",
                    plan.tasks.len(),
                    summary.ran.len(),
                    summary.skipped.len(),
                    summary.failed.len()
                );
                for id in &summary.skipped {
                    println!("{id}: already finished, skipped");
                }
                if !summary.failed.is_empty() {
                    let lines: Vec<String> = summary
                        .failed
                        .iter()
                        .map(|(id, st, log)| format!("{id} ({st}; log {})", log.display()))
                        .collect();
                    anyhow::bail!(
                        "{} task(s) failed: {}; run the sweep again to resume them",
                        lines.len(),
                        lines.join(", ")
                    );
                }
                pairings_and_report(&parsed, &plan, &topts(device))
            }
            (On::Slurm, dry_run) => {
                let jobs = slurm::Jobs {
                    exe: std::env::current_exe()?,
                    file: slurm::absolute(&self.file)?,
                    out: slurm::absolute(&out)?,
                    workdir: std::env::current_dir()?,
                    throttle: self.jobs,
                    extra,
                };
                let r = &parsed.resources;
                if dry_run {
                    let dir = jobs.out.join(slurm::SCRIPTS);
                    let (a, p) = (dir.join("array.sbatch"), dir.join("pairings.sbatch"));
                    println!(
                        "# {} ({} tasks)\n{}",
                        a.display(),
                        plan.tasks.len(),
                        jobs.array_script(&plan, r)
                    );
                    println!("# {}\n{}", p.display(), jobs.pairings_script(&plan, r));
                    println!("# submitted with:");
                    for line in slurm::Jobs::submit_lines(&a, &p, slurm::ARRAY_JOB) {
                        println!("{line}");
                    }
                    return Ok(());
                }
                task::ensure_plan(&out, &plan)?;
                let (array, pairings) = jobs.submit(&plan, r)?;
                println!(
                    "submitted array job {array} ({} tasks) and pairings job {pairings}",
                    plan.tasks.len()
                );
                println!("report when done: mrs report --sweep {}", out.display());
                Ok(())
            }
        }
    }
}

/// Cross-play of the finished tasks, then the sweep report.
fn pairings_and_report(
    parsed: &sweep::Sweep,
    plan: &sweep::Plan,
    opts: &task::Options,
) -> anyhow::Result<()> {
    let p = task::pairings(parsed, plan, opts)?;
    if plan.cross_play {
        eprintln!("cross-play: {} pairings played, {} kept from before", p.played, p.kept);
    }
    if !p.missing.is_empty() {
        eprintln!("warning: {} task(s) unfinished: {}", p.missing.len(), p.missing.join(", "));
    }
    let (_, path) = crate::report::sweep::write(&opts.out)?;
    println!("{}", path.display());
    Ok(())
}
