//! Human-readable rendering of a resolved scenario (the first part of `mrs compile --format text`).

use super::ir::{ObservationKind, RandomShape, Scenario, Shape};
use std::fmt::Write;

fn shape(s: &Shape) -> String {
    match s {
        Shape::Circle { center, radius } => {
            format!("Circle(center: ({}, {}), radius: {radius})", center.x, center.y)
        }
        Shape::Rect { min, max } => format!("Rect(min: ({}, {}), max: ({}, {}))", min.x, min.y, max.x, max.y),
        Shape::Polygon { points } => {
            let pts: Vec<String> = points.iter().map(|p| format!("({}, {})", p.x, p.y)).collect();
            format!("Polygon(points: [{}])", pts.join(", "))
        }
    }
}

fn opt_m(v: Option<f32>) -> String {
    v.map_or_else(|| "none".to_string(), |v| format!("{v} m"))
}

/// The resolved scenario as text: every role with its numbers, areas, obstacles, constants, outcomes.
pub fn to_text(s: &Scenario) -> String {
    let mut o = String::new();
    let w = &s.world;
    let _ = writeln!(o, "scenario {}", s.name);
    let _ = writeln!(o, "world: {} m × {} m, dt {} s, horizon {} steps", w.size.x, w.size.y, w.dt, w.horizon);
    let _ = writeln!(o, "areas:");
    if s.areas.is_empty() {
        let _ = writeln!(o, "  (none)");
    }
    for (id, a) in s.areas.iter().enumerate() {
        let _ = writeln!(o, "  [{id}] {}: {}", a.name, shape(&a.shape));
    }
    let ob = &s.obstacles;
    let yes = |b: bool| if b { "yes" } else { "no" };
    let _ = writeln!(
        o,
        "obstacles: links blocked by obstacles: {}; robots steer clear of obstacles: {}",
        yes(ob.block_links),
        yes(ob.steer_clear)
    );
    for f in &ob.fixed {
        let _ = writeln!(o, "  fixed {}", shape(f));
    }
    for r in &ob.random {
        let kind = match &r.kind {
            RandomShape::Circle { radius } => format!("Circle(radius {}..{})", radius.0, radius.1),
            RandomShape::Rect { width, height } => {
                format!("Rect(width {}..{}, height {}..{})", width.0, width.1, height.0, height.1)
            }
        };
        let avoid: Vec<&str> = r.avoid_areas.iter().map(|&a| s.areas[a].name.as_str()).collect();
        let _ = writeln!(
            o,
            "  random {} × {kind}, avoiding areas [{}], avoiding spawns: {}, min gap {} m",
            r.count,
            avoid.join(", "),
            if r.avoid_spawns { "yes" } else { "no" },
            r.min_gap
        );
    }
    let _ = writeln!(o, "constants:");
    if s.constants.is_empty() {
        let _ = writeln!(o, "  (none)");
    }
    for (k, v) in &s.constants {
        let _ = writeln!(o, "  {k} = {v}");
    }
    let _ = writeln!(o, "roles ({} robots per environment):", s.robot_count());
    for (id, r) in s.roles.iter().enumerate() {
        let _ = writeln!(o, "  [{id}] {} (team {}) × {}", r.name, r.team, r.count);
        let _ =
            writeln!(o, "      speed {}..{} m/s, heading centre {}°", r.speed.0, r.speed.1, r.heading_center);
        let captures: Vec<&str> = r.captures.iter().map(|&c| s.roles[c].name.as_str()).collect();
        let _ = writeln!(
            o,
            "      sensing radius {}, capture radius {}{}, jamming radius {}",
            opt_m(r.sensing_radius),
            opt_m(r.capture_radius),
            if captures.is_empty() { String::new() } else { format!(" (captures {})", captures.join(", ")) },
            opt_m(r.jamming_radius)
        );
        let obs = match r.observation {
            ObservationKind::Global => "Global",
            ObservationKind::Local => "Local",
        };
        let patrol = r.patrol_area.map_or("none", |a| s.areas[a].name.as_str());
        let _ = writeln!(o, "      observation {obs}, patrol area {patrol}");
        let _ = writeln!(o, "      spawn {}", shape(&r.spawn));
        if r.comm_modes.is_empty() {
            let _ = writeln!(o, "      comm modes: none (no links)");
        } else {
            let _ = writeln!(o, "      comm modes (first match wins, Eq. 3):");
            for m in &r.comm_modes {
                let _ = writeln!(o, "        {}: r_c = {} m when `{}`", m.name, m.radius, m.when.source);
            }
        }
        if r.rewards.is_empty() {
            let _ = writeln!(o, "      rewards: none");
        } else {
            let _ = writeln!(o, "      rewards:");
            for t in &r.rewards {
                let eq = t.eq.as_ref().map_or_else(String::new, |e| format!(" (Eq. {e})"));
                let _ = writeln!(o, "        {}{eq}: `{}`", t.name, t.expr.source);
            }
        }
    }
    let _ = writeln!(o, "outcomes (priority order):");
    for out in &s.outcomes {
        let winner = out.winner.as_deref().unwrap_or("draw");
        let kind = if out.truncation { "truncation" } else { "terminal" };
        let _ = writeln!(o, "  {} ({kind}, winner {winner}): when `{}`", out.name, out.when.source);
        for (role, e) in &out.rewards {
            let _ = writeln!(o, "      terminal reward for {}: `{}`", s.roles[*role].name, e.source);
        }
    }
    o
}
