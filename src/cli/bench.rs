//! `mrs bench`: simulator throughput (env-steps/s), with `--train` MADDPG update rounds/s, with `--learn`
//! the learning benchmark (trained vs scripted vs random predators over seeds, [`crate::rl::learnbench`]).

use super::Format;
use crate::diagnostic::UserError;
use std::path::PathBuf;

/// Arguments of `mrs bench`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Scenario file (`--learn`: any number; default scenarios/scenario1.ron and scenarios/scenario4.ron).
    pub scenario: Vec<PathBuf>,
    /// The learning benchmark: train predators against the scripted opponents for every seed with
    /// `mrs train`'s defaults; evaluate them, scripted and random predators on the same rounds.
    #[arg(long, conflicts_with = "train")]
    pub learn: bool,
    /// `--learn`: training seeds, e.g. `1-5` or `1,3,7`.
    #[arg(long, default_value = "1-5")]
    pub seeds: String,
    /// `--learn`: evaluation rounds per cell (played with the evaluation seed 12345, as `mrs eval`).
    #[arg(long, default_value_t = 400)]
    pub rounds: u64,
    /// `--learn`: training runs at a time (each on one libtorch thread when more than one).
    #[arg(long, default_value_t = 1)]
    pub jobs: usize,
    /// `--learn` and `--train`: trainer config file (default: `mrs train`'s defaults).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// `--learn`: env steps of training per seed (default: `mrs train`'s default budget).
    #[arg(long)]
    pub train_steps: Option<u64>,
    /// `--learn`: the directory for the runs, `learn.json` and `learn.md`.
    #[arg(short = 'o', long, default_value = "runs/learn-bench")]
    pub out: PathBuf,
    /// Benchmark MADDPG updates (update rounds/s at batch 1024) instead of the simulator.
    #[arg(long)]
    pub train: bool,
    /// Number of environments stepped together (simulator bench).
    #[arg(long, alias = "envs", default_value_t = 1024)]
    pub num_envs: usize,
    /// Steps per environment (simulator bench).
    #[arg(long, default_value_t = 1000)]
    pub steps: usize,
    /// Simulator bench: also time every system of the schedule (a second run of as many steps) and
    /// print the time per system per step. `--train`: also time every phase of an update round (a
    /// further 5-second run) and print the time per phase per round.
    #[arg(long, conflicts_with = "learn")]
    pub profile: bool,
    /// Seed of the environments and random actions (simulator bench) or of the networks (`--train`);
    /// default 0, as `mrs train`. `--learn` takes `--seeds` instead.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output format (json: one JSON object).
    #[arg(long, value_enum, default_value_t = Format::Text)]
    pub format: Format,
    /// The same as `--format json` (kept for scripts written before `--format`).
    #[arg(long, hide = true)]
    pub json: bool,
}

impl Args {
    pub fn run(self) -> anyhow::Result<()> {
        if self.learn {
            return self.learn();
        }
        let [scenario] = self.scenario.as_slice() else {
            return Err(
                UserError::plain("mrs bench: exactly one SCENARIO file is needed (or --learn)").into()
            );
        };
        if self.train {
            let bench = crate::rl::bench::run(scenario, self.seed, &self.trainer_config()?, self.profile)?;
            self.print(&bench, &bench)
        } else {
            let bench = crate::sim::bench::run(scenario, self.num_envs, self.steps, self.seed, self.profile)?;
            for w in &bench.warnings {
                eprintln!("warning: {w}");
            }
            self.print(&bench, &bench)
        }
    }

    /// The trainer config of `--learn` and `--train`: `--config`'s file, else `mrs train`'s defaults.
    fn trainer_config(&self) -> anyhow::Result<crate::rl::Config> {
        match &self.config {
            Some(f) => Ok(crate::rl::Config::load(f)?),
            None => Ok(crate::rl::Config::default()),
        }
    }

    /// Prints a benchmark's result: one JSON object (keys sorted) with `--format json`, else its text.
    fn print(&self, json: &impl serde::Serialize, text: &impl std::fmt::Display) -> anyhow::Result<()> {
        if self.json || self.format == Format::Json {
            println!("{}", serde_json::to_value(json)?);
        } else {
            println!("{text}");
        }
        Ok(())
    }

    fn learn(&self) -> anyhow::Result<()> {
        let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
        let scenarios = if self.scenario.is_empty() {
            vec![root.join("scenarios/scenario1.ron"), root.join("scenarios/scenario4.ron")]
        } else {
            self.scenario.clone()
        };
        let config = self.trainer_config()?;
        if self.rounds == 0 || self.jobs == 0 {
            let flag = if self.rounds == 0 { "--rounds" } else { "--jobs" };
            return Err(UserError::plain(format!("{flag} 0: at least one is needed")).into());
        }
        let bench = crate::rl::learnbench::LearnBench {
            scenarios,
            seeds: parse_seeds(&self.seeds).map_err(UserError::plain)?,
            rounds: self.rounds,
            eval_seed: crate::rl::eval::EVAL_SEED,
            config,
            budget: self.train_steps.map_or(crate::rl::DEFAULT_BUDGET, crate::rl::Budget::Steps),
            algo: crate::rl::Algo::Maddpg,
            jobs: self.jobs,
            out: self.out.clone(),
        };
        let report = crate::rl::learnbench::run(&bench)?;
        if self.json || self.format == Format::Json {
            println!("{}", serde_json::to_string_pretty(&report)?);
        } else {
            print!("{}", report.markdown());
            println!("(written to {})", self.out.join("learn.md").display());
        }
        Ok(())
    }
}

/// `1-5` → 1..=5; `1,3,7` → those; both may mix (`1-3,9`).
fn parse_seeds(s: &str) -> Result<Vec<u64>, String> {
    let bad = || format!("--seeds `{s}`: expected seeds like `1-5` or `1,3,7`");
    let mut out = Vec::new();
    for part in s.split(',').map(str::trim) {
        match part.split_once('-') {
            Some((a, b)) => {
                let (a, b): (u64, u64) = (a.parse().map_err(|_| bad())?, b.parse().map_err(|_| bad())?);
                if b < a || b - a > 10_000 {
                    return Err(bad());
                }
                out.extend(a..=b);
            }
            None => out.push(part.parse().map_err(|_| bad())?),
        }
    }
    if out.is_empty() { Err(bad()) } else { Ok(out) }
}

#[cfg(test)]
mod tests {
    #[test]
    fn seeds_parse() {
        assert_eq!(super::parse_seeds("1-5").unwrap(), vec![1, 2, 3, 4, 5]);
        assert_eq!(super::parse_seeds("1,3, 7").unwrap(), vec![1, 3, 7]);
        assert_eq!(super::parse_seeds("1-2,9").unwrap(), vec![1, 2, 9]);
        assert!(super::parse_seeds("5-1").is_err() && super::parse_seeds("x").is_err());
    }
}
