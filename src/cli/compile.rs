//! `mrs compile`.

/// Arguments of `mrs compile`.
#[derive(Debug, clap::Args)]
pub struct Args {}

impl Args {
    pub fn run(self) -> anyhow::Result<()> {
        anyhow::bail!("`mrs compile` is not implemented yet")
    }
}
