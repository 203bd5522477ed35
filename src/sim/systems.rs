//! The per-environment computations of one step, each in exactly one function, and the bevy_ecs
//! schedule that runs them over every environment in phase order
//! (Act → Move → Sense → Communicate → Reward → Outcome → Observe): one bevy system, which takes each
//! environment through every stage in turn.

use super::geometry::{disc_box, segment_box};
use super::model::{EnvId, EnvState, Finished, Model};
use crate::compile::{ObsLayout, SelfField, SlotField, System};
use crate::dsl::{RobotIx, Vars};
use bevy_ecs::prelude::*;
use bevy_ecs::schedule::{Schedule, SingleThreadedExecutor};
use glam::Vec2;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

/// What a shard's systems read besides their query and outputs, in one resource (so that a system
/// fetches one parameter for all of it).
#[derive(Resource)]
pub struct ShardRes {
    /// The static model, shared by all shards.
    pub model: Arc<Model>,
    /// The time spent in each system while profiling.
    pub profile: Profile,
    /// The global index of the shard's first environment: batch buffers of the shard are indexed by
    /// `EnvId - start`, while seeding uses the global [`EnvId`].
    pub start: usize,
    /// The batch of actions `[B][N][2]` for the next step (this shard's environments only).
    pub actions: Vec<f32>,
}

/// One of [`Outputs`]' buffers: storage of its own, or a window onto consecutive rows of the whole
/// batch's buffer. Each shard's [`Outputs`] are windows ([`Outputs::windows`]), one shard or several, so
/// its systems write their rows of the batch in place and no step gathers them.
pub struct Buf<T> {
    ptr: std::ptr::NonNull<T>,
    len: usize,
    /// The storage when the buffer owns it (empty for a window); kept only so that `ptr` stays valid.
    _own: Vec<T>,
}

// SAFETY: a `Buf` is used as a `&mut [T]` (owned, or a window whose rows no other `Buf` covers and whose
// storage outlives it, see `Outputs::windows`), so it is as `Send`/`Sync` as the slice.
unsafe impl<T: Send> Send for Buf<T> {}
unsafe impl<T: Sync> Sync for Buf<T> {}

impl<T: Clone> Buf<T> {
    /// `len` copies of `value`, owned.
    fn filled(len: usize, value: T) -> Self {
        let mut own = vec![value; len];
        Buf {
            ptr: std::ptr::NonNull::new(own.as_mut_ptr()).expect("a Vec's pointer is not null"),
            len,
            _own: own,
        }
    }
}

impl<T> Default for Buf<T> {
    fn default() -> Self {
        Buf { ptr: std::ptr::NonNull::dangling(), len: 0, _own: Vec::new() }
    }
}

impl<T> std::ops::Deref for Buf<T> {
    type Target = [T];
    fn deref(&self) -> &[T] {
        // SAFETY: `ptr` points at `len` initialised items: `_own`'s heap storage (which moving `_own`
        // does not move), or rows of a batch buffer that outlives the window (`Outputs::windows`).
        unsafe { std::slice::from_raw_parts(self.ptr.as_ptr(), self.len) }
    }
}

impl<T> std::ops::DerefMut for Buf<T> {
    fn deref_mut(&mut self) -> &mut [T] {
        // SAFETY: as in `deref`; no other `Buf` covers these items.
        unsafe { std::slice::from_raw_parts_mut(self.ptr.as_ptr(), self.len) }
    }
}

/// The batch buffers a step returns (see [`crate::env::Step`]), for the environments of one shard or,
/// in [`crate::sim::SimEnv`], of the whole batch.
#[derive(Resource, Default)]
pub struct Outputs {
    pub obs: Buf<f32>,
    pub final_obs: Buf<f32>,
    pub rewards: Buf<f32>,
    pub term_rewards: Buf<f32>,
    /// Live at the start of the step just taken.
    pub step_mask: Buf<f32>,
    /// Live for the current observations.
    pub mask: Buf<f32>,
    pub terminated: Buf<bool>,
    pub truncated: Buf<bool>,
    pub outcome: Buf<i32>,
}

impl Outputs {
    /// Zeroed buffers for `envs` environments of `na` agents, observation width `d`, `t` reward terms.
    pub fn new(envs: usize, na: usize, d: usize, t: usize) -> Outputs {
        Outputs {
            obs: Buf::filled(envs * na * d, 0.0),
            final_obs: Buf::filled(envs * na * d, 0.0),
            rewards: Buf::filled(envs * na, 0.0),
            term_rewards: Buf::filled(envs * na * t, 0.0),
            step_mask: Buf::filled(envs * na, 0.0),
            mask: Buf::filled(envs * na, 0.0),
            terminated: Buf::filled(envs, false),
            truncated: Buf::filled(envs, false),
            outcome: Buf::filled(envs, -1),
        }
    }

