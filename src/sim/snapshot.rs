//! Exact snapshots of every environment's state for checkpoints: a resumed run steps on from the very
//! positions, obstacles, step counts and episode seeds where the checkpoint was taken.
//!
//! The snapshot is the RON text of every [`EnvState`] in environment order (RON reads `f32`s back
//! bit-exactly; obstacles are written as their declared shapes and prepared again). Episode starts are
//! seeded from `(seed, env, episode)` (see [`super::spawn`]), both of which the state holds, so no other
//! RNG state exists.

use super::SimEnv;
use super::model::{EnvState, Finished};
use crate::diagnostic::UserError;

impl SimEnv {
    /// Every environment's state, in environment order, as bytes for a checkpoint.
    pub fn save_state(&self) -> anyhow::Result<Vec<u8>> {
        let states: Vec<&EnvState> = (0..self.spec.num_envs).map(|b| self.state(b)).collect();
        Ok(ron::to_string(&states)?.into_bytes())
    }

    /// Restores what [`SimEnv::save_state`] wrote. The snapshot must be of this scenario and layout
    /// (same number of environments and robots); otherwise an error and nothing changes.
    pub fn load_state(&mut self, bytes: &[u8]) -> anyhow::Result<()> {
        let bad = |why: String| UserError::plain(format!("checkpoint environment state: {why}"));
        let text = std::str::from_utf8(bytes).map_err(|e| bad(e.to_string()))?;
        let states: Vec<EnvState> = ron::from_str(text).map_err(|e| bad(e.to_string()))?;
        if states.len() != self.spec.num_envs {
            return Err(bad(format!(
                "holds {} environments, this run has {} (num_envs must not change on resume)",
                states.len(),
                self.spec.num_envs
            ))
            .into());
        }
        let like = EnvState::new(&self.model);
        if let Some(b) = states.iter().position(|s| !s.fits(&like)) {
            return Err(bad(format!("environment {b} does not fit this scenario's robots")).into());
        }
        let mut states = states.into_iter().map(|mut s| {
            s.restore_derived(&like);
            s
        });
        for shard in &mut self.shards {
            for &e in &shard.entities {
                let s = states.next().expect("one state per environment, checked above");
                if let Some(mut fin) = shard.world.get_mut::<Finished>(e) {
                    fin.fresh = false;
                }
                *shard.world.get_mut::<EnvState>(e).expect("every env entity has a state") = s;
            }
        }
        Ok(())
    }
}
