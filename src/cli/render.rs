//! `mrs render`.

/// Arguments of `mrs render`.
#[derive(Debug, clap::Args)]
pub struct Args {}

impl Args {
    pub fn run(self) -> anyhow::Result<()> {
        anyhow::bail!("`mrs render` is not implemented yet")
    }
}
