//! A sweep's grid cells and tasks, in one fixed order: budget scale, then algorithm, then the trainer
//! settings (fields by name, the last varying fastest, values in file order), then the seed. The same
//! file therefore always gives the same task ids in the same order (the Slurm array index is a task's
//! position).

use super::{Plan, PlanTask, Sweep};
use crate::rl::Algo;

/// One grid cell: every grid value but the seed.
#[derive(Debug, Clone, PartialEq)]
pub struct Cell {
    /// `algo=maddpg batch_size=64 …` (the budget scale only when the grid sets one).
    pub label: String,
    pub algo: Algo,
    pub budget_scale: f64,
    /// The cell's grid values of trainer settings, `(field, RON value)`.
    pub config: Vec<(String, String)>,
}

/// Every cell of the grid, in the sweep's order.
pub fn cells(sweep: &Sweep) -> Vec<Cell> {
    let mut combos: Vec<Vec<(String, String)>> = vec![Vec::new()];
    for (field, values) in &sweep.config {
        combos = combos
            .into_iter()
            .flat_map(|c| {
                values.iter().map(move |v| {
                    let mut c = c.clone();
                    c.push((field.clone(), v.clone()));
                    c
                })
            })
            .collect();
    }
    let show_scale = sweep.budget_scale != [1.0];
    let mut out = Vec::new();
    for &scale in &sweep.budget_scale {
        for &algo in &sweep.algos {
            for config in &combos {
                let mut words = vec![format!("algo={}", algo.name())];
                words.extend(config.iter().map(|(f, v)| format!("{f}={v}")));
                if show_scale {
                    words.push(format!("scale={scale}"));
                }
                out.push(Cell { label: words.join(" "), algo, budget_scale: scale, config: config.clone() });
            }
        }
    }
    out
}

/// The tasks of the sweep (every cell × every seed) as they go into the plan; `budget_scale` is the
/// factor `--budget-scale` puts on every cell's.
pub fn tasks(sweep: &Sweep, budget_scale: f64) -> Vec<PlanTask> {
    let cells = cells(sweep);
    let total = cells.len() * sweep.seeds.len();
    let width = total.saturating_sub(1).to_string().len().max(3);
    let mut out = Vec::with_capacity(total);
    for cell in &cells {
        for &seed in &sweep.seeds {
            let index = out.len();
            let slug = crate::run::safe_component(&cell.label.replace(' ', "_").replace('=', "-"));
            out.push(PlanTask {
                index,
                id: format!("{index:0width$}__{slug}__seed-{seed}"),
                cell: cell.label.clone(),
                seed,
                algo: cell.algo.name().to_string(),
                budget_scale: cell.budget_scale * budget_scale,
                config: cell.config.clone(),
            });
        }
    }
    out
}

/// The plan of a sweep run with `--budget-scale budget_scale`.
pub fn plan(sweep: &Sweep, budget_scale: f64) -> Plan {
    Plan {
        name: sweep.name.clone(),
        source: sweep.source.display().to_string(),
        kind: sweep.kind().to_string(),
        budget_scale,
        cross_play: sweep.eval.cross_play,
        rounds: sweep.eval.rounds,
        eval_seed: sweep.eval.seed,
        eval_envs: sweep.eval.envs,
        window: sweep.eval.window,
        budget: match &sweep.run {
            super::Run::Train { budget, .. } => Some(*budget),
            super::Run::Curriculum { .. } => None,
        },
        trainer: sweep.trainer.clone(),
        tasks: tasks(sweep, budget_scale),
    }
}
