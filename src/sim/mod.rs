//! Plan → bevy_ecs World holding B environments + Schedule (shape queries: `scenario::geometry`).
//!
//! One entity per environment carries its [`model::EnvState`] and [`model::EnvId`]; a single-threaded
//! schedule of coarse systems ([`systems`]) steps all of them. Large batches are split into shards, each
//! its own World and schedule, stepped in parallel by a persistent worker pool (`pool`). Every quantity
//! of MODEL.md is computed by one function of [`systems`] and read by rewards, observations and audits
//! alike; DSL expressions are evaluated in their lowered form ([`crate::dsl::Expr::number`]).

pub mod bench;
pub mod model;
mod pool;
pub mod scripted;
mod snapshot;
pub mod spawn;
pub mod state;
pub mod systems;

/// Shape queries (parry2d) live with the shapes they answer for; the simulator uses them from there.
pub use crate::scenario::geometry;

use crate::audit::{AuditReport, RobotAudit};
use crate::compile::SlotLayout;
use crate::dsl::RobotIx;
use crate::env::{AgentSpec, EnvSpec, Step, VecEnv};
use crate::scenario::ir::Scenario;
use bevy_ecs::prelude::*;
use glam::Vec2;
use model::{EnvId, EnvState, Finished, Model};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use systems::{Outputs, ShardRes};

/// Most robots one environment may hold (sets are bit masks of this width).
pub use crate::scenario::ir::MAX_ROBOTS;

/// Fewest environments per shard: smaller batches are not split across threads (waking a worker and
/// waiting for it each step would cost more than it saves).
pub const MIN_ENVS_PER_SHARD: usize = 128;

/// Most environments one [`SimEnv`] holds (each costs its state and observation rows; more would
/// exhaust memory before they helped).
pub const MAX_ENVS: usize = 65_536;

/// Most worker threads a [`SimEnv`] uses.
pub const MAX_THREADS: usize = 16;

/// Shards per worker thread, so that workers balance the load when some cores are busy elsewhere.
pub const SHARDS_PER_THREAD: usize = 4;

/// The number of threads [`SimEnv::new`] uses: `MRS_SIM_THREADS` when set to a positive integer, else the
/// machine's available parallelism, capped at [`MAX_THREADS`].
pub fn default_threads() -> usize {
    std::env::var("MRS_SIM_THREADS")
        .ok()
        .and_then(|v| v.trim().parse::<usize>().ok())
        .filter(|&t| t >= 1)
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .min(MAX_THREADS)
}

/// A contiguous run of environments `start..start + len` in their own World and Schedule, stepped by
/// one thread at a time.
struct Shard {
    world: World,
    schedule: Schedule,
    start: usize,
    /// Entity of each of the shard's environments, by index within the shard.
    entities: Vec<Entity>,
}

/// CONTRACT: the simulator as a [`VecEnv`] of `num_envs` environments of `scenario`, laid out per
/// `slots` (default: the scenario's own counts). Also: `audit(b)` and `scripted_actions`.
///
/// The environments are split into contiguous shards, each a bevy_ecs World with its own schedule,
/// stepped in parallel by worker threads that take shards one at a time. Environment `b` is seeded from `(seed, b, episode)`
/// whatever the shard count, so trajectories are bit-identical for any `B` and any number of threads.
pub struct SimEnv {
    spec: EnvSpec,
    model: Arc<Model>,
    shards: Vec<Shard>,
    /// Worker threads stepping the shards (the calling thread and the pool's).
    threads: usize,
    /// The persistent workers besides the calling thread (none for a single shard).
    pool: pool::Pool,
    /// The whole batch's buffers; each shard's [`Outputs`] are windows onto its rows.
    out: Outputs,
}

impl SimEnv {
    /// Builds `num_envs` environments of `scenario`, sharded over [`default_threads`] threads.
    pub fn new(scenario: &Scenario, slots: Option<&SlotLayout>, num_envs: usize) -> anyhow::Result<Self> {
        Self::with_threads(scenario, slots, num_envs, default_threads())
    }

