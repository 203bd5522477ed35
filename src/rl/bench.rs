//! `mrs bench --train`: MADDPG update rounds per second at batch 1024.

/// Runs the training benchmark and prints `update_rounds_per_s`.
pub fn run(args: &crate::cli::bench::Args) -> anyhow::Result<()> {
    let _ = args;
    anyhow::bail!("training bench not implemented yet")
}
