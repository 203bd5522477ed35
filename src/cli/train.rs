//! `mrs train`: MADDPG or DDPG on a scenario, into a run directory (see [`crate::rl`] and [`crate::run`]).

use crate::diagnostic::UserError;
use crate::rl::{Algo, Budget, Config, ConfigFlags, InitFrom, RolePolicy, TrainJob};
use std::collections::BTreeMap;
use std::path::PathBuf;

/// Arguments of `mrs train`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Scenario file (RON). Optional with --resume (the run's own is used: the one its `job.json`
    /// names).
    pub scenario: Option<PathBuf>,
    /// With --resume: the scenario file to resume on instead of the run's own, as `mrs eval --scenario`
    /// (the same as giving SCENARIO).
    #[arg(long = "scenario", value_name = "FILE", requires = "resume", conflicts_with = "scenario")]
    pub scenario_file: Option<PathBuf>,
    /// Algorithm: MADDPG (centralised critics) or DDPG (own observation and action only).
    #[arg(long, value_enum, default_value_t = Algo::Maddpg)]
    pub algo: Algo,
    /// Budget in finished episodes (over all environments).
    #[arg(long, conflicts_with = "steps")]
    pub episodes: Option<u64>,
    /// Budget in env steps (summed over all environments). Default: 60000 steps.
    #[arg(long)]
    pub steps: Option<u64>,
    /// Seed of networks, exploration, sampling and environments (default 0; `mrs eval` plays from
    /// 12345, so that evaluation rounds are not the episodes trained on).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// RON file of trainer hyperparameters (fields of `Config`; flags below override it).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Initialise from a previous run (run directory or checkpoint); agents matched by id.
    #[arg(long)]
    pub init: Option<PathBuf>,
    /// Continue a (killed) run from its last checkpoint.
    #[arg(long, conflicts_with_all = ["init", "config"])]
    pub resume: Option<PathBuf>,
    /// cpu, cuda or cuda:N.
    #[arg(long, default_value = "cpu")]
    pub device: String,
    /// A role's policy: ROLE=trained|random|scripted|RUN_DIR (frozen). Repeatable.
    #[arg(long = "policy", value_name = "ROLE=SRC")]
    pub policies: Vec<String>,
    /// The parent directory in which a new run directory `<scenario>__<algo>__<seed>__<time>` is made
    /// when `--out` is not given (each created exclusively: `-2`, `-3`, ... appended when another run
    /// took the name).
    #[arg(long, default_value = "runs")]
    pub runs: PathBuf,
    /// The run directory itself (a directory), instead of a new one under --runs; it must not hold a run
    /// already.
    #[arg(short = 'o', long, alias = "run-dir", conflicts_with_all = ["resume", "runs"])]
    pub out: Option<PathBuf>,
    #[command(flatten)]
    pub overrides: Box<ConfigFlags>,
    /// Logs for other tools, comma-separated: `tensorboard` (event files in the run directory, for
    /// `tensorboard --logdir runs/`) and/or `csv` (`scalars.csv`). A resume keeps the run's own.
    #[arg(long, value_enum, value_delimiter = ',')]
    pub log: Vec<crate::run::log::LogFormat>,
    /// No progress output.
    #[arg(long)]
    pub quiet: bool,
}

