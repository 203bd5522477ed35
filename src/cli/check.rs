//! `mrs check`.

/// Arguments of `mrs check`.
#[derive(Debug, clap::Args)]
pub struct Args {}

impl Args {
    pub fn run(self) -> anyhow::Result<()> {
        anyhow::bail!("`mrs check` is not implemented yet")
    }
}
