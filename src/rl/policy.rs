//! How each agent acts — one enum, [`AgentPolicy`], for training, evaluation and rendering — and
//! [`fill_actions`], the one loop that turns actor outputs, scripted actions and random draws into the
//! clamped, masked actions of a step.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// How one agent acts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AgentPolicy {
    /// Through an actor network: outputs `nets[net]` of [`fill_actions`]. `trained`: the actor is being
    /// trained, so collection adds exploration noise (and may hand the episode to the scripted guide).
    Actor { net: usize, trained: bool },
    /// Uniform random actions in −1..1.
    Random,
    /// The simulator's scripted policy (`sim::scripted`).
    Scripted,
}

impl AgentPolicy {
    /// How an agent of a finished run acts when the run is replayed (`mrs eval`, `mrs render`): as its
    /// role acted in training, an actor's outputs being `nets[net]` and never explored.
    pub fn replaying(acting: super::Acting, net: usize) -> AgentPolicy {
        match acting {
            super::Acting::Actor => AgentPolicy::Actor { net, trained: false },
            super::Acting::Random => AgentPolicy::Random,
            super::Acting::Scripted => AgentPolicy::Scripted,
        }
    }

    /// Whether the agent's actions come from an actor network (trained or frozen).
    pub fn uses_actor(self) -> bool {
        matches!(self, AgentPolicy::Actor { .. })
    }

    /// Whether the agent's actor is being trained.
    pub fn trained(self) -> bool {
        matches!(self, AgentPolicy::Actor { trained: true, .. })
    }
}

/// Exploration of trained actors during collection: Gaussian noise on every action, and per environment
/// whether its episode is played by the scripted guide (`guide_scripted`) instead of the actor, for the
/// agents `guide_agents` marks (`guide_roles`).
pub struct Explore<'a> {
    pub noise: Normal<f32>,
    pub guided: &'a [bool],
    pub guide_agents: &'a [bool],
}

/// Writes `out` (`[B][N][act_dim]`) for `policies` (`[N]`): actor outputs from `nets[k]` (each
/// `[B][N][act_dim]`), `scripted` (same layout; read only by scripted agents and guided episodes), random
/// draws from `rng`; every action of a trained actor gets `explore`'s noise when given, then is clamped to
/// −1..1, and an agent whose `mask` (`[B][N]`) is 0 gets zeros. Draws from `rng` in one fixed order
/// (environment, agent, action component), so a seed gives the same actions wherever this is called.
#[allow(clippy::too_many_arguments)]
pub fn fill_actions(
    policies: &[AgentPolicy],
    nets: &[&[f32]],
    scripted: &[f32],
    mask: &[f32],
    act_dim: usize,
    explore: Option<&Explore>,
    rng: &mut ChaCha8Rng,
    out: &mut [f32],
) {
    let n = policies.len();
    let envs = mask.len() / n.max(1);
    for b in 0..envs {
        for (i, policy) in policies.iter().enumerate() {
            let live = mask[b * n + i];
            for k in 0..act_dim {
                let j = (b * n + i) * act_dim + k;
                let v = match (*policy, explore) {
                    (AgentPolicy::Actor { net, trained: true }, Some(e)) => {
                        let base = if e.guided[b] && e.guide_agents[i] { scripted[j] } else { nets[net][j] };
                        (base + e.noise.sample(rng)).clamp(-1.0, 1.0)
                    }
                    (AgentPolicy::Actor { net, .. }, _) => nets[net][j],
                    (AgentPolicy::Random, _) => rng.random_range(-1.0f32..=1.0),
                    (AgentPolicy::Scripted, _) => scripted[j].clamp(-1.0, 1.0),
                };
                out[j] = v * live;
            }
        }
    }
}

/// Environment `b`'s rows of `scripted` (`[B][N][act_dim]`) as [`fill_actions`] plays them for scripted
/// agents — clamped to −1..1, zero for agents masked out (`mask`: `[B][N]`): the labels behaviour cloning
/// (`guide_label`) clones toward.
pub fn scripted_rows(scripted: &[f32], mask: &[f32], n: usize, act_dim: usize, b: usize) -> Vec<f32> {
    let w = n * act_dim;
    let rows = &scripted[b * w..(b + 1) * w];
    rows.iter().enumerate().map(|(j, v)| v.clamp(-1.0, 1.0) * mask[b * n + j / act_dim]).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// Two environments, three agents (a trained actor, a scripted one, a frozen one), one action each:
    /// scripted actions are clamped, masked agents get 0, a guided episode acts by the script, and without
    /// noise (σ = 0) a trained actor's outputs pass through.
    #[test]
    fn each_kind_of_agent_gets_its_action() {
        let policies = [
            AgentPolicy::Actor { net: 0, trained: true },
            AgentPolicy::Scripted,
            AgentPolicy::Actor { net: 1, trained: false },
        ];
        let net0 = [0.5, 0.5, 0.5, -0.25, -0.25, -0.25];
        let net1 = [0.0, 0.0, 0.75, 0.0, 0.0, 0.125];
        let scripted = [2.0, -3.0, 0.0, 0.3, 0.2, 0.0];
        let mask = [1.0, 1.0, 1.0, 1.0, 0.0, 1.0];
        let guided = [false, true];
        let guide_agents = [true; 3];
        let explore =
            Explore { noise: Normal::new(0.0, 0.0).unwrap(), guided: &guided, guide_agents: &guide_agents };
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut out = [9.0f32; 6];
        fill_actions(&policies, &[&net0, &net1], &scripted, &mask, 1, Some(&explore), &mut rng, &mut out);
        assert_eq!(out, [0.5, -1.0, 0.75, 0.3, 0.0, 0.125]);
        // Evaluation: no exploration, so the trained actor acts by its network in the guided environment too.
        fill_actions(&policies, &[&net0, &net1], &scripted, &mask, 1, None, &mut rng, &mut out);
        assert_eq!(out, [0.5, -1.0, 0.75, -0.25, 0.0, 0.125]);
    }

    /// The labels of behaviour cloning are what scripted agents play.
    #[test]
    fn scripted_rows_are_what_scripted_agents_play() {
        let policies = [AgentPolicy::Scripted; 3];
        let scripted = [2.0, -3.0, 0.5, 0.3, 0.2, -0.1, 1.5, 0.0, -0.7, 0.1, 0.9, -2.0];
        let mask = [1.0, 0.0, 1.0, 1.0, 1.0, 0.0];
        let mut out = [9.0f32; 12];
        fill_actions(&policies, &[], &scripted, &mask, 2, None, &mut ChaCha8Rng::seed_from_u64(1), &mut out);
        let rows: Vec<f32> = (0..2).flat_map(|b| scripted_rows(&scripted, &mask, 3, 2, b)).collect();
        assert_eq!(rows, out);
        assert_eq!(rows[..6], [1.0, -1.0, 0.0, 0.0, 0.2, -0.1]);
    }

    /// Random agents draw in −1..1 from the given RNG, the same draws for the same seed.
    #[test]
    fn random_agents_are_seeded() {
        let policies = [AgentPolicy::Random, AgentPolicy::Random];
        let mask = [1.0; 8];
        let draw = |seed| {
            let mut out = [0.0f32; 16];
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            fill_actions(&policies, &[], &[], &mask, 2, None, &mut rng, &mut out);
            out
        };
        assert_eq!(draw(3), draw(3));
        assert_ne!(draw(3), draw(4));
        assert!(draw(3).iter().all(|a| (-1.0..=1.0).contains(a)));
    }
}
