//! In-process training tests (trainer, curricula, the learning bar on scenario 1): one test binary.
//! Every trainer here sets the same intra-op thread count, so the tests may share the process.

#[path = "../support/mod.rs"]
mod support;

mod curriculum_early;
mod curriculum_harden;
mod curriculum_resume;
mod curriculum_transfer;
mod logs;
mod rl_learns_scenario1;
mod rl_train;