    /// Windows onto disjoint consecutive runs of `lens[k]` environments of these buffers, one
    /// [`Outputs`] per run (a shard's).
    ///
    /// # Safety
    /// The windows point into `self`'s storage: `self` must outlive them, never be read or written while
    /// a window is in use, and the windows must not be used while `self` is (the [`crate::sim::SimEnv`]
    /// that holds both steps its shards, then reads `self`, never both at once).
    pub unsafe fn windows(&mut self, lens: &[usize], na: usize, d: usize, t: usize) -> Vec<Outputs> {
        fn window<T>(rows: &mut [T]) -> Buf<T> {
            let ptr = std::ptr::NonNull::new(rows.as_mut_ptr()).expect("a slice's pointer is not null");
            Buf { ptr, len: rows.len(), _own: Vec::new() }
        }
        let (mut obs, mut final_obs) = (&mut self.obs[..], &mut self.final_obs[..]);
        let (mut rewards, mut term_rewards) = (&mut self.rewards[..], &mut self.term_rewards[..]);
        let (mut step_mask, mut mask) = (&mut self.step_mask[..], &mut self.mask[..]);
        let (mut terminated, mut truncated) = (&mut self.terminated[..], &mut self.truncated[..]);
        let mut outcome = &mut self.outcome[..];
        lens.iter()
            .map(|&n| Outputs {
                obs: window(take(&mut obs, n * na * d)),
                final_obs: window(take(&mut final_obs, n * na * d)),
                rewards: window(take(&mut rewards, n * na)),
                term_rewards: window(take(&mut term_rewards, n * na * t)),
                step_mask: window(take(&mut step_mask, n * na)),
                mask: window(take(&mut mask, n * na)),
                terminated: window(take(&mut terminated, n)),
                truncated: window(take(&mut truncated, n)),
                outcome: window(take(&mut outcome, n)),
            })
            .collect()
    }
}

/// Cuts the first `n` items off `rest`.
fn take<'a, T>(rest: &mut &'a mut [T], n: usize) -> &'a mut [T] {
    let (head, tail) = std::mem::take(rest).split_at_mut(n);
    *rest = tail;
    head
}

/// Time spent in each system of a shard's schedule while on (`mrs bench --profile`); off, a system
/// only reads the flag.
#[derive(Default)]
pub struct Profile {
    on: AtomicBool,
    /// Nanoseconds per system, indexed as [`System::ALL`].
    nanos: [AtomicU64; System::ALL.len()],
}

impl Profile {
    /// Starts (clearing what was measured) or stops timing.
    pub fn set(&self, on: bool) {
        if on {
            for n in &self.nanos {
                n.store(0, Ordering::Relaxed);
            }
        }
        self.on.store(on, Ordering::Relaxed);
    }

    /// Nanoseconds measured in `system`.
    pub fn nanos(&self, system: System) -> u64 {
        System::ALL.iter().position(|&s| s == system).map_or(0, |k| self.nanos[k].load(Ordering::Relaxed))
    }

    /// Whether timing is on.
    #[inline]
    pub fn is_on(&self) -> bool {
        self.on.load(Ordering::Relaxed)
    }

    /// Runs `f`, adding its time to `system`'s when on.
    #[inline]
    fn time<R>(&self, system: System, f: impl FnOnce() -> R) -> R {
        if !self.on.load(Ordering::Relaxed) {
            return f();
        }
        let start = std::time::Instant::now();
        let r = f();
        let k = System::ALL.iter().position(|&s| s == system).unwrap_or(0);
        self.nanos[k].fetch_add(start.elapsed().as_nanos() as u64, Ordering::Relaxed);
        r
    }
}

/// A per-environment computation of the pipeline.
pub type Stage = fn(&Model, &mut EnvState);

/// What a system of the plan runs.
#[derive(Clone, Copy)]
pub enum Runs {
    /// [`act`] on each environment's rows of the batch's actions.
    Act,
    /// A pure computation on one environment's state.
    Stage(Stage),
    /// [`observe`] into the batch buffers; finished environments keep their final state and reset.
    Observe,
}

