//! The resolved scenario: the one intermediate representation every later layer reads.
//!
//! Produced by `scenario::load` after `extends` and validation; nothing here refers to file syntax.
//! Indices (`RoleId`, `AreaId`) are positions in the `Scenario`'s vectors.

use crate::dsl::Expr;
use glam::Vec2;
use serde::Serialize;
use std::path::PathBuf;

/// Index of an area in [`Scenario::areas`] (defined by the expression language, which names areas).
pub use crate::dsl::AreaId;
/// Index of a role in [`Scenario::roles`] (defined by the expression language, which names roles).
pub use crate::dsl::RoleId;

/// Most robots one environment may hold (the simulator's sets are bit masks of this width).
pub const MAX_ROBOTS: usize = 64;

/// A fully resolved, validated scenario.
#[derive(Debug, Clone, Serialize)]
pub struct Scenario {
    /// Scenario name (file stem unless the file sets `name`).
    pub name: String,
    /// The file it was loaded from (after `extends`, the most derived file).
    #[serde(skip)]
    pub source: PathBuf,
    pub world: World,
    /// Named areas (the paper's protected, sensitive and intruding bands, or any other).
    pub areas: Vec<Area>,
    pub obstacles: Obstacles,
    /// Named constants (a, b, k1, k2, ρ1, ...), already folded into expressions; kept for display.
    pub constants: Vec<(String, f64)>,
    /// Roles in declaration order; robots are numbered role by role (`role#index`).
    pub roles: Vec<Role>,
    /// Outcomes in priority order: the first whose condition holds ends the episode.
    pub outcomes: Vec<Outcome>,
}

/// The world rectangle `[0, size.x] × [0, size.y]` and its clock.
#[derive(Debug, Clone, Serialize)]
pub struct World {
    /// Width and height in metres (paper: 200 × 200).
    pub size: Vec2,
    /// Step length in seconds.
    pub dt: f32,
    /// Episode horizon `T` in steps; reaching it truncates the episode.
    pub horizon: u32,
}

/// A 2-D shape in world coordinates (metres). Written in JSON as `{"circle": {...}}` (snake case, as
/// every enum of `mrs compile --format json` and `mrs audit --format json`); read as state files spell it
/// (`Circle(center: ..., radius: ...)`) and in either case from JSON.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
#[serde(rename_all(serialize = "snake_case"))]
pub enum Shape {
    #[serde(alias = "circle")]
    Circle { center: Vec2, radius: f32 },
    #[serde(alias = "rect")]
    Rect { min: Vec2, max: Vec2 },
    #[serde(alias = "polygon")]
    Polygon { points: Vec<Vec2> },
}

#[derive(Debug, Clone, Serialize)]
pub struct Area {
    pub name: String,
    pub shape: Shape,
}

/// Fixed obstacles plus generators of obstacles placed at random (seeded per environment).
#[derive(Debug, Clone, Default, Serialize)]
pub struct Obstacles {
    pub fixed: Vec<Shape>,
    pub random: Vec<RandomObstacles>,
    /// Links between robots need line of sight: the segment i–k must not cross an obstacle (scenario 4).
    pub block_links: bool,
    /// Every robot's controller steers clear of obstacles: a commanded heading whose next two moves would
    /// end inside an obstacle is turned by the smallest multiple of 15° that keeps them clear
    /// ([`crate::sim::systems::steer_clear`]), so a policy gives the intent and the robot finds the way
    /// round. Off, a move into an obstacle is blocked (Eq. 6) and the policy must steer itself.
    pub steer_clear: bool,
}

/// `count` obstacles of one kind, placed uniformly at random under constraints.
#[derive(Debug, Clone, Serialize)]
pub struct RandomObstacles {
    pub count: u32,
    pub kind: RandomShape,
    /// Areas (by id) the obstacle must not overlap.
    pub avoid_areas: Vec<AreaId>,
    /// Do not overlap any role's spawn region.
    pub avoid_spawns: bool,
    /// Minimum gap in metres between this obstacle and every other obstacle.
    pub min_gap: f32,
}