impl Args {
    pub fn run(self) -> anyhow::Result<()> {
        let device = crate::rl::parse_device(&self.device)?;
        let mut policies = BTreeMap::new();
        for p in &self.policies {
            let (role, src) = p.split_once('=').ok_or_else(|| {
                UserError::plain(format!("--policy `{p}`: expected ROLE=trained|random|scripted|RUN_DIR"))
            })?;
            policies.insert(role.to_string(), src.parse::<RolePolicy>().map_err(UserError::plain)?);
        }
        let budget_flag = match (self.episodes, self.steps) {
            (Some(e), _) => Some(Budget::Episodes(e)),
            (None, Some(s)) => Some(Budget::Steps(s)),
            (None, None) => None,
        };
        if let Some(b) = budget_flag.filter(|b| b.amount() == 0) {
            return Err(UserError::plain(format!("--{}s 0: the budget must be at least 1", b.unit())).into());
        }
        let job = if let Some(dir) = &self.resume {
            let record: crate::rl::JobRecordFile = crate::rl::read_job_record(dir)?;
            let given = self.scenario_file.as_deref().or(self.scenario.as_deref());
            let scenario = crate::run::record::load_run_scenario(dir, given)?;
            let mut config = Config::load(&dir.join(crate::run::CONFIG))?;
            self.overrides.apply(&mut config);
            let mut job = TrainJob::new(
                Some(scenario),
                record.algo,
                budget_flag.unwrap_or(record.budget),
                record.seed,
                dir.clone(),
            );
            job.config = config;
            job.policies = if policies.is_empty() { record.policies } else { policies };
            job.stop = record.stop;
            job.log = if self.log.is_empty() { record.log } else { self.log.clone() };
            // Used only when the run was killed before its first checkpoint (it then starts over).
            job.init = record.init;
            job.init_roles = record.init_roles;
            job.resume = true;
            job
        } else {
            let path = self.scenario.clone().ok_or_else(|| {
                UserError::plain("mrs train: a SCENARIO file is required (or --resume RUN_DIR)")
            })?;
            let scenario = crate::scenario::load(&path)?;
            let mut config = match &self.config {
                Some(f) => Config::load(f)?,
                None => Config::default(),
            };
            self.overrides.apply(&mut config);
            config.validate().map_err(UserError::plain)?;
            let dir = match &self.out {
                Some(dir) => {
                    if dir.join(crate::run::JOB).exists() {
                        return Err(UserError::plain(format!(
                            "--out {}: already holds a run; continue it with --resume {0}",
                            dir.display()
                        ))
                        .into());
                    }
                    dir.clone()
                }
                None => crate::run::create_run_dir(&crate::run::run_dir_name(
                    &self.runs,
                    &scenario.name,
                    self.algo.name(),
                    self.seed,
                ))?,
            };
            let budget = budget_flag.unwrap_or(crate::rl::DEFAULT_BUDGET);
            let mut job = TrainJob::new(Some(scenario), self.algo, budget, self.seed, dir);
            job.config = config;
            job.policies = policies;
            job.init = self.init.clone().map(|checkpoint| InitFrom { checkpoint, agent_map: None });
            job.log = self.log.clone();
            job
        };
        let mut job = job;
        job.device = device;
        job.progress = !self.quiet;
        let summary = match crate::rl::train(&job) {
            Ok(s) => s,
            Err(e) => {
                // A new run refused before it wrote anything leaves no empty directory behind.
                if !job.resume && !job.run_dir.join(crate::run::JOB).exists() {
                    let _ = std::fs::remove_file(job.run_dir.join(crate::run::LOCK));
                    let _ = std::fs::remove_dir(&job.run_dir);
                }
                return Err(e);
            }
        };
        if summary.update_rounds == 0 {
            eprintln!(
                "warning: the run ended before its first update round: nothing was trained ({} env steps \
                 collected, updates start once the buffer holds learning_starts = {} transitions); give a \
                 larger budget or a smaller --learning-starts",
                summary.env_steps,
                job.config.learning_starts.max(job.config.batch_size)
            );
        }
        let wins = match summary.window_episodes {
            0 => "no episode finished".to_string(),
            k => format!("{} win rate {:.1}% (last {k} episodes)", summary.team, summary.win_rate * 100.0),
        };
        println!(
            "{}: {} episodes, {} env steps, {} update rounds, {:.1} s, {:.0} env steps/s; {wins}",
            summary.run_dir.display(),
            summary.episodes,
            summary.env_steps,
            summary.update_rounds,
            summary.wall_s,
            summary.env_steps_per_s,
        );
        Ok(())
    }
}
