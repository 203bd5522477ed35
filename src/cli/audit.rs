//! `mrs audit`.

/// Arguments of `mrs audit`.
#[derive(Debug, clap::Args)]
pub struct Args {}

impl Args {
    pub fn run(self) -> anyhow::Result<()> {
        anyhow::bail!("`mrs audit` is not implemented yet")
    }
}
