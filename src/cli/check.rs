//! `mrs check`: validates scenario and curriculum files and reports every invalid one.

use std::path::PathBuf;

/// Arguments of `mrs check`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Scenario or curriculum files (RON) to validate.
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
}

impl Args {
    /// Loads each file; prints `ok` per valid file and a located diagnostic per invalid one.
    /// Fails (exit 2) when any file is invalid, after checking all of them.
    pub fn run(self) -> anyhow::Result<()> {
        let mut invalid = 0usize;
        for file in &self.files {
            let result = if crate::curriculum::is_curriculum_file(file) {
                crate::curriculum::check(file).map(|c| format!("curriculum, {} stages", c.scenarios.len()))
            } else {
                crate::scenario::load(file).map(|s| format!("scenario `{}`", s.name))
            };
            match result {
                Ok(what) => println!("ok: {} ({what})", file.display()),
                Err(e) => {
                    invalid += 1;
                    crate::diagnostic::report(&anyhow::Error::new(e));
                }
            }
        }
        if invalid > 0 {
            let msg = format!("{invalid} of {} file(s) invalid", self.files.len());
            return Err(crate::diagnostic::UserError::plain(msg).into());
        }
        Ok(())
    }
}