/// The function each system of the plan runs (the function of this module with the system's name).
pub fn runs(system: System) -> Runs {
    match system {
        System::Act => Runs::Act,
        System::Motion => Runs::Stage(motion),
        System::Capture => Runs::Stage(capture),
        System::Perception => Runs::Stage(perception),
        System::Jamming => Runs::Stage(jamming),
        System::CommMode => Runs::Stage(comm_mode),
        System::Links => Runs::Stage(links),
        System::Rewards => Runs::Stage(rewards),
        System::Outcome => Runs::Stage(outcome),
        System::Observe => Runs::Observe,
    }
}

/// Runs, in order, the stages of the model's plan that `keep` selects: [`System::after_move`] is what
/// `mrs audit` evaluates on a given state, [`System::on_reset`] what a reset runs so that first
/// observations see sensing and comms.
pub fn run_stages(m: &Model, s: &mut EnvState, keep: fn(System) -> bool) {
    for &system in &m.plan.systems {
        if let (true, Runs::Stage(f)) = (keep(system), runs(system)) {
            f(m, s);
        }
    }
}

/// The number of environments from which a shard prefetches each environment's state ahead of its
/// step: below it the shard's states stay in cache between steps, and prefetching only costs
/// instructions (about 300 per env-step in scenario 4).
const PREFETCH_FROM: usize = 64;

/// Builds the schedule of a plan's systems (the model's `plan.systems`), in that order, as one bevy
/// system: the systems before [`System::Observe`] (Act to Outcome), then Observe.
///
/// The system takes each environment through every one of the plan's systems in turn, Observe
/// included (one query pass, the environment's state hot in cache, one bevy system's fixed cost
/// instead of one per system). While the shard's [`Profile`] is on it runs them system by system
/// instead, each over every environment and timed: the same computations on the same states
/// (environments are independent), so the results are the same bits either way.
pub fn schedule(systems: &[System]) -> Schedule {
    let mut schedule = Schedule::default();
    schedule.set_executor(SingleThreadedExecutor::new());
    let split = systems.iter().position(|&s| matches!(runs(s), Runs::Observe)).unwrap_or(systems.len());
    assert!(split + 1 >= systems.len(), "observe is the plan's last system");
    let observes = split < systems.len();
    let stages: Vec<(System, Runs)> = systems[..split].iter().map(|&s| (s, runs(s))).collect();
    let step = move |shard: Res<ShardRes>,
                     mut out: ResMut<Outputs>,
                     mut q: Query<(&EnvId, &mut EnvState, &mut Finished)>| {
        let (m, start, actions) = (&*shard.model, shard.start, &shard.actions);
        let per_env = m.agent_robot.len() * crate::compile::ACT_DIM;
        let out = out.bypass_change_detection();
        let run = |run: Runs, b: usize, s: &mut EnvState| match run {
            Runs::Act => act(m, s, &actions[b * per_env..(b + 1) * per_env]),
            Runs::Stage(f) => f(m, s),
            Runs::Observe => unreachable!("observe runs after the stages"),
        };
        if shard.profile.is_on() {
            for &(system, r) in &stages {
                shard.profile.time(system, || {
                    for (id, mut s, _) in &mut q {
                        run(r, id.0 - start, s.bypass_change_detection());
                    }
                });
            }
            if observes {
                shard.profile.time(System::Observe, || {
                    for (id, mut s, mut fin) in &mut q {
                        let (s, fin) = (s.bypass_change_detection(), fin.bypass_change_detection());
                        observe_env(m, out, id.0, id.0 - start, s, fin);
                    }
                });
            }
        } else {
            // Two environments behind the query: an environment's columns (scattered on the heap,
            // out of cache at large batches) are prefetched while the two before it step.
            let (mut held, mut held2) = (None, None);
            let mut step_env = |id: usize, s: &mut EnvState, fin: &mut Finished| {
                let b = id - start;
                for &(_, r) in &stages {
                    run(r, b, s);
                }
                if observes {
                    observe_env(m, out, id, b, s, fin);
                }
            };
            if actions.len() < PREFETCH_FROM * per_env {
                // A shard that stays in cache from step to step: nothing to prefetch.
                for (id, mut s, mut fin) in &mut q {
                    step_env(id.0, s.bypass_change_detection(), fin.bypass_change_detection());
                }
                return;
            }
            for (id, s, fin) in &mut q {
                s.prefetch();
                let older = held.replace((id.0, s, fin));
                if let Some((id, mut s, mut fin)) = older.and_then(|o| held2.replace(o)) {
                    step_env(id, s.bypass_change_detection(), fin.bypass_change_detection());
                }
            }
            for (id, mut s, mut fin) in held2.into_iter().chain(held) {
                step_env(id, s.bypass_change_detection(), fin.bypass_change_detection());
            }
        }
    };
    // No system has deferred parameters (commands): nothing to apply after the last one.
    schedule.set_apply_final_deferred(false);
    schedule.add_systems(step);
    schedule
}

