//! The simulator's data: the static [`Model`] of a scenario (shared by every environment) and the
//! per-environment [`EnvState`], with the [`Quantities`] view DSL expressions are evaluated against.

use super::geometry::Solid;
use crate::compile::{Plan, SlotLayout};
use crate::dsl::{AreaId, Areas, Columns, Quantities, RobotIx};
use crate::scenario::ir::{ObservationKind, RoleId, Scenario};
use bevy_ecs::component::Component;
use glam::Vec2;

/// Everything about a scenario that does not change during an episode, with per-robot lookups.
#[derive(Debug)]
pub struct Model {
    pub scenario: Scenario,
    pub plan: Plan,
    /// Robots per environment.
    pub n: usize,
    /// Per robot: its role.
    pub role_of: Vec<RoleId>,
    /// Per robot: its team (index into `teams`).
    pub team_of: Vec<u16>,
    pub teams: Vec<String>,
    /// Per team: the areas named by `in_area` in the conditions of the outcomes it wins, in outcome
    /// order (where its scripted robots head).
    pub goal_areas: Vec<Vec<usize>>,
    /// Per team: the same for the outcomes the other teams win (what its scripted robots guard).
    pub guarded_areas: Vec<Vec<usize>>,
    /// Per robot: index within its role.
    pub index_in_role: Vec<u32>,
    /// Per robot: whether its role communicates (has comm modes).
    pub has_comm: Vec<bool>,
    /// Per robot: observation kind of its role.
    pub observation: Vec<ObservationKind>,
    /// Per robot: its role's sensing radius `r_s` (0 when it has none).
    pub sensing_radius: Vec<f32>,
    /// Per robot: its role's jamming radius `r_o`, if it jams.
    pub jamming_radius: Vec<Option<f32>>,
    /// Per robot: number of reward terms of its role.
    pub term_count: Vec<usize>,
    /// Per role: the mask of its robots (bit `k` = robot `k`).
    pub role_robots: Vec<u64>,
    /// Per robot: the robots of the other teams (who it may sense).
    pub opponents: Vec<u64>,
    /// Per robot: its teammates with comm modes (itself excluded; empty when it has none).
    pub comm_mates: Vec<u64>,
    /// The robots with comm modes.
    pub comm_robots: u64,
    /// Per robot: the robots of the roles it captures (0: captures nothing).
    pub capture_targets: Vec<u64>,
    /// Per robot: its destruction radius and the bit mask of roles it captures (0: captures nothing).
    pub capture: Vec<(f32, u64)>,
    /// Random obstacle generators (by index) whose constraints admitted a placement in a trial run;
    /// the others are skipped at every reset instead of failing their tries again.
    pub feasible_generators: Vec<bool>,
    /// Areas prepared for queries, by [`AreaId`].
    pub areas: Vec<Solid>,
    /// Spawn regions by role.
    pub spawns: Vec<Solid>,
    /// Fixed obstacles.
    pub fixed_obstacles: Vec<Solid>,
    pub world: Vec2,
    /// Agent slots: the robot filling each (None: absent slot, always masked).
    pub agent_robot: Vec<Option<RobotIx>>,
    /// Per robot: its agent slot.
    pub robot_agent: Vec<usize>,
    /// Whether agent slot `k` is robot `k` for every slot and robot (the per-agent buffers then have
    /// the per-robot state's rows in the same order).
    pub slots_are_robots: bool,
    /// The robots that fill an agent slot.
    pub slotted: u64,
    /// Per robot: where its agent slot's block starts in an observation row (`ObsLayout::slot`).
    pub slot_at: Vec<usize>,
    /// Per robot: the speed its observation's velocities are divided by (its role's `v_max`, at least
    /// 1e-6).
    pub obs_speed: Vec<f32>,
    pub obs_dim: usize,
    pub max_terms: usize,
}