/// The shape family of a random obstacle; sizes are drawn uniformly in the ranges.
#[derive(Debug, Clone, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RandomShape {
    Circle { radius: (f32, f32) },
    Rect { width: (f32, f32), height: (f32, f32) },
}

/// How a role perceives the world (Eq. 1 vs. global observation).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ObservationKind {
    /// Every robot is sensed (scenario 1, IRAS, and the prey everywhere).
    Global,
    /// Only opponents within `sensing_radius` of a member of the robot's group (Eqs. 1, 5).
    Local,
}

/// One robot role (predator, prey, jammer, ...).
#[derive(Debug, Clone, Serialize)]
pub struct Role {
    pub name: String,
    /// Team name; robots of the same team are teammates, of other teams opponents.
    pub team: String,
    /// Number of robots of this role (≥ 1).
    pub count: u32,
    /// Speed range `[v_min, v_max]` in m/s; policy output −1..1 maps linearly onto it.
    pub speed: (f32, f32),
    /// Heading centre `c` in degrees (counter-clockwise from +x): the heading output `a` maps onto
    /// `θ = c + a·π` ([`Role::heading`]), so `a = 0` points along `c` and the wrap `a = ±1` lies opposite.
    pub heading_center: f32,
    /// How the two policy outputs map onto the robot action `a = [v, θ]` ([`Role::velocity`]).
    pub action: ActionSpace,
    /// Perception radius `r_s` (Eq. 1); `None` when the role has none (global observation).
    pub sensing_radius: Option<f32>,
    /// Destruction radius: robots of `captures` roles within it are destroyed (Sect. 3.1 (3)).
    pub capture_radius: Option<f32>,
    /// Roles this role destroys within `capture_radius`.
    pub captures: Vec<RoleId>,
    /// Jamming radius `r_o` (Eq. 13); `Some` makes the robot a jammer for comm-mode rules.
    pub jamming_radius: Option<f32>,
    /// Communication modes (Eq. 3), tried in order; the first whose condition holds is the mode.
    /// Empty: the role does not communicate (no links, group = itself).
    pub comm_modes: Vec<CommMode>,
    pub observation: ObservationKind,
    /// Region robots of this role spawn in (uniformly, seeded).
    pub spawn: Shape,
    /// Patrol area (Eq. 10), if any.
    pub patrol_area: Option<AreaId>,
    /// Reward terms summed into the robot's per-step reward (Eqs. 6–13).
    pub rewards: Vec<RewardTerm>,
}

/// How a role's two policy outputs (each in −1..1) become its action `a = [v, θ]` (MODEL.md, Sect. 2.2).
/// Written in JSON in snake case (`"cartesian"`), read as scenario files spell it (`action: Cartesian`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, serde::Deserialize)]
#[serde(rename_all(serialize = "snake_case"))]
pub enum ActionSpace {
    /// `[speed, heading]`: `v` linear onto `[v_min, v_max]`, `θ = c + a·π` ([`Role::heading`]).
    #[default]
    Polar,
    /// `[x, y]` of a direction: `θ = atan2(y, x)`, `v = v_min + min(|(x, y)|, 1)·(v_max − v_min)`. The
    /// same robot action without the heading's wrap, and "toward a point" is linear in its offset.
    Cartesian,
}

impl Role {
    /// A role of `count` robots of `team` spawning in `spawn`, with nothing declared beyond that: speed
    /// 0–10 m/s, heading centre 180°, the default action space, global observation, no sensing,
    /// capture, jamming, communication, patrol area or rewards. Hand-made scenarios (tests, pictures)
    /// set the rest with struct update syntax: `Role { capture_radius: Some(10.0), ..Role::new(…) }`.
    pub fn new(name: &str, team: &str, count: u32, spawn: Shape) -> Role {
        Role {
            name: name.into(),
            team: team.into(),
            count,
            speed: (0.0, 10.0),
            heading_center: 180.0,
            action: ActionSpace::default(),
            sensing_radius: None,
            capture_radius: None,
            captures: vec![],
            jamming_radius: None,
            comm_modes: vec![],
            observation: ObservationKind::Global,
            spawn,
            patrol_area: None,
            rewards: vec![],
        }
    }

