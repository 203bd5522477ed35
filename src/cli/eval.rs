//! `mrs eval`: evaluation rounds without exploration; wins/draws/losses with 95% Wilson intervals.
//!
//! A side played by a run plays as that run trained (see [`crate::rl::eval`]): by default both sides are
//! the run's own, so a run trained against the scripted prey is evaluated against the scripted prey.
//! `--save` keeps the result in the run directory's `evals.json` for `mrs report --compare`.

use super::Format;
use crate::diagnostic::UserError;
use crate::rl::eval::{SavedEval, Source};
use std::path::PathBuf;

/// Arguments of `mrs eval`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Run directory or checkpoint; its scenario is played and it supplies any side not given below.
    pub run: PathBuf,
    /// Rounds to play.
    #[arg(long, default_value_t = 1000)]
    pub rounds: u64,
    /// Predators' policy: RUN_DIR, random or scripted (default: the run's, as it trained).
    #[arg(long)]
    pub predators: Option<String>,
    /// Opponents' (every other team's) policy: RUN_DIR, random or scripted (default: the run's, as it
    /// trained: the opponents it trained against when they were random or scripted).
    #[arg(long)]
    pub opponents: Option<String>,
    /// Scenario file to play instead of the run's own (the one its `job.json` names).
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Environments played in parallel.
    #[arg(long, alias = "envs", default_value_t = 64)]
    pub num_envs: usize,
    /// Seed of the evaluation environments. The default (12345) differs from the training seeds on
    /// purpose, so that evaluation rounds are not the episodes the run trained on.
    #[arg(long, default_value_t = crate::rl::eval::EVAL_SEED)]
    pub seed: u64,
    /// cpu, cuda or cuda:N.
    #[arg(long, default_value = "cpu")]
    pub device: String,
    /// Output format (json: one JSON object).
    #[arg(long, value_enum, default_value_t = Format::Text)]
    pub format: Format,
    /// The same as `--format json` (kept for scripts written before `--format`).
    #[arg(long, hide = true)]
    pub json: bool,
    /// Also keep the result in the run directory's `evals.json` (replacing one of the same sides,
    /// scenario and seed).
    #[arg(long)]
    pub save: bool,
    /// No progress output.
    #[arg(long)]
    pub quiet: bool,
}

impl Args {
    pub fn run(self) -> anyhow::Result<()> {
        if self.rounds == 0 || self.num_envs == 0 {
            let flag = if self.rounds == 0 { "--rounds" } else { "--num-envs" };
            return Err(UserError::plain(format!("{flag} 0: at least one is needed")).into());
        }
        let device = crate::rl::parse_device(&self.device)?;
        let run_dir = crate::run::run_dir_of(&self.run);
        // With `--scenario` no run needs to exist: `mrs eval - --scenario FILE --predators scripted
        // --opponents scripted` plays the scripted policies alone.
        let scenario = crate::run::record::load_run_scenario(&run_dir, self.scenario.as_deref())?;
        let own = Source::Run(self.run.clone());
        let parse = |flag: &str, s: &Option<String>| -> Result<Source, UserError> {
            let source =
                s.as_deref().map_or(Ok(own.clone()), str::parse::<Source>).map_err(UserError::plain)?;
            match &source {
                Source::Run(path) if !path.exists() => Err(UserError::plain(format!(
                    "{flag} {}: no such run directory or checkpoint",
                    path.display()
                ))
                .with_help(
                    "expected RUN_DIR (a directory `mrs train` wrote), a checkpoint, random or scripted",
                )),
                _ => Ok(source),
            }
        };
        let predators = parse("--predators", &self.predators)?;
        let opponents = parse("--opponents", &self.opponents)?;
        let mut env = crate::sim::SimEnv::new(&scenario, None, self.num_envs)?;
        let team = crate::rl::eval::primary_team(crate::env::VecEnv::spec(&env));
        let progress = crate::run::progress::Progress::new(!self.quiet, self.rounds, "rounds");
        let rounds = crate::rl::eval::Rounds::new(self.rounds, self.seed, device).shown(&progress);
        let report = crate::rl::eval::evaluate_team(&mut env, &team, &predators, &opponents, &rounds)?;
        progress.finish("done");
        let saved = SavedEval { scenario: scenario.name.clone(), report };
        if self.json || self.format == Format::Json {
            println!("{}", serde_json::to_string_pretty(&saved)?);
        } else {
            println!("{}", saved.report);
        }
        if self.save {
            crate::rl::eval::save(&run_dir, &saved)?;
        }
        Ok(())
    }
}