/// Act: maps each live robot's policy outputs (−1..1) to a velocity through its role's action space
/// ([`crate::scenario::ir::Role::velocity`]: speed onto `[v_min, v_max]` and heading `θ = c + a·π`, or
/// a Cartesian direction), turned clear of obstacles by [`steer_clear`] where the scenario says robots
/// steer themselves (`obstacles.steer_clear`). Also records who is live at the start of the step.
pub fn act(m: &Model, s: &mut EnvState, actions: &[f32]) {
    let n = m.n;
    let (destroyed, live_at_start, vel) = (&s.destroyed[..n], &mut s.live_at_start[..n], &mut s.vel[..n]);
    for r in 0..n {
        live_at_start[r] = !destroyed[r];
        let a = m.robot_agent[r] * crate::compile::ACT_DIM;
        let role = &m.scenario.roles[m.role_of[r]];
        vel[r] = if destroyed[r] { Vec2::ZERO } else { role.velocity([actions[a], actions[a + 1]]) };
    }
    // Steering reads positions and obstacles only, so turning every velocity after all are set gives
    // what turning each as it is set would.
    if m.scenario.obstacles.steer_clear && !s.obstacles.is_empty() {
        for r in 0..n {
            let v = s.vel[r];
            s.vel[r] = steer_clear(m, s, r, v, v.length() * m.scenario.world.dt);
        }
    }
}

/// Headings tried, in order, when the straight move is blocked: ±15°, ±30°, … ±180°.
const STEER_STEPS: usize = 12;

/// Moves of look-ahead along a heading that must stay clear of obstacles.
const LOOK_AHEAD: usize = 2;

/// `dir` turned by the smallest multiple of 15° (alternating sides, the side nearer `dir` first) whose
/// next [`LOOK_AHEAD`] moves of length `step` from robot `r`'s position stay outside every obstacle;
/// `dir` itself when it is clear, when nothing is clear, or when it is zero. The turn keeps `dir`'s
/// length. A robot that would otherwise press against an obstacle for a whole episode (a blocked move
/// leaves it where it was, Eq. 6) slides around it instead. Every scripted policy steers with it, and
/// so does [`act`] for every robot of a scenario with `obstacles.steer_clear` (MODEL.md, Sect. 2.2).
pub fn steer_clear(m: &Model, s: &EnvState, r: usize, dir: Vec2, step: f32) -> Vec2 {
    if s.obstacles.is_empty() || dir.length_squared() < 1e-9 {
        return dir;
    }
    let p = s.pos[r];
    // Every point tried lies within LOOK_AHEAD moves of p (clamping to the world keeps it there): only
    // obstacles whose boxes reach that far can block, and a robot far from all of them goes on at once.
    // The margin keeps rounding from dropping an obstacle whose box only touches the reach.
    let reach = disc_box(p, step * LOOK_AHEAD as f32 * 1.001 + 1e-3);
    let near = || s.obstacles.iter().filter(|o| o.box_overlaps(&reach));
    if near().next().is_none() {
        return dir;
    }
    let clear = |d: Vec2| {
        let u = d.normalize_or_zero();
        (1..=LOOK_AHEAD).all(|k| {
            let q = (p + u * step * k as f32).clamp(Vec2::ZERO, m.world);
            !near().any(|o| o.contains(q))
        })
    };
    if clear(dir) {
        return dir;
    }
    let turn = std::f32::consts::PI / STEER_STEPS as f32;
    for k in 1..=STEER_STEPS {
        for side in [1.0f32, -1.0] {
            let d = Vec2::from_angle(side * turn * k as f32).rotate(dir);
            if clear(d) {
                return d;
            }
        }
    }
    dir
}

/// Move: `p += v·dt`, clamped to the world; a move ending inside an obstacle is blocked (the robot stays)
/// and counts as a hit (Eq. 6).
pub fn motion(m: &Model, s: &mut EnvState) {
    let dt = m.scenario.world.dt;
    s.step += 1;
    s.hit_mask = 0;
    for r in 0..m.n {
        s.hit[r] = false;
        if s.destroyed[r] {
            continue;
        }
        let next = (s.pos[r] + s.vel[r] * dt).clamp(Vec2::ZERO, m.world);
        if s.obstacles.iter().any(|o| o.contains(next)) {
            s.hit[r] = true;
            s.hit_mask |= 1 << r;
        } else {
            s.pos[r] = next;
        }
    }
}

