//! In-process tests of the lower layers (expression language, scenarios, simulator, pictures,
//! checkpoint files, the libtorch link): one test binary.

#[path = "../support/mod.rs"]
mod support;

mod doc_links;
mod dsl_errors;
mod dsl_eval;
mod dsl_fuzz;
mod dsl_lowered;
mod libtorch_link;
mod render_pictures;
mod run_checkpoint;
mod scenario4_obstacles;
mod scenario_fuzz;
mod sim_determinism;
mod sim_layout;
mod sim_rules;
