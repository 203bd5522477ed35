//! `mrs bench`: simulator throughput (env-steps/s) or, with `--train`, MADDPG update rounds/s.

use std::path::PathBuf;

/// Arguments of `mrs bench`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Scenario file.
    pub scenario: PathBuf,
    /// Benchmark MADDPG updates (update rounds/s at batch 1024) instead of the simulator.
    #[arg(long)]
    pub train: bool,
    /// Number of environments stepped together (simulator bench).
    #[arg(long, default_value_t = 1024)]
    pub envs: usize,
    /// Steps per environment (simulator bench).
    #[arg(long, default_value_t = 1000)]
    pub steps: usize,
    /// Seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

impl Args {
    pub fn run(self) -> anyhow::Result<()> {
        if self.train { crate::rl::bench::run(&self) } else { crate::sim::bench::run(&self) }
    }
}