/// Move: robots of a captured role within a capturer's destruction radius are destroyed (Sect. 3.1 (3));
/// they leave the world (masked, excluded from every set). Refreshes the live robots per role.
pub fn capture(m: &Model, s: &mut EnvState) {
    let n = m.n;
    let mut live = live_mask(m, s);
    let (pos, destroyed) = (&s.pos[..n], &mut s.destroyed[..n]);
    for r in 0..n {
        let targets = m.capture_targets[r];
        if targets == 0 || live & (1 << r) == 0 {
            continue;
        }
        let (radius, p) = (m.capture[r].0, pos[r]);
        let mut bits = live & targets;
        while bits != 0 {
            let v = bits.trailing_zeros() as usize;
            bits &= bits - 1;
            if p.distance(pos[v]) <= radius {
                destroyed[v] = true;
                live &= !(1 << v);
            }
        }
    }
    s.live_mask = live;
    for (role, &robots) in m.role_robots.iter().enumerate() {
        push_bits(&mut s.role_live, role, live & robots);
    }
}

/// The robots of `s` not destroyed, as a bit mask.
fn live_mask(m: &Model, s: &EnvState) -> u64 {
    s.destroyed[..m.n].iter().enumerate().fold(0u64, |acc, (r, &d)| if d { acc } else { acc | 1 << r })
}

/// Sense: opponents within `r_s` (Eq. 1), or every opponent under global observation.
pub fn perception(m: &Model, s: &mut EnvState) {
    let (n, live) = (m.n, s.live_mask);
    let (pos, sensed_mask, sets) = (&s.pos[..n], &mut s.sensed_mask[..n], &mut s.sensed);
    for r in 0..n {
        let mut sensed = 0u64;
        if live & (1 << r) != 0 {
            let global = m.observation[r] == crate::scenario::ir::ObservationKind::Global;
            let opponents = live & m.opponents[r];
            if global {
                sensed = opponents;
            } else {
                let (rs, p) = (m.sensing_radius[r], pos[r]);
                let mut bits = opponents;
                while bits != 0 {
                    let o = bits.trailing_zeros() as usize;
                    bits &= bits - 1;
                    if p.distance(pos[o]) <= rs {
                        sensed |= 1 << o;
                    }
                }
            }
        }
        sensed_mask[r] = sensed;
        push_bits(sets, r, sensed);
    }
}

/// Sense: for each jammer, the live robots with comm modes strictly within its jamming radius `r_o`
/// (Eq. 13's set; strict, matching Eq. 3's `d_il < r_o`).
pub fn jamming(m: &Model, s: &mut EnvState) {
    let (n, live) = (m.n, s.live_mask);
    let (pos, jamming_mask, sets) = (&s.pos[..n], &mut s.jamming_mask[..n], &mut s.jamming);
    for r in 0..n {
        let mut jammed = 0u64;
        if let (true, Some(ro)) = (live & (1 << r) != 0, m.jamming_radius[r]) {
            let p = pos[r];
            let mut bits = live & m.comm_robots & !(1 << r);
            while bits != 0 {
                let v = bits.trailing_zeros() as usize;
                bits &= bits - 1;
                if p.distance(pos[v]) < ro {
                    jammed |= 1 << v;
                }
            }
        }
        jamming_mask[r] = jammed;
        push_bits(sets, r, jammed);
    }
}

/// Communicate: the comm mode of each robot, the first declared mode whose condition holds, and its
/// radius `r_c` (Eq. 3). No mode holding (or no comm) gives radius 0.
///
/// Robots are taken in index order, each seeing the radii already set this step for the robots
/// before it; the view of the state ([`Model::columns`]) is built again only after a radius changed.
pub fn comm_mode(m: &Model, s: &mut EnvState) {
    let mut modes = std::mem::take(&mut s.comm_mode);
    let mut r = 0;
    while r < m.n {
        let c = m.columns(s);
        let mut changed = None;
        while r < m.n {
            let mut mode = -1i16;
            let mut radius = 0.0;
            if m.has_comm[r] && !s.destroyed[r] {
                for (k, cm) in m.scenario.roles[m.role_of[r]].comm_modes.iter().enumerate() {
                    if cm.when.condition(&c, Some(r as RobotIx)) {
                        mode = k as i16;
                        radius = cm.radius;
                        break;
                    }
                }
            }
            modes[r] = mode;
            r += 1;
            if radius.to_bits() != c.comm_radius[r - 1].to_bits() {
                changed = Some((r - 1, radius));
                break;
            }
        }
        if let Some((k, radius)) = changed {
            s.comm_radius[k] = radius;
        }
    }
    s.comm_mode = modes;
}

