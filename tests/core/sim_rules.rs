//! MODEL.md rules checked on hand-placed states of a Rust-built scenario-4-like IR (`support::sim`),
//! each value worked out by hand in the comments.

use crate::support;

use glam::Vec2;
use mrs::audit::{AuditReport, RobotAudit};
use mrs::scenario::ir::Shape;
use mrs::sim::SimEnv;
use mrs::sim::geometry::Solid;

/// Robot positions in index order: predator#0..3, prey#0, jammer#0.
fn positions(pos: [(f32, f32); 6]) -> Vec<Vec2> {
    pos.iter().map(|&(x, y)| Vec2::new(x, y)).collect()
}

/// Robots in index order: predator#0..3, prey#0, jammer#0.
fn audit(pos: [(f32, f32); 6], obstacles: &[Shape]) -> AuditReport {
    let scenario = support::sim::scenario(0);
    let mut env = SimEnv::new(&scenario, None, 1).expect("sim builds");
    let solids: Vec<Solid> = obstacles.iter().map(Solid::new).collect();
    env.set_state(0, &positions(pos), Some(&solids), 0);
    env.audit(0)
}

fn robot<'a>(r: &'a AuditReport, id: &str) -> &'a RobotAudit {
    r.robots.iter().find(|x| x.id == id).unwrap_or_else(|| panic!("no robot {id}"))
}

fn term(r: &RobotAudit, name: &str) -> f32 {
    r.rewards.iter().find(|(n, _)| n == name).unwrap_or_else(|| panic!("no term {name}")).1
}

fn close(a: f32, b: f32) {
    assert!((a - b).abs() < 1e-4, "{a} != {b}");
}

#[test]
fn comm_modes_links_groups_jamming_and_rewards() {
    // jammer at (120,100). p0 (100,100): d_jam 20 < 40, nearest teammate p1 at 10 ≤ 20 → strong, 60.
    // p1 (110,100): d_jam 10, nearest teammate p0 at 10 ≤ 10 → strong, 60.
    // p2 (100,150): d_jam √(20²+50²) = 53.85 ≥ 40 → conventional, 80.
    // p3 (140,100): d_jam 20, nearest teammate p1 at 30 > 20 → jammed, 0.
    // prey (175,100): 35 from p3 only.
    let r = audit(
        [(100.0, 100.0), (110.0, 100.0), (100.0, 150.0), (140.0, 100.0), (175.0, 100.0), (120.0, 100.0)],
        &[],
    );
    let modes: Vec<(&str, f32)> =
        r.robots[..4].iter().map(|x| (x.comm_mode.as_str(), x.comm_radius)).collect();
    assert_eq!(modes, [("strong", 60.0), ("strong", 60.0), ("conventional", 80.0), ("jammed", 0.0)]);
    // Links: p0–p1 10 ≤ 60, p0–p2 50 ≤ min(60, 80), p1–p2 50.99 ≤ 60; the jammed p3 has none.
    assert_eq!(robot(&r, "predator#0").linked, ["predator#1", "predator#2"]);
    assert_eq!(robot(&r, "predator#2").linked, ["predator#0", "predator#1"]);
    assert!(robot(&r, "predator#3").linked.is_empty());
    assert_eq!(r.groups[0], ["predator#0", "predator#1", "predator#2"]);
    assert_eq!(r.groups[1], ["predator#3"]);
    assert_eq!(robot(&r, "predator#3").group, 1);
    // Jamming set (strictly within 40): p0 20, p1 10, p3 20; p2 at 53.85 is not. Eq. 13 = 3.
    assert_eq!(robot(&r, "jammer#0").jamming, ["predator#0", "predator#1", "predator#3"]);
    close(term(robot(&r, "jammer#0"), "jamming"), 3.0);
    // Sensing: p0 senses the jammer (20); p2 nothing; p3 the prey (35) and the jammer (20).
    assert_eq!(robot(&r, "predator#0").sensed, ["jammer#0"]);
    assert!(robot(&r, "predator#2").sensed.is_empty());
    assert_eq!(robot(&r, "predator#2").joint_sensed, ["jammer#0"]);
    assert_eq!(robot(&r, "predator#3").sensed, ["prey#0", "jammer#0"]);
    // p0: comm exp(-0.01·max{10, 50}) − 1 = e^-0.5 − 1 = −0.393469; no prey joint-sensed → task 0,
    // in the sensitive band with no prey → patrol 1. Total 0.606531.
    let p0 = robot(&r, "predator#0");
    close(term(p0, "comm"), (-0.5f32).exp() - 1.0);
    close(term(p0, "task"), 0.0);
    close(term(p0, "patrol"), 1.0);
    close(p0.reward_total, (-0.5f32).exp());
    // p3: no links → comm −1 (worst); task −0.01·35 = −0.35; patrol 0 (its group senses the prey).
    let p3 = robot(&r, "predator#3");
    close(term(p3, "comm"), -1.0);
    close(term(p3, "task"), -0.35);
    close(term(p3, "patrol"), 0.0);
    // Prey: confrontation 0.01·35 = 0.35; depth term 0.01·(140 − 175) = −0.35.
    let prey = robot(&r, "prey#0");
    close(term(prey, "confrontation"), 0.35);
    close(term(prey, "task"), -0.35);
    assert_eq!(r.outcome, "running");
}

