//! Scenario files (RON): the serde file format, `extends`, validation → the resolved [`ir::Scenario`].

pub mod ir;

use crate::diagnostic::UserError;
use std::path::Path;

/// CONTRACT: loads a scenario file, resolves `extends`, validates, and compiles its expressions.
/// Every problem is a located [`UserError`].
pub fn load(path: &Path) -> Result<ir::Scenario, UserError> {
    Err(UserError::plain(format!("{}: scenario loading not implemented yet", path.display())))
}
