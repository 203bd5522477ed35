//! A tiny deterministic 2-D pursuit [`VecEnv`] for testing and benchmarking the trainer without the simulator.
//!
//! Unit square; `predators` predators (team `predators`) chase one prey (team `prey`) that runs for the
//! right edge. Actions are velocities `(vx, vy)` in −1..1 scaled by each role's speed (the real simulator's
//! actions are speed and heading; this toy only needs some 2-D action). Capture (any predator within
//! `capture_radius` of the prey) → `capture`, predators win; prey reaching `x ≥ 0.95` → `intrusion`, prey
//! wins; `horizon` steps → truncated, a draw. Optional `absent` extra prey slots are always masked, to
//! exercise masks. Observation of agent i: own position, then every other slot's relative position
//! (zeros for masked slots); masked agents observe zeros.

use super::TrainEnv;
use crate::env::{AgentSpec, EnvSpec, Step, VecEnv};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Sizes and speeds of the toy pursuit.
#[derive(Debug, Clone)]
pub struct PursuitConfig {
    pub num_envs: usize,
    pub predators: usize,
    /// Extra, always-masked prey slots.
    pub absent: usize,
    pub horizon: u32,
    pub predator_speed: f32,
    pub prey_speed: f32,
    pub capture_radius: f32,
}

impl Default for PursuitConfig {
    fn default() -> Self {
        PursuitConfig {
            num_envs: 8,
            predators: 2,
            absent: 0,
            horizon: 25,
            predator_speed: 0.06,
            prey_speed: 0.04,
            capture_radius: 0.1,
        }
    }
}

/// The toy environment (see the module docs).
#[derive(Debug)]
pub struct Pursuit {
    cfg: PursuitConfig,
    spec: EnvSpec,
    rngs: Vec<ChaCha8Rng>,
    pos: Vec<[f32; 2]>,
    t: Vec<u32>,
    obs: Vec<f32>,
    final_obs: Vec<f32>,
    rewards: Vec<f32>,
    term_rewards: Vec<f32>,
    mask: Vec<f32>,
    step_mask: Vec<f32>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    outcome: Vec<i32>,
}

const GOAL_X: f32 = 0.95;

impl Pursuit {
    pub fn new(cfg: PursuitConfig) -> Pursuit {
        let mut agents = Vec::new();
        for i in 0..cfg.predators {
            agents.push(AgentSpec {
                id: format!("predator#{i}"),
                role: "predator".into(),
                team: "predators".into(),
                reward_terms: vec!["chase".into(), "capture".into()],
            });
        }
        for i in 0..=cfg.absent {
            agents.push(AgentSpec {
                id: format!("prey#{i}"),
                role: "prey".into(),
                team: "prey".into(),
                reward_terms: vec!["evade".into(), "escape".into()],
            });
        }
        let n = agents.len();
        let spec = EnvSpec {
            num_envs: cfg.num_envs,
            agents,
            obs_dim: 2 * n,
            act_dim: 2,
            max_terms: 2,
            outcomes: vec!["capture".into(), "intrusion".into()],
            outcome_winners: vec![Some("predators".into()), Some("prey".into())],
            horizon: cfg.horizon,
        };
        let b = cfg.num_envs;
        let mut mask = vec![1.0; b * n];
        for e in 0..b {
            for i in cfg.predators + 1..n {
                mask[e * n + i] = 0.0;
            }
        }
        Pursuit {
            rngs: Vec::new(),
            pos: vec![[0.0; 2]; b * n],
            t: vec![0; b],
            obs: vec![0.0; b * n * 2 * n],
            final_obs: vec![0.0; b * n * 2 * n],
            rewards: vec![0.0; b * n],
            term_rewards: vec![0.0; b * n * 2],
            step_mask: mask.clone(),
            mask,
            terminated: vec![false; b],
            truncated: vec![false; b],
            outcome: vec![-1; b],
            cfg,
            spec,
        }
    }