impl Model {
    /// Prepares the static model of `scenario` laid out per `slots`.
    pub fn new(
        scenario: &Scenario,
        slots: Option<&SlotLayout>,
    ) -> Result<Model, crate::diagnostic::UserError> {
        let plan = crate::compile::plan(scenario, slots)?;
        let mut teams: Vec<String> = Vec::new();
        let (mut role_of, mut team_of, mut index_in_role, mut has_comm, mut observation, mut term_count) =
            (vec![], vec![], vec![], vec![], vec![], vec![]);
        let mut capture = vec![];
        for (rid, role) in scenario.roles.iter().enumerate() {
            let team = match teams.iter().position(|t| *t == role.team) {
                Some(t) => t,
                None => {
                    teams.push(role.team.clone());
                    teams.len() - 1
                }
            };
            for k in 0..role.count {
                role_of.push(rid);
                team_of.push(team as u16);
                index_in_role.push(k);
                has_comm.push(!role.comm_modes.is_empty());
                observation.push(role.observation);
                term_count.push(role.rewards.len());
                let mask = role.captures.iter().filter(|&&c| c < 64).fold(0u64, |m, &c| m | 1 << c);
                capture.push((
                    role.capture_radius.unwrap_or(0.0),
                    if role.capture_radius.is_some() { mask } else { 0 },
                ));
            }
        }
        let n = role_of.len();
        let mut agent_robot = Vec::with_capacity(plan.agents.len());
        let mut robot_agent = vec![0; n];
        for (a, slot) in plan.agents.iter().enumerate() {
            let robot = scenario.role_id(&slot.role).and_then(|rid| {
                let k: u32 = slot.id.rsplit('#').next()?.parse().ok()?;
                (k < scenario.roles[rid].count)
                    .then(|| scenario.roles[..rid].iter().map(|r| r.count).sum::<u32>() + k)
            });
            if let Some(r) = robot {
                robot_agent[r as usize] = a;
            }
            agent_robot.push(robot);
        }
        let (mut goal_areas, mut guarded_areas) =
            (vec![Vec::new(); teams.len()], vec![Vec::new(); teams.len()]);
        for o in &scenario.outcomes {
            let Some(w) = o.winner.as_ref().and_then(|w| teams.iter().position(|t| t == w)) else { continue };
            for a in o.when.areas_entered() {
                for t in 0..teams.len() {
                    let list: &mut Vec<usize> =
                        if t == w { &mut goal_areas[t] } else { &mut guarded_areas[t] };
                    if !list.contains(&a) {
                        list.push(a);
                    }
                }
            }
        }
        // Robot sets as bit masks (bit `k` = robot `k`); robots past the 64th (refused by the simulator,
        // see `MAX_ROBOTS`) get no bit.
        let bit = |k: usize| 1u64.checked_shl(k as u32).unwrap_or(0);
        let mut role_robots = vec![0u64; scenario.roles.len()];
        for (r, &role) in role_of.iter().enumerate() {
            role_robots[role] |= bit(r);
        }
        let team_robots =
            |r: usize| (0..n).filter(|&k| team_of[k] == team_of[r]).fold(0u64, |m, k| m | bit(k));
        let comm_robots = (0..n).filter(|&k| has_comm[k]).fold(0u64, |m, k| m | bit(k));
        let all = (0..n).fold(0u64, |m, k| m | bit(k));
        let opponents = (0..n).map(|r| all & !team_robots(r)).collect();
        let comm_mates =
            (0..n).map(|r| if has_comm[r] { team_robots(r) & comm_robots & !bit(r) } else { 0 }).collect();
        let capture_targets = (0..n)
            .map(|r| (0..n).filter(|&v| capture[r].1 & bit(role_of[v]) != 0).fold(0u64, |m, v| m | bit(v)))
            .collect();
        let sensing_radius =
            role_of.iter().map(|&r| scenario.roles[r].sensing_radius.unwrap_or(0.0)).collect();
        let jamming_radius = role_of.iter().map(|&r| scenario.roles[r].jamming_radius).collect();
        let slots_are_robots =
            agent_robot.len() == n && agent_robot.iter().enumerate().all(|(a, r)| *r == Some(a as RobotIx));
        let obs_speed = role_of.iter().map(|&r| scenario.roles[r].speed.1.max(1e-6)).collect();
        let mut model = Model {
            n,
            role_robots,
            opponents,
            comm_mates,
            comm_robots,
            capture_targets,
            goal_areas,
            guarded_areas,
            capture,
            feasible_generators: vec![true; scenario.obstacles.random.len()],
            role_of,
            team_of,
            teams,
            index_in_role,
            has_comm,
            observation,
            sensing_radius,
            jamming_radius,
            term_count,
            areas: scenario.areas.iter().map(|a| Solid::new(&a.shape)).collect(),
            spawns: scenario.roles.iter().map(|r| Solid::new(&r.spawn)).collect(),
            fixed_obstacles: scenario.obstacles.fixed.iter().map(Solid::new).collect(),
            world: scenario.world.size,
            obs_dim: plan.obs_dim,
            max_terms: scenario.roles.iter().map(|r| r.rewards.len()).max().unwrap_or(0),
            slotted: agent_robot.iter().flatten().fold(0u64, |m, &r| m | bit(r as usize)),
            slot_at: robot_agent
                .iter()
                .map(|&a| crate::compile::ObsLayout::slot(a, crate::compile::SlotField::Relative))
                .collect(),
            obs_speed,
            slots_are_robots,
            agent_robot,
            robot_agent,
            plan,
            scenario: scenario.clone(),
        };
        model.feasible_generators = super::spawn::feasible_generators(&model);
        Ok(model)
    }