/// Communicate: links `d_ik ≤ min(r_i, r_k)` between teammates (with line of sight where the scenario's
/// obstacles block links), `c_i` (Eq. 2); groups by DFS over links (Eq. 4); joint sensing, the union of
/// the group's sensed sets (Eq. 5); whether the group's joint comm scope touches an obstacle (Eq. 7).
pub fn links(m: &Model, s: &mut EnvState) {
    let n = m.n;
    let block = m.scenario.obstacles.block_links;
    // The fields as separate borrows: their buffers' addresses stay in registers across the stores.
    let EnvState {
        pos,
        comm_radius,
        obstacles,
        link_mask,
        linked,
        sensed_mask,
        group_id,
        scope_hits: scope_hit,
        scope_mask,
        group_mask,
        joint_mask,
        group,
        joint_sensed,
        visible,
        live_mask,
        ..
    } = s;
    let (pos, comm_radius, obstacles, sensed_mask) =
        (&pos[..n], &comm_radius[..n], &obstacles[..], &sensed_mask[..n]);
    let (link_mask, group_mask, joint_mask) =
        (&mut link_mask[..n], &mut group_mask[..n], &mut joint_mask[..n]);
    let (group_id, scope_hit, visible) = (&mut group_id[..n], &mut scope_hit[..n], &mut visible[..n]);
    let live = *live_mask;
    link_mask.fill(0);
    for i in 0..n {
        // Live teammates with comm modes after `i` (pairs once each).
        let mut bits = live & m.comm_mates[i] & !(u64::MAX >> (63 - i));
        if live & (1 << i) == 0 || bits == 0 {
            continue;
        }
        let (pi, ri) = (pos[i], comm_radius[i]);
        while bits != 0 {
            let k = bits.trailing_zeros() as usize;
            bits &= bits - 1;
            let range = ri.min(comm_radius[k]);
            if range <= 0.0 || pi.distance(pos[k]) > range {
                continue;
            }
            if block {
                // The segment's box once, tested against every obstacle's.
                let (pk, seg) = (pos[k], segment_box(pi, pos[k]));
                if obstacles.iter().any(|o| o.blocks_segment_within(&seg, pi, pk)) {
                    continue;
                }
            }
            link_mask[i] |= 1 << k;
            link_mask[k] |= 1 << i;
        }
    }
    for (r, &mask) in link_mask.iter().enumerate() {
        push_bits(linked, r, mask);
    }
    // Groups: DFS over links (on bit masks) from each not-yet-grouped robot, in index order (Eq. 4).
    let all = crate::dsl::low_bits(n);
    let mut unassigned = all;
    let mut scopes = 0u64;
    let mut next_group = 0u32;
    while unassigned != 0 {
        let start = unassigned.trailing_zeros() as usize;
        let mut members = 0u64;
        let mut frontier = 1u64 << start;
        while frontier != 0 {
            let v = frontier.trailing_zeros() as usize;
            frontier &= frontier - 1;
            members |= 1 << v;
            frontier |= link_mask[v] & !members;
        }
        unassigned &= !members;
        // Joint sensing (Eq. 5) and joint comm scope (Eq. 7) of this group.
        let mut joint = 0u64;
        let mut scope_hits = false;
        let mut bits = members;
        while bits != 0 {
            let v = bits.trailing_zeros() as usize;
            bits &= bits - 1;
            joint |= sensed_mask[v];
            let (c, rc) = (pos[v], comm_radius[v]);
            // (`intersects_disc` is false unless the radius is > 0: a robot without comm range tests none.)
            scope_hits = scope_hits
                || (rc > 0.0 && {
                    let disc = disc_box(c, rc);
                    obstacles.iter().any(|o| o.intersects_disc_within(&disc, c, rc))
                });
        }
        if scope_hits {
            scopes |= members;
        }
        let mut bits = members;
        while bits != 0 {
            let v = bits.trailing_zeros() as usize;
            bits &= bits - 1;
            group_id[v] = next_group;
            scope_hit[v] = scope_hits;
            group_mask[v] = members;
            joint_mask[v] = joint;
            push_bits(group, v, members);
            push_bits(joint_sensed, v, joint);
        }
        next_group += 1;
    }
    *scope_mask = scopes;
    // What each robot sees in its observation ([`visible`]), as bit masks.
    for r in 0..n {
        let seen = if m.observation[r] == crate::scenario::ir::ObservationKind::Global {
            live
        } else {
            // Group members are teammates by construction; joint-sensed robots are opponents.
            (group_mask[r] | joint_mask[r]) & live
        };
        visible[r] = seen | 1 << r;
    }
}