    fn n(&self) -> usize {
        self.spec.agents.len()
    }

    fn prey(&self) -> usize {
        self.cfg.predators
    }

    fn spawn(&mut self, e: usize) {
        let (n, p) = (self.n(), self.prey());
        let rng = &mut self.rngs[e];
        for i in 0..n {
            self.pos[e * n + i] = if i < p {
                [rng.random_range(0.4..0.9), rng.random_range(0.0..1.0)]
            } else if i == p {
                [rng.random_range(0.0..0.2), rng.random_range(0.0..1.0)]
            } else {
                [0.0, 0.0]
            };
        }
        self.t[e] = 0;
    }

    fn observe(&self, e: usize, out: &mut [f32]) {
        let n = self.n();
        let od = 2 * n;
        for i in 0..n {
            let row = &mut out[(e * n + i) * od..(e * n + i + 1) * od];
            row.fill(0.0);
            if self.mask[e * n + i] == 0.0 {
                continue;
            }
            let me = self.pos[e * n + i];
            row[0] = me[0];
            row[1] = me[1];
            let mut k = 2;
            for j in 0..n {
                if j == i {
                    continue;
                }
                if self.mask[e * n + j] > 0.0 {
                    let other = self.pos[e * n + j];
                    row[k] = other[0] - me[0];
                    row[k + 1] = other[1] - me[1];
                }
                k += 2;
            }
        }
    }

    /// Distance from the prey to its nearest predator in env `e`.
    fn nearest(&self, e: usize) -> (usize, f32) {
        let (n, p) = (self.n(), self.prey());
        let prey = self.pos[e * n + p];
        (0..p)
            .map(|i| (i, dist(self.pos[e * n + i], prey)))
            .fold((0, f32::INFINITY), |best, x| if x.1 < best.1 { x } else { best })
    }
}

fn dist(a: [f32; 2], b: [f32; 2]) -> f32 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

impl VecEnv for Pursuit {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, seed: u64) -> &[f32] {
        self.rngs = (0..self.cfg.num_envs)
            .map(|b| ChaCha8Rng::seed_from_u64(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ b as u64))
            .collect();
        let mut obs = std::mem::take(&mut self.obs);
        for e in 0..self.cfg.num_envs {
            self.spawn(e);
            self.observe(e, &mut obs);
        }
        self.obs = obs;
        &self.obs
    }

    fn mask(&self) -> &[f32] {
        &self.mask
    }

    fn step(&mut self, actions: &[f32]) -> Step<'_> {
        let (n, p) = (self.n(), self.prey());
        self.step_mask.copy_from_slice(&self.mask);
        let mut obs = std::mem::take(&mut self.obs);
        let mut final_obs = std::mem::take(&mut self.final_obs);
        for e in 0..self.cfg.num_envs {
            let before = self.nearest(e).1;
            for i in 0..=p {
                let speed = if i < p { self.cfg.predator_speed } else { self.cfg.prey_speed };
                let a = &actions[(e * n + i) * 2..(e * n + i) * 2 + 2];
                let q = &mut self.pos[e * n + i];
                q[0] = (q[0] + a[0].clamp(-1.0, 1.0) * speed).clamp(0.0, 1.0);
                q[1] = (q[1] + a[1].clamp(-1.0, 1.0) * speed).clamp(0.0, 1.0);
            }
            self.t[e] += 1;
            let after = self.nearest(e).1;
            let captured = after <= self.cfg.capture_radius;
            let escaped = !captured && self.pos[e * n + p][0] >= GOAL_X;
            let chase = (before - after) * 10.0;
            let (capture, escape) = (if captured { 10.0 } else { 0.0 }, if escaped { 10.0 } else { 0.0 });
            for i in 0..n {
                let (t0, t1) = if i < p {
                    (chase, capture - escape)
                } else if i == p {
                    (-chase, escape - capture)
                } else {
                    (0.0, 0.0)
                };
                self.term_rewards[(e * n + i) * 2] = t0;
                self.term_rewards[(e * n + i) * 2 + 1] = t1;
                self.rewards[e * n + i] = t0 + t1;
            }
            self.terminated[e] = captured || escaped;
            self.truncated[e] = !self.terminated[e] && self.t[e] >= self.cfg.horizon;
            self.outcome[e] = if captured {
                0
            } else if escaped {
                1
            } else {
                -1
            };
            self.observe(e, &mut final_obs);
            if self.terminated[e] || self.truncated[e] {
                self.spawn(e);
            }
            self.observe(e, &mut obs);
        }
        self.obs = obs;
        self.final_obs = final_obs;
        Step {
            obs: &self.obs,
            final_obs: &self.final_obs,
            rewards: &self.rewards,
            term_rewards: &self.term_rewards,
            mask: &self.step_mask,
            terminated: &self.terminated,
            truncated: &self.truncated,
            outcome: &self.outcome,
        }
    }
}