    /// Random obstacle generators that could not place a single obstacle (their constraints leave no
    /// room), as `(index, count)`: the simulator places none of them.
    pub fn infeasible_generators(&self) -> Vec<(usize, u32)> {
        self.feasible_generators
            .iter()
            .enumerate()
            .filter(|(_, ok)| !**ok)
            .map(|(k, _)| (k, self.scenario.obstacles.random[k].count))
            .collect()
    }

    /// `role#index` of robot `r`.
    pub fn robot_id(&self, r: usize) -> String {
        format!("{}#{}", self.scenario.roles[self.role_of[r]].name, self.index_in_role[r])
    }

    /// The lowered DSL evaluator's view of state `s` ([`crate::dsl::Expr::number`]): the same quantities
    /// [`View`] shows, as columns and bit masks.
    #[inline]
    pub fn columns<'a>(&'a self, s: &'a EnvState) -> Columns<'a> {
        Columns {
            pos: &s.pos,
            comm_radius: &s.comm_radius,
            role_of: &self.role_of,
            role_robots: &self.role_robots,
            live: s.live_mask,
            hit: s.hit_mask,
            scope_hits: s.scope_mask,
            sensed: &s.sensed_mask,
            joint_sensed: &s.joint_mask,
            linked: &s.link_mask,
            group: &s.group_mask,
            jamming: &s.jamming_mask,
            step: s.step,
            areas: &self.areas,
        }
    }

    /// Whether robots `a` and `b` are teammates.
    pub fn teammates(&self, a: usize, b: usize) -> bool {
        self.team_of[a] == self.team_of[b]
    }
}

/// Fixed-capacity rows of robot indices (one row per robot or role), without allocation per step.
#[derive(Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct Sets {
    width: usize,
    data: Vec<RobotIx>,
    len: Vec<u32>,
    /// Per row: the mask [`Sets::set_row`] last wrote it from (`None` after a [`Sets::push`]), so that
    /// writing the same mask again leaves the row as it is. Not saved: a set read back from a
    /// checkpoint has none, and its rows are written again on their first `set_row`.
    #[serde(skip)]
    written: Vec<Option<u64>>,
}

impl Clone for Sets {
    fn clone(&self) -> Self {
        Sets {
            width: self.width,
            data: self.data.clone(),
            len: self.len.clone(),
            written: self.written.clone(),
        }
    }
    fn clone_from(&mut self, source: &Self) {
        self.width = source.width;
        self.data.clone_from(&source.data);
        self.len.clone_from(&source.len);
        self.written.clone_from(&source.written);
    }
}

