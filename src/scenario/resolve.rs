//! `extends` chains, merging of overrides, validation, and lowering of the file format into [`ir::Scenario`].
//!
//! Merge rules (a derived file reads as "its base plus what it changes"):
//! - `world`, `obstacles`, and each role and outcome are merged field by field;
//! - `areas`, `constants` and an outcome's terminal `rewards` are merged by key, roles, outcomes and reward terms by `name`
//!   (a matching entry is overridden in place, a new one is appended);
//! - every other list (`comm_modes`, `captures`, `fixed`, `random`, `avoid_areas`) is replaced whole.

use super::format::*;
use super::ir;
use crate::diagnostic::{Marks, RonStyle, UserError, Wording, list};
use crate::dsl::{self, DslEnv, Scope, Ty};
use crate::spans::{self, Node, Seg};
use glam::Vec2;
use std::path::{Path, PathBuf};

/// One file of an `extends` chain.
struct Source {
    path: PathBuf,
    text: String,
    index: Option<Node>,
    file: FileScenario,
}

/// The chain, most derived file first; locates semantic errors in whichever file wrote the value.
struct Chain {
    files: Vec<Source>,
}

type R<T> = Result<T, UserError>;

/// Whether the fixed `obstacles` leave no point of `spawn` free: none of a 64 × 64 grid of sample
/// points over its bounding box lies in the region and outside every obstacle (robots would start
/// inside an obstacle).
fn spawn_covered(spawn: &ir::Shape, obstacles: &[ir::Shape]) -> bool {
    use super::geometry::Solid;
    let region = Solid::new(spawn);
    let solids: Vec<Solid> = obstacles.iter().map(Solid::new).collect();
    let (lo, hi) = region.bounds();
    let k = 64;
    let free = (0..=k).flat_map(|i| (0..=k).map(move |j| (i, j))).any(|(i, j)| {
        let p = lo + (hi - lo) * Vec2::new(i as f32 / k as f32, j as f32 / k as f32);
        region.contains(p) && !solids.iter().any(|o| o.contains(p))
    });
    !free
}

/// Most obstacles one random obstacle group may place per episode (each is tried up to 200 times at
/// every reset, so the bound keeps resets fast).
pub const MAX_RANDOM_OBSTACLES: u32 = 1000;

/// A role's `heading_center` (degrees) when its file leaves it out: 180, so that `θ = (a + 1)·π` maps
/// `a ∈ [−1, 1]` linearly onto the paper's `θ ∈ [0, 2π)` (Sect. 2.2).
const DEFAULT_HEADING_CENTER: f32 = 180.0;

fn f(name: &'static str) -> Seg {
    Seg::Field(name)
}
fn named(name: &str) -> Seg {
    Seg::Named(name.to_string())
}
fn key(name: &str) -> Seg {
    Seg::Key(name.to_string())
}

/// "did you mean `x`?" for the closest known name ([`crate::diagnostic::suggest`]).
fn suggest(name: &str, known: &[String]) -> Option<String> {
    crate::diagnostic::did_you_mean(name, known.iter().map(String::as_str))
}

fn unknown(kind: &str, name: &str, known: &[String]) -> (String, Option<String>) {
    let known_list = if known.is_empty() { "none are declared".to_string() } else { list(known) };
    let msg = format!("unknown {kind} `{name}`; expected one of: {known_list}");
    (msg, suggest(name, known))
}

/// `a/b/../c` → `a/c` (lexically, for readable paths in messages; `..` at the start is kept).
fn normalize(path: &Path) -> PathBuf {
    use std::path::Component;
    let mut out: Vec<Component> = Vec::new();
    for c in path.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir if matches!(out.last(), Some(Component::Normal(_))) => {
                out.pop();
            }
            other => out.push(other),
        }
    }
    out.iter().collect()
}

/// Whether `name` can be written in an expression: ASCII letters, digits and `_`, not starting with a digit.
fn is_identifier(name: &str) -> bool {
    name.chars().next().is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
}

/// Reads one file and parses it as the scenario file format.
fn parse_file(path: &Path, text: String) -> R<Source> {
    let opts = ron::Options::default().with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME);
    match opts.from_str::<FileScenario>(&text) {
        Ok(file) => {
            let index = spans::index(&text);
            Ok(Source { path: path.to_path_buf(), text, index, file })
        }
        Err(e) => {
            let style = RonStyle { prefix: "", help: None, wording: Wording::Ours, marks: Marks::Span };
            Err(crate::diagnostic::ron_error(path, &text, 0, &text, &e, &style))
        }
    }
}

