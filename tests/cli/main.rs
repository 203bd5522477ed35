//! Tests that drive the real `mrs` binary (check, compile, audit, render, train, eval, report): one test
//! binary, so libtorch is linked once for all of them.

#[path = "../support/mod.rs"]
mod support;

mod checkpoint_format;
mod curriculum_best_response;
mod curriculum_invalid;
mod render_browser;
mod render_cli;
mod report_compare;
mod report_indicators;
mod rl_cli;
mod run_scenario;
mod scenario_cli;
mod sim_audit;
mod sweep_cli;
mod sweep_invalid;
mod vocabulary;
