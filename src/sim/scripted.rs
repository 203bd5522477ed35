//! Scripted policies (the baselines and the opponents trained predators meet): prey head for the
//! protected area while evading the nearest capturer, jammers seek the largest predator group, predators
//! chase the nearest joint-sensed prey or sweep their patrol area; every one steers around obstacles.

use super::model::{EnvState, Model};
use glam::Vec2;

/// Headings tried, in order, when the straight move is blocked: ±15°, ±30°, … ±180°.
const STEER_STEPS: usize = 12;

/// Steps of look-ahead along a heading that must stay clear of obstacles.
const LOOK_AHEAD: f32 = 2.0;

/// The scripted policy of every robot of one environment: actions `[N][act_dim]` in −1..1.
pub fn actions(m: &Model, s: &EnvState, out: &mut [f32]) {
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
        let dir = steer_clear(m, s, r, dir);
        let a = m.robot_agent[r] * crate::compile::ACT_DIM;
        out[a..a + 2].copy_from_slice(&role.action_toward(dir));
    }
}

/// `dir` turned by the smallest multiple of 15° (alternating sides, the side nearer `dir` first) whose
/// next [`LOOK_AHEAD`] moves at full speed stay outside every obstacle; `dir` itself when it is clear,
/// when nothing is clear, or when it is zero. A robot that would otherwise press against an obstacle for a
/// whole episode (a blocked move leaves it where it was, Eq. 6) slides around it instead.
fn steer_clear(m: &Model, s: &EnvState, r: usize, dir: Vec2) -> Vec2 {
    if s.obstacles.is_empty() || dir.length_squared() < 1e-9 {
        return dir;
    }
    let role = &m.scenario.roles[m.role_of[r]];
    let step = role.speed.1 * m.scenario.world.dt;
    let p = s.pos[r];
    let clear = |d: Vec2| {
        let u = d.normalize_or_zero();
        (1..=LOOK_AHEAD as usize).all(|k| {
            let q = (p + u * step * k as f32).clamp(Vec2::ZERO, m.world);
            !s.obstacles.iter().any(|o| o.contains(q))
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
