//! `mrs report`.

/// Arguments of `mrs report`.
#[derive(Debug, clap::Args)]
pub struct Args {}

impl Args {
    pub fn run(self) -> anyhow::Result<()> {
        anyhow::bail!("`mrs report` is not implemented yet")
    }
}