impl Sets {
    pub fn new(rows: usize, width: usize) -> Sets {
        Sets { width, data: vec![0; rows * width], len: vec![0; rows], written: vec![Some(0); rows] }
    }
    #[inline]
    pub fn row(&self, r: usize) -> &[RobotIx] {
        &self.data[r * self.width..r * self.width + self.len[r] as usize]
    }
    #[inline]
    pub fn clear(&mut self, r: usize) {
        self.len[r] = 0;
        if let Some(w) = self.written.get_mut(r) {
            *w = Some(0);
        }
    }
    #[inline]
    pub fn push(&mut self, r: usize, x: RobotIx) {
        let l = self.len[r] as usize;
        self.data[r * self.width + l] = x;
        self.len[r] += 1;
        if let Some(w) = self.written.get_mut(r) {
            *w = None;
        }
    }
    /// Sets row `r` to the robots of bit mask `bits` (at most the row's width), in index order.
    #[inline(always)]
    pub fn set_row(&mut self, r: usize, bits: u64) {
        if self.written.get(r) != Some(&Some(bits)) {
            self.write_row(r, bits);
        }
    }

    /// [`Sets::set_row`] for a row not written from `bits` last.
    #[inline(never)]
    fn write_row(&mut self, r: usize, mut bits: u64) {
        let mask = bits;
        let row = &mut self.data[r * self.width..(r + 1) * self.width];
        let mut l = 0;
        while bits != 0 && l < row.len() {
            row[l] = bits.trailing_zeros();
            bits &= bits - 1;
            l += 1;
        }
        self.len[r] = l as u32;
        if self.written.len() != self.len.len() {
            self.written.resize(self.len.len(), None);
        }
        self.written[r] = Some(mask);
    }
    #[inline]
    pub fn contains(&self, r: usize, x: RobotIx) -> bool {
        self.row(r).contains(&x)
    }

    /// Whether `self` has `like`'s rows and width, every row within the width and every index below
    /// `robots` (a set read back from a checkpoint must not index outside its environment).
    pub fn fits(&self, like: &Sets, robots: usize) -> bool {
        self.width == like.width
            && self.data.len() == like.data.len()
            && self.len.len() == like.len.len()
            && self.len.iter().all(|&l| l as usize <= self.width)
            && self.data.iter().all(|&x| (x as usize) < robots.max(1))
    }
}

