//! Plan → bevy_ecs World holding B environments + Schedule; the only user of parry2d (geometry.rs).
//!
//! One entity per environment carries its [`model::EnvState`] and [`model::EnvId`]; a single-threaded
//! schedule of coarse systems ([`systems`]) steps all of them. Every quantity of MODEL.md is computed by
//! one function of [`systems`] and read by rewards, observations and audits alike.

pub mod bench;
pub mod geometry;
pub mod model;
pub mod spawn;
pub mod state;
pub mod systems;

use crate::audit::{AuditReport, RobotAudit};
use crate::compile::SlotLayout;
use crate::dsl::RobotIx;
use crate::env::{AgentSpec, EnvSpec, Step, VecEnv};
use crate::scenario::ir::Scenario;
use bevy_ecs::prelude::*;
use glam::Vec2;
use model::{EnvId, EnvState, Finished, Model};
use std::sync::Arc;
use systems::{Actions, ModelRes, Outputs};

/// Most robots one environment may hold (sets are bit masks of this width).
pub const MAX_ROBOTS: usize = 64;

/// CONTRACT: the simulator as a [`VecEnv`] of `num_envs` environments of `scenario`, laid out per
/// `slots` (default: the scenario's own counts). Also: `audit(b)` and `scripted_actions`.
pub struct SimEnv {
    spec: EnvSpec,
    model: Arc<Model>,
    world: World,
    schedule: Schedule,
    /// Entity of each environment, by index.
    entities: Vec<Entity>,
}

impl SimEnv {
    /// Builds `num_envs` environments of `scenario` in one bevy_ecs World.
    pub fn new(scenario: &Scenario, slots: Option<&SlotLayout>, num_envs: usize) -> anyhow::Result<Self> {
        let model = Model::new(scenario, slots)?;
        if model.n > MAX_ROBOTS {
            anyhow::bail!(crate::diagnostic::UserError::plain(format!(
                "{}: {} robots per environment; the simulator supports at most {MAX_ROBOTS}",
                scenario.source.display(),
                model.n
            )));
        }
        anyhow::ensure!(num_envs >= 1, "at least one environment is needed");
        let model = Arc::new(model);
        let spec = EnvSpec {
            num_envs,
            agents: model
                .plan
                .agents
                .iter()
                .map(|a| AgentSpec {
                    id: a.id.clone(),
                    role: a.role.clone(),
                    team: a.team.clone(),
                    reward_terms: scenario
                        .role_id(&a.role)
                        .map(|r| scenario.roles[r].rewards.iter().map(|t| t.name.clone()).collect())
                        .unwrap_or_default(),
                })
                .collect(),
            obs_dim: model.obs_dim,
            act_dim: crate::compile::ACT_DIM,
            max_terms: model.max_terms,
            outcomes: scenario.outcomes.iter().map(|o| o.name.clone()).collect(),
            outcome_winners: scenario.outcomes.iter().map(|o| o.winner.clone()).collect(),
            horizon: scenario.world.horizon,
        };
        let mut world = World::new();
        let (na, d, t) = (spec.agents.len(), spec.obs_dim, spec.max_terms);
        world.insert_resource(ModelRes(model.clone()));
        world.insert_resource(Actions(vec![0.0; num_envs * na * crate::compile::ACT_DIM]));
        world.insert_resource(Outputs {
            obs: vec![0.0; num_envs * na * d],
            final_obs: vec![0.0; num_envs * na * d],
            rewards: vec![0.0; num_envs * na],
            term_rewards: vec![0.0; num_envs * na * t],
            step_mask: vec![0.0; num_envs * na],
            mask: vec![0.0; num_envs * na],
            terminated: vec![false; num_envs],
            truncated: vec![false; num_envs],
            outcome: vec![-1; num_envs],
        });
        let entities = (0..num_envs)
            .map(|b| {
                let state = EnvState::new(&model);
                world.spawn((EnvId(b), Finished { state: state.clone(), fresh: false }, state)).id()
            })
            .collect();
        let mut env = SimEnv { spec, model, world, schedule: systems::schedule(), entities };
        env.reset(0);
        Ok(env)
    }

    /// The static model (scenario, plan, per-robot lookups).
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// The current state of environment `b`.
    pub fn state(&self, b: usize) -> &EnvState {
        self.world.get::<EnvState>(self.entities[b]).expect("every env entity has a state")
    }

    /// The state after the last step's move: the pre-reset copy when `b` finished on the last step.
    fn audited_state(&self, b: usize) -> &EnvState {
        let fin = self.world.get::<Finished>(self.entities[b]).expect("every env entity has a Finished");
        if fin.fresh { &fin.state } else { self.state(b) }
    }

