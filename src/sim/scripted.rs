//! Scripted policies (the baselines and the opponents trained predators meet): prey head for the area
//! their team's winning outcome names while evading the nearest capturer, jammers seek the largest
//! predator group, predators hold a guard line in front of the area their opponents must reach (from
//! step [`HUNT_AFTER`] on, the line sweeps toward the prey's spawn, so a prey that waits out of reach is
//! found) and, once their group senses a prey, the nearest chases it while the second cuts it off from
//! that area; every one steers around obstacles. Goals come from the scenario's outcomes (`in_area` in a
//! `when` won by a team), not from area names.

use super::model::{EnvState, Model};
use super::systems::steer_clear;
use glam::Vec2;

/// Metres in front of the guarded area's facing edge where the guard line runs. OUR choice, tuned on
/// scenario 4 against the scripted prey and jammer (400 rounds, eval seed 12345) with the first guard:
/// margins 5–20 m won 72–75%, 30 m 68% (the chase of the nearest prey it replaced won 20.5%).
const GUARD_MARGIN: f32 = 15.0;

/// Metres ahead of a chased prey, toward the area it heads for, where the second predator cuts it off.
/// OUR choice, swept with the intercept below (1000 rounds each, eval seed 12345, scripted predators vs
/// the scripted prey, scenario 1 / scenario 4 with the jammer): cut-offs 15 / 20 / 25 / 30 m won
/// 99.7 / 99.7 / 99.7 / 99.4% and 89.4 / 96.5 / 97.2 / 96.4% with a 12-step cap.
const CUT_OFF: f32 = 25.0;

/// Most steps ahead the chasing predator aims at, where it would meet the prey ([`intercept_time`]).
/// OUR choice: caps of 3 / 8 / 12 / 16 / 20 / 40 steps / none won 96.3 / 99.3 / 99.7 / 99.7 / 99.4 /
/// 98.1 / 93.2% in scenario 1 (20 m cut-off) and 92.6 / 97.0 / 96.5 / 97.8 / 97.2 / 95.1 / 80.6% in
/// scenario 4 (a far-off meeting point draws the chaser away from the line); with a 25 m cut-off and
/// 16 steps 99.7% and 98.6% (eval seed 999: 97.9%). Leading the prey by a fixed 3 steps of its velocity,
/// which this replaced, won 96.3% and 92.7%.
const INTERCEPT_STEPS: f32 = 16.0;

/// Step of an episode from which the guard line advances toward the spawn of the robots it captures, at
/// [`HUNT_PACE`] of the guards' top speed, so that a prey that waits out of reach is swept up instead of
/// drawing the round. OUR choice, on scenario 4 (400 rounds, eval seed 12345; capture / intrusion /
/// timeout): against the scripted prey and jammer the line that never advances won 390 / 5 / 5, from step
/// 50 at full speed 395 / 5 / 0 (from step 30 at 0.8: 379 / 20 / 1; from step 40 at 0.8: 393 / 7 / 0);
/// against a prey and jammer trained 300 episodes as a best response to the line that never advances
/// (they wait: 0 / 0 / 400 against it) 382 / 0 / 18. The learning benchmark's actors cloned from it: 92.2–
/// 96.8% in scenario 4 (from step 40 at 0.8: 87.0–93.8%). docs/LEARNING.md, row 12f.
const HUNT_AFTER: f32 = 50.0;

/// Share of the guards' top speed at which the line advances from [`HUNT_AFTER`] on (see there).
const HUNT_PACE: f32 = 1.0;

