//! STATE.ron, the hand-written environment state `mrs audit` evaluates:
//! `State(robots: {"predator": [(x, y), ...], ...}, obstacles: Some([Circle(center: (x, y), radius: r)]))`.

use super::SimEnv;
use super::geometry::Solid;
use crate::diagnostic::UserError;
use crate::diagnostic::{Marks, RonStyle, Wording};
use crate::scenario::ir::{Scenario, Shape};
use glam::Vec2;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::Path;

/// The file format.
#[derive(Debug, Deserialize)]
#[serde(rename = "State", deny_unknown_fields)]
pub struct StateFile {
    /// Positions per role name, robot by robot (`role#index` is the index in the list).
    pub robots: BTreeMap<String, Vec<(f32, f32)>>,
    /// Obstacles replacing the scenario's (fixed and random) when given.
    #[serde(default)]
    pub obstacles: Option<Vec<Shape>>,
    /// Steps taken in the episode (default 0), for step-dependent rules.
    #[serde(default)]
    pub step: u32,
}

/// Parses STATE.ron text; errors name `file:line:column`.
pub fn parse(path: &Path, text: &str) -> Result<StateFile, UserError> {
    ron::Options::default().from_str::<StateFile>(text).map_err(|e| {
        let style = RonStyle {
            prefix: "invalid state file: ",
            help: Some(
                "expected State(robots: {\"role\": [(x, y), ...]}, obstacles: Some([Circle(center: (x, y), radius: r)]))",
            ),
            wording: Wording::Ours,
            marks: Marks::Span,
        };
        crate::diagnostic::ron_error(path, text, 0, text, &e, &style)
    })
}

/// What is wrong with an obstacle of a state file, if anything: a circle radius that is not positive
/// and finite, an empty rectangle, a polygon that is not simple, or a shape reaching outside the world
/// (also what keeps a picture of the state from hanging on a radius of 1e38).
fn shape_defect(shape: &Shape, world: Vec2) -> Option<String> {
    let (lo, hi) = match shape {
        Shape::Circle { center, radius } => {
            if !(*radius > 0.0 && radius.is_finite()) {
                return Some("circle radius must be positive and finite".into());
            }
            (*center - Vec2::splat(*radius), *center + Vec2::splat(*radius))
        }
        Shape::Rect { min, max } => {
            if !(min.x < max.x && min.y < max.y) {
                return Some("rectangle needs min < max in x and y".into());
            }
            (*min, *max)
        }
        Shape::Polygon { points } => {
            if let Some(d) = super::geometry::polygon_defect(points) {
                return Some(d);
            }
            let lo = points.iter().fold(Vec2::INFINITY, |a, p| a.min(*p));
            (lo, points.iter().fold(Vec2::NEG_INFINITY, |a, p| a.max(*p)))
        }
    };
    let inside =
        lo.is_finite() && hi.is_finite() && lo.x >= 0.0 && lo.y >= 0.0 && hi.x <= world.x && hi.y <= world.y;
    (!inside).then(|| format!("lies outside the world [0, {}] × [0, {}]", world.x, world.y))
}

/// Builds a one-environment simulator holding the state of `file` (evaluated as after a move).
pub fn load_env(scenario: &Scenario, path: &Path) -> anyhow::Result<SimEnv> {
    let text = crate::diagnostic::read_input(path, "state file")?;
    let file = parse(path, &text)?;
    let roles: Vec<&str> = scenario.roles.iter().map(|r| r.name.as_str()).collect();
    let key_span = |name: &str| text.find(&format!("\"{name}\"")).map_or(0..0, |s| s..s + name.len() + 2);
    if let Some(unknown) = file.robots.keys().find(|k| scenario.role_id(k).is_none()) {
        let hint = crate::diagnostic::suggest(unknown, roles.iter().copied())
            .map_or(String::new(), |s| format!("; did you mean `{s}`?"));
        return Err(UserError::at(
            path,
            &text,
            key_span(unknown),
            format!("unknown role `{unknown}`{hint} (roles of {}: {})", scenario.name, roles.join(", ")),
            "not a role of the scenario",
        )
        .into());
    }
    let obstacles: Option<Vec<Solid>> = match &file.obstacles {
        Some(list) => {
            for (k, shape) in list.iter().enumerate() {
                if let Some(why) = shape_defect(shape, scenario.world.size) {
                    let span = text.find("obstacles").map_or(0..0, |s| s..s + "obstacles".len());
                    return Err(UserError::at(
                        path,
                        &text,
                        span,
                        format!("obstacle {}: {why}", k + 1),
                        "obstacles",
                    )
                    .into());
                }
            }
            Some(list.iter().map(Solid::new).collect())
        }
        None => None,
    };
    let fixed: Vec<Solid>;
    let in_force = match &obstacles {
        Some(o) => o.as_slice(),
        None => {
            fixed = scenario.obstacles.fixed.iter().map(Solid::new).collect();
            fixed.as_slice()
        }
    };
    let mut positions = Vec::new();
    for role in &scenario.roles {
        let given = file.robots.get(&role.name).map(Vec::as_slice).unwrap_or(&[]);
        if given.len() != role.count as usize {
            return Err(UserError::at(
                path,
                &text,
                key_span(&role.name),
                format!(
                    "role `{}` needs {} positions (its count in {}), found {}",
                    role.name,
                    role.count,
                    scenario.name,
                    given.len()
                ),
                "positions of this role",
            )
            .into());
        }
        for (k, &(x, y)) in given.iter().enumerate() {
            let p = Vec2::new(x, y);
            let size = scenario.world.size;
            let why = if !p.is_finite() {
                Some("is not a finite position".to_string())
            } else if !(0.0..=size.x).contains(&x) || !(0.0..=size.y).contains(&y) {
                Some(format!("lies outside the world [0, {}] × [0, {}]", size.x, size.y))
            } else {
                in_force.iter().position(|o| o.contains(p)).map(|o| format!("lies inside obstacle {}", o + 1))
            };
            if let Some(why) = why {
                return Err(UserError::at(
                    path,
                    &text,
                    key_span(&role.name),
                    format!("{}#{k} at ({x}, {y}) {why}", role.name),
                    "positions of this role",
                )
                .into());
            }
        }
        positions.extend(given.iter().map(|&(x, y)| Vec2::new(x, y)));
    }
    let mut env = SimEnv::new(scenario, None, 1)?;
    env.set_state(0, &positions, obstacles.as_deref(), file.step);
    Ok(env)
}
