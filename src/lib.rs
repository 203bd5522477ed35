//! `mrs`: declarative cooperative–competitive multi-robot scenarios — compile, simulate, train, curricula.
//!
//! Data flows one way (see ARCHITECTURE in the README): `dsl` → `scenario` → `compile` → `sim` → `env`
//! → `rl` → `curriculum` → `run`/`report`/`render` → `cli`. `diagnostic` and `spans` sit at the bottom.

// User errors carry their source text for located diagnostics; they are cold paths, so their size is fine.
#![allow(clippy::result_large_err)]

pub mod audit;
pub mod cli;
pub mod compile;
pub mod curriculum;
pub mod diagnostic;
pub mod dsl;
pub mod env;
pub mod render;
pub mod report;
pub mod rl;
pub mod run;
pub mod scenario;
pub mod sim;
pub mod spans;
