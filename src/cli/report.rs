//! `mrs report`: regenerates a curriculum run's `report.md` and plots from its metrics alone.

use std::path::PathBuf;

/// Arguments of `mrs report`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A curriculum run directory (holding `curriculum.json`).
    pub run_dir: PathBuf,
}

impl Args {
    pub fn run(self) -> anyhow::Result<()> {
        let path = crate::report::write(&self.run_dir)?;
        println!("{}", path.display());
        Ok(())
    }
}