impl Chain {
    /// Reads `path` and every file it extends; detects cycles and missing files.
    fn read(path: &Path) -> R<Chain> {
        let mut files: Vec<Source> = Vec::new();
        let mut seen: Vec<PathBuf> = Vec::new();
        let mut next = path.to_path_buf();
        loop {
            let canonical = next.canonicalize().unwrap_or_else(|_| next.clone());
            if let Some(prev) = files.last() {
                if seen.contains(&canonical) {
                    let chain: Vec<String> = files
                        .iter()
                        .map(|s| s.path.display().to_string())
                        .chain(std::iter::once(next.display().to_string()))
                        .collect();
                    return Err(prev.at_path(
                        &[f("extends")],
                        format!("`extends` cycle: {}", chain.join(" → ")),
                        "extends a file already in the chain",
                    ));
                }
                if !next.is_file() {
                    return Err(prev.at_path(
                        &[f("extends")],
                        format!("extended file `{}` does not exist", next.display()),
                        "no such file",
                    ));
                }
            }
            let text = crate::diagnostic::read_input(&next, "scenario file")?;
            let source = parse_file(&next, text)?;
            seen.push(canonical);
            let ext = source.file.extends.clone();
            let dir = next.parent().map(Path::to_path_buf).unwrap_or_default();
            files.push(source);
            match ext {
                Some(e) => next = normalize(&dir.join(e)),
                None => break,
            }
        }
        Ok(Chain { files })
    }

    /// An error at the value `path` leads to, in the most derived file that writes it.
    fn at(&self, path: &[Seg], message: impl Into<String>, label: impl Into<String>) -> UserError {
        let (src, node) = self.find(path);
        match node {
            Some(node) => UserError::at(&src.path, &src.text, node.label_span(), message, label),
            None => UserError::at(&src.path, &src.text, 0..0, message, label),
        }
    }

    /// An error at byte range `span` of the string literal at `path`.
    fn at_string(
        &self,
        path: &[Seg],
        span: std::ops::Range<usize>,
        message: impl Into<String>,
        label: impl Into<String>,
    ) -> UserError {
        let (src, node) = self.find(path);
        let located = node.and_then(|n| {
            let start = n.string_offset(&src.text, span.start)?;
            let end = n.string_offset(&src.text, span.end)?.max(start);
            Some(start..end)
        });
        match located {
            Some(range) => UserError::at(&src.path, &src.text, range, message, label),
            None => self.at(path, message, label),
        }
    }

    /// The file and node where `path` matches deepest (full matches in the most derived file win).
    fn find(&self, path: &[Seg]) -> (&Source, Option<&Node>) {
        let mut best: Option<(&Source, &Node, usize)> = None;
        for src in &self.files {
            let Some(root) = &src.index else { continue };
            let (node, depth) = root.walk(path);
            if depth == path.len() {
                return (src, Some(node));
            }
            if best.as_ref().is_none_or(|b| depth > b.2) {
                best = Some((src, node, depth));
            }
        }
        match best {
            Some((src, node, _)) => (src, Some(node)),
            None => (&self.files[0], None),
        }
    }
}

impl Source {
    fn at_path(&self, path: &[Seg], message: impl Into<String>, label: impl Into<String>) -> UserError {
        let span = self.index.as_ref().map_or(0..0, |root| root.walk(path).0.label_span());
        UserError::at(&self.path, &self.text, span, message, label)
    }
}

/// Overrides `base` with what `over` sets.
fn merge_opt<T>(base: &mut Option<T>, over: Option<T>) {
    if over.is_some() {
        *base = over;
    }
}

/// Merges a layer into the accumulated scenario (see the module doc for the rules).
fn merge(acc: &mut FileScenario, layer: &Source) -> R<()> {
    let over = layer.file.clone();
    if let Some(w) = over.world {
        let a = acc.world.get_or_insert_with(Default::default);
        merge_opt(&mut a.size, w.size);
        merge_opt(&mut a.dt, w.dt);
        merge_opt(&mut a.horizon, w.horizon);
    }
    if let Some(areas) = over.areas {
        let a = acc.areas.get_or_insert_with(Default::default);
        merge_keyed(&mut a.0, areas.0, layer, "areas")?;
    }
    if let Some(consts) = over.constants {
        let a = acc.constants.get_or_insert_with(Default::default);
        merge_keyed(&mut a.0, consts.0, layer, "constants")?;
    }
    if let Some(o) = over.obstacles {
        let a = acc.obstacles.get_or_insert_with(Default::default);
        merge_opt(&mut a.fixed, o.fixed);
        merge_opt(&mut a.random, o.random);
        merge_opt(&mut a.block_links, o.block_links);
        merge_opt(&mut a.steer_clear, o.steer_clear);
    }
    if let Some(roles) = over.roles {
        let acc_roles = acc.roles.get_or_insert_with(Vec::new);
        let mut names_here: Vec<String> = Vec::new();
        for (i, role) in roles.into_iter().enumerate() {
            let Some(name) = role.name.clone() else {
                return Err(layer.at_path(
                    &[f("roles"), Seg::Index(i)],
                    "role without `name`; every role needs one (roles are merged by name)",
                    "add `name: \"...\"`",
                ));
            };
            if names_here.contains(&name) {
                return Err(layer.at_path(
                    &[f("roles"), Seg::Index(i), f("name")],
                    format!("role `{name}` declared twice in this file"),
                    "second declaration",
                ));
            }
            names_here.push(name.clone());
            match acc_roles.iter_mut().find(|r| r.name.as_deref() == Some(name.as_str())) {
                Some(a) => merge_role(a, role, layer, &name)?,
                None => {
                    let mut fresh = FileRole::default();
                    merge_role(&mut fresh, role, layer, &name)?;
                    acc_roles.push(fresh);
                }
            }
        }
    }
    if let Some(outcomes) = over.outcomes {
        let acc_out = acc.outcomes.get_or_insert_with(Vec::new);
        let mut names_here: Vec<String> = Vec::new();
        for (i, o) in outcomes.into_iter().enumerate() {
            let Some(name) = o.name.clone() else {
                return Err(layer.at_path(
                    &[f("outcomes"), Seg::Index(i)],
                    "outcome without `name`; every outcome needs one (outcomes are merged by name)",
                    "add `name: \"...\"`",
                ));
            };
            if names_here.contains(&name) {
                return Err(layer.at_path(
                    &[f("outcomes"), Seg::Index(i), f("name")],
                    format!("outcome `{name}` declared twice in this file"),
                    "second declaration",
                ));
            }
            names_here.push(name.clone());
            match acc_out.iter_mut().find(|a| a.name.as_deref() == Some(name.as_str())) {
                Some(a) => {
                    merge_opt(&mut a.when, o.when);
                    merge_opt(&mut a.winner, o.winner);
                    merge_opt(&mut a.truncation, o.truncation);
                    if let Some(rw) = o.rewards {
                        let acc_rw = a.rewards.get_or_insert_with(Default::default);
                        merge_keyed(&mut acc_rw.0, rw.0, layer, "rewards")?;
                    }
                }
                None => acc_out.push(o),
            }
        }
    }
    Ok(())
}

