//! Scenario files (RON): the serde file format, `extends`, validation → the resolved [`ir::Scenario`].
//!
//! The file format is documented in `docs/SCENARIOS.md`; [`format`] holds its serde types, [`resolve`]
//! the `extends` merge rules and every validation; [`crate::spans`] is the positional index that locates errors.

mod display;
pub mod format;
pub mod geometry;
pub mod ir;
mod resolve;

use crate::diagnostic::UserError;
use std::path::Path;

pub use display::to_text;

/// CONTRACT: loads a scenario file, resolves `extends`, validates, and compiles its expressions.
/// Every problem is a located [`UserError`].
pub fn load(path: &Path) -> Result<ir::Scenario, UserError> {
    resolve::load(path)
}