/// Sets row `row` to the robots of bit mask `bits`, in index order.
#[inline(always)]
fn push_bits(sets: &mut super::model::Sets, row: usize, bits: u64) {
    sets.set_row(row, bits);
}

/// Reward: each role's reward terms (compiled DSL) for every robot live at the start of the step;
/// `total` is their sum (terminal rewards are added by [`outcome`]).
pub fn rewards(m: &Model, s: &mut EnvState) {
    let t = m.max_terms;
    // Taken out while the state is read (no allocation: the vectors are moved, then put back).
    let (mut terms_out, mut totals) = (std::mem::take(&mut s.terms), std::mem::take(&mut s.total));
    let c = m.columns(s);
    for r in 0..m.n {
        let terms = &m.scenario.roles[m.role_of[r]].rewards;
        let out = &mut terms_out[r * t..r * t + terms.len()];
        if !s.live_at_start[r] {
            out.fill(0.0);
            totals[r] = 0.0;
            continue;
        }
        // The role's terms in one pass, with one set of variables.
        let mut vars = Vars::new(r as RobotIx);
        let mut total = 0.0;
        for (term, o) in terms.iter().zip(out) {
            let v = term.expr.lowered_number()(&c, &mut vars) as f32;
            // `+ 0.0` turns a negative zero (e.g. `k2 · 0`) into 0.
            *o = v + 0.0;
            total += v;
        }
        totals[r] = total;
    }
    s.terms = terms_out;
    s.total = totals;
}

/// Outcome: the first outcome whose condition holds, in priority order, ends the episode (terminated, or
/// truncated for a time-limit outcome) and adds its terminal rewards; reaching the horizon truncates.
pub fn outcome(m: &Model, s: &mut EnvState) {
    s.outcome = -1;
    s.terminated = false;
    s.truncated = false;
    let c = m.columns(s);
    let fired = m.scenario.outcomes.iter().position(|o| o.when.condition(&c, None));
    if let Some(k) = fired {
        let o = &m.scenario.outcomes[k];
        s.outcome = k as i32;
        if o.truncation {
            s.truncated = true;
        } else {
            s.terminated = true;
        }
        let mut totals = std::mem::take(&mut s.total);
        let c = m.columns(s);
        for (role, expr) in &o.rewards {
            for (r, total) in totals.iter_mut().enumerate() {
                if m.role_of[r] == *role && s.live_at_start[r] {
                    *total += expr.number(&c, Some(r as RobotIx));
                }
            }
        }
        s.total = totals;
    }
    if s.outcome < 0 && s.step >= m.scenario.world.horizon {
        s.truncated = true;
    }
}

/// The slot block [`observe`] writes in one piece: relative (2), visible, linked, velocity (2).
const SLOT_ORDER: [(SlotField, usize); 4] =
    [(SlotField::Relative, 0), (SlotField::Visible, 2), (SlotField::Linked, 3), (SlotField::Velocity, 4)];
const _: () = {
    let mut i = 0;
    while i < SLOT_ORDER.len() {
        let at = ObsLayout::slot(0, SLOT_ORDER[i].0) - ObsLayout::slot(0, SlotField::Relative);
        assert!(at == SLOT_ORDER[i].1, "slot layout changed: update observe");
        i += 1;
    }
    assert!(ObsLayout::SLOT_BLOCK == 6, "slot layout changed: update observe");
};

/// Whether robot `r` sees robot `k` in its observation: itself always; otherwise not when `k` is
/// destroyed; every robot under global observation; under local observation teammates in its group
/// (Eq. 4) and joint-sensed opponents (Eq. 5). Computed as bit masks at the end of [`links`].
pub fn visible(s: &EnvState, r: usize, k: usize) -> bool {
    s.visible[r] & (1 << k) != 0
}

