//! `mrs`: declarative cooperative–competitive multi-robot scenarios — compile, simulate, train, curricula.
//!
//! # Layers
//!
//! Data flows scenario file → plan → simulator → trainer → run directory → report. Imports go one way:
//! a module uses only modules on lower layers (the list below, lowest first); the test
//! `layers::imports_go_down` reads every `crate::…` path in `src/` and fails on one that points up or
//! sideways. Each module has one job:
//!
//! 1. `spans`, `diagnostic` — where a value sits in a RON file; located errors (file:line:column, exit 2).
//! 2. `dsl` — the expression language: parse, type check, compile, evaluate; role and area ids.
//! 3. `scenario` — scenario files: format, `extends`, validation → the resolved IR; shape geometry.
//! 4. `compile`, `audit` — the plan (agent slots, observation layout, the typed system list); the audit
//!    view of one state.
//! 5. `env` — the `VecEnv` door between simulation and learning: plain `f32` buffers.
//! 6. `sim` — the bevy_ecs simulator that runs a plan: every quantity of the model, computed once.
//! 7. `run` — run directories: their records and file names, budgets and stop rules read from them.
//! 8. `rl` — MADDPG/DDPG on tch: networks, replay, losses, training and evaluation loops.
//! 9. `render` — pictures of states and episodes; the text metrics, bitmap text and label placement
//!    every picture uses.
//! 10. `report` — reports and plots from run directories.
//! 11. `curriculum` — S-SCL/A-SCL: stages, one shared layout, weight transfer, then the report.
//! 12. `sweep` — grids of seeds, algorithms and settings: tasks, a local process pool, Slurm job arrays.
//! 13. `cli` — the command line, one file per subcommand; prints what the layers below return.
//!
//! Where to look: a reward is computed in `sim::systems::rewards` (the DSL terms of `scenario`); the
//! step's systems and the observation row are `compile::System` and `compile::ObsLayout`; an agent's
//! action comes from `rl::policy` (`AgentPolicy`, `fill_actions`; the scripted ones from `sim::scripted`);
//! MADDPG's losses (Eqs. 15–16) are `rl::learner`, right after `Learner::update`; the training loop
//! (act → step → store → update → checkpoint → log) is `rl::trainer::train_env`; what a run directory
//! records is `run::record`.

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
pub mod sweep;

#[cfg(test)]
mod layers;