    /// Builds `num_envs` environments of `scenario` stepped by at most `threads` threads: with more than
    /// one, the batch is split into up to [`SHARDS_PER_THREAD`] shards per thread of at least
    /// [`MIN_ENVS_PER_SHARD`] environments each (one shard, one thread when the batch is smaller).
    pub fn with_threads(
        scenario: &Scenario,
        slots: Option<&SlotLayout>,
        num_envs: usize,
        threads: usize,
    ) -> anyhow::Result<Self> {
        let model = Model::new(scenario, slots)?;
        if model.n > MAX_ROBOTS {
            anyhow::bail!(crate::diagnostic::UserError::plain(format!(
                "{}: {} robots per environment; the simulator supports at most {MAX_ROBOTS}",
                scenario.source.display(),
                model.n
            )));
        }
        anyhow::ensure!(num_envs >= 1, "at least one environment is needed");
        if num_envs > MAX_ENVS {
            anyhow::bail!(crate::diagnostic::UserError::plain(format!(
                "{num_envs} environments asked for; at most {MAX_ENVS} are stepped together"
            )));
        }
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
        let (na, d, t) = (spec.agents.len(), spec.obs_dim, spec.max_terms);
        let threads = threads.clamp(1, MAX_THREADS).min((num_envs / MIN_ENVS_PER_SHARD).max(1));
        let count = if threads > 1 {
            (threads * SHARDS_PER_THREAD).min(num_envs / MIN_ENVS_PER_SHARD).max(threads)
        } else {
            1
        };
        let mut shards = Vec::with_capacity(count);
        let mut start = 0;
        for k in 0..count {
            let len = num_envs / count + usize::from(k < num_envs % count);
            let mut world = World::new();
            world.insert_resource(ShardRes {
                model: model.clone(),
                profile: systems::Profile::default(),
                start,
                actions: vec![0.0; len * na * crate::compile::ACT_DIM],
            });
            world.insert_resource(Outputs::default());
            // Every live state first, then the copies kept for finished episodes: an environment's
            // columns lie together on the heap, next to the following environment's, and apart from
            // the copies, which a step touches only when its episode ends.
            let states: Vec<EnvState> = (0..len).map(|_| EnvState::new(&model)).collect();
            let kept: Vec<EnvState> = states.iter().map(EnvState::clone).collect();
            let entities = (start..start + len)
                .zip(states.into_iter().zip(kept))
                .map(|(b, (state, kept))| {
                    world.spawn((EnvId(b), Finished { state: kept, fresh: false }, state)).id()
                })
                .collect();
            shards.push(Shard { world, schedule: systems::schedule(&model.plan.systems), start, entities });
            start += len;
        }
        // The shards (one or several) write their rows of the batch's buffers in place.
        let mut out = Outputs::new(num_envs, na, d, t);
        let lens: Vec<usize> = shards.iter().map(|sh| sh.entities.len()).collect();
        // SAFETY: `out` moves into the SimEnv with the shards and is never resized; its heap
        // storage lives as long as they do. The shards write it only inside `step` and `reset`,
        // and `outputs` reads it only outside them.
        for (shard, window) in shards.iter_mut().zip(unsafe { out.windows(&lens, na, d, t) }) {
            shard.world.insert_resource(window);
        }
        let workers = if count > 1 { threads - 1 } else { 0 };
        let mut env = SimEnv { spec, model, shards, threads, out, pool: pool::Pool::new(workers) };
        env.reset(0);
        Ok(env)
    }

    /// The number of worker threads stepping the environments.
    pub fn threads(&self) -> usize {
        self.threads
    }

    /// The number of shards (Worlds) the environments are split into.
    pub fn shards(&self) -> usize {
        self.shards.len()
    }

    /// Starts (clearing what was measured) or stops timing every system of every shard's schedule.
    pub fn set_profiling(&mut self, on: bool) {
        for shard in &self.shards {
            shard.world.resource::<ShardRes>().profile.set(on);
        }
    }

    /// Seconds spent in each system since profiling started, summed over shards (thread time, so with
    /// several threads it exceeds the wall time), for the systems of the plan in schedule order.
    pub fn profile(&self) -> Vec<(crate::compile::System, f64)> {
        self.model
            .plan
            .systems
            .iter()
            .map(|&system| {
                let nanos: u64 =
                    self.shards.iter().map(|sh| sh.world.resource::<ShardRes>().profile.nanos(system)).sum();
                (system, nanos as f64 * 1e-9)
            })
            .collect()
    }

    /// The static model (scenario, plan, per-robot lookups).
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// The shard holding environment `b`, and `b`'s index within it.
    fn shard_of(&self, b: usize) -> (usize, usize) {
        let k = self.shards.partition_point(|sh| sh.start <= b) - 1;
        (k, b - self.shards[k].start)
    }

    /// The World and entity of environment `b`.
    fn entity(&self, b: usize) -> (&World, Entity) {
        let (k, i) = self.shard_of(b);
        (&self.shards[k].world, self.shards[k].entities[i])
    }

    /// The current state of environment `b`.
    pub fn state(&self, b: usize) -> &EnvState {
        let (world, e) = self.entity(b);
        world.get::<EnvState>(e).expect("every env entity has a state")
    }