/// Observe: writes environment `s`'s observation rows `[N][obs_dim]` in the plan's [`ObsLayout`] and
/// its mask row.
pub fn observe(m: &Model, s: &EnvState, obs: &mut [f32], mask: &mut [f32]) {
    let (n, d) = (m.n, m.plan.layout.dim());
    let horizon = m.scenario.world.horizon.max(1) as f32;
    let side = m.world.x.max(m.world.y);
    // Per-robot columns cut to the robot count, so that a slot's robot indexes them unchecked.
    let (pos, vel, slot_at) = (&s.pos[..n], &s.vel[..n], &m.slot_at[..n]);
    let time = s.step as f32 / horizon;
    obs.fill(0.0);
    for (a, (robot, mask)) in m.agent_robot.iter().zip(&mut mask[..]).enumerate() {
        let Some(r) = *robot else {
            *mask = 0.0;
            continue;
        };
        let r = r as usize;
        *mask = if s.destroyed[r] { 0.0 } else { 1.0 };
        if s.destroyed[r] {
            continue;
        }
        let row = &mut obs[a * d..(a + 1) * d];
        let vmax = m.obs_speed[r];
        let pr = pos[r];
        let p = pr / m.world * 2.0 - Vec2::ONE;
        let v = vel[r] / vmax;
        let at = ObsLayout::own;
        row[at(SelfField::Position)..][..2].copy_from_slice(&[p.x, p.y]);
        row[at(SelfField::Velocity)..][..2].copy_from_slice(&[v.x, v.y]);
        row[at(SelfField::CommRadius)] = s.comm_radius[r] / side;
        row[at(SelfField::Time)] = time;
        let linked = s.link_mask[r];
        // The visible robots that fill an agent slot, each written into its slot.
        let mut visible = s.visible[r] & m.slotted & crate::dsl::low_bits(n);
        while visible != 0 {
            let k = visible.trailing_zeros() as usize;
            visible &= visible - 1;
            let (pk, vk, at) = (pos[k], vel[k], slot_at[k]);
            let rel = (pk - pr) / m.world;
            let vk = vk / vmax;
            let link = (linked >> k & 1) as f32;
            // The slot's whole block in one write, fields in `SLOT_ORDER`.
            row[at..at + ObsLayout::SLOT_BLOCK].copy_from_slice(&[rel.x, rel.y, 1.0, link, vk.x, vk.y]);
        }
    }
}

/// Observe for one environment (global index `id`, row `b` of the shard's buffers): its rewards,
/// flags and observations into the shard's buffers, and the automatic reset when it finished.
fn observe_env(m: &Model, out: &mut Outputs, id: usize, b: usize, s: &mut EnvState, fin: &mut Finished) {
    let (na, d, t) = (m.agent_robot.len(), m.obs_dim, m.max_terms);
    // This environment's rows of the per-agent buffers, sliced once.
    let rewards = &mut out.rewards[b * na..(b + 1) * na];
    let step_mask = &mut out.step_mask[b * na..(b + 1) * na];
    let term_rows = &mut out.term_rewards[b * na * t..(b + 1) * na * t];
    if m.slots_are_robots {
        // Agent `a` is robot `a`: the rows are the state's, copied whole.
        rewards.copy_from_slice(&s.total);
        term_rows.copy_from_slice(&s.terms);
        for (mask, &live) in step_mask.iter_mut().zip(&s.live_at_start) {
            *mask = if live { 1.0 } else { 0.0 };
        }
    } else {
        per_agent_rewards(m, s, rewards, step_mask, term_rows);
    }
    out.terminated[b] = s.terminated;
    out.truncated[b] = s.truncated;
    out.outcome[b] = s.outcome;
    let rows = b * na * d..(b + 1) * na * d;
    let mask = b * na..(b + 1) * na;
    observe(m, s, &mut out.final_obs[rows.clone()], &mut out.mask[mask.clone()]);
    fin.fresh = s.terminated || s.truncated;
    if fin.fresh {
        fin.state.clone_from(s);
        // The global `id` seeds the next episode.
        let (seed, episode) = (s.seed, s.episode + 1);
        super::spawn::reset_env(m, s, seed, id, episode);
        observe(m, s, &mut out.obs[rows], &mut out.mask[mask]);
    } else {
        let (obs, fin_obs) = (&mut out.obs, &out.final_obs);
        obs[rows.clone()].copy_from_slice(&fin_obs[rows]);
    }
}

/// [`observe_env`]'s rewards, term rewards and step mask of each agent slot from its robot's
/// (zeros for an absent slot).
fn per_agent_rewards(
    m: &Model,
    s: &EnvState,
    rewards: &mut [f32],
    step_mask: &mut [f32],
    term_rows: &mut [f32],
) {
    let t = m.max_terms;
    for (a, robot) in m.agent_robot.iter().enumerate() {
        let row = &mut term_rows[a * t..(a + 1) * t];
        match *robot {
            Some(r) => {
                let r = r as usize;
                rewards[a] = s.total[r];
                row.copy_from_slice(&s.terms[r * t..(r + 1) * t]);
                step_mask[a] = if s.live_at_start[r] { 1.0 } else { 0.0 };
            }
            None => {
                rewards[a] = 0.0;
                row.fill(0.0);
                step_mask[a] = 0.0;
            }
        }
    }
}
