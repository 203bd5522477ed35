//! `mrs compile`: prints the resolved scenario (after `extends`) and the plan it compiles to.

use super::Format;
use std::path::PathBuf;

/// Arguments of `mrs compile`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The scenario file (RON).
    pub file: PathBuf,
    /// Output format (json: `{"version": 1, "scenario": ..., "plan": ...}`, docs/PLAN.md).
    #[arg(long, value_enum, default_value_t = Format::Text)]
    pub format: Format,
}

impl Args {
    pub fn run(self) -> anyhow::Result<()> {
        if crate::curriculum::is_curriculum_file(&self.file) {
            return crate::curriculum::compile_command(&self.file, self.format == Format::Json);
        }
        let scenario = crate::scenario::load(&self.file)?;
        let plan = crate::compile::plan(&scenario, None)?;
        match self.format {
            Format::Text => {
                print!("{}", crate::scenario::to_text(&scenario));
                println!();
                print!("{plan}");
            }
            Format::Json => {
                let json = serde_json::json!({
                    "version": crate::compile::SCHEMA_VERSION,
                    "scenario": scenario,
                    "plan": plan,
                });
                println!("{}", serde_json::to_string_pretty(&json)?);
            }
        }
        Ok(())
    }
}
