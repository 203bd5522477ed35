//! `mrs check`: validates scenario and curriculum files and reports every invalid one.

use super::Format;
use std::path::PathBuf;

/// Arguments of `mrs check`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Scenario or curriculum files (RON) to validate.
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Output format (json: one array, `{"file", "valid", "what"}` or `{"file", "valid", "error"}` per file;
    /// the diagnostics still go to stderr).
    #[arg(long, value_enum, default_value_t = Format::Text)]
    pub format: Format,
}

impl Args {
    /// Loads each file; prints `ok` per valid file and a located diagnostic per invalid one.
    /// Fails (exit 2) when any file is invalid, after checking all of them.
    pub fn run(self) -> anyhow::Result<()> {
        let mut invalid = 0usize;
        let mut json = Vec::new();
        for file in &self.files {
            let result = if crate::curriculum::is_curriculum_file(file) {
                crate::curriculum::check(file).map(|c| format!("curriculum, {} stages", c.scenarios.len()))
            } else {
                crate::scenario::load(file).map(|s| format!("scenario `{}`", s.name))
            };
            match result {
                Ok(what) => {
                    json.push(serde_json::json!({ "file": file, "valid": true, "what": what }));
                    if self.format == Format::Text {
                        println!("ok: {} ({what})", file.display());
                    }
                }
                Err(e) => {
                    invalid += 1;
                    json.push(serde_json::json!({ "file": file, "valid": false, "error": e.to_string() }));
                    crate::diagnostic::report(&anyhow::Error::new(e));
                }
            }
        }
        if self.format == Format::Json {
            println!("{}", serde_json::to_string_pretty(&json)?);
        }
        if invalid > 0 {
            let msg = format!("{invalid} of {} file(s) invalid", self.files.len());
            return Err(crate::diagnostic::UserError::plain(msg).into());
        }
        Ok(())
    }
}