    /// The velocity the policy outputs `out` (clamped to −1..1) command: the action `a = [v, θ]` of
    /// [`Role::action`] as a vector, `v·(cos θ, sin θ)`.
    pub fn velocity(&self, out: [f32; 2]) -> glam::Vec2 {
        let (a0, a1) = (out[0].clamp(-1.0, 1.0), out[1].clamp(-1.0, 1.0));
        let (vmin, vmax) = self.speed;
        match self.action {
            ActionSpace::Polar => {
                let v = vmin + (a0 + 1.0) * 0.5 * (vmax - vmin);
                let (sin, cos) = self.heading(a1).sin_cos();
                glam::Vec2::new(cos, sin) * v
            }
            ActionSpace::Cartesian => {
                let d = glam::Vec2::new(a0, a1);
                let len = d.length();
                let v = vmin + len.min(1.0) * (vmax - vmin);
                if len < 1e-6 { glam::Vec2::new(v, 0.0) } else { d / len * v }
            }
        }
    }

    /// The policy outputs that move at full speed along `dir` (at `v_min` when `dir` is zero): the
    /// inverse of [`Role::velocity`], used by every scripted policy.
    pub fn action_toward(&self, dir: glam::Vec2) -> [f32; 2] {
        let zero = dir.length_squared() < 1e-9;
        match (self.action, zero) {
            (ActionSpace::Polar, true) => [-1.0, 0.0],
            (ActionSpace::Polar, false) => [1.0, self.heading_action(dir.y.atan2(dir.x))],
            (ActionSpace::Cartesian, true) => [0.0, 0.0],
            (ActionSpace::Cartesian, false) => dir.normalize().to_array(),
        }
    }

    /// The heading `θ` (radians) of heading output `a ∈ [−1, 1]`: `θ = c + a·π`, `c` the role's
    /// [`heading_center`](Role::heading_center) — the action space of `a = [v, θ]` (MODEL.md, Sect. 2.2).
    /// Values outside `[−1, 1]` are clamped.
    pub fn heading(&self, a: f32) -> f32 {
        self.heading_center.to_radians() + a.clamp(-1.0, 1.0) * std::f32::consts::PI
    }

    /// The heading output `a ∈ [−1, 1)` that points along `theta` (radians, any value): the inverse of
    /// [`Role::heading`], `a = ((θ − c)/π + 1) mod 2 − 1`, used by every scripted policy.
    pub fn heading_action(&self, theta: f32) -> f32 {
        ((theta - self.heading_center.to_radians()) / std::f32::consts::PI + 1.0).rem_euclid(2.0) - 1.0
    }
}

/// A communication mode: name, radius, and the condition selecting it (Eq. 3).
#[derive(Debug, Clone, Serialize)]
pub struct CommMode {
    /// e.g. `conventional`, `strong`, `jammed`.
    pub name: String,
    /// Communication radius `r_c` in this mode (`r_l`, `r_h`, or 0 when jammed).
    pub radius: f32,
    /// Boolean DSL condition evaluated for the robot (may use `nearest_jammer_dist`, ...).
    pub when: Expr,
}

/// A named reward term with its equation label.
#[derive(Debug, Clone, Serialize)]
pub struct RewardTerm {
    pub name: String,
    /// Equation label from the paper, e.g. `"8"`.
    pub eq: Option<String>,
    /// Numeric DSL expression evaluated per robot per step.
    pub expr: Expr,
}

/// An episode outcome (capture, intrusion, timeout, ...).
#[derive(Debug, Clone, Serialize)]
pub struct Outcome {
    pub name: String,
    /// Boolean DSL condition over the environment (no robot in scope; aggregates bind robots).
    pub when: Expr,
    /// The team that wins, or `None` for a draw.
    pub winner: Option<String>,
    /// True when this outcome is a time limit (truncation, bootstrapped in TD targets), not a terminal state.
    pub truncation: bool,
    /// Terminal rewards per role, added to each robot of the role on the step the outcome fires.
    pub rewards: Vec<(RoleId, Expr)>,
}