#[test]
fn link_blocked_by_obstacle_and_group_scope() {
    // p0 (100,100) and p1 (100,140), 40 apart, both conventional (jammer far away); a circle of radius 5
    // at (100,120) blocks the line of sight → no link, two singleton groups.
    let circle = Shape::Circle { center: Vec2::new(100.0, 120.0), radius: 5.0 };
    let pos = [(100.0, 100.0), (100.0, 140.0), (20.0, 20.0), (20.0, 180.0), (190.0, 100.0), (190.0, 190.0)];
    let r = audit(pos, std::slice::from_ref(&circle));
    assert!(robot(&r, "predator#0").linked.is_empty());
    assert_ne!(robot(&r, "predator#0").group, robot(&r, "predator#1").group);
    // Eq. 7: p0's comm disc (r 80) reaches the obstacle → −0.5; p2 at (20,20) is 128 away → 0.
    close(term(robot(&r, "predator#0"), "group_obstacle"), -0.5);
    close(term(robot(&r, "predator#2"), "group_obstacle"), 0.0);
    // Without the obstacle the two link.
    let r = audit(pos, &[]);
    assert_eq!(robot(&r, "predator#0").linked, ["predator#1"]);
}

#[test]
fn relay_chain_and_joint_sensing_through_relay() {
    // p0 (100,20) – p1 (100,95) – p2 (100,170): 75 apart each, p0–p2 150 > 80: one group by relay.
    // Prey (100,200) is 30 from p2 only; p0 joint-senses it through the chain.
    let r = audit(
        [(100.0, 20.0), (100.0, 95.0), (100.0, 170.0), (190.0, 20.0), (100.0, 200.0), (10.0, 190.0)],
        &[],
    );
    assert_eq!(robot(&r, "predator#0").linked, ["predator#1"]);
    assert_eq!(r.groups[0], ["predator#0", "predator#1", "predator#2"]);
    assert!(robot(&r, "predator#0").sensed.is_empty());
    assert_eq!(robot(&r, "predator#0").joint_sensed, ["prey#0"]);
    // Eq. 9 for p0: −0.01 · (distance from p0 to the prey, 180) = −1.8; patrol 0 (group senses prey).
    close(term(robot(&r, "predator#0"), "task"), -1.8);
    close(term(robot(&r, "predator#0"), "patrol"), 0.0);
    // p3 alone in the corner, no prey joint-sensed, in the intruding band (x 190) → patrol 0.
    close(term(robot(&r, "predator#3"), "patrol"), 0.0);
}

