//! Plan → bevy_ecs World holding B environments + Schedule; the only user of parry2d (geometry.rs).

pub mod bench;

use crate::compile::SlotLayout;
use crate::env::{EnvSpec, Step, VecEnv};
use crate::scenario::ir::Scenario;

/// CONTRACT: the simulator as a [`VecEnv`] of `num_envs` environments of `scenario`, laid out per
/// `slots` (default: the scenario's own counts). Also: `audit(b)` and `scripted_actions`.
pub struct SimEnv {
    spec: EnvSpec,
}

impl SimEnv {
    /// Builds `num_envs` environments of `scenario` in one bevy_ecs World.
    pub fn new(scenario: &Scenario, slots: Option<&SlotLayout>, num_envs: usize) -> anyhow::Result<Self> {
        let _ = (scenario, slots, num_envs);
        anyhow::bail!("simulator not implemented yet")
    }

    /// The audit view of environment `b` after the last step's move (before any automatic reset).
    pub fn audit(&self, b: usize) -> crate::audit::AuditReport {
        let _ = b;
        todo!("audit")
    }

    /// Writes scripted actions `[B][N][act_dim]` for every agent: prey head for the protected area
    /// while evading the nearest predator; jammers move toward the densest predator group; predators
    /// chase the nearest joint-sensed prey, else patrol.
    pub fn scripted_actions(&self, out: &mut [f32]) {
        let _ = out;
        todo!("scripted policies")
    }
}

impl VecEnv for SimEnv {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }
    fn reset(&mut self, seed: u64) -> &[f32] {
        let _ = seed;
        todo!()
    }
    fn mask(&self) -> &[f32] {
        todo!()
    }
    fn step(&mut self, actions: &[f32]) -> Step<'_> {
        let _ = actions;
        todo!()
    }
}
