//! `mrs eval`.

/// Arguments of `mrs eval`.
#[derive(Debug, clap::Args)]
pub struct Args {}

impl Args {
    pub fn run(self) -> anyhow::Result<()> {
        anyhow::bail!("`mrs eval` is not implemented yet")
    }
}