#[test]
fn capture_and_intrusion_outcomes() {
    // Prey 5 from p3 (≤ 10) → destroyed; capture outcome, predators +10 terminal.
    let r = audit(
        [(100.0, 100.0), (110.0, 100.0), (100.0, 150.0), (140.0, 100.0), (145.0, 100.0), (190.0, 190.0)],
        &[],
    );
    assert!(robot(&r, "prey#0").destroyed);
    assert_eq!(r.outcome, "capture");
    let p3 = robot(&r, "predator#3");
    let terms: f32 = p3.rewards.iter().map(|(_, v)| v).sum();
    close(p3.reward_total, terms + 10.0);
    assert!(p3.joint_sensed.iter().all(|id| id != "prey#0"), "a destroyed prey leaves the world");
    // Prey in the protected band (x 30) → intrusion; the prey gets +10.
    let r = audit(
        [(100.0, 100.0), (110.0, 100.0), (100.0, 150.0), (140.0, 100.0), (30.0, 100.0), (190.0, 190.0)],
        &[],
    );
    assert_eq!(r.outcome, "intrusion");
    let prey = robot(&r, "prey#0");
    let terms: f32 = prey.rewards.iter().map(|(_, v)| v).sum();
    close(prey.reward_total, terms + 10.0);
}

/// Predators 0 and 1 at (100,100) and (100,150) move one step at full speed along θ = 0 (+x), beside a
/// circle at (110,100) r 5; every other robot stays (speed −1 → v_min = 0). The audit after the step,
/// with `obstacles.steer_clear` as given.
fn move_beside_a_circle(steer_clear: bool) -> AuditReport {
    use mrs::env::VecEnv;
    let mut scenario = support::sim::scenario(0);
    scenario.obstacles.steer_clear = steer_clear;
    let mut env = SimEnv::new(&scenario, None, 1).expect("sim builds");
    let pos = positions([
        (100.0, 100.0),
        (100.0, 150.0),
        (20.0, 20.0),
        (20.0, 180.0),
        (190.0, 100.0),
        (190.0, 190.0),
    ]);
    let circle = Solid::new(&Shape::Circle { center: Vec2::new(110.0, 100.0), radius: 5.0 });
    env.set_state(0, &pos, Some(&[circle]), 0);
    let mut actions = vec![-1.0f32; 6 * 2];
    actions[0] = 1.0;
    actions[1] = 0.0;
    actions[2] = 1.0;
    actions[3] = 0.0;
    env.step(&actions);
    env.audit(0)
}

#[test]
fn blocked_move_counts_as_obstacle_hit() {
    // predator#0 at (100,100) moves at full speed (10 m/s, dt 1) along θ = 0 into the circle at (110,100)
    // r 5: the move is blocked (it stays at (100,100)) and Eq. 6 gives -a = -1. predator#1 moves the same
    // way from (100,150) with a clear path: it reaches (110,150) and its obstacle term is 0.
    let r = move_beside_a_circle(false);
    assert_eq!(robot(&r, "predator#0").position, [100.0, 100.0]);
    close(term(robot(&r, "predator#0"), "obstacle"), -1.0);
    assert_eq!(robot(&r, "predator#1").position, [110.0, 150.0]);
    close(term(robot(&r, "predator#1"), "obstacle"), 0.0);
}

#[test]
fn steering_robot_slides_round_an_obstacle() {
    // The state of `blocked_move_counts_as_obstacle_hit`, with `obstacles.steer_clear`: predator#0's
    // heading θ = 0 from (100,100) at 10 m/s would end at (110,100), inside the circle at (110,100) r 5.
    // ±15° ends at (109.659, 102.588), 2.61 m from the centre: inside. +30° (the counter-clockwise side
    // first) ends at (108.660, 105.000), 5.18 m from the centre, and its second move at (117.321, 110.000),
    // 12.4 m: clear. So predator#0 moves to (108.660, 105.000) with no hit, Eq. 6 gives 0, and its velocity
    // keeps its length (10 m/s). predator#1's path is clear: it reaches (110,150) as before.
    let r = move_beside_a_circle(true);
    let [x, y] = robot(&r, "predator#0").position;
    close(x, 100.0 + 10.0 * 30f32.to_radians().cos());
    close(y, 105.0);
    close(term(robot(&r, "predator#0"), "obstacle"), 0.0);
    assert_eq!(robot(&r, "predator#1").position, [110.0, 150.0]);
}