    /// Replaces environment `b`'s positions (and obstacles, when given) and evaluates the state as after
    /// a move: capture, sensing, comms, rewards and outcome, without stepping. Used by `mrs audit`.
    pub fn set_state(
        &mut self,
        b: usize,
        positions: &[Vec2],
        obstacles: Option<&[geometry::Solid]>,
        step: u32,
    ) {
        let model = self.model.clone();
        let entity = self.entities[b];
        if let Some(mut fin) = self.world.get_mut::<Finished>(entity) {
            fin.fresh = false;
        }
        let mut s = self.world.get_mut::<EnvState>(entity).expect("every env entity has a state");
        s.pos.copy_from_slice(positions);
        if let Some(obs) = obstacles {
            s.obstacles = obs.to_vec();
        }
        spawn::start_episode(&model, &mut s);
        s.step = step;
        for (_, stage) in systems::stages_after_move() {
            stage(&model, &mut s);
        }
    }

    /// The audit view of environment `b` after the last step's move (before any automatic reset).
    pub fn audit(&self, b: usize) -> AuditReport {
        audit_report(&self.model, self.audited_state(b))
    }

    /// Writes scripted actions `[B][N][act_dim]` for every agent: prey head for the protected area
    /// while evading the nearest predator; jammers move toward the densest predator group; predators
    /// chase the nearest joint-sensed prey, else patrol.
    pub fn scripted_actions(&self, out: &mut [f32]) {
        let per_env = self.spec.agents.len() * crate::compile::ACT_DIM;
        for (b, &e) in self.entities.iter().enumerate() {
            let s = self.world.get::<EnvState>(e).expect("every env entity has a state");
            scripted(&self.model, s, &mut out[b * per_env..(b + 1) * per_env]);
        }
    }
}

/// The scripted policy for one environment (see [`SimEnv::scripted_actions`]).
fn scripted(m: &Model, s: &EnvState, out: &mut [f32]) {
    out.fill(0.0);
    let sc = &m.scenario;
    let protected = sc.area_id("protected").map(|a| &m.areas[a]);
    for r in 0..m.n {
        if s.destroyed[r] {
            continue;
        }
        let role = &sc.roles[m.role_of[r]];
        let p = s.pos[r];
        let nearest = |pred: &dyn Fn(usize) -> bool| {
            (0..m.n)
                .filter(|&k| k != r && !s.destroyed[k] && pred(k))
                .min_by(|&a, &b| p.distance(s.pos[a]).total_cmp(&p.distance(s.pos[b])))
        };
        let dir = if role.jamming_radius.is_some() {
            // Toward the centroid of the largest group of comm robots.
            let mut best: Option<(usize, Vec2)> = None;
            for k in 0..m.n {
                if s.destroyed[k] || !m.has_comm[k] || m.teammates(r, k) {
                    continue;
                }
                let g = s.group.row(k);
                if best.is_none_or(|(len, _)| g.len() > len) {
                    let c = g.iter().map(|&v| s.pos[v as usize]).sum::<Vec2>() / g.len() as f32;
                    best = Some((g.len(), c));
                }
            }
            best.map_or(Vec2::ZERO, |(_, c)| c - p)
        } else if !role.captures.is_empty() {
            // Chase the nearest joint-sensed capturable robot, else patrol.
            let target = s
                .joint_sensed
                .row(r)
                .iter()
                .map(|&k| k as usize)
                .filter(|&k| role.captures.contains(&m.role_of[k]))
                .min_by(|&a, &b| p.distance(s.pos[a]).total_cmp(&p.distance(s.pos[b])));
            match (target, role.patrol_area) {
                (Some(k), _) => s.pos[k] - p,
                (None, Some(area)) => {
                    let (lo, hi) = m.areas[area].bounds();
                    // Sweep the patrol area vertically around its centre line.
                    let phase = (s.step as f32 * 0.05 + r as f32).sin();
                    Vec2::new((lo.x + hi.x) * 0.5, lo.y + (hi.y - lo.y) * (0.5 + 0.4 * phase)) - p
                }
                (None, None) => Vec2::ZERO,
            }
        } else {
            // Head for the protected area while evading the nearest opponent capturer.
            let goal = protected.map_or(Vec2::new(0.0, p.y), |a| {
                let (lo, hi) = a.bounds();
                Vec2::new(hi.x.min(m.world.x) * 0.5 + lo.x * 0.5, p.y.clamp(lo.y, hi.y))
            });
            let mut d = (goal - p).normalize_or_zero();
            if let Some(k) =
                nearest(&|k| !m.teammates(r, k) && sc.roles[m.role_of[k]].capture_radius.is_some())
            {
                let away = p - s.pos[k];
                let dist = away.length().max(1e-3);
                d += away / dist * (30.0 / dist).min(2.0);
            }
            d
        };
        let a = m.robot_agent[r] * crate::compile::ACT_DIM;
        if dir.length_squared() < 1e-9 {
            out[a] = -1.0;
            out[a + 1] = 0.0;
        } else {
            let theta = dir.y.atan2(dir.x).rem_euclid(std::f32::consts::TAU);
            out[a] = 1.0;
            out[a + 1] = theta / std::f32::consts::PI - 1.0;
        }
    }
}

