//! `mrs curriculum`: runs (or resumes) a scenario curriculum and its baseline, then writes the report.

use crate::curriculum::{self, BudgetChoice};
use crate::rl::{Algo, ConfigFlags};
use std::path::PathBuf;

/// Arguments of `mrs curriculum`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The curriculum file (RON), e.g. curricula/a-scl.ron.
    pub file: PathBuf,
    /// Scale every stage's budget (and the baseline's) by this factor, or `paper` for the paper's
    /// budgets (20,000 episodes per stage, Sect. 6.2).
    #[arg(long, default_value = "1")]
    pub budget: BudgetChoice,
    /// Train only these seeds (default: the file's `seeds`), e.g. `--seeds 1,2`. Each stage's evaluation
    /// rounds are played from its seed mixed with a fixed constant, apart from its training episodes.
    #[arg(long, value_delimiter = ',')]
    pub seeds: Vec<u64>,
    /// The curriculum run directory (a directory; default: runs/<name>__<algo>__<time>).
    #[arg(short = 'o', long)]
    pub out: Option<PathBuf>,
    /// Resume the curriculum run in this directory: finished stages are skipped, the running one resumed.
    #[arg(long, conflicts_with = "out")]
    pub resume: Option<PathBuf>,
    #[arg(long, value_enum, default_value_t = Algo::Maddpg)]
    pub algo: Algo,
    /// `cpu`, `cuda` or `cuda:N`.
    #[arg(long, default_value = "cpu")]
    pub device: String,
    /// Hide the progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Chains trained side by side (per seed: the stages in order, and the baseline; each followed by
    /// its best response). Default: one per core. Results are the same for any value.
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Logs for other tools in every run directory, comma-separated: `tensorboard` and/or `csv`.
    #[arg(long, value_enum, value_delimiter = ',')]
    pub log: Vec<crate::run::log::LogFormat>,
    /// Trainer settings for every stage; they beat the curriculum file's `trainer` overrides.
    #[command(flatten)]
    pub config: Box<ConfigFlags>,
}

impl Args {
    pub fn run(self) -> anyhow::Result<()> {
        let mut parsed = curriculum::parse(&self.file)?.with_budget(self.budget);
        if !self.seeds.is_empty() {
            parsed.seeds = self.seeds.clone();
        }
        let resolved = curriculum::resolve(parsed)?;
        let device = crate::rl::parse_device(&self.device)?;
        let run_dir = match (&self.resume, &self.out) {
            (Some(dir), _) => dir.clone(),
            (None, Some(dir)) => dir.clone(),
            (None, None) => {
                let name = crate::run::safe_component(&resolved.curriculum.name);
                let secs = std::time::SystemTime::now()
                    .duration_since(std::time::UNIX_EPOCH)
                    .map_or(0, |d| d.as_secs());
                let base = PathBuf::from("runs").join(format!(
                    "{name}__{}__{}",
                    self.algo.name(),
                    crate::run::utc_stamp(secs)
                ));
                crate::run::create_run_dir(&base)?
            }
        };
        if self.resume.is_none() && run_dir.join(crate::run::curriculum::MANIFEST).exists() {
            return Err(crate::diagnostic::UserError::plain(format!(
                "{} already holds a curriculum run; continue it with --resume {0}",
                run_dir.display()
            ))
            .into());
        }
        if let Some(dir) = &self.resume
            && !dir.join(crate::run::curriculum::MANIFEST).exists()
        {
            return Err(crate::diagnostic::UserError::plain(format!(
                "{}: no curriculum run to resume (no {})",
                dir.display(),
                crate::run::curriculum::MANIFEST
            ))
            .into());
        }
        eprintln!("{}", resolved.describe());
        eprintln!("curriculum run directory: {}", run_dir.display());
        let opts = curriculum::run::Options {
            run_dir,
            algo: self.algo,
            device,
            progress: !self.quiet,
            abort_after_steps: None,
            flags: *self.config,
            log: self.log.clone(),
            jobs: self.jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())),
        };
        let report = curriculum::run::run(&resolved, &opts)?;
        println!("{}", report.display());
        Ok(())
    }
}
