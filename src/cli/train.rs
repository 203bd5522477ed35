//! `mrs train`.

/// Arguments of `mrs train`.
#[derive(Debug, clap::Args)]
pub struct Args {}

impl Args {
    pub fn run(self) -> anyhow::Result<()> {
        anyhow::bail!("`mrs train` is not implemented yet")
    }
}
