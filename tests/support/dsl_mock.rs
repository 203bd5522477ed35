//! A hand-made [`Quantities`] for DSL tests: seven robots with positions and model sets written out by
//! hand, so that every expected value in the tests can be worked out on paper.
//!
//! Roles: 0 `predator`, 1 `prey`, 2 `jammer` (teams: predators | intruders | intruders).
//! Areas are vertical bands: `protected` x∈[0,50), `sensitive` x∈[50,100), `intruding` x∈[100,200].
//!
//! | robot | role     | position  | notes                                        |
//! |-------|----------|-----------|----------------------------------------------|
//! | 0     | predator | (60, 0)   | linked to 1 (5 m) and 2 (30 m), r_c = 80      |
//! | 1     | predator | (63, 4)   | linked to 0, r_c = 60, hit an obstacle        |
//! | 2     | predator | (60, 30)  | linked to 0, senses prey 4 (10 m)             |
//! | 3     | predator | (90, 100) | jammed: r_c = 0, no links, group {3}          |
//! | 4     | prey     | (60, 40)  | live                                          |
//! | 5     | jammer   | (66, 8)   | jams 0 and 1                                  |
//! | 6     | prey     | (10, 10)  | destroyed                                     |
#![allow(dead_code)]

use glam::Vec2;
use mrs::dsl::{DslEnv, Quantities, RobotIx};

pub struct Mock {
    pub roles: Vec<usize>,
    pub pos: Vec<Vec2>,
    pub destroyed: Vec<bool>,
    pub live_of_role: Vec<Vec<RobotIx>>,
    pub sensed: Vec<Vec<RobotIx>>,
    pub joint_sensed: Vec<Vec<RobotIx>>,
    pub linked: Vec<Vec<RobotIx>>,
    pub group: Vec<Vec<RobotIx>>,
    pub jamming: Vec<Vec<RobotIx>>,
    pub comm_radius: Vec<f32>,
    pub hit_obstacle: Vec<bool>,
    pub group_scope_hits_obstacle: Vec<bool>,
    pub step: u32,
}

pub const BANDS: [(&str, f32, f32); 3] =
    [("protected", 0.0, 50.0), ("sensitive", 50.0, 100.0), ("intruding", 100.0, 200.0)];

pub fn env() -> DslEnv {
    DslEnv {
        roles: vec!["predator".into(), "prey".into(), "jammer".into()],
        areas: BANDS.iter().map(|b| b.0.to_string()).collect(),
        constants: vec![
            ("a".into(), 2.0),
            ("b".into(), 1.0),
            ("k1".into(), -0.1),
            ("k2".into(), -0.05),
            ("rho1".into(), 0.2),
            ("r_o".into(), 40.0),
            ("g_slope".into(), 0.1),
            ("horizon".into(), 100.0),
        ],
        teams: vec!["predators".into(), "intruders".into(), "intruders".into()],
    }
}

impl Mock {
    pub fn new() -> Mock {
        let roles = vec![0, 0, 0, 0, 1, 2, 1];
        let pos = vec![
            Vec2::new(60.0, 0.0),
            Vec2::new(63.0, 4.0),
            Vec2::new(60.0, 30.0),
            Vec2::new(90.0, 100.0),
            Vec2::new(60.0, 40.0),
            Vec2::new(66.0, 8.0),
            Vec2::new(10.0, 10.0),
        ];
        let destroyed = vec![false, false, false, false, false, false, true];
        let mut m = Mock {
            roles,
            pos,
            destroyed,
            live_of_role: Vec::new(),
            sensed: vec![vec![5], vec![5], vec![4], vec![], vec![0, 1, 2, 3], vec![], vec![]],
            joint_sensed: vec![vec![4, 5], vec![4, 5], vec![4, 5], vec![], vec![0, 1, 2, 3], vec![], vec![]],
            linked: vec![vec![1, 2], vec![0], vec![0], vec![], vec![], vec![], vec![]],
            group: vec![vec![0, 1, 2], vec![0, 1, 2], vec![0, 1, 2], vec![3], vec![4], vec![5], vec![]],
            jamming: vec![vec![], vec![], vec![], vec![], vec![], vec![0, 1], vec![]],
            comm_radius: vec![80.0, 60.0, 80.0, 0.0, 0.0, 0.0, 0.0],
            hit_obstacle: vec![false, true, false, false, false, false, false],
            group_scope_hits_obstacle: vec![true, true, true, false, false, false, false],
            step: 7,
        };
        m.refresh();
        m
    }