    /// The state after the last step's move: the pre-reset copy when `b` finished on the last step.
    fn audited_state(&self, b: usize) -> &EnvState {
        let (world, e) = self.entity(b);
        let fin = world.get::<Finished>(e).expect("every env entity has a Finished");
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
        let (k, i) = self.shard_of(b);
        let shard = &mut self.shards[k];
        let entity = shard.entities[i];
        if let Some(mut fin) = shard.world.get_mut::<Finished>(entity) {
            fin.fresh = false;
        }
        let mut s = shard.world.get_mut::<EnvState>(entity).expect("every env entity has a state");
        s.pos.copy_from_slice(positions);
        if let Some(obs) = obstacles {
            s.obstacles = obs.to_vec();
        }
        spawn::start_episode(&model, &mut s);
        s.step = step;
        systems::run_stages(&model, &mut s, crate::compile::System::after_move);
    }

    /// The audit view of environment `b` after the last step's move (before any automatic reset).
    pub fn audit(&self, b: usize) -> AuditReport {
        audit_report(&self.model, self.audited_state(b))
    }

    /// Writes scripted actions `[B][N][act_dim]` for every agent: prey head for the protected area
    /// while evading the nearest predator; jammers move toward the densest predator group; predators
    /// chase the nearest joint-sensed prey, else patrol.
    pub fn scripted_actions(&self, out: &mut [f32]) {
        self.scripted_actions_holding(&[], out);
    }

    /// [`SimEnv::scripted_actions`] with the prey of environment `b` holding back until step `hold[b]`
    /// of its episode (see [`scripted::actions`]; an environment past the end of `hold` does not hold).
    pub fn scripted_actions_holding(&self, hold: &[u32], out: &mut [f32]) {
        let per_env = self.spec.agents.len() * crate::compile::ACT_DIM;
        for shard in &self.shards {
            for (i, &e) in shard.entities.iter().enumerate() {
                let b = shard.start + i;
                let s = shard.world.get::<EnvState>(e).expect("every env entity has a state");
                let until = hold.get(b).copied().unwrap_or(0);
                scripted::actions(&self.model, s, until, &mut out[b * per_env..(b + 1) * per_env]);
            }
        }
    }

    /// The whole batch's buffers, which the shards' windows filled in place.
    fn outputs(&self) -> &Outputs {
        &self.out
    }
}

impl Shard {
    /// Resets every environment of the shard (see [`VecEnv::reset`]).
    fn reset(&mut self, model: &Model, seed: u64, na: usize, d: usize) {
        let mut q = self.world.query::<(&EnvId, &mut EnvState, &mut Finished)>();
        let mut out = std::mem::take(&mut *self.world.resource_mut::<Outputs>());
        for (id, mut s, mut fin) in q.iter_mut(&mut self.world) {
            spawn::reset_env(model, &mut s, seed, id.0, 0);
            fin.fresh = false;
            let b = id.0 - self.start;
            let rows = b * na * d..(b + 1) * na * d;
            systems::observe(model, &s, &mut out.obs[rows.clone()], &mut out.mask[b * na..(b + 1) * na]);
            out.final_obs[rows.clone()].copy_from_slice(&out.obs[rows]);
        }
        out.rewards.fill(0.0);
        out.term_rewards.fill(0.0);
        out.terminated.fill(false);
        out.truncated.fill(false);
        out.outcome.fill(-1);
        *self.world.resource_mut::<Outputs>() = out;
    }

    /// Runs one step of the shard's schedule on `actions` (its environments' rows).
    fn step(&mut self, actions: &[f32]) {
        self.world.resource_mut::<ShardRes>().actions.copy_from_slice(actions);
        self.schedule.run(&mut self.world);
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
        let (na, d) = (self.spec.agents.len(), self.spec.obs_dim);
        for shard in &mut self.shards {
            shard.reset(&self.model, seed, na, d);
        }
        &self.outputs().obs
    }

    fn mask(&self) -> &[f32] {
        &self.outputs().mask
    }

    fn step(&mut self, actions: &[f32]) -> Step<'_> {
        let per_env = self.spec.agents.len() * self.spec.act_dim;
        match self.shards.as_mut_slice() {
            [one] => one.step(actions),
            shards => {
                // Each shard is a job; workers take the next job until none is left, so a worker
                // slowed by other processes on its core takes fewer shards. A shard writes its rows
                // of the batch's buffers in place (its `Outputs` are windows onto them).
                let jobs: Vec<Mutex<Option<_>>> = shards
                    .iter_mut()
                    .map(|shard| {
                        let rows =
                            &actions[shard.start * per_env..(shard.start + shard.entities.len()) * per_env];
                        Mutex::new(Some((shard, rows)))
                    })
                    .collect();
                let next = AtomicUsize::new(0);
                let work = || {
                    while let Some(job) = jobs.get(next.fetch_add(1, Ordering::Relaxed)) {
                        let taken = job.lock().unwrap_or_else(std::sync::PoisonError::into_inner).take();
                        if let Some((shard, rows)) = taken {
                            shard.step(rows);
                        }
                    }
                };
                self.pool.run(&work);
            }
        }
        let out = self.outputs();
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