/// The state of one environment: positions and every derived quantity of the last step.
/// One ECS entity per environment carries it (with its [`EnvId`]). `clone_from` reuses allocations.
/// Serialized whole into checkpoints ([`super::SimEnv::save_state`]) so a resumed run continues exactly.
#[derive(Debug, Component, serde::Serialize, serde::Deserialize)]
pub struct EnvState {
    pub pos: Vec<Vec2>,
    /// Velocity of the last move (m/s), from the action.
    pub vel: Vec<Vec2>,
    pub destroyed: Vec<bool>,
    /// Not destroyed at the start of the current step.
    pub live_at_start: Vec<bool>,
    /// The last move was blocked by an obstacle (Eq. 6).
    pub hit: Vec<bool>,
    /// Live robots per role.
    pub role_live: Sets,
    /// Opponents sensed (Eq. 1).
    pub sensed: Sets,
    /// Opponents joint-sensed by the group (Eq. 5).
    pub joint_sensed: Sets,
    /// Directly linked teammates (Eq. 2).
    pub linked: Sets,
    /// Group members including self (Eq. 4).
    pub group: Sets,
    /// For jammers: robots with comm modes within the jamming radius (Eq. 13).
    pub jamming: Sets,
    /// Per robot: bit mask of the robots it sees in its observation (see `systems::visible`).
    pub visible: Vec<u64>,
    /// Per robot: `linked` as a bit mask.
    pub link_mask: Vec<u64>,
    /// Per robot: `sensed` as a bit mask.
    pub sensed_mask: Vec<u64>,
    /// Per robot: `joint_sensed`, `group` and `jamming` as bit masks (derived each step: not saved).
    #[serde(skip)]
    pub joint_mask: Vec<u64>,
    #[serde(skip)]
    pub group_mask: Vec<u64>,
    #[serde(skip)]
    pub jamming_mask: Vec<u64>,
    /// Robots not destroyed, robots whose move was blocked (`hit`) and robots whose group's comm scope
    /// touches an obstacle (`scope_hits`), as bit masks (derived each step: not saved).
    #[serde(skip)]
    pub live_mask: u64,
    #[serde(skip)]
    pub hit_mask: u64,
    #[serde(skip)]
    pub scope_mask: u64,
    /// Group index per robot (groups numbered by their smallest member).
    pub group_id: Vec<u32>,
    /// Index of the comm mode in the role's list, −1 for none (Eq. 3).
    pub comm_mode: Vec<i16>,
    /// Comm radius `r_c` (Eq. 3).
    pub comm_radius: Vec<f32>,
    /// The group's joint comm scope touches an obstacle (Eq. 7).
    pub scope_hits: Vec<bool>,
    /// Steps taken in this episode.
    pub step: u32,
    /// Seed of the current `reset` and episodes started since it (for per-episode seeding).
    pub seed: u64,
    pub episode: u64,
    /// Obstacles in force (fixed plus this episode's random ones).
    pub obstacles: Vec<Solid>,
    /// Reward per term per robot (`n × max_terms`), and total per robot (terms plus terminal rewards).
    pub terms: Vec<f32>,
    pub total: Vec<f32>,
    /// Outcome index fired this step, or −1.
    pub outcome: i32,
    pub terminated: bool,
    pub truncated: bool,
}

/// Calls `$m!(dst, src; fields...)` with every field of [`EnvState`].
macro_rules! env_state_fields {
    ($m:ident, $dst:ident, $src:ident) => {
        $m!($dst, $src; pos, vel, destroyed, live_at_start, hit, role_live, sensed, joint_sensed, linked,
            group, jamming, visible, link_mask, sensed_mask, joint_mask, group_mask, jamming_mask, live_mask,
            hit_mask, scope_mask, group_id, comm_mode, comm_radius, scope_hits, step, seed, episode,
            obstacles, terms, total, outcome, terminated, truncated)
    };
}

macro_rules! cloned {
    ($dst:ident, $src:ident; $($f:ident),*) => {
        EnvState { $($f: $src.$f.clone()),* }
    };
}

macro_rules! cloned_from {
    ($dst:ident, $src:ident; $($f:ident),*) => {
        $($dst.$f.clone_from(&$src.$f);)*
    };
}

impl Clone for EnvState {
    fn clone(&self) -> Self {
        let src = self;
        env_state_fields!(cloned, dst, src)
    }
    fn clone_from(&mut self, source: &Self) {
        let dst = self;
        env_state_fields!(cloned_from, dst, source);
    }
}

impl EnvState {
    /// An empty state sized for `m`.
    pub fn new(m: &Model) -> EnvState {
        let n = m.n;
        EnvState {
            pos: vec![Vec2::ZERO; n],
            vel: vec![Vec2::ZERO; n],
            destroyed: vec![false; n],
            live_at_start: vec![true; n],
            hit: vec![false; n],
            role_live: Sets::new(m.scenario.roles.len(), n),
            sensed: Sets::new(n, n),
            joint_sensed: Sets::new(n, n),
            linked: Sets::new(n, n),
            group: Sets::new(n, n),
            jamming: Sets::new(n, n),
            visible: vec![0; n],
            link_mask: vec![0; n],
            sensed_mask: vec![0; n],
            joint_mask: vec![0; n],
            group_mask: vec![0; n],
            jamming_mask: vec![0; n],
            live_mask: crate::dsl::low_bits(n),
            hit_mask: 0,
            scope_mask: 0,
            group_id: vec![0; n],
            comm_mode: vec![-1; n],
            comm_radius: vec![0.0; n],
            scope_hits: vec![false; n],
            step: 0,
            seed: 0,
            episode: 0,
            obstacles: Vec::new(),
            terms: vec![0.0; n * m.max_terms],
            total: vec![0.0; n],
            outcome: -1,
            terminated: false,
            truncated: false,
        }
    }
}

