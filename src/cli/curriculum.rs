//! `mrs curriculum`.

/// Arguments of `mrs curriculum`.
#[derive(Debug, clap::Args)]
pub struct Args {}

impl Args {
    pub fn run(self) -> anyhow::Result<()> {
        anyhow::bail!("`mrs curriculum` is not implemented yet")
    }
}
