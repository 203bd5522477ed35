//! A training budget (episodes or env steps): part of every job and curriculum stage record.

use serde::{Deserialize, Serialize};

/// How long to train: a training run's budget, and a curriculum stage's (`budget: Episodes(300)` in a
/// curriculum file). Serialized as `Episodes`/`Steps`; the lowercase names older `job.json` files hold
/// are read too.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Budget {
    /// Finished episodes (over all environments; the paper's "training iterations").
    #[serde(alias = "episodes")]
    Episodes(u64),
    /// Env steps (summed over all environments).
    #[serde(alias = "steps")]
    Steps(u64),
}

impl Budget {
    /// The number of episodes or steps.
    pub fn amount(&self) -> u64 {
        match self {
            Budget::Episodes(n) | Budget::Steps(n) => *n,
        }
    }

    /// `episode` or `step`.
    pub fn unit(&self) -> &'static str {
        match self {
            Budget::Episodes(_) => "episode",
            Budget::Steps(_) => "step",
        }
    }

    /// Whether a run with these counters has used the budget up.
    pub fn reached(&self, episodes: u64, env_steps: u64) -> bool {
        match self {
            Budget::Episodes(n) => episodes >= *n,
            Budget::Steps(n) => env_steps >= *n,
        }
    }

    /// The counter the budget is measured in: `episodes` or `env_steps`.
    pub fn progress(&self, episodes: u64, env_steps: u64) -> u64 {
        match self {
            Budget::Episodes(_) => episodes,
            Budget::Steps(_) => env_steps,
        }
    }

    /// The budget scaled by `factor`, rounded up, never below 1 (nor above `u64::MAX`: the cast saturates).
    pub fn scaled(&self, factor: f64) -> Budget {
        let f = |n: u64| ((n as f64 * factor).ceil() as u64).max(1);
        match self {
            Budget::Episodes(n) => Budget::Episodes(f(*n)),
            Budget::Steps(n) => Budget::Steps(f(*n)),
        }
    }
}

impl std::fmt::Display for Budget {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} {}s", self.amount(), self.unit())
    }
}