fn merge_keyed<T>(
    acc: &mut Vec<(String, T)>,
    over: Vec<(String, T)>,
    layer: &Source,
    field: &'static str,
) -> R<()> {
    let mut here: Vec<String> = Vec::new();
    for (k, v) in over {
        if here.contains(&k) {
            return Err(layer.at_path(
                &[f(field), Seg::KeyOf(k.clone())],
                format!("`{k}` given twice in `{field}`"),
                "duplicate key",
            ));
        }
        here.push(k.clone());
        match acc.iter_mut().find(|(n, _)| *n == k) {
            Some(slot) => slot.1 = v,
            None => acc.push((k, v)),
        }
    }
    Ok(())
}

fn merge_role(a: &mut FileRole, r: FileRole, layer: &Source, role: &str) -> R<()> {
    merge_opt(&mut a.name, r.name);
    merge_opt(&mut a.team, r.team);
    merge_opt(&mut a.count, r.count);
    merge_opt(&mut a.speed, r.speed);
    merge_opt(&mut a.heading_center, r.heading_center);
    merge_opt(&mut a.action, r.action);
    merge_opt(&mut a.sensing_radius, r.sensing_radius);
    merge_opt(&mut a.capture_radius, r.capture_radius);
    merge_opt(&mut a.captures, r.captures);
    merge_opt(&mut a.jamming_radius, r.jamming_radius);
    merge_opt(&mut a.comm_modes, r.comm_modes);
    merge_opt(&mut a.observation, r.observation);
    merge_opt(&mut a.spawn, r.spawn);
    merge_opt(&mut a.patrol_area, r.patrol_area);
    if let Some(rewards) = r.rewards {
        let acc = a.rewards.get_or_insert_with(Vec::new);
        let mut here: Vec<String> = Vec::new();
        for (i, t) in rewards.into_iter().enumerate() {
            let path = [f("roles"), named(role), f("rewards"), Seg::Index(i)];
            let Some(name) = t.name.clone() else {
                return Err(layer.at_path(&path, "reward term without `name`", "add `name: \"...\"`"));
            };
            if here.contains(&name) {
                return Err(layer.at_path(
                    &[f("roles"), named(role), f("rewards"), Seg::Index(i), f("name")],
                    format!("reward term `{name}` declared twice for role `{role}`"),
                    "second declaration",
                ));
            }
            here.push(name.clone());
            match acc.iter_mut().find(|x| x.name.as_deref() == Some(name.as_str())) {
                Some(slot) => {
                    merge_opt(&mut slot.eq, t.eq);
                    merge_opt(&mut slot.expr, t.expr);
                }
                None => acc.push(t),
            }
        }
    }
    Ok(())
}

/// Loads, merges, validates and lowers a scenario file.
pub fn load(path: &Path) -> R<ir::Scenario> {
    let chain = Chain::read(path)?;
    let mut acc = FileScenario::default();
    for layer in chain.files.iter().rev() {
        merge(&mut acc, layer)?;
    }
    Lower { chain: &chain, file: &acc }.scenario()
}

/// Validation and lowering of the merged file into the IR.
struct Lower<'a> {
    chain: &'a Chain,
    file: &'a FileScenario,
}

fn v2((x, y): (f32, f32)) -> Vec2 {
    Vec2::new(x, y)
}