    /// Recomputes the live robots of each role after `destroyed` changed.
    pub fn refresh(&mut self) {
        self.live_of_role = (0..3)
            .map(|role| {
                (0..self.roles.len() as RobotIx)
                    .filter(|&r| self.roles[r as usize] == role && !self.destroyed[r as usize])
                    .collect()
            })
            .collect();
    }
}

impl Quantities for Mock {
    fn robot_count(&self) -> usize {
        self.roles.len()
    }
    fn role_of(&self, r: RobotIx) -> usize {
        self.roles[r as usize]
    }
    fn robots_of_role(&self, role: usize) -> &[RobotIx] {
        &self.live_of_role[role]
    }
    fn destroyed(&self, r: RobotIx) -> bool {
        self.destroyed[r as usize]
    }
    fn position(&self, r: RobotIx) -> Vec2 {
        self.pos[r as usize]
    }
    fn dist(&self, a: RobotIx, b: RobotIx) -> f32 {
        self.pos[a as usize].distance(self.pos[b as usize])
    }
    fn sensed(&self, r: RobotIx) -> &[RobotIx] {
        &self.sensed[r as usize]
    }
    fn joint_sensed(&self, r: RobotIx) -> &[RobotIx] {
        &self.joint_sensed[r as usize]
    }
    fn linked(&self, r: RobotIx) -> &[RobotIx] {
        &self.linked[r as usize]
    }
    fn group(&self, r: RobotIx) -> &[RobotIx] {
        &self.group[r as usize]
    }
    fn jamming(&self, r: RobotIx) -> &[RobotIx] {
        &self.jamming[r as usize]
    }
    fn comm_radius(&self, r: RobotIx) -> f32 {
        self.comm_radius[r as usize]
    }
    fn hit_obstacle(&self, r: RobotIx) -> bool {
        self.hit_obstacle[r as usize]
    }
    fn group_scope_hits_obstacle(&self, r: RobotIx) -> bool {
        self.group_scope_hits_obstacle[r as usize]
    }
    fn in_area(&self, r: RobotIx, area: usize) -> bool {
        let x = self.pos[r as usize].x;
        let (_, lo, hi) = BANDS[area];
        x >= lo && x < hi
    }
    fn depth(&self, r: RobotIx, area: usize) -> f32 {
        let x = self.pos[r as usize].x;
        let (_, lo, hi) = BANDS[area];
        (x - lo).min(hi - x)
    }
    fn step(&self) -> u32 {
        self.step
    }
}

/// Words of the language that compile against the mock's names (its roles, areas and constants): the
/// token vocabulary of the property tests (`dsl_fuzz`, `dsl_lowered`).
pub const WORDS: &[&str] = &[
    "(",
    ")",
    ",",
    ":",
    "??",
    "+",
    "-",
    "*",
    "/",
    "<",
    "<=",
    ">",
    ">=",
    "==",
    "!=",
    "and",
    "or",
    "not",
    "if",
    "then",
    "else",
    "in",
    "1",
    "0",
    "2.5",
    "-1",
    "40 m",
    "inf",
    "true",
    "false",
    "k1",
    "k2",
    "r_o",
    "predator",
    "prey",
    "jammer",
    "p",
    "q",
    "self",
    "sensed",
    "joint_sensed",
    "linked",
    "group",
    "jamming",
    "teammates",
    "opponents",
    "comm_dist",
    "comm_radius",
    "x",
    "y",
    "step",
    "nearest_jammer_dist",
    "nearest_teammate_dist",
    "hit_obstacle",
    "group_scope_hits_obstacle",
    "destroyed",
    "dist",
    "depth",
    "in_area",
    "nearest_dist",
    "exp",
    "ln",
    "sqrt",
    "abs",
    "min",
    "max",
    "clamp",
    "sum",
    "mean",
    "count",
    "any",
    "all",
    "\"sensitive\"",
    "\"protected\"",
];