/// Scenario 3 at step 0 with predator#0..3 at (60, 20), (60, 60), (60, 100), (60, 180), the prey at
/// (190, 100) and the jammer at (70, 180): the state of the two scripted-policy tests below.
fn scenario3_guard_state() -> SimEnv {
    let scenario =
        mrs::scenario::load(&support::root().join("scenarios/scenario3.ron")).expect("scenario 3 loads");
    let mut env = SimEnv::new(&scenario, None, 1).expect("sim builds");
    let pos =
        positions([(60.0, 20.0), (60.0, 60.0), (60.0, 100.0), (60.0, 180.0), (190.0, 100.0), (70.0, 180.0)]);
    env.set_state(0, &pos, None, 0);
    env
}

/// A scripted prey that holds back (`scripted_actions_holding`, the trainer's `pool_scripted_hold`)
/// only evades its nearest capturer until the step it holds to. Scenario 3, step 0, the prey at
/// (190, 100) and its nearest predator, predator#2, at (60, 100): held back it heads away from it, due
/// east (1, 0); not held (hold 0, or no entry) it heads for the protected band, due west: its goal's
/// direction (−1, 0) plus the evasion (130, 0)/130 · 30/130 = (0.23, 0), normalised to (−1, 0). The
/// predators' actions are the same either way.
#[test]
fn a_held_back_scripted_prey_evades_instead_of_attacking() {
    let env = scenario3_guard_state();
    let prey = |hold: &[u32]| {
        let mut actions = vec![0.0f32; 6 * 2];
        env.scripted_actions_holding(hold, &mut actions);
        actions
    };
    let (held, attacking, plain) = (prey(&[1]), prey(&[0]), prey(&[]));
    close(held[8], 1.0);
    close(held[9], 0.0);
    close(attacking[8], -1.0);
    close(attacking[9], 0.0);
    assert_eq!(attacking, plain);
    assert_eq!(held[..8], plain[..8], "the predators' actions do not depend on the prey holding back");
}

/// The scripted guard's posts in scenario 3 at step 0 (the line 15 m in front of the protected band,
/// x = 55, along y over 0–200; docs/MODEL.md). predator#0..2 stand at (60, 20), (60, 60), (60, 100)
/// and are linked (80 m apart at most, conventional mode: the jammer at (70, 180) is 80.6 m from
/// predator#2). predator#3 at (60, 180) is 10 m from the jammer and 80 m from its nearest teammate:
/// jammed, a group of one. No prey is sensed (it is at (190, 100), 130 m away).
/// - The group of three holds 3/4 of the line centred on its mean y = 60, clamped to [75, 125] m: 75 m;
///   its posts at 75 + 150·((rank + 0.5)/3 − 0.5) = 25, 75, 125 m, so predator#0 heads (−5, +5),
///   predator#1 (−5, +15), predator#2 (−5, +25).
/// - predator#3 holds 1/4 of the line centred on its own y = 180, clamped to [25, 175] m: its post is
///   (55, 175), heading (−5, −5) — it keeps its lane. Spread over the whole line as a group of one, it
///   would have run for the middle, (55, 100): heading (−5, −80).
#[test]
fn guards_hold_their_groups_share_of_the_line() {
    let env = scenario3_guard_state();
    let r = env.audit(0);
    assert_eq!(robot(&r, "predator#3").comm_mode, "jammed");
    assert_eq!(robot(&r, "predator#0").group, robot(&r, "predator#2").group);
    let mut actions = vec![0.0f32; 6 * 2];
    env.scripted_actions(&mut actions);
    for (k, (dx, dy)) in [(-5.0f32, 5.0f32), (-5.0, 15.0), (-5.0, 25.0), (-5.0, -5.0)].into_iter().enumerate()
    {
        let want = Vec2::new(dx, dy).normalize();
        close(actions[2 * k], want.x);
        close(actions[2 * k + 1], want.y);
    }
}
