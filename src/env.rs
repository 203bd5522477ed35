//! The door between simulation and learning: a batched multi-agent environment of plain `f32` buffers.
//!
//! CONTRACT: the trainer (`rl`) sees environments only through [`VecEnv`]; no tch type crosses it and
//! no simulator type leaks out of it. Buffers are row-major:
//! observations `[B][N][obs_dim]`, actions `[B][N][act_dim]`, rewards `[B][N]`, masks `[B][N]`,
//! term rewards `[B][N][max_terms]`, flags and outcomes `[B]`.
//! Agents are the robot slots of the layout, role by role (`predator#0`, ..., `prey#0`, ...).

use serde::Serialize;

/// One agent slot.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AgentSpec {
    /// `role#index`.
    pub id: String,
    pub role: String,
    pub team: String,
    /// Names of this agent's reward terms, in the order of the term-reward buffer.
    pub reward_terms: Vec<String>,
}

/// Shapes and names of a [`VecEnv`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EnvSpec {
    /// Number of environments `B`.
    pub num_envs: usize,
    /// Agent slots `N` (fixed for the env's life; absent/destroyed agents are masked).
    pub agents: Vec<AgentSpec>,
    /// Observation width shared by all agents (role layouts padded with zeros).
    pub obs_dim: usize,
    /// Action width (2: speed, heading, each in −1..1).
    pub act_dim: usize,
    /// Widest reward-term list over agents.
    pub max_terms: usize,
    /// Outcome names; `outcome[b]` indexes this list.
    pub outcomes: Vec<String>,
    /// For each outcome: the winning team, or `None` for a draw.
    pub outcome_winners: Vec<Option<String>>,
    /// Episode horizon in steps.
    pub horizon: u32,
}

impl EnvSpec {
    /// Each agent's team, in agent order.
    pub fn teams(&self) -> Vec<String> {
        self.agents.iter().map(|s| s.team.clone()).collect()
    }
}

/// What one [`VecEnv::step`] returns, borrowed from the env's buffers. An implementation keeps each
/// buffer at one address for its whole life (the Python package hands out views of them, and checks
/// this on every step).
pub struct Step<'a> {
    /// Observations to act on next: for finished envs, the first observation of the new episode.
    pub obs: &'a [f32],
    /// For envs that finished this step, their last observation (before the automatic reset);
    /// other rows equal `obs`. Use this as `S'` in the TD target.
    pub final_obs: &'a [f32],
    /// Total reward per agent this step (sum of terms plus terminal rewards).
    pub rewards: &'a [f32],
    /// Reward per term per agent.
    pub term_rewards: &'a [f32],
    /// 1.0 where the agent slot is live (present and not destroyed) at the *start* of this step.
    pub mask: &'a [f32],
    /// Per env: the episode ended in a terminal state (capture, intrusion).
    pub terminated: &'a [bool],
    /// Per env: the episode was cut by the horizon (bootstrap in TD targets).
    pub truncated: &'a [bool],
    /// Per env: index into [`EnvSpec::outcomes`] of the outcome that ended the episode this step, or −1.
    pub outcome: &'a [i32],
}

/// A batch of `B` environments stepped together.
pub trait VecEnv {
    fn spec(&self) -> &EnvSpec;
    /// Resets every environment; environment `b` is seeded from `(seed, b)` only, so the same seed
    /// gives the same trajectories whatever `B` is. Returns observations `[B][N][obs_dim]`.
    fn reset(&mut self, seed: u64) -> &[f32];
    /// Live-agent mask `[B][N]` for the current observations.
    fn mask(&self) -> &[f32];
    /// Steps every environment with actions `[B][N][act_dim]` in −1..1; finished envs reset themselves.
    fn step(&mut self, actions: &[f32]) -> Step<'_>;
}