/// Builds the [`AuditReport`] of one environment state.
pub fn audit_report(m: &Model, s: &EnvState) -> AuditReport {
    let ids: Vec<String> = (0..m.n).map(|r| m.robot_id(r)).collect();
    let names = |set: &[RobotIx]| set.iter().map(|&k| ids[k as usize].clone()).collect::<Vec<_>>();
    // Groups numbered by first appearance in robot order; destroyed robots are singletons.
    let mut group_of = vec![usize::MAX; m.n];
    let mut groups: Vec<Vec<String>> = Vec::new();
    for r in 0..m.n {
        if group_of[r] != usize::MAX {
            continue;
        }
        let members: Vec<usize> =
            if s.destroyed[r] { vec![r] } else { s.group.row(r).iter().map(|&k| k as usize).collect() };
        for &k in &members {
            group_of[k] = groups.len();
        }
        groups.push(members.iter().map(|&k| ids[k].clone()).collect());
    }
    let robots = (0..m.n)
        .map(|r| {
            let role = &m.scenario.roles[m.role_of[r]];
            let comm_mode = usize::try_from(s.comm_mode[r])
                .ok()
                .map_or_else(|| "none".to_string(), |k| role.comm_modes[k].name.clone());
            RobotAudit {
                id: ids[r].clone(),
                role: role.name.clone(),
                position: s.pos[r].to_array(),
                comm_mode,
                comm_radius: s.comm_radius[r],
                group: group_of[r],
                linked: names(s.linked.row(r)),
                sensed: names(s.sensed.row(r)),
                joint_sensed: names(s.joint_sensed.row(r)),
                jamming: names(s.jamming.row(r)),
                destroyed: s.destroyed[r],
                rewards: role
                    .rewards
                    .iter()
                    .enumerate()
                    .map(|(k, t)| (t.name.clone(), s.terms[r * m.max_terms + k]))
                    .collect(),
                reward_total: s.total[r],
            }
        })
        .collect();
    let outcome = usize::try_from(s.outcome)
        .ok()
        .map_or_else(|| "running".to_string(), |k| m.scenario.outcomes[k].name.clone());
    AuditReport { robots, groups, outcome, obstacles: s.obstacles.iter().map(|o| o.shape.clone()).collect() }
}

impl VecEnv for SimEnv {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, seed: u64) -> &[f32] {
        let model = self.model.clone();
        let (na, d) = (self.spec.agents.len(), self.spec.obs_dim);
        let mut q = self.world.query::<(&EnvId, &mut EnvState, &mut Finished)>();
        let mut out = std::mem::take(&mut *self.world.resource_mut::<Outputs>());
        for (id, mut s, mut fin) in q.iter_mut(&mut self.world) {
            let b = id.0;
            spawn::reset_env(&model, &mut s, seed, b, 0);
            fin.fresh = false;
            let rows = b * na * d..(b + 1) * na * d;
            systems::observe(&model, &s, &mut out.obs[rows.clone()], &mut out.mask[b * na..(b + 1) * na]);
            out.final_obs[rows.clone()].copy_from_slice(&out.obs[rows]);
        }
        out.rewards.fill(0.0);
        out.term_rewards.fill(0.0);
        out.terminated.fill(false);
        out.truncated.fill(false);
        out.outcome.fill(-1);
        *self.world.resource_mut::<Outputs>() = out;
        &self.world.resource::<Outputs>().obs
    }

    fn mask(&self) -> &[f32] {
        &self.world.resource::<Outputs>().mask
    }

    fn step(&mut self, actions: &[f32]) -> Step<'_> {
        {
            let mut a = self.world.resource_mut::<Actions>();
            a.0.copy_from_slice(actions);
        }
        self.schedule.run(&mut self.world);
        let out = self.world.resource::<Outputs>();
        Step {
            obs: &out.obs,
            final_obs: &out.final_obs,
            rewards: &out.rewards,
            term_rewards: &out.term_rewards,
            mask: &out.step_mask,
            terminated: &out.terminated,
            truncated: &out.truncated,
            outcome: &out.outcome,
        }
    }
}