/// What [`TrainEnv::save_state`] of [`Pursuit`] writes: per environment its RNG (ChaCha8 seed, stream,
/// word position in decimal: RON has no 128-bit integers), positions and step count.
#[derive(serde::Serialize, serde::Deserialize)]
struct PursuitState {
    rngs: Vec<([u8; 32], u64, String)>,
    pos: Vec<[f32; 2]>,
    t: Vec<u32>,
}

impl TrainEnv for Pursuit {
    fn save_state(&self) -> anyhow::Result<Vec<u8>> {
        let rngs =
            self.rngs.iter().map(|r| (r.get_seed(), r.get_stream(), r.get_word_pos().to_string())).collect();
        let state = PursuitState { rngs, pos: self.pos.clone(), t: self.t.clone() };
        Ok(ron::to_string(&state)?.into_bytes())
    }

    fn load_state(&mut self, bytes: &[u8]) -> anyhow::Result<()> {
        let s: PursuitState = ron::from_str(std::str::from_utf8(bytes)?)?;
        let b = self.cfg.num_envs;
        anyhow::ensure!(
            s.rngs.len() == b && s.t.len() == b && s.pos.len() == self.pos.len(),
            "toy pursuit state of another size"
        );
        self.rngs = s
            .rngs
            .into_iter()
            .map(|(seed, stream, pos)| {
                let mut r = ChaCha8Rng::from_seed(seed);
                r.set_stream(stream);
                r.set_word_pos(pos.parse()?);
                Ok(r)
            })
            .collect::<anyhow::Result<_>>()?;
        self.pos = s.pos;
        self.t = s.t;
        Ok(())
    }

    /// Predators head for the prey; the prey heads right, veering away from a predator within 0.3.
    fn scripted_actions(&self, out: &mut [f32]) -> anyhow::Result<()> {
        let (n, p) = (self.n(), self.prey());
        out.fill(0.0);
        for e in 0..self.cfg.num_envs {
            let prey = self.pos[e * n + p];
            for i in 0..p {
                let me = self.pos[e * n + i];
                let d = dist(me, prey).max(1e-6);
                out[(e * n + i) * 2] = (prey[0] - me[0]) / d;
                out[(e * n + i) * 2 + 1] = (prey[1] - me[1]) / d;
            }
            let (k, d) = self.nearest(e);
            let hunter = self.pos[e * n + k];
            let mut v = [1.0f32, 0.0];
            if d < 0.3 {
                let w = (0.3 - d) / 0.3 * 2.0;
                v[0] += w * (prey[0] - hunter[0]) / d.max(1e-6);
                v[1] += w * (prey[1] - hunter[1]) / d.max(1e-6);
            }
            let norm = (v[0] * v[0] + v[1] * v[1]).sqrt().max(1e-6);
            out[(e * n + p) * 2] = v[0] / norm;
            out[(e * n + p) * 2 + 1] = v[1] / norm;
        }
        Ok(())
    }
}
