//! What every test binary shares: running the real `mrs` binary, paths into the repository, and the
//! one snapshot naming scheme.
//!
//! Snapshots live in `snapshots/` as `<area>__<case>[__<format>].snap`: `compile__scenario1__json`,
//! `invalid__unknown_field_top`, `invalid_curriculum__zero_budget`, `audit__scenario3__comm_modes__text`,
//! `dsl__errors`, `render__tiny_layout__svg`, `report__synthetic`. [`assert_snapshot`] and
//! [`snapshot_settings`] are the only ways tests pin one.
#![allow(dead_code)]

pub mod dsl_mock;
pub mod sim;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The repository root (where `scenarios/`, `tests/` and `snapshots/` are).
pub fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// `scenarios/NAME.ron` as an absolute path.
pub fn scenario(name: &str) -> PathBuf {
    root().join("scenarios").join(format!("{name}.ron"))
}

/// The real `mrs` binary, run from the repository root.
pub fn mrs() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_mrs"));
    c.current_dir(root());
    c
}

/// Runs `mrs ARGS` and returns its output.
pub fn run(args: &[&str]) -> Output {
    mrs().args(args).output().expect("run mrs")
}

/// Runs `mrs ARGS` and returns its exit code (-1 when killed) and stderr.
pub fn code_and_stderr(args: &[&str]) -> (i32, String) {
    let out = run(args);
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stderr).to_string())
}

/// Settings that pin snapshots under the naming scheme: `snapshots/<name>.snap`, no module prefix.
pub fn snapshot_settings() -> insta::Settings {
    let mut s = insta::Settings::clone_current();
    s.set_snapshot_path(root().join("snapshots"));
    s.set_prepend_module_to_snapshot(false);
    s
}

/// Pins `value` as `snapshots/<name>.snap` (see the module docs for the names).
pub fn assert_snapshot(name: &str, value: &str) {
    snapshot_settings().bind(|| insta::assert_snapshot!(name.to_string(), value));
}

/// Renders a user error the way `mrs` prints it (miette, no colours), 110 columns wide: the text the
/// invalid-input snapshots pin.
pub fn render_user_error(e: &mrs::diagnostic::UserError) -> String {
    let handler =
        miette::GraphicalReportHandler::new_themed(miette::GraphicalTheme::unicode_nocolor()).with_width(110);
    let mut out = String::new();
    handler.render_report(&mut out, e).unwrap();
    out
}

/// The `.ron` files directly in `dir`, sorted, as `dir` joined with their names.
pub fn ron_files(dir: &Path) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "ron"))
        .collect();
    files.sort();
    files
}
