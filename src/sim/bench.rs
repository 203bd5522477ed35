//! `mrs bench` for the simulator: random actions through the full pipeline, env-steps/s.

/// Runs the simulator benchmark and prints `env_steps_per_s`.
pub fn run(args: &crate::cli::bench::Args) -> anyhow::Result<()> {
    let _ = args;
    anyhow::bail!("simulator bench not implemented yet")
}