impl Scenario {
    /// The role with this name.
    pub fn role_id(&self, name: &str) -> Option<RoleId> {
        self.roles.iter().position(|r| r.name == name)
    }
    /// The area with this name.
    pub fn area_id(&self, name: &str) -> Option<AreaId> {
        self.areas.iter().position(|a| a.name == name)
    }
    /// Total robots per environment.
    pub fn robot_count(&self) -> usize {
        self.roles.iter().map(|r| r.count as usize).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f32::consts::{PI, TAU};

    fn role(heading_center: f32) -> Role {
        Role {
            speed: (0.0, 1.0),
            heading_center,
            action: ActionSpace::Polar,
            ..Role::new("r", "t", 1, Shape::Circle { center: Vec2::ZERO, radius: 1.0 })
        }
    }

    /// The angle between two headings, in [0, π].
    fn gap(a: f32, b: f32) -> f32 {
        let d = (a - b).rem_euclid(TAU);
        d.min(TAU - d)
    }

    #[test]
    fn centre_at_zero_output_and_wrap_opposite() {
        for c in [0.0f32, 90.0, 180.0, -45.0, 270.0] {
            let r = role(c);
            assert!(gap(r.heading(0.0), c.to_radians()) < 1e-5, "centre {c}");
            assert!(gap(r.heading(1.0), c.to_radians() + PI) < 1e-5, "centre {c}: +1 is opposite");
            assert!(gap(r.heading(-1.0), c.to_radians() + PI) < 1e-5, "centre {c}: −1 is opposite");
            assert!(gap(r.heading(0.5), c.to_radians() + PI / 2.0) < 1e-5, "centre {c}: +0.5 turns left");
            assert_eq!(r.heading(7.0), r.heading(1.0), "outputs are clamped");
        }
        // Centre 180 is the paper's θ = (a + 1)·π ∈ [0, 2π).
        let r = role(180.0);
        for a in [-1.0f32, -0.3, 0.0, 0.6, 1.0] {
            assert!((r.heading(a) - (a + 1.0) * PI).abs() < 1e-5);
        }
    }

    /// Cartesian outputs: a direction whose length (capped at 1) sets the speed on `[v_min, v_max]`;
    /// `action_toward` is full speed along the direction, for both spaces.
    #[test]
    fn cartesian_velocity_and_its_inverse() {
        let mut r = role(0.0);
        r.speed = (2.0, 10.0);
        r.action = ActionSpace::Cartesian;
        assert!((r.velocity([0.0, 1.0]) - glam::Vec2::new(0.0, 10.0)).length() < 1e-5, "north, full speed");
        assert!((r.velocity([-0.5, 0.0]) - glam::Vec2::new(-6.0, 0.0)).length() < 1e-5, "west, 2 + 0.5·8");
        assert!((r.velocity([3.0, 3.0]).length() - 10.0).abs() < 1e-4, "outputs clamped, length capped");
        assert!((r.velocity([0.0, 0.0]).length() - 2.0).abs() < 1e-6, "zero direction: v_min");
        for space in [ActionSpace::Polar, ActionSpace::Cartesian] {
            r.action = space;
            for k in 0..16 {
                let dir = glam::Vec2::from_angle(k as f32 * 0.4) * 3.0;
                let v = r.velocity(r.action_toward(dir));
                assert!((v - dir.normalize() * 10.0).length() < 1e-3, "{space:?}, {dir}: {v}");
            }
        }
    }

    #[test]
    fn heading_action_inverts_heading() {
        for c in [0.0f32, 90.0, 180.0, -45.0, 270.0] {
            let r = role(c);
            for k in 0..64 {
                let theta = -3.0 * PI + k as f32 * 0.3;
                let a = r.heading_action(theta);
                assert!((-1.0..1.0).contains(&a), "centre {c}, θ {theta}: a = {a}");
                assert!(gap(r.heading(a), theta) < 1e-4, "centre {c}, θ {theta}: a = {a}");
            }
            for k in 0..40 {
                let a = -1.0 + k as f32 * 0.05; // [−1, 1): the inverse's range
                assert!((r.heading_action(r.heading(a)) - a).abs() < 1e-5, "centre {c}, a {a}");
            }
        }
    }
}