/// The scripted policy of every robot of one environment: actions `[N][act_dim]` in −1..1. Until step
/// `hold_until` of the episode (0: never) the robots that neither capture nor jam (the prey) hold back:
/// they only evade the nearest capturer, which drifts them away from it, to the far wall, and head for
/// their goal from then on (the trainer's `pool_scripted_hold`: a stand-in for the waiting prey that a
/// best response learns against a guard line).
pub fn actions(m: &Model, s: &EnvState, hold_until: u32, out: &mut [f32]) {
    out.fill(0.0);
    let sc = &m.scenario;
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
            // The nearest joint-sensed capturable robot is intercepted in front of the area the opponents
            // must reach (chased where no outcome names one); without one, hold the guard post (or sweep
            // the patrol area).
            let target = s
                .joint_sensed
                .row(r)
                .iter()
                .map(|&k| k as usize)
                .filter(|&k| role.captures.contains(&m.role_of[k]))
                .min_by(|&a, &b| p.distance(s.pos[a]).total_cmp(&p.distance(s.pos[b])));
            let guarded = m.guarded_areas[usize::from(m.team_of[r])].first().map(|&a| &m.areas[a]);
            match (target, guarded, role.patrol_area) {
                (Some(k), Some(area), _) => intercept(m, s, r, k, area),
                (Some(k), None, _) => s.pos[k] - p,
                (None, Some(area), _) => guard_post(m, s, r, area).0 - p,
                (None, None, Some(area)) => {
                    let (lo, hi) = m.areas[area].bounds();
                    // Sweep the patrol area vertically around its centre line.
                    let phase = (s.step as f32 * 0.05 + r as f32).sin();
                    Vec2::new((lo.x + hi.x) * 0.5, lo.y + (hi.y - lo.y) * (0.5 + 0.4 * phase)) - p
                }
                (None, None, None) => Vec2::ZERO,
            }
        } else {
            // Head for the area of the team's winning outcome while evading the nearest opponent capturer.
            let goal_area = m.goal_areas[usize::from(m.team_of[r])].first().map(|&a| &m.areas[a]);
            let goal = goal_area.map_or(Vec2::new(0.0, p.y), |a| {
                let (lo, hi) = a.bounds();
                Vec2::new(hi.x.min(m.world.x) * 0.5 + lo.x * 0.5, p.y.clamp(lo.y, hi.y))
            });
            let mut d = if s.step < hold_until { Vec2::ZERO } else { (goal - p).normalize_or_zero() };
            if let Some(k) =
                nearest(&|k| !m.teammates(r, k) && sc.roles[m.role_of[k]].capture_radius.is_some())
            {
                let away = p - s.pos[k];
                let dist = away.length().max(1e-3);
                d += away / dist * (30.0 / dist).min(2.0);
            }
            d
        };
        // Scenarios whose robots steer clear of obstacles themselves (`steer_clear`) get the heading as
        // it is, so that an actor cloned from it learns the intent and the robot's controller the detour.
        let dir = if m.scenario.obstacles.steer_clear {
            dir
        } else {
            steer_clear(m, s, r, dir, role.speed.1 * m.scenario.world.dt)
        };
        let a = m.robot_agent[r] * crate::compile::ACT_DIM;
        out[a..a + 2].copy_from_slice(&role.action_toward(dir));
    }
}

/// Robot `r`'s post on the guard line: [`GUARD_MARGIN`] in front of the edge of `area` that faces the
/// spawn of the robots `r` captures (farther from step [`HUNT_AFTER`] on), posts spread evenly among the
/// live robots of its role in its group (Eq. 4), assigned in their order along the line (ties by robot
/// index), over the group's share of the edge (its guards among the role's live ones) centred on where
/// the group stands along it; with the line's direction (a unit vector). A group of the whole role
/// spreads over the whole edge. Ordered posts never make two guards cross, and they depend only on what
/// the group knows, so a trained actor can learn them from its observation: posts by index within the
/// role won 78.2% in scenario 4 (a guard spawned at one end could be posted at the other), ordered posts
/// among the whole role 98.8%, among the group 95.2%, and actors cloned from them 77.0% / 87.0%
/// (docs/LEARNING.md, rows 6a, 6b, 6k and 6f). Until session 20 a group spread over the whole edge
/// whatever its size, so a guard the jammer cut off ran for the middle and back each time it left and
/// re-entered the jamming disc, while co-trained prey waited in the corner it left open; against 120
/// prey and jammers of earlier curriculum runs (co-trained and best responses, 200 rounds each, eval seed
/// 12345) the share centred on the group captures 95.9% instead of 90.8% (timeouts 4.0% instead of 8.4%,
/// intrusions 0.05% instead of 0.8%), and the scripted prey and jammer as before (395 / 5 / 0 of 400);
/// docs/LEARNING.md, row 20a.
fn guard_post(m: &Model, s: &EnvState, r: usize, area: &super::geometry::Solid) -> (Vec2, Vec2) {
    let role = &m.scenario.roles[m.role_of[r]];
    let (lo, hi) = area.bounds();
    let (lo, hi) = (lo.max(Vec2::ZERO), hi.min(m.world));
    let from = role.captures.first().map_or(m.world * 0.5, |&k| {
        let (a, b) = m.spawns[k].bounds();
        (a + b) * 0.5
    });
    let off = from - from.clamp(lo, hi);
    let along_x = off.x.abs() < off.y.abs();
    let coord = |v: usize| if along_x { (s.pos[v].x, v) } else { (s.pos[v].y, v) };
    let guard = |v: &usize| !s.destroyed[*v] && m.role_of[*v] == m.role_of[r];
    let mates = s.group.row(r).iter().map(|&v| v as usize).filter(guard);
    let count = mates.clone().count().max(1) as f32;
    let rank = mates.clone().filter(|&v| coord(v) < coord(r)).count();
    // The group holds its share of the line (its live guards among the role's), centred where the group
    // stands along it: a whole role spreads over the whole line, a guard cut off by jamming keeps its lane.
    let live = (0..m.n).filter(guard).count().max(1) as f32;
    let share = count / live;
    let (base, len) = if along_x { (lo.x, hi.x - lo.x) } else { (lo.y, hi.y - lo.y) };
    let mean = mates.map(|v| coord(v).0).sum::<f32>() / count;
    let centre = ((mean - base) / len.max(1e-6)).clamp(share * 0.5, 1.0 - share * 0.5);
    let f = centre + share * ((rank as f32 + 0.5) / count - 0.5);
    // From HUNT_AFTER on, the line advances toward the spawn side, up to GUARD_MARGIN from the far wall.
    let hunt = (s.step as f32 - HUNT_AFTER).max(0.0) * HUNT_PACE * role.speed.1 * m.scenario.world.dt;
    let margin = GUARD_MARGIN + hunt;
    let (post, along) = if !along_x {
        let x = if off.x >= 0.0 {
            (hi.x + margin).min(m.world.x - GUARD_MARGIN)
        } else {
            (lo.x - margin).max(GUARD_MARGIN)
        };
        (Vec2::new(x, lo.y + (hi.y - lo.y) * f), Vec2::Y)
    } else {
        let y = if off.y >= 0.0 {
            (hi.y + margin).min(m.world.y - GUARD_MARGIN)
        } else {
            (lo.y - margin).max(GUARD_MARGIN)
        };
        (Vec2::new(lo.x + (hi.x - lo.x) * f, y), Vec2::X)
    };
    (post.clamp(Vec2::ZERO, m.world), along)
}