impl Lower<'_> {
    fn missing(&self, path: &[Seg], what: &str, field: &str, example: &str) -> UserError {
        self.chain
            .at(path, format!("{what} is missing field `{field}`"), format!("`{field}` needed here"))
            .with_help(format!("add e.g. `{field}: {example}`"))
    }

    fn scenario(&self) -> R<ir::Scenario> {
        let top = &self.chain.files[0];
        // The name is not inherited: it is the most derived file's `name`, else its file stem.
        let name = top.file.name.clone().unwrap_or_else(|| {
            top.path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default()
        });
        let world = self.world()?;
        let constants = self.constants(&world)?;
        let areas = self.areas(&world)?;
        let roles_file = self.file.roles.as_deref().unwrap_or(&[]);
        if roles_file.is_empty() {
            return Err(self.missing(&[], "the scenario", "roles", "[(name: \"predator\", ...)]"));
        }
        // Every role's team first: expressions of any role may refer to teammates of every other.
        let mut teams: Vec<String> = Vec::new();
        for r in roles_file {
            let name = r.name.clone().unwrap_or_default();
            let team = r.team.clone().ok_or_else(|| {
                self.missing(&[f("roles"), named(&name)], &format!("role `{name}`"), "team", "\"predators\"")
            })?;
            teams.push(team);
        }
        let env = DslEnv {
            roles: roles_file.iter().filter_map(|r| r.name.clone()).collect(),
            areas: areas.iter().map(|a| a.name.clone()).collect(),
            constants: constants.clone(),
            teams: teams.clone(),
        };
        let mut roles: Vec<ir::Role> = Vec::new();
        for r in roles_file {
            let role = self.role(r, &world, &areas, &env)?;
            let total = roles.iter().map(|x| u64::from(x.count)).sum::<u64>() + u64::from(role.count);
            if total > ir::MAX_ROBOTS as u64 {
                let path = [f("roles"), named(&role.name), f("count")];
                return Err(self.chain.at(
                    &path,
                    format!(
                        "role `{}`: {total} robots in all ({}), the simulator holds at most {} per environment",
                        role.name,
                        roles
                            .iter()
                            .chain(std::iter::once(&role))
                            .map(|x| format!("{} {}", x.name, x.count))
                            .collect::<Vec<_>>()
                            .join(" + "),
                        ir::MAX_ROBOTS
                    ),
                    "lower this count",
                ));
            }
            roles.push(role);
        }
        let outcomes = self.outcomes(&env, &teams)?;
        let obstacles = self.obstacles(&world, &areas)?;
        for role in &roles {
            if spawn_covered(&role.spawn, &obstacles.fixed) {
                return Err(self.chain.at(
                    &[f("roles"), named(&role.name), f("spawn")],
                    format!("role `{}`: its spawn region is covered by fixed obstacles", role.name),
                    "no free point to spawn in",
                ));
            }
        }
        // Display constants: the user's, without the implicit ones.
        let constants = constants.into_iter().filter(|(n, _)| n != "horizon").collect();
        Ok(ir::Scenario {
            name,
            source: top.path.clone(),
            world,
            areas,
            obstacles,
            constants,
            roles,
            outcomes,
        })
    }

    fn world(&self) -> R<ir::World> {
        let Some(w) = &self.file.world else {
            return Err(self.missing(
                &[],
                "the scenario",
                "world",
                "(size: (200, 200), dt: 1.0, horizon: 100)",
            ));
        };
        let p = [f("world")];
        let size = w.size.ok_or_else(|| self.missing(&p, "`world`", "size", "(200, 200)"))?;
        let dt = w.dt.ok_or_else(|| self.missing(&p, "`world`", "dt", "1.0"))?;
        let horizon = w.horizon.ok_or_else(|| self.missing(&p, "`world`", "horizon", "100"))?;
        if !(size.0 > 0.0 && size.1 > 0.0 && size.0.is_finite() && size.1.is_finite()) {
            return Err(self.chain.at(
                &[f("world"), f("size")],
                "world size must be positive and finite in both directions",
                "expected (width > 0, height > 0)",
            ));
        }
        if !(dt > 0.0 && dt.is_finite()) {
            return Err(self.chain.at(
                &[f("world"), f("dt")],
                "`dt` must be a positive number of seconds",
                "expected > 0",
            ));
        }
        if horizon == 0 {
            return Err(self.chain.at(
                &[f("world"), f("horizon")],
                "`horizon` must be at least 1 step",
                "expected ≥ 1",
            ));
        }
        Ok(ir::World { size: v2(size), dt, horizon })
    }

    fn constants(&self, world: &ir::World) -> R<Vec<(String, f64)>> {
        let mut out: Vec<(String, f64)> = Vec::new();
        for (k, v) in self.file.constants.as_ref().map(|c| c.0.as_slice()).unwrap_or(&[]) {
            let p = [f("constants"), Seg::KeyOf(k.clone())];
            if k == "horizon" {
                return Err(self.chain.at(
                    &p,
                    "`horizon` is reserved: it is the world's horizon in steps",
                    "choose another name",
                ));
            }
            if !is_identifier(k) {
                return Err(self.chain.at(
                    &p,
                    format!("constant name `{k}` is not an identifier"),
                    "expected letters, digits and `_`, starting with a letter",
                ));
            }
            // An expression sees the constants declared before it (and `horizon`).
            let v = match v {
                Num::Value(x) => *x,
                Num::Const(src) => {
                    let mut known = out.clone();
                    known.push(("horizon".into(), f64::from(world.horizon)));
                    let env = DslEnv { constants: known, ..DslEnv::default() };
                    dsl::constant(src, &env).map_err(|e| {
                        let at = [f("constants"), key(k)];
                        let err = self.chain.at_string(
                            &at,
                            e.span.clone(),
                            format!("constant `{k}`: {}", e.message),
                            "here",
                        );
                        err.with_help(e.help.unwrap_or_else(|| {
                            "a constant is a number or an expression of the constants above it".into()
                        }))
                    })?
                }
            };
            if !v.is_finite() {
                return Err(self.chain.at(
                    &[f("constants"), key(k)],
                    format!("constant `{k}` must be finite"),
                    "not finite",
                ));
            }
            out.push((k.clone(), v));
        }
        out.push(("horizon".into(), f64::from(world.horizon)));
        Ok(out)
    }

    /// Converts and checks a shape; `inside` requires it to lie within the world.
    fn shape(
        &self,
        s: &FileShape,
        path: &[Seg],
        world: &ir::World,
        what: &str,
        inside: bool,
    ) -> R<ir::Shape> {
        let shape = match s.clone() {
            FileShape::Circle { center, radius } => ir::Shape::Circle { center: v2(center), radius },
            FileShape::Rect { min, max } => ir::Shape::Rect { min: v2(min), max: v2(max) },
            FileShape::Polygon { points } => {
                ir::Shape::Polygon { points: points.into_iter().map(v2).collect() }
            }
        };
        let bad = |msg: String, label: &str| Err(self.chain.at(path, msg, label));
        let (lo, hi) = match &shape {
            ir::Shape::Circle { center, radius } => {
                if !(*radius > 0.0 && radius.is_finite()) {
                    return bad(format!("{what}: circle radius must be positive"), "expected radius > 0");
                }
                (*center - Vec2::splat(*radius), *center + Vec2::splat(*radius))
            }
            ir::Shape::Rect { min, max } => {
                if !(min.x < max.x && min.y < max.y) {
                    return bad(
                        format!("{what}: rectangle needs min < max in x and y, got min {min} max {max}"),
                        "empty rectangle",
                    );
                }
                (*min, *max)
            }
            ir::Shape::Polygon { points } => {
                if let Some(defect) = super::geometry::polygon_defect(points) {
                    let label = if points.len() < 3 { "too few points" } else { "not a valid polygon" };
                    return bad(format!("{what}: {defect}"), label);
                }
                let lo = points.iter().fold(Vec2::splat(f32::INFINITY), |a, p| a.min(*p));
                let hi = points.iter().fold(Vec2::splat(f32::NEG_INFINITY), |a, p| a.max(*p));
                (lo, hi)
            }
        };
        if !(lo.is_finite() && hi.is_finite()) {
            return bad(format!("{what}: coordinates must be finite"), "not finite");
        }
        if inside && (lo.x < 0.0 || lo.y < 0.0 || hi.x > world.size.x || hi.y > world.size.y) {
            let (src, node) = self.chain.find(&[f("world"), f("size")]);
            let (line, col) = crate::diagnostic::line_col(&src.text, node.map_or(0, |n| n.span.start));
            let help = format!("the world size is set at {}:{line}:{col}", src.path.display());
            return Err(self
                .chain
                .at(
                    path,
                    format!(
                        "{what} lies outside the world [0, {}] × [0, {}] (its bounds are {lo} to {hi})",
                        world.size.x, world.size.y
                    ),
                    "outside the world",
                )
                .with_help(help));
        }
        Ok(shape)
    }

    fn areas(&self, world: &ir::World) -> R<Vec<ir::Area>> {
        let mut out = Vec::new();
        for (name, s) in self.file.areas.as_ref().map(|a| a.0.as_slice()).unwrap_or(&[]) {
            let shape = self.shape(s, &[f("areas"), key(name)], world, &format!("area `{name}`"), true)?;
            out.push(ir::Area { name: name.clone(), shape });
        }
        Ok(out)
    }

    /// Where the value of a number is written: the constant's definition when it names one.
    fn value_path(&self, n: Option<&Num>, path: Vec<Seg>) -> Vec<Seg> {
        match n {
            Some(Num::Const(c)) => vec![f("constants"), key(c)],
            _ => path,
        }
    }

    /// A number, or a constant's value.
    fn num(&self, n: &Num, path: &[Seg], env: &DslEnv) -> R<f32> {
        match n {
            Num::Value(v) => Ok(*v as f32),
            Num::Const(c) => match env.constants.iter().find(|(k, _)| k == c) {
                Some((_, v)) => Ok(*v as f32),
                // Not a name: a constant expression (`"r_l - 20"`).
                None if !is_identifier(c) => {
                    let consts = DslEnv { constants: env.constants.clone(), ..DslEnv::default() };
                    dsl::constant(c, &consts).map(|v| v as f32).map_err(|e| {
                        let msg = format!("in a constant expression: {}", e.message);
                        let err = self.chain.at_string(path, e.span.clone(), msg, "here");
                        err.with_help(e.help.unwrap_or_else(|| {
                            "a number, a constant's name or an expression of constants".into()
                        }))
                    })
                }
                None => {
                    let known: Vec<String> = env.constants.iter().map(|(k, _)| k.clone()).collect();
                    let (msg, help) = unknown("constant", c, &known);
                    let e = self.chain.at(path, msg, "not a declared constant");
                    Err(match help {
                        Some(h) => e.with_help(h),
                        None => e,
                    })
                }
            },
        }
    }

    fn radius(&self, n: &Option<Num>, path: &[Seg], env: &DslEnv, what: &str) -> R<Option<f32>> {
        let Some(n) = n else { return Ok(None) };
        let v = self.num(n, path, env)?;
        if !(v > 0.0 && v.is_finite()) {
            return Err(self.chain.at(path, format!("{what} must be positive, got {v}"), "expected > 0"));
        }
        Ok(Some(v))
    }

    fn expr(&self, src: &str, ty: Ty, scope: Scope, env: &DslEnv, path: &[Seg], what: &str) -> R<dsl::Expr> {
        dsl::compile(src, ty, scope, env).map_err(|e| {
            let err = self.chain.at_string(path, e.span.clone(), format!("in {what}: {}", e.message), "here");
            match e.help {
                Some(h) => err.with_help(h),
                None => err,
            }
        })
    }

    fn name_ref(&self, name: &str, path: &[Seg], kind: &str, known: &[String]) -> R<usize> {
        known.iter().position(|k| k == name).ok_or_else(|| {
            let (msg, help) = unknown(kind, name, known);
            let e = self.chain.at(path, msg, format!("not a declared {kind}"));
            match help {
                Some(h) => e.with_help(h),
                None => e,
            }
        })
    }

    fn role(&self, r: &FileRole, world: &ir::World, areas: &[ir::Area], env: &DslEnv) -> R<ir::Role> {
        let name = r.name.clone().unwrap_or_default();
        let base = vec![f("roles"), named(&name)];
        let p = |extra: &[Seg]| -> Vec<Seg> { base.iter().cloned().chain(extra.iter().cloned()).collect() };
        let what = format!("role `{name}`");
        if !is_identifier(&name) {
            return Err(self.chain.at(
                &p(&[f("name")]),
                format!("role name `{name}` is not an identifier (expressions refer to roles by name)"),
                "expected letters, digits and `_`, starting with a letter",
            ));
        }
        let team = r.team.clone().ok_or_else(|| self.missing(&base, &what, "team", "\"predators\""))?;
        let count = r.count.ok_or_else(|| self.missing(&base, &what, "count", "4"))?;
        if count == 0 {
            return Err(self.chain.at(
                &p(&[f("count")]),
                format!("{what}: `count` must be at least 1"),
                "expected ≥ 1",
            ));
        }
        let (smin, smax) = r.speed.clone().ok_or_else(|| self.missing(&base, &what, "speed", "(0, 10)"))?;
        let vmin = self.num(&smin, &p(&[f("speed"), Seg::Index(0)]), env)?;
        let vmax = self.num(&smax, &p(&[f("speed"), Seg::Index(1)]), env)?;
        if !(vmin >= 0.0 && vmin.is_finite() && vmax.is_finite()) {
            return Err(self.chain.at(
                &p(&[f("speed")]),
                format!("{what}: speeds must be finite and ≥ 0"),
                "bad speed",
            ));
        }
        if vmin > vmax {
            return Err(self.chain.at(
                &p(&[f("speed")]),
                format!("{what}: minimum speed {vmin} exceeds maximum speed {vmax}"),
                "expected (min, max) with min ≤ max",
            ));
        }
        let heading_center = match &r.heading_center {
            Some(n) => {
                let path = p(&[f("heading_center")]);
                let c = self.num(n, &path, env)?;
                if !c.is_finite() {
                    return Err(self.chain.at(
                        &path,
                        format!("{what}: `heading_center` must be a finite angle in degrees, got {c}"),
                        "expected degrees, e.g. 0 (east) or 180 (west)",
                    ));
                }
                c
            }
            None => DEFAULT_HEADING_CENTER,
        };
        let sensing_radius = self.radius(
            &r.sensing_radius,
            &p(&[f("sensing_radius")]),
            env,
            &format!("{what}: sensing radius"),
        )?;
        let capture_radius = self.radius(
            &r.capture_radius,
            &p(&[f("capture_radius")]),
            env,
            &format!("{what}: capture radius"),
        )?;
        let jamming_radius = self.radius(
            &r.jamming_radius,
            &p(&[f("jamming_radius")]),
            env,
            &format!("{what}: jamming radius"),
        )?;
        let mut captures = Vec::new();
        for (i, c) in r.captures.as_deref().unwrap_or(&[]).iter().enumerate() {
            captures.push(self.name_ref(c, &p(&[f("captures"), Seg::Index(i)]), "role", &env.roles)?);
        }
        if !captures.is_empty() && capture_radius.is_none() {
            return Err(self.missing(
                &base,
                &format!("{what} (it `captures` other roles)"),
                "capture_radius",
                "10",
            ));
        }
        let observation =
            match r.observation.ok_or_else(|| self.missing(&base, &what, "observation", "Local"))? {
                FileObservation::Global => ir::ObservationKind::Global,
                FileObservation::Local => ir::ObservationKind::Local,
            };
        if observation == ir::ObservationKind::Local && sensing_radius.is_none() {
            return Err(self.missing(
                &base,
                &format!("{what} (it has `observation: Local`)"),
                "sensing_radius",
                "40",
            ));
        }
        let mut comm_modes = Vec::new();
        let mut mode_radius_paths = Vec::new();
        for (i, m) in r.comm_modes.as_deref().unwrap_or(&[]).iter().enumerate() {
            let mp = p(&[f("comm_modes"), Seg::Index(i)]);
            let mwhat = format!("comm mode {} of {what}", i + 1);
            let mname =
                m.name.clone().ok_or_else(|| self.missing(&mp, &mwhat, "name", "\"conventional\""))?;
            if comm_modes.iter().any(|c: &ir::CommMode| c.name == mname) {
                return Err(self.chain.at(
                    &p(&[f("comm_modes"), Seg::Index(i), f("name")]),
                    format!("{what}: comm mode `{mname}` declared twice"),
                    "second declaration",
                ));
            }
            let mwhat = format!("comm mode `{mname}` of {what}");
            let rn = m.radius.as_ref().ok_or_else(|| self.missing(&mp, &mwhat, "radius", "\"r_l\""))?;
            let rpath = p(&[f("comm_modes"), Seg::Index(i), f("radius")]);
            let radius = self.num(rn, &rpath, env)?;
            if !(radius >= 0.0 && radius.is_finite()) {
                return Err(self.chain.at(&rpath, format!("{mwhat}: radius must be ≥ 0"), "expected ≥ 0"));
            }
            // r_s < r_c for every mode that communicates at all (Sect. 6).
            if let Some(rs) = sensing_radius
                && radius > 0.0
                && rs >= radius
            {
                let spath = self.value_path(r.sensing_radius.as_ref(), p(&[f("sensing_radius")]));
                return Err(self
                    .chain
                    .at(
                        &spath,
                        format!(
                            "{mwhat}: sensing radius r_s = {rs} must be smaller than the comm radius r_c = {radius}"
                        ),
                        "expected r_s < r_c",
                    )
                    .with_help("the model requires r_s < r_c (Sect. 6); lower `sensing_radius` or raise the radius of this comm mode"));
            }
            let when_src = m.when.clone().ok_or_else(|| self.missing(&mp, &mwhat, "when", "\"true\""))?;
            let when = self.expr(
                &when_src,
                Ty::Bool,
                Scope::Robot,
                env,
                &p(&[f("comm_modes"), Seg::Index(i), f("when")]),
                &format!("the condition of {mwhat}"),
            )?;
            mode_radius_paths.push(self.value_path(Some(rn), rpath));
            comm_modes.push(ir::CommMode { name: mname, radius, when });
        }
        // r_h < r_l: the strong (anti-jamming) mode has the shorter range (Sect. 6).
        let mode = |n: &str| comm_modes.iter().position(|m| m.name == n);
        if let (Some(s), Some(c)) = (mode("strong"), mode("conventional"))
            && comm_modes[s].radius >= comm_modes[c].radius
        {
            return Err(self
                .chain
                .at(
                    &mode_radius_paths[s],
                    format!(
                        "{what}: strong-mode radius r_h = {} must be smaller than conventional radius r_l = {}",
                        comm_modes[s].radius, comm_modes[c].radius
                    ),
                    "expected r_h < r_l",
                )
                .with_help("the model requires r_h < r_l (Sect. 6)"));
        }
        let spawn_file =
            r.spawn.clone().ok_or_else(|| self.missing(&base, &what, "spawn", "Area(\"intruding\")"))?;
        let spath = p(&[f("spawn")]);
        let swhat = format!("spawn region of {what}");
        let spawn = match spawn_file {
            FileRegion::Area(a) => {
                let names: Vec<String> = areas.iter().map(|a| a.name.clone()).collect();
                let id = self.name_ref(&a, &p(&[f("spawn"), Seg::Index(0)]), "area", &names)?;
                areas[id].shape.clone()
            }
            FileRegion::Circle { center, radius } => {
                self.shape(&FileShape::Circle { center, radius }, &spath, world, &swhat, true)?
            }
            FileRegion::Rect { min, max } => {
                self.shape(&FileShape::Rect { min, max }, &spath, world, &swhat, true)?
            }
            FileRegion::Polygon { points } => {
                self.shape(&FileShape::Polygon { points }, &spath, world, &swhat, true)?
            }
        };
        let patrol_area = match &r.patrol_area {
            Some(a) => {
                let names: Vec<String> = areas.iter().map(|a| a.name.clone()).collect();
                Some(self.name_ref(a, &p(&[f("patrol_area")]), "area", &names)?)
            }
            None => None,
        };
        let mut rewards = Vec::new();
        for t in r.rewards.as_deref().unwrap_or(&[]) {
            let tname = t.name.clone().unwrap_or_default();
            let tp = p(&[f("rewards"), named(&tname)]);
            let twhat = format!("reward term `{tname}` of {what}");
            let src = t
                .expr
                .clone()
                .ok_or_else(|| self.missing(&tp, &twhat, "expr", "\"if hit_obstacle then -a else 0\""))?;
            let expr = self.expr(
                &src,
                Ty::Number,
                Scope::Robot,
                env,
                &p(&[f("rewards"), named(&tname), f("expr")]),
                &twhat,
            )?;
            rewards.push(ir::RewardTerm { name: tname, eq: t.eq.clone(), expr });
        }
        Ok(ir::Role {
            name,
            team,
            count,
            speed: (vmin, vmax),
            heading_center,
            action: r.action.unwrap_or_default(),
            sensing_radius,
            capture_radius,
            captures,
            jamming_radius,
            comm_modes,
            observation,
            spawn,
            patrol_area,
            rewards,
        })
    }

    fn outcomes(&self, env: &DslEnv, teams: &[String]) -> R<Vec<ir::Outcome>> {
        let file = self.file.outcomes.as_deref().unwrap_or(&[]);
        if file.is_empty() {
            return Err(self.missing(&[], "the scenario", "outcomes", "[(name: \"timeout\", ...)]"));
        }
        let mut teams_unique: Vec<String> = Vec::new();
        for t in teams {
            if !teams_unique.contains(t) {
                teams_unique.push(t.clone());
            }
        }
        let mut out = Vec::new();
        for o in file {
            let name = o.name.clone().unwrap_or_default();
            let base = vec![f("outcomes"), named(&name)];
            let p =
                |extra: &[Seg]| -> Vec<Seg> { base.iter().cloned().chain(extra.iter().cloned()).collect() };
            let what = format!("outcome `{name}`");
            let src =
                o.when.clone().ok_or_else(|| self.missing(&base, &what, "when", "\"step >= horizon\""))?;
            let when = self.expr(
                &src,
                Ty::Bool,
                Scope::Environment,
                env,
                &p(&[f("when")]),
                &format!("the condition of {what}"),
            )?;
            let winner = match &o.winner {
                Some(w) => {
                    self.name_ref(w, &p(&[f("winner")]), "team", &teams_unique)?;
                    Some(w.clone())
                }
                None => None,
            };
            let mut rewards = Vec::new();
            for (role, src) in o.rewards.as_ref().map(|r| r.0.as_slice()).unwrap_or(&[]) {
                let id =
                    self.name_ref(role, &p(&[f("rewards"), Seg::KeyOf(role.clone())]), "role", &env.roles)?;
                let expr = self.expr(
                    src,
                    Ty::Number,
                    Scope::Robot,
                    env,
                    &p(&[f("rewards"), key(role)]),
                    &format!("the terminal reward of role `{role}` in {what}"),
                )?;
                rewards.push((id, expr));
            }
            out.push(ir::Outcome { name, when, winner, truncation: o.truncation.unwrap_or(false), rewards });
        }
        Ok(out)
    }

    fn obstacles(&self, world: &ir::World, areas: &[ir::Area]) -> R<ir::Obstacles> {
        let Some(o) = &self.file.obstacles else { return Ok(ir::Obstacles::default()) };
        let mut fixed = Vec::new();
        for (i, s) in o.fixed.as_deref().unwrap_or(&[]).iter().enumerate() {
            let path = [f("obstacles"), f("fixed"), Seg::Index(i)];
            fixed.push(self.shape(s, &path, world, &format!("fixed obstacle {}", i + 1), true)?);
        }
        let names: Vec<String> = areas.iter().map(|a| a.name.clone()).collect();
        let mut random = Vec::new();
        for (i, g) in o.random.as_deref().unwrap_or(&[]).iter().enumerate() {
            let base = vec![f("obstacles"), f("random"), Seg::Index(i)];
            let p =
                |extra: &[Seg]| -> Vec<Seg> { base.iter().cloned().chain(extra.iter().cloned()).collect() };
            let what = format!("random obstacle group {}", i + 1);
            let count = g.count.ok_or_else(|| self.missing(&base, &what, "count", "4"))?;
            if count == 0 || count > MAX_RANDOM_OBSTACLES {
                return Err(self.chain.at(
                    &p(&[f("count")]),
                    format!("{what}: `count` must be in 1..={MAX_RANDOM_OBSTACLES}"),
                    format!("expected 1 to {MAX_RANDOM_OBSTACLES}"),
                ));
            }
            let shape = g
                .shape
                .clone()
                .ok_or_else(|| self.missing(&base, &what, "shape", "Circle(radius: (5, 10))"))?;
            let ranges: Vec<(f32, f32)> = match &shape {
                FileRandomShape::Circle { radius } => vec![*radius],
                FileRandomShape::Rect { width, height } => vec![*width, *height],
            };
            if ranges.iter().any(|(lo, hi)| !(*lo > 0.0 && lo <= hi && hi.is_finite())) {
                return Err(self.chain.at(
                    &p(&[f("shape")]),
                    format!("{what}: size ranges must be (min, max) with 0 < min ≤ max"),
                    "bad size range",
                ));
            }
            let kind = match shape {
                FileRandomShape::Circle { radius } => ir::RandomShape::Circle { radius },
                FileRandomShape::Rect { width, height } => ir::RandomShape::Rect { width, height },
            };
            let mut avoid_areas = Vec::new();
            for (k, a) in g.avoid_areas.iter().enumerate() {
                avoid_areas.push(self.name_ref(a, &p(&[f("avoid_areas"), Seg::Index(k)]), "area", &names)?);
            }
            if !(g.min_gap >= 0.0 && g.min_gap.is_finite()) {
                return Err(self.chain.at(
                    &p(&[f("min_gap")]),
                    format!("{what}: `min_gap` must be ≥ 0"),
                    "expected ≥ 0",
                ));
            }
            random.push(ir::RandomObstacles {
                count,
                kind,
                avoid_areas,
                avoid_spawns: g.avoid_spawns,
                min_gap: g.min_gap,
            });
        }
        Ok(ir::Obstacles {
            fixed,
            random,
            block_links: o.block_links.unwrap_or(false),
            steer_clear: o.steer_clear.unwrap_or(false),
        })
    }
}
