//! STATE.ron, the hand-written environment state `mrs audit` evaluates:
//! `State(robots: {"predator": [(x, y), ...], ...}, obstacles: Some([Circle(center: (x, y), radius: r)]))`.

use super::SimEnv;
use super::geometry::Solid;
use crate::diagnostic::UserError;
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
        let (line, col) = (e.span.start.line, e.span.start.col);
        let offset = crate::diagnostic::byte_offset(text, line, col);
        UserError::at(path, text, offset..offset, format!("invalid state file: {}", e.code), "here")
            .with_help("expected State(robots: {\"role\": [(x, y), ...]}, obstacles: Some([Circle(center: (x, y), radius: r)]))")
    })
}

/// Builds a one-environment simulator holding the state of `file` (evaluated as after a move).
pub fn load_env(scenario: &Scenario, path: &Path) -> anyhow::Result<SimEnv> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| UserError::plain(format!("{}: cannot read state file: {e}", path.display())))?;
    let file = parse(path, &text)?;
    let mut positions = Vec::new();
    for role in &scenario.roles {
        let given = file.robots.get(&role.name).map(Vec::as_slice).unwrap_or(&[]);
        if given.len() != role.count as usize {
            let span = text.find(&format!("\"{}\"", role.name)).map_or(0..0, |s| s..s + role.name.len() + 2);
            return Err(UserError::at(
                path,
                &text,
                span,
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
        positions.extend(given.iter().map(|&(x, y)| Vec2::new(x, y)));
    }
    if let Some(unknown) = file.robots.keys().find(|k| scenario.role_id(k).is_none()) {
        let s = text.find(&format!("\"{unknown}\"")).unwrap_or(0);
        let roles: Vec<&str> = scenario.roles.iter().map(|r| r.name.as_str()).collect();
        return Err(UserError::at(
            path,
            &text,
            s..s + unknown.len() + 2,
            format!("unknown role `{unknown}`; expected one of: {}", roles.join(", ")),
            "not a role of the scenario",
        )
        .into());
    }
    let obstacles: Option<Vec<Solid>> = file.obstacles.as_ref().map(|o| o.iter().map(Solid::new).collect());
    let mut env = SimEnv::new(scenario, None, 1)?;
    env.set_state(0, &positions, obstacles.as_deref(), file.step);
    Ok(env)
}