/// Asks the CPU to bring the cache line at `p` in ahead of use (a hint: no effect on results).
#[inline(always)]
fn prefetch_line<T>(p: *const T) {
    // SAFETY: a prefetch never faults, whatever the address, and reads nothing the program sees.
    #[cfg(target_arch = "x86_64")]
    unsafe {
        std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(p as *const i8)
    };
    #[cfg(not(target_arch = "x86_64"))]
    let _ = p;
}

/// [`prefetch_line`] of `v`'s first and last lines: all of a column of up to 128 bytes (a per-robot
/// column of a few robots), wherever its start falls in a line.
#[inline(always)]
fn prefetch<T>(v: &[T]) {
    let p = v.as_ptr() as *const u8;
    prefetch_line(p);
    prefetch_line(p.wrapping_add(std::mem::size_of_val(v).saturating_sub(1)));
}

/// [`prefetch_line`] of every line of `v`.
#[inline(always)]
fn prefetch_all<T>(v: &[T]) {
    let (p, bytes) = (v.as_ptr() as *const u8, std::mem::size_of_val(v));
    let mut off = 0;
    while off < bytes {
        prefetch_line(p.wrapping_add(off));
        off += 64;
    }
}

impl Sets {
    /// [`prefetch`]es the rows.
    #[inline(always)]
    fn prefetch(&self) {
        prefetch_all(&self.data);
        prefetch(&self.len);
        prefetch(&self.written);
    }
}

impl EnvState {
    /// Brings the state's heap columns into cache ahead of a step (the schedule calls it for the next
    /// environment while it steps the current one, whose columns lie elsewhere on the heap).
    #[inline]
    pub fn prefetch(&self) {
        prefetch(&self.pos);
        prefetch(&self.vel);
        prefetch(&self.destroyed);
        prefetch(&self.live_at_start);
        prefetch(&self.hit);
        for sets in
            [&self.role_live, &self.sensed, &self.joint_sensed, &self.linked, &self.group, &self.jamming]
        {
            sets.prefetch();
        }
        for masks in [
            &self.visible,
            &self.link_mask,
            &self.sensed_mask,
            &self.joint_mask,
            &self.group_mask,
            &self.jamming_mask,
        ] {
            prefetch(masks);
        }
        prefetch(&self.group_id);
        prefetch(&self.comm_mode);
        prefetch(&self.comm_radius);
        prefetch(&self.scope_hits);
        prefetch_all(&self.obstacles);
        prefetch_all(&self.terms);
        prefetch(&self.total);
    }
}

impl EnvState {
    /// Gives a state read back from a checkpoint (that [`EnvState::fits`] `like`, a fresh state of the same
    /// model) the derived masks its file does not hold; the next step recomputes them before they are read.
    pub fn restore_derived(&mut self, like: &EnvState) {
        let derived = [
            (&mut self.joint_mask, &like.joint_mask),
            (&mut self.group_mask, &like.group_mask),
            (&mut self.jamming_mask, &like.jamming_mask),
        ];
        for (mine, fresh) in derived {
            mine.clone_from(fresh);
        }
        self.live_mask =
            self.destroyed.iter().enumerate().fold(0, |m, (r, &d)| if d { m } else { m | 1 << r });
        self.hit_mask = self.hit.iter().enumerate().fold(0, |m, (r, &h)| if h { m | 1 << r } else { m });
        self.scope_mask =
            self.scope_hits.iter().enumerate().fold(0, |m, (r, &h)| if h { m | 1 << r } else { m });
    }