/// Where robot `r` heads once its group senses capturable robot `k` that is making for `area`: ranked
/// by distance to `k` among the live robots of its role in its group, the nearest heads for where it
/// would meet `k` ([`intercept_time`], at most [`INTERCEPT_STEPS`] ahead), the second cuts it off
/// [`CUT_OFF`] ahead toward `area`, the others slide along the guard line to where `k` would cross it
/// (halfway there won 72%, all the way 75%).
fn intercept(m: &Model, s: &EnvState, r: usize, k: usize, area: &super::geometry::Solid) -> Vec2 {
    let (p, q) = (s.pos[r], s.pos[k]);
    let d = p.distance(q);
    let rank = s
        .group
        .row(r)
        .iter()
        .map(|&v| v as usize)
        .filter(|&v| v != r && !s.destroyed[v] && m.role_of[v] == m.role_of[r])
        .filter(|&v| (s.pos[v].distance(q), v) < (d, r))
        .count();
    let (lo, hi) = area.bounds();
    match rank {
        0 => {
            let speed = m.scenario.roles[m.role_of[r]].speed.1;
            let cap = INTERCEPT_STEPS * m.scenario.world.dt;
            q + s.vel[k] * intercept_time(p, speed, q, s.vel[k], cap) - p
        }
        1 => q + (q.clamp(lo, hi) - q).normalize_or_zero() * CUT_OFF - p,
        _ => {
            let (post, along) = guard_post(m, s, r, area);
            post + along * (q - post).dot(along) - p
        }
    }
}

/// Seconds until a pursuer at `p` moving at `speed` can meet a target at `q` that keeps its velocity
/// `v`: the smallest `t > 0` with `|q + v·t − p| = speed·t`, at most `cap` (also `cap` when they never
/// meet, a faster target moving away).
fn intercept_time(p: Vec2, speed: f32, q: Vec2, v: Vec2, cap: f32) -> f32 {
    // (v·v − s²) t² + 2 (q − p)·v t + |q − p|² = 0
    let d = q - p;
    let (a, b, c) = (v.length_squared() - speed * speed, 2.0 * d.dot(v), d.length_squared());
    let roots: Vec<f32> = if a.abs() < 1e-6 {
        if b.abs() < 1e-9 { vec![] } else { vec![-c / b] }
    } else {
        let disc = b * b - 4.0 * a * c;
        if disc < 0.0 { vec![] } else { vec![(-b - disc.sqrt()) / (2.0 * a), (-b + disc.sqrt()) / (2.0 * a)] }
    };
    roots.into_iter().filter(|t| *t > 0.0).fold(cap, f32::min)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Meeting times worked by hand: a still target 10 m off at 2 m/s meets after 5 s; one 10 m ahead
    /// coming at 1 m/s toward a 1 m/s pursuer meets halfway after 5 s; one running away as fast as the
    /// pursuer, or one sideways out of reach, is never met (the cap); the cap bounds everything.
    #[test]
    fn intercept_times() {
        let close = |a: f32, b: f32| (a - b).abs() < 1e-4;
        assert!(close(intercept_time(Vec2::ZERO, 2.0, Vec2::new(10.0, 0.0), Vec2::ZERO, 99.0), 5.0));
        assert!(close(
            intercept_time(Vec2::ZERO, 1.0, Vec2::new(10.0, 0.0), Vec2::new(-1.0, 0.0), 99.0),
            5.0
        ));
        assert!(close(
            intercept_time(Vec2::ZERO, 1.0, Vec2::new(10.0, 0.0), Vec2::new(1.0, 0.0), 99.0),
            99.0
        ));
        assert!(close(
            intercept_time(Vec2::ZERO, 1.0, Vec2::new(10.0, 0.0), Vec2::new(0.0, 3.0), 99.0),
            99.0
        ));
        // A crossing target: 3-4-5 triangle, target at (0, 3) moving +x at 4 m/s, pursuer 5 m/s → 1 s.
        assert!(close(intercept_time(Vec2::ZERO, 5.0, Vec2::new(0.0, 3.0), Vec2::new(4.0, 0.0), 99.0), 1.0));
        assert!(close(intercept_time(Vec2::ZERO, 2.0, Vec2::new(10.0, 0.0), Vec2::ZERO, 3.0), 3.0));
    }
}
