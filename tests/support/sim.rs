//! A scenario-4-like Scenario IR built in Rust (no scenario files), for simulator tests.
#![allow(dead_code)]

use glam::Vec2;
use mrs::dsl::{DslEnv, Scope, Ty};
use mrs::scenario::ir::*;

fn env() -> DslEnv {
    DslEnv {
        roles: vec!["predator".into(), "prey".into(), "jammer".into()],
        areas: vec!["protected".into(), "sensitive".into(), "intruding".into()],
        constants: vec![
            ("a".into(), 1.0),
            ("b".into(), 0.5),
            ("k1".into(), -0.01),
            ("k2".into(), -0.01),
            ("rho1".into(), 0.01),
            ("r_o".into(), 40.0),
        ],
        teams: vec!["defenders".into(), "intruders".into(), "intruders".into()],
    }
}

pub fn expr(src: &str, ty: Ty, scope: Scope) -> mrs::dsl::Expr {
    mrs::dsl::compile(src, ty, scope, &env()).unwrap_or_else(|e| panic!("`{src}`: {e}"))
}

fn term(name: &str, eq: &str, src: &str) -> RewardTerm {
    RewardTerm { name: name.into(), eq: Some(eq.into()), expr: expr(src, Ty::Number, Scope::Robot) }
}

fn rect(x0: f32, y0: f32, x1: f32, y1: f32) -> Shape {
    Shape::Rect { min: Vec2::new(x0, y0), max: Vec2::new(x1, y1) }
}

/// 200 × 200 world, bands protected [0,60), sensitive [60,140), intruding [140,200];
/// 4 predators, 1 prey, 1 jammer; `random_obstacles` circles placed at random.
pub fn scenario(random_obstacles: u32) -> Scenario {
    let modes = vec![
        CommMode {
            name: "conventional".into(),
            radius: 80.0,
            when: expr("nearest_jammer_dist >= r_o", Ty::Bool, Scope::Robot),
        },
        CommMode {
            name: "strong".into(),
            radius: 60.0,
            when: expr(
                "nearest_jammer_dist < r_o and nearest_teammate_dist <= nearest_jammer_dist",
                Ty::Bool,
                Scope::Robot,
            ),
        },
        CommMode { name: "jammed".into(), radius: 0.0, when: expr("true", Ty::Bool, Scope::Robot) },
    ];
    let predator = Role {
        heading_center: 0.0, // heading output 0 points along +x (toward the prey)
        sensing_radius: Some(40.0),
        capture_radius: Some(10.0),
        captures: vec![1],
        comm_modes: modes,
        observation: ObservationKind::Local,
        patrol_area: Some(1),
        rewards: vec![
            term("obstacle", "6", "if hit_obstacle then -a else 0"),
            term("group_obstacle", "7", "if group_scope_hits_obstacle then -b else 0"),
            term("comm", "8", "exp(k1 * (max(comm_dist) ?? inf)) - 1"),
            term("task", "9", "k2 * (min(dist(joint_sensed(prey))) ?? 0)"),
            term(
                "patrol",
                "10",
                "if in_area(\"sensitive\") and count(joint_sensed(prey)) == 0 then 1 else 0",
            ),
        ],
        ..Role::new("predator", "defenders", 4, rect(60.0, 20.0, 100.0, 180.0))
    };
    let prey = Role {
        speed: (0.0, 12.0),
        rewards: vec![
            term("obstacle", "6", "if hit_obstacle then -a else 0"),
            term("confrontation", "11", "rho1 * (min(dist(predator)) ?? 0)"),
            term("task", "12", "0.01 * (140 - x)"),
        ],
        ..Role::new("prey", "intruders", 1, rect(160.0, 20.0, 195.0, 180.0))
    };
    let jammer = Role {
        speed: (0.0, 8.0),
        jamming_radius: Some(40.0),
        rewards: vec![
            term("obstacle", "6", "if hit_obstacle then -a else 0"),
            term("jamming", "13", "count(jamming)"),
        ],
        ..Role::new("jammer", "intruders", 1, rect(160.0, 20.0, 195.0, 180.0))
    };
    Scenario {
        name: "sim_test".into(),
        source: "sim_test.ron".into(),
        world: World { size: Vec2::new(200.0, 200.0), dt: 1.0, horizon: 50 },
        areas: vec![
            Area { name: "protected".into(), shape: rect(0.0, 0.0, 60.0, 200.0) },
            Area { name: "sensitive".into(), shape: rect(60.0, 0.0, 140.0, 200.0) },
            Area { name: "intruding".into(), shape: rect(140.0, 0.0, 200.0, 200.0) },
        ],
        obstacles: Obstacles {
            fixed: vec![],
            random: if random_obstacles > 0 {
                vec![RandomObstacles {
                    count: random_obstacles,
                    kind: RandomShape::Circle { radius: (5.0, 12.0) },
                    avoid_areas: vec![0],
                    avoid_spawns: true,
                    min_gap: 5.0,
                }]
            } else {
                vec![]
            },
            block_links: true,
            steer_clear: false,
        },
        constants: vec![],
        roles: vec![predator, prey, jammer],
        outcomes: vec![
            Outcome {
                name: "capture".into(),
                when: expr("all(p in prey: destroyed(p))", Ty::Bool, Scope::Environment),
                winner: Some("defenders".into()),
                truncation: false,
                rewards: vec![(0, expr("10", Ty::Number, Scope::Robot))],
            },
            Outcome {
                name: "intrusion".into(),
                when: expr("any(p in prey: in_area(p, \"protected\"))", Ty::Bool, Scope::Environment),
                winner: Some("intruders".into()),
                truncation: false,
                rewards: vec![(1, expr("10", Ty::Number, Scope::Robot))],
            },
            Outcome {
                name: "timeout".into(),
                when: expr("step >= 50", Ty::Bool, Scope::Environment),
                winner: None,
                truncation: true,
                rewards: vec![],
            },
        ],
    }
}