    /// Whether a state read back from a checkpoint has the sizes of `like` (a fresh state of the same
    /// model) and only finite positions, so stepping it cannot index out of bounds.
    pub fn fits(&self, like: &EnvState) -> bool {
        let n = like.pos.len();
        let sizes = [
            (self.pos.len(), n),
            (self.vel.len(), n),
            (self.destroyed.len(), n),
            (self.live_at_start.len(), n),
            (self.hit.len(), n),
            (self.visible.len(), n),
            (self.link_mask.len(), n),
            (self.sensed_mask.len(), n),
            (self.group_id.len(), n),
            (self.comm_mode.len(), n),
            (self.comm_radius.len(), n),
            (self.scope_hits.len(), n),
            (self.terms.len(), like.terms.len()),
            (self.total.len(), n),
        ];
        let sets = [
            (&self.role_live, &like.role_live),
            (&self.sensed, &like.sensed),
            (&self.joint_sensed, &like.joint_sensed),
            (&self.linked, &like.linked),
            (&self.group, &like.group),
            (&self.jamming, &like.jamming),
        ];
        sizes.iter().all(|(a, b)| a == b)
            && sets.iter().all(|(a, b)| a.fits(b, n))
            && self.pos.iter().chain(&self.vel).all(|p| p.is_finite())
    }
}

impl Areas for Vec<Solid> {
    #[inline]
    fn contains(&self, area: AreaId, p: Vec2) -> bool {
        self[area].contains(p)
    }
    #[inline]
    fn depth(&self, area: AreaId, p: Vec2) -> f32 {
        self[area].depth(p)
    }
}

/// Which environment of the batch an entity is.
#[derive(Debug, Clone, Copy, Component)]
pub struct EnvId(pub usize);

/// A copy of an environment's state as it ended (after the last move, before the automatic reset).
#[derive(Debug, Clone, Component)]
pub struct Finished {
    pub state: EnvState,
    /// Whether the env finished on the latest step (the copy is then what `audit` shows).
    pub fresh: bool,
}

/// The read-only view of one environment the DSL evaluates against.
pub struct View<'a> {
    pub m: &'a Model,
    pub s: &'a EnvState,
}

impl Quantities for View<'_> {
    fn robot_count(&self) -> usize {
        self.m.n
    }
    fn role_of(&self, r: RobotIx) -> RoleId {
        self.m.role_of[r as usize]
    }
    fn robots_of_role(&self, role: RoleId) -> &[RobotIx] {
        self.s.role_live.row(role)
    }
    fn destroyed(&self, r: RobotIx) -> bool {
        self.s.destroyed[r as usize]
    }
    fn position(&self, r: RobotIx) -> Vec2 {
        self.s.pos[r as usize]
    }
    fn dist(&self, a: RobotIx, b: RobotIx) -> f32 {
        self.s.pos[a as usize].distance(self.s.pos[b as usize])
    }
    fn sensed(&self, r: RobotIx) -> &[RobotIx] {
        self.s.sensed.row(r as usize)
    }
    fn joint_sensed(&self, r: RobotIx) -> &[RobotIx] {
        self.s.joint_sensed.row(r as usize)
    }
    fn linked(&self, r: RobotIx) -> &[RobotIx] {
        self.s.linked.row(r as usize)
    }
    fn group(&self, r: RobotIx) -> &[RobotIx] {
        self.s.group.row(r as usize)
    }
    fn jamming(&self, r: RobotIx) -> &[RobotIx] {
        self.s.jamming.row(r as usize)
    }
    fn comm_radius(&self, r: RobotIx) -> f32 {
        self.s.comm_radius[r as usize]
    }
    fn hit_obstacle(&self, r: RobotIx) -> bool {
        self.s.hit[r as usize]
    }
    fn group_scope_hits_obstacle(&self, r: RobotIx) -> bool {
        self.s.scope_hits[r as usize]
    }
    fn in_area(&self, r: RobotIx, area: AreaId) -> bool {
        self.m.areas[area].contains(self.s.pos[r as usize])
    }
    fn depth(&self, r: RobotIx, area: AreaId) -> f32 {
        self.m.areas[area].depth(self.s.pos[r as usize])
    }
    fn step(&self) -> u32 {
        self.s.step
    }
}
