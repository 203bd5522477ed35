//! Drawing one picture onto any plotters backend (SVG or bitmap): the world, its areas and obstacles,
//! robots with their discs (capture, sensing `r_s`, comm `r_c` by mode, jamming `r_o`), links, groups,
//! trails, a header and a legend panel — the style of the paper's Fig. 9.
//!
//! A picture is drawn in two layers so that episodes can share the first: [`draw_background`] (things
//! that do not move: areas, dividing lines, obstacles, the legend) and [`draw_state`] (robots and
//! everything that changes per step). Nothing here computes a model quantity: comm modes, radii,
//! links, groups and jamming sets are read from the [`AuditReport`] the simulator produced.

use super::label::{Placer, Rect};
use crate::audit::{AuditReport, RobotAudit};
use crate::scenario::ir::{RandomShape, Role, Scenario, Shape};
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// Anything plotters returns as an error becomes an `anyhow` error naming the drawing step.
pub(crate) trait Drawn<T> {
    fn drawn(self) -> anyhow::Result<T>;
}
impl<T, E: std::fmt::Display> Drawn<T> for Result<T, E> {
    fn drawn(self) -> anyhow::Result<T> {
        self.map_err(|e| anyhow::anyhow!("drawing failed: {e}"))
    }
}

const MARGIN: i32 = 16;
const HEADER: i32 = 46;
const PANEL_WIDTH: i32 = 330;
const ROW: i32 = 19;
const TABLE_ROW: i32 = 15;

/// Team colours in order of a team's first appearance among the roles (the paper: predators red,
/// opponents green).
const TEAM_COLOURS: [RGBColor; 5] = [
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(140, 86, 75),
];
/// Area tints, by area index.
const AREA_TINTS: [RGBColor; 5] = [
    RGBColor(198, 219, 239),
    RGBColor(255, 237, 160),
    RGBColor(229, 229, 229),
    RGBColor(253, 208, 162),
    RGBColor(218, 218, 235),
];
/// Link colours, one per group (Eq. 4) with more than one member, cycling.
const GROUP_COLOURS: [RGBColor; 6] = [
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
    RGBColor(227, 119, 194),
    RGBColor(188, 189, 34),
    RGBColor(140, 86, 75),
    RGBColor(0, 0, 0),
];
const COMM: RGBColor = RGBColor(40, 80, 170);
const JAMMED: RGBColor = RGBColor(170, 0, 0);
const JAMMING: RGBColor = RGBColor(148, 103, 189);
const OBSTACLE: RGBColor = RGBColor(90, 90, 90);
const DIVIDER: RGBColor = RGBColor(70, 70, 70);
const DESTROYED: RGBColor = RGBColor(120, 120, 120);

/// How a robot's comm disc is drawn, from its audited mode (Eq. 3).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum CommStyle {
    /// The role does not communicate.
    None,
    /// The role's first declared mode (the paper's conventional mode): solid circle.
    Solid,
    /// Any later mode with a radius (the paper's strong mode): dashed circle.
    Dashed,
    /// Radius 0 (jammed): no disc, a cross on the robot.
    Jammed,
}

/// The comm style of a robot of `role` in the audited mode.
pub(crate) fn comm_style(role: &Role, robot: &RobotAudit) -> CommStyle {
    match role.comm_modes.first() {
        None => CommStyle::None,
        Some(_) if robot.comm_mode == "none" => CommStyle::None,
        Some(_) if robot.comm_radius <= 0.0 => CommStyle::Jammed,
        Some(first) if first.name == robot.comm_mode => CommStyle::Solid,
        Some(_) => CommStyle::Dashed,
    }
}

/// Marker of a role: its position among the roles of its team.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Marker {
    Dot,
    Triangle,
    Square,
    Diamond,
}

/// Which picture is drawn: decides legend rows and the overlays of the layout view.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum View {
    /// Areas, obstacles, spawn regions, patrol areas.
    Layout,
    /// One state or an episode's frames.
    State,
}

/// Pixel geometry of a picture: world → pixels (y up), the legend panel and the canvas size.
#[derive(Debug, Clone)]
pub(crate) struct Geometry {
    /// Pixels per metre.
    scale: f64,
    /// World size in metres.
    world: (f32, f32),
    /// Top-left pixel of the world rectangle.
    origin: (i32, i32),
    panel_x: i32,
    /// Where the per-state table starts in the panel.
    table_y: i32,
    pub width: u32,
    pub height: u32,
}

impl Geometry {
    /// Geometry for `scenario` with the world's longer side `plot_px` pixels and room in the panel for
    /// `robots` robots (the state table).
    pub fn new(scenario: &Scenario, view: View, plot_px: u32, robots: usize) -> Self {
        let world = (scenario.world.size.x.max(1e-3), scenario.world.size.y.max(1e-3));
        let scale = f64::from(plot_px.max(50)) / f64::from(world.0.max(world.1));
        let plot_w = (f64::from(world.0) * scale).round() as i32;
        let plot_h = (f64::from(world.1) * scale).round() as i32;
        let origin = (MARGIN, MARGIN + HEADER);
        let panel_x = origin.0 + plot_w + MARGIN;
        let legend_rows = legend(scenario, view).len() as i32;
        let table_y = origin.1 + 22 + legend_rows * ROW + 12;
        let table_rows = match view {
            View::Layout => 0,
            // outcome, "groups", groups (≤ robots), table header, one row per robot
            View::State => 3 + robots as i32 + (robots as i32 + 1) / 2,
        };
        let panel_bottom = table_y + table_rows * TABLE_ROW;
        let height = (origin.1 + plot_h).max(panel_bottom) + MARGIN;
        let width = panel_x + PANEL_WIDTH + MARGIN;
        Geometry { scale, world, origin, panel_x, table_y, width: width as u32, height: height as u32 }
    }

    /// Pixel of a world point.
    fn px(&self, p: [f32; 2]) -> (i32, i32) {
        let x = f64::from(self.origin.0) + f64::from(p[0]) * self.scale;
        let y = f64::from(self.origin.1) + f64::from(self.world.1 - p[1]) * self.scale;
        (x.round() as i32, y.round() as i32)
    }

    /// Pixels of a length in metres.
    fn len(&self, metres: f32) -> i32 {
        (f64::from(metres) * self.scale).round() as i32
    }
}

/// Team names in order of first appearance among the roles.
fn teams(scenario: &Scenario) -> Vec<&str> {
    let mut out: Vec<&str> = Vec::new();
    for r in &scenario.roles {
        if !out.contains(&r.team.as_str()) {
            out.push(&r.team);
        }
    }
    out
}

fn team_colour(scenario: &Scenario, team: &str) -> RGBColor {
    let i = teams(scenario).iter().position(|t| *t == team).unwrap_or(0);
    TEAM_COLOURS[i % TEAM_COLOURS.len()]
}

fn marker_of(scenario: &Scenario, role: &Role) -> Marker {
    let i = scenario.roles.iter().filter(|r| r.team == role.team).position(|r| r.name == role.name);
    match i.unwrap_or(0) % 4 {
        0 => Marker::Dot,
        1 => Marker::Triangle,
        2 => Marker::Square,
        _ => Marker::Diamond,
    }
}

/// A legend swatch.
#[derive(Debug, Clone, PartialEq)]
enum Swatch {
    Marker(RGBColor, Marker),
    CaptureDisc(RGBColor),
    SensingDisc(RGBColor),
    Comm(CommStyle),
    JammingDisc,
    Link,
    Obstacle,
    SampleObstacle,
    Area(RGBColor),
    Spawn(RGBColor),
    Patrol(RGBColor),
    Trail,
}

/// Legend rows for `scenario`: what the picture can contain and how it is drawn.
fn legend(scenario: &Scenario, view: View) -> Vec<(Swatch, String)> {
    let mut rows = Vec::new();
    for role in &scenario.roles {
        let colour = team_colour(scenario, &role.team);
        rows.push((
            Swatch::Marker(colour, marker_of(scenario, role)),
            format!("{} (team {})", role.name, role.team),
        ));
    }
    if view == View::State {
        if let Some(role) = scenario.roles.iter().find(|r| r.capture_radius.is_some()) {
            let colour = team_colour(scenario, &role.team);
            rows.push((Swatch::CaptureDisc(colour), "capture radius".to_string()));
        }
        if let Some(role) = scenario.roles.iter().find(|r| r.sensing_radius.is_some()) {
            let colour = team_colour(scenario, &role.team);
            rows.push((Swatch::SensingDisc(colour), "sensing disc r_s (Eq. 1)".to_string()));
        }
        let mut seen: Vec<&str> = Vec::new();
        for role in &scenario.roles {
            for (i, mode) in role.comm_modes.iter().enumerate() {
                if seen.contains(&mode.name.as_str()) {
                    continue;
                }
                seen.push(&mode.name);
                let (style, what) = if mode.radius <= 0.0 {
                    (CommStyle::Jammed, "no disc, no links".to_string())
                } else if i == 0 {
                    (CommStyle::Solid, format!("r_c = {}", mode.radius))
                } else {
                    (CommStyle::Dashed, format!("r_c = {}", mode.radius))
                };
                rows.push((Swatch::Comm(style), format!("comm {}: {what} (Eq. 3)", mode.name)));
            }
        }
        if scenario.roles.iter().any(|r| r.jamming_radius.is_some()) {
            rows.push((Swatch::JammingDisc, "jamming disc r_o (Eq. 13)".to_string()));
        }
        if scenario.roles.iter().any(|r| !r.comm_modes.is_empty()) {
            rows.push((Swatch::Link, "link (colour: group, Eqs. 2, 4)".to_string()));
        }
        rows.push((Swatch::Trail, "trail (episodes)".to_string()));
    }
    if !scenario.obstacles.fixed.is_empty() || !scenario.obstacles.random.is_empty() {
        rows.push((Swatch::Obstacle, "obstacle".to_string()));
    }
    for (i, area) in scenario.areas.iter().enumerate() {
        rows.push((Swatch::Area(AREA_TINTS[i % AREA_TINTS.len()]), format!("area {}", area.name)));
    }
    if view == View::Layout {
        for role in &scenario.roles {
            let colour = team_colour(scenario, &role.team);
            rows.push((Swatch::Spawn(colour), format!("spawn region of {}", role.name)));
            if let Some(a) = role.patrol_area.and_then(|a| scenario.areas.get(a)) {
                rows.push((
                    Swatch::Patrol(colour),
                    format!("patrol area of {} ({}, Eq. 10)", role.name, a.name),
                ));
            }
        }
        for r in &scenario.obstacles.random {
            let what = match r.kind {
                RandomShape::Circle { radius } => format!("circles r {}–{}", radius.0, radius.1),
                RandomShape::Rect { width, height } => {
                    format!("rects {}–{} × {}–{}", width.0, width.1, height.0, height.1)
                }
            };
            rows.push((Swatch::SampleObstacle, format!("{} random {what} per episode", r.count)));
        }
    }
    rows
}

fn font(size: u32) -> TextStyle<'static> {
    ("sans-serif", size).into_font().color(&BLACK)
}

fn mono(size: u32) -> TextStyle<'static> {
    ("monospace", size).into_font().color(&BLACK)
}

/// Text with its top-left corner at `at`: an SVG `<text>` element, or glyphs painted by
/// [`super::font::Glyphs`] on bitmaps.
pub(crate) fn text<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    s: &str,
    at: (i32, i32),
    style: &TextStyle,
) -> anyhow::Result<()> {
    text_aligned(area, s, at, style, HPos::Left)
}

/// Text with its top edge at `at.1` and its left end, centre or right end (`h`) at `at.0`.
fn text_aligned<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    s: &str,
    at: (i32, i32),
    style: &TextStyle,
    h: HPos,
) -> anyhow::Result<()> {
    let style = style.pos(Pos::new(h, VPos::Top));
    area.draw(&Text::new(s.to_string(), at, style)).drawn()
}

/// Pixel size of `s` in `style`, as [`super::font`] lays it out.
fn text_size(s: &str, style: &TextStyle) -> (u32, u32) {
    // The shipped fonts are checked before drawing; unreadable, text has no size.
    super::font::text_size(s, style.font.get_name(), style.font.get_size()).unwrap_or((0, 0))
}

/// Points of a circle outline (closed) in pixels.
fn circle_points(c: (i32, i32), r: i32) -> Vec<(i32, i32)> {
    let n = 96;
    (0..=n)
        .map(|k| {
            let t = f64::from(k) / f64::from(n) * std::f64::consts::TAU;
            (c.0 + (f64::from(r) * t.cos()).round() as i32, c.1 + (f64::from(r) * t.sin()).round() as i32)
        })
        .collect()
}

/// A line style for disc outlines: solid, or dashed with (dash, gap) pixels.
#[derive(Debug, Clone, Copy)]
struct Outline {
    style: ShapeStyle,
    dash: Option<(i32, i32)>,
}

fn solid(style: ShapeStyle) -> Outline {
    Outline { style, dash: None }
}

fn dash(style: ShapeStyle, dash: i32, gap: i32) -> Outline {
    Outline { style, dash: Some((dash, gap)) }
}

/// The world rectangle in pixels: `(x0, y0, x1, y1)`.
fn world_px(geo: &Geometry) -> (f64, f64, f64, f64) {
    let a = geo.px([0.0, geo.world.1]);
    let b = geo.px([geo.world.0, 0.0]);
    (f64::from(a.0), f64::from(a.1), f64::from(b.0), f64::from(b.1))
}

/// The part of segment `a`–`b` inside `rect` (Liang–Barsky), if any.
fn clip_segment(
    a: (f64, f64),
    b: (f64, f64),
    rect: (f64, f64, f64, f64),
) -> Option<((f64, f64), (f64, f64))> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [(-dx, a.0 - rect.0), (dx, rect.2 - a.0), (-dy, a.1 - rect.1), (dy, rect.3 - a.1)] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let t = q / p;
            if p < 0.0 {
                t0 = t0.max(t);
            } else {
                t1 = t1.min(t);
            }
        }
    }
    (t0 <= t1).then_some(((a.0 + t0 * dx, a.1 + t0 * dy), (a.0 + t1 * dx, a.1 + t1 * dy)))
}

fn to_px(p: (f64, f64)) -> (i32, i32) {
    (p.0.round() as i32, p.1.round() as i32)
}

/// The runs of a polyline that lie inside `rect`, each a polyline.
fn clip_polyline(points: &[(f64, f64)], rect: (f64, f64, f64, f64)) -> Vec<Vec<(i32, i32)>> {
    let mut runs: Vec<Vec<(i32, i32)>> = Vec::new();
    let mut open = false;
    for w in points.windows(2) {
        match clip_segment(w[0], w[1], rect) {
            Some((a, b)) => {
                if !open || a != w[0] {
                    runs.push(vec![to_px(a)]);
                }
                if let Some(run) = runs.last_mut() {
                    run.push(to_px(b));
                }
                open = b == w[1];
            }
            None => open = false,
        }
    }
    runs
}

/// A convex or concave polygon clipped to `rect` (Sutherland–Hodgman; exact for a rectangle).
fn clip_polygon(points: &[(f64, f64)], rect: (f64, f64, f64, f64)) -> Vec<(i32, i32)> {
    type Inside = fn((f64, f64), (f64, f64, f64, f64)) -> bool;
    let edges: [(Inside, usize, usize); 4] = [
        (|p, r| p.0 >= r.0, 0, 0),
        (|p, r| p.0 <= r.2, 0, 2),
        (|p, r| p.1 >= r.1, 1, 1),
        (|p, r| p.1 <= r.3, 1, 3),
    ];
    let bound = |r: (f64, f64, f64, f64), k: usize| [r.0, r.1, r.2, r.3][k];
    let mut poly: Vec<(f64, f64)> = points.to_vec();
    for (inside, axis, k) in edges {
        let v = bound(rect, k);
        let mut out = Vec::with_capacity(poly.len() + 4);
        for i in 0..poly.len() {
            let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
            let cut = |a: (f64, f64), b: (f64, f64)| {
                let (ca, cb) = if axis == 0 { (a.0, b.0) } else { (a.1, b.1) };
                let t = (v - ca) / (cb - ca);
                (a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1))
            };
            match (inside(a, rect), inside(b, rect)) {
                (true, true) => out.push(b),
                (true, false) => out.push(cut(a, b)),
                (false, true) => {
                    out.push(cut(a, b));
                    out.push(b);
                }
                (false, false) => {}
            }
        }
        poly = out;
        if poly.is_empty() {
            break;
        }
    }
    poly.into_iter().map(to_px).collect()
}

/// A disc of `r` pixels at `c`, clipped to the world rectangle: drawn as circles when wholly inside,
/// else as the clipped polygon (fill) and the outline's runs inside the world.
fn disc<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    geo: &Geometry,
    c: (i32, i32),
    r: i32,
    fill: Option<RGBAColor>,
    outline: Option<Outline>,
) -> anyhow::Result<()> {
    let rect = world_px(geo);
    let (cx, cy, rf) = (f64::from(c.0), f64::from(c.1), f64::from(r.max(1)));
    let inside = cx - rf >= rect.0 && cx + rf <= rect.2 && cy - rf >= rect.1 && cy + rf <= rect.3;
    if inside {
        if let Some(f) = fill {
            area.draw(&Circle::new(c, r.max(1), f.filled())).drawn()?;
        }
        match outline {
            Some(Outline { style, dash: None }) => area.draw(&Circle::new(c, r.max(1), style)).drawn()?,
            Some(Outline { style, dash: Some((d, g)) }) => {
                dashed(area, circle_points(c, r.max(1)), d, g, style)?
            }
            None => {}
        }
        return Ok(());
    }
    let n = 96;
    let pts: Vec<(f64, f64)> = (0..=n)
        .map(|k| {
            let t = f64::from(k) / f64::from(n) * std::f64::consts::TAU;
            (cx + rf * t.cos(), cy + rf * t.sin())
        })
        .collect();
    if let Some(f) = fill {
        let poly = clip_polygon(&pts[..n as usize], rect);
        if poly.len() >= 3 {
            area.draw(&Polygon::new(poly, f.filled())).drawn()?;
        }
    }
    if let Some(o) = outline {
        for run in clip_polyline(&pts, rect) {
            match o.dash {
                None => area.draw(&PathElement::new(run, o.style)).drawn()?,
                Some((d, g)) => dashed(area, run, d, g, o.style)?,
            }
        }
    }
    Ok(())
}

fn dashed<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    points: Vec<(i32, i32)>,
    dash: i32,
    gap: i32,
    style: ShapeStyle,
) -> anyhow::Result<()> {
    area.draw(&DashedPathElement::new(points, dash, gap, style)).drawn()
}

/// Draws a world shape: filled with `fill` (if any) and outlined with `outline` (if any).
fn shape<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    geo: &Geometry,
    s: &Shape,
    fill: Option<RGBAColor>,
    outline: Option<ShapeStyle>,
) -> anyhow::Result<()> {
    let points: Vec<(i32, i32)> = match s {
        Shape::Circle { center, radius } => {
            let c = geo.px([center.x, center.y]);
            let r = geo.len(*radius).max(1);
            if let Some(f) = fill {
                area.draw(&Circle::new(c, r, f.filled())).drawn()?;
            }
            if let Some(o) = outline {
                area.draw(&Circle::new(c, r, o)).drawn()?;
            }
            return Ok(());
        }
        Shape::Rect { min, max } => {
            let a = geo.px([min.x, max.y]);
            let b = geo.px([max.x, min.y]);
            vec![a, (b.0, a.1), b, (a.0, b.1), a]
        }
        Shape::Polygon { points } => {
            let mut v: Vec<(i32, i32)> = points.iter().map(|p| geo.px([p.x, p.y])).collect();
            if let Some(first) = v.first().copied() {
                v.push(first);
            }
            v
        }
    };
    if let Some(f) = fill {
        area.draw(&Polygon::new(points.clone(), f.filled())).drawn()?;
    }
    if let Some(o) = outline {
        area.draw(&PathElement::new(points, o)).drawn()?;
    }
    Ok(())
}

/// Dashed outline of a world shape.
fn dashed_shape<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    geo: &Geometry,
    s: &Shape,
    dash: i32,
    gap: i32,
    style: ShapeStyle,
) -> anyhow::Result<()> {
    let points = match s {
        Shape::Circle { center, radius } => {
            circle_points(geo.px([center.x, center.y]), geo.len(*radius).max(1))
        }
        Shape::Rect { min, max } => {
            let a = geo.px([min.x, max.y]);
            let b = geo.px([max.x, min.y]);
            vec![a, (b.0, a.1), b, (a.0, b.1), a]
        }
        Shape::Polygon { points } => {
            let mut v: Vec<(i32, i32)> = points.iter().map(|p| geo.px([p.x, p.y])).collect();
            if let Some(first) = v.first().copied() {
                v.push(first);
            }
            v
        }
    };
    dashed(area, points, dash, gap, style)
}

/// Top-left world corner of a shape's bounding box, for labels.
fn top_left(s: &Shape) -> [f32; 2] {
    match s {
        Shape::Circle { center, radius } => [center.x - radius, center.y + radius],
        Shape::Rect { min, max } => [min.x, max.y],
        Shape::Polygon { points } => {
            let x = points.iter().map(|p| p.x).fold(f32::INFINITY, f32::min);
            let y = points.iter().map(|p| p.y).fold(f32::NEG_INFINITY, f32::max);
            [x, y]
        }
    }
}

/// Bottom-left world corner of a shape's bounding box, for labels.
fn bottom_left(s: &Shape) -> [f32; 2] {
    match s {
        Shape::Circle { center, radius } => [center.x - radius, center.y - radius],
        Shape::Rect { min, .. } => [min.x, min.y],
        Shape::Polygon { points } => {
            let x = points.iter().map(|p| p.x).fold(f32::INFINITY, f32::min);
            let y = points.iter().map(|p| p.y).fold(f32::INFINITY, f32::min);
            [x, y]
        }
    }
}

/// One placement of a scenario's random obstacles, drawn light with a dashed edge in the layout view.
pub(crate) fn draw_sampled_obstacles<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    geo: &Geometry,
    obstacles: &[Shape],
) -> anyhow::Result<()> {
    for o in obstacles {
        shape(area, geo, o, Some(OBSTACLE.mix(0.35)), None)?;
        dashed_shape(area, geo, o, 3, 2, BLACK.stroke_width(1))?;
    }
    Ok(())
}

fn draw_marker<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    c: (i32, i32),
    colour: RGBColor,
    marker: Marker,
) -> anyhow::Result<()> {
    let style = colour.filled();
    let edge = BLACK.stroke_width(1);
    let r = 5;
    match marker {
        Marker::Dot => {
            area.draw(&Circle::new(c, r, style)).drawn()?;
            area.draw(&Circle::new(c, r, edge)).drawn()
        }
        Marker::Triangle => {
            let pts = vec![(c.0, c.1 - r - 1), (c.0 + r + 1, c.1 + r), (c.0 - r - 1, c.1 + r)];
            area.draw(&Polygon::new(pts.clone(), style)).drawn()?;
            let mut closed = pts.clone();
            closed.push(pts[0]);
            area.draw(&PathElement::new(closed, edge)).drawn()
        }
        Marker::Square => {
            let pts = [(c.0 - r, c.1 - r), (c.0 + r, c.1 + r)];
            area.draw(&Rectangle::new(pts, style)).drawn()?;
            area.draw(&Rectangle::new(pts, edge)).drawn()
        }
        Marker::Diamond => {
            let d = r + 1;
            let pts = vec![(c.0, c.1 - d), (c.0 + d, c.1), (c.0, c.1 + d), (c.0 - d, c.1), (c.0, c.1 - d)];
            area.draw(&Polygon::new(pts.clone(), style)).drawn()?;
            area.draw(&PathElement::new(pts, edge)).drawn()
        }
    }
}

fn cross<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    c: (i32, i32),
    size: i32,
    style: ShapeStyle,
) -> anyhow::Result<()> {
    area.draw(&PathElement::new(vec![(c.0 - size, c.1 - size), (c.0 + size, c.1 + size)], style)).drawn()?;
    area.draw(&PathElement::new(vec![(c.0 - size, c.1 + size), (c.0 + size, c.1 - size)], style)).drawn()
}

fn draw_swatch<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    swatch: &Swatch,
    at: (i32, i32),
) -> anyhow::Result<()> {
    let c = (at.0 + 12, at.1 + 8);
    match swatch {
        Swatch::Marker(colour, m) => draw_marker(area, c, *colour, *m),
        Swatch::CaptureDisc(colour) => {
            area.draw(&Circle::new(c, 8, colour.mix(0.25).filled())).drawn()?;
            area.draw(&Circle::new(c, 8, colour.stroke_width(1))).drawn()
        }
        Swatch::SensingDisc(colour) => {
            area.draw(&Circle::new(c, 8, colour.mix(0.45).stroke_width(1))).drawn()
        }
        Swatch::Comm(CommStyle::Solid) | Swatch::Comm(CommStyle::None) => {
            area.draw(&PathElement::new(vec![(at.0, c.1), (at.0 + 24, c.1)], COMM.stroke_width(2))).drawn()
        }
        Swatch::Comm(CommStyle::Dashed) => {
            dashed(area, vec![(at.0, c.1), (at.0 + 24, c.1)], 6, 3, COMM.stroke_width(2))
        }
        Swatch::Comm(CommStyle::Jammed) => cross(area, c, 6, JAMMED.stroke_width(3)),
        Swatch::JammingDisc => {
            area.draw(&Circle::new(c, 8, JAMMING.mix(0.2).filled())).drawn()?;
            area.draw(&Circle::new(c, 8, JAMMING.stroke_width(1))).drawn()
        }
        Swatch::Link => area
            .draw(&PathElement::new(
                vec![(at.0, c.1 + 4), (at.0 + 24, c.1 - 4)],
                GROUP_COLOURS[0].stroke_width(3),
            ))
            .drawn(),
        Swatch::Obstacle => area
            .draw(&Rectangle::new([(at.0 + 2, at.1 + 1), (at.0 + 22, at.1 + 15)], OBSTACLE.filled()))
            .drawn(),
        Swatch::SampleObstacle => {
            let corners = [(at.0 + 2, at.1 + 1), (at.0 + 22, at.1 + 15)];
            area.draw(&Rectangle::new(corners, OBSTACLE.mix(0.35).filled())).drawn()?;
            let (a, b) = (corners[0], corners[1]);
            dashed(area, vec![a, (b.0, a.1), b, (a.0, b.1), a], 3, 2, BLACK.stroke_width(1))
        }
        Swatch::Area(tint) => {
            area.draw(&Rectangle::new([(at.0 + 2, at.1 + 1), (at.0 + 22, at.1 + 15)], tint.filled()))
                .drawn()?;
            area.draw(&Rectangle::new(
                [(at.0 + 2, at.1 + 1), (at.0 + 22, at.1 + 15)],
                DIVIDER.stroke_width(1),
            ))
            .drawn()
        }
        Swatch::Spawn(colour) => dashed(
            area,
            vec![
                (at.0 + 2, at.1 + 1),
                (at.0 + 22, at.1 + 1),
                (at.0 + 22, at.1 + 15),
                (at.0 + 2, at.1 + 15),
                (at.0 + 2, at.1 + 1),
            ],
            5,
            3,
            colour.stroke_width(2),
        ),
        Swatch::Patrol(colour) => dashed(
            area,
            vec![
                (at.0 + 2, at.1 + 1),
                (at.0 + 22, at.1 + 1),
                (at.0 + 22, at.1 + 15),
                (at.0 + 2, at.1 + 15),
                (at.0 + 2, at.1 + 1),
            ],
            2,
            2,
            colour.stroke_width(3),
        ),
        Swatch::Trail => area
            .draw(&PathElement::new(
                vec![(at.0, c.1 + 4), (at.0 + 8, c.1), (at.0 + 16, c.1 + 2), (at.0 + 24, c.1 - 4)],
                TEAM_COLOURS[0].mix(0.6).stroke_width(2),
            ))
            .drawn(),
    }
}

/// The layer that does not change over an episode: white canvas, areas with their names and dividing
/// lines, obstacles in force, the world border and the legend; in the layout view also spawn regions,
/// patrol areas and fixed obstacles.
pub(crate) fn draw_background<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    scenario: &Scenario,
    geo: &Geometry,
    view: View,
    obstacles: &[Shape],
) -> anyhow::Result<()> {
    area.fill(&WHITE).drawn()?;
    for (i, a) in scenario.areas.iter().enumerate() {
        let tint = AREA_TINTS[i % AREA_TINTS.len()];
        shape(area, geo, &a.shape, Some(tint.mix(0.6)), None)?;
    }
    // Dividing lines: every area outline, drawn after all fills so shared edges stay visible.
    for a in &scenario.areas {
        shape(area, geo, &a.shape, None, Some(DIVIDER.stroke_width(2)))?;
    }
    let corner = geo.px([0.0, scenario.world.size.y]);
    let far = geo.px([scenario.world.size.x, 0.0]);
    area.draw(&Rectangle::new([corner, far], BLACK.stroke_width(2))).drawn()?;
    for (name, at) in area_labels(scenario, geo) {
        text(area, name, at, &area_label_font())?;
    }
    for o in obstacles {
        shape(area, geo, o, Some(OBSTACLE.mix(0.85)), Some(BLACK.stroke_width(1)))?;
    }
    if view == View::Layout {
        for role in &scenario.roles {
            let colour = team_colour(scenario, &role.team);
            if let Some(p) = role.patrol_area.and_then(|a| scenario.areas.get(a)) {
                dashed_shape(area, geo, &p.shape, 2, 3, colour.stroke_width(3))?;
            }
            dashed_shape(area, geo, &role.spawn, 7, 4, colour.stroke_width(2))?;
        }
        // One label per distinct spawn region, naming every role that spawns there.
        for (i, role) in scenario.roles.iter().enumerate() {
            if scenario.roles[..i].iter().any(|r| r.spawn == role.spawn) {
                continue;
            }
            let names: Vec<&str> =
                scenario.roles.iter().filter(|r| r.spawn == role.spawn).map(|r| r.name.as_str()).collect();
            let colour = team_colour(scenario, &role.team);
            // Bottom-left, so that a spawn region equal to an area does not cover the area's name.
            let (x, y) = geo.px(bottom_left(&role.spawn));
            let label = format!("spawn {}", names.join(", "));
            text(area, &label, (x + 4, y - 18), &font(12).color(&colour))?;
        }
    }
    // Legend panel.
    let x = geo.panel_x;
    let mut y = geo.origin.1;
    text(area, "Legend", (x, y), &font(15))?;
    y += 22;
    for (swatch, label) in legend(scenario, view) {
        draw_swatch(area, &swatch, (x, y))?;
        text(area, &label, (x + 32, y + 1), &font(13))?;
        y += ROW;
    }
    Ok(())
}

/// A robot's earlier positions, oldest first, for trails.
pub(crate) type Trail<'a> = (&'a str, Vec<[f32; 2]>);

/// The per-state layer: header lines, trails, discs, links, robots, and the state table in the panel.
pub(crate) fn draw_state<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    scenario: &Scenario,
    geo: &Geometry,
    state: &AuditReport,
    trails: &[Trail<'_>],
    header: &[String],
) -> anyhow::Result<()> {
    for (i, line) in header.iter().take(2).enumerate() {
        let size = if i == 0 { 16 } else { 13 };
        text(area, line, (MARGIN, MARGIN + 2 + 22 * i as i32), &font(size))?;
    }
    let role_of = |r: &RobotAudit| scenario.roles.iter().find(|role| role.name == r.role);
    let live = || state.robots.iter().filter(|r| !r.destroyed);
    // Trails under everything else.
    for (id, points) in trails {
        let Some(robot) = state.robots.iter().find(|r| r.id == *id) else { continue };
        let Some(role) = role_of(robot) else { continue };
        if points.len() > 1 {
            let colour = team_colour(scenario, &role.team);
            let px: Vec<(i32, i32)> = points.iter().map(|p| geo.px(*p)).collect();
            area.draw(&PathElement::new(px, colour.mix(0.55).stroke_width(2))).drawn()?;
        }
    }
    // Jamming discs (Eq. 13) and lines to the predators each jammer jams.
    for robot in live() {
        let Some(role) = role_of(robot) else { continue };
        if let Some(r_o) = role.jamming_radius {
            let c = geo.px(robot.position);
            let outline = solid(JAMMING.mix(0.9).stroke_width(1));
            disc(area, geo, c, geo.len(r_o), Some(JAMMING.mix(0.16)), Some(outline))?;
            for target in &robot.jamming {
                if let Some(t) = state.robots.iter().find(|r| &r.id == target) {
                    dashed(area, vec![c, geo.px(t.position)], 3, 3, JAMMING.stroke_width(1))?;
                }
            }
        }
    }
    // Capture, sensing and comm discs.
    for robot in live() {
        let Some(role) = role_of(robot) else { continue };
        let colour = team_colour(scenario, &role.team);
        let c = geo.px(robot.position);
        if let Some(r) = role.capture_radius {
            let outline = solid(colour.mix(0.8).stroke_width(1));
            disc(area, geo, c, geo.len(r), Some(colour.mix(0.28)), Some(outline))?;
        }
        if let Some(r_s) = role.sensing_radius {
            // Thin and light in the team colour; solid, because a dashed circle costs one SVG element a dash.
            disc(area, geo, c, geo.len(r_s), None, Some(solid(colour.mix(0.45).stroke_width(1))))?;
        }
        match comm_style(role, robot) {
            CommStyle::Solid => {
                disc(
                    area,
                    geo,
                    c,
                    geo.len(robot.comm_radius),
                    None,
                    Some(solid(COMM.mix(0.8).stroke_width(1))),
                )?;
            }
            CommStyle::Dashed => {
                let outline = dash(COMM.mix(0.9).stroke_width(2), 8, 5);
                disc(area, geo, c, geo.len(robot.comm_radius), None, Some(outline))?;
            }
            CommStyle::None | CommStyle::Jammed => {}
        }
    }
    // Links (Eq. 2), coloured by group (Eq. 4); each two-way link once.
    let group_colour = group_colours(state);
    for robot in live() {
        for other in &robot.linked {
            if other.as_str() <= robot.id.as_str() {
                continue;
            }
            if let Some(o) = state.robots.iter().find(|r| &r.id == other) {
                let colour = group_colour[robot.group.min(group_colour.len().saturating_sub(1))];
                let line = vec![geo.px(robot.position), geo.px(o.position)];
                area.draw(&PathElement::new(line, colour.stroke_width(3))).drawn()?;
            }
        }
    }
    // Robots on top; jammed robots crossed, destroyed ones grey crosses.
    for robot in &state.robots {
        let c = geo.px(robot.position);
        let Some(role) = role_of(robot) else { continue };
        if robot.destroyed {
            cross(area, c, 5, DESTROYED.stroke_width(2))?;
            continue;
        }
        let colour = team_colour(scenario, &role.team);
        draw_marker(area, c, colour, marker_of(scenario, role))?;
        if comm_style(role, robot) == CommStyle::Jammed {
            cross(area, c, 8, JAMMED.stroke_width(3))?;
        }
    }
    // Their ids, placed clear of each other, of the robots and of the area names.
    for (robot, at) in state.robots.iter().zip(robot_labels(scenario, geo, state)) {
        let style = if robot.destroyed { robot_label_font().color(&DESTROYED) } else { robot_label_font() };
        text(area, &robot.id, at, &style)?;
    }
    draw_table(area, geo, state, &group_colour)
}

fn area_label_font() -> TextStyle<'static> {
    font(13).color(&DIVIDER)
}

fn robot_label_font() -> TextStyle<'static> {
    font(11)
}

/// Each area's name and where it goes: inside the area's top-left corner.
fn area_labels<'a>(scenario: &'a Scenario, geo: &Geometry) -> Vec<(&'a str, (i32, i32))> {
    let labels = scenario.areas.iter().map(|a| {
        let (x, y) = geo.px(top_left(&a.shape));
        (a.name.as_str(), (x + 4, y + 4))
    });
    labels.collect()
}

/// Half-width of the box a robot's marker (and jammed cross) covers, in pixels.
const MARKER_BOX: i32 = 8;

/// Top-left corners of the robots' id labels, in robot order: placed by [`Placer`] inside the world
/// (never over the header or the legend panel), clear of each other, of every robot's marker and of
/// the area names.
pub(crate) fn robot_labels(scenario: &Scenario, geo: &Geometry, state: &AuditReport) -> Vec<(i32, i32)> {
    let (x0, y0, x1, y1) = world_px(geo);
    let bounds = Rect { x0: x0 as i32 - 4, y0: y0 as i32, x1: x1 as i32 + 4, y1: y1 as i32 + 4 };
    let mut placer = Placer::new(bounds);
    for robot in &state.robots {
        placer.block(Rect::around(geo.px(robot.position), MARKER_BOX));
    }
    let style = area_label_font();
    for (name, at) in area_labels(scenario, geo) {
        placer.block(Rect::at(at, text_size(name, &style)));
    }
    let style = robot_label_font();
    let labels = state.robots.iter().map(|robot| {
        let size = text_size(&robot.id, &style);
        placer.place(geo.px(robot.position), size, MARKER_BOX)
    });
    labels.collect()
}

/// One colour per group index: groups with more than one member get a palette colour.
fn group_colours(state: &AuditReport) -> Vec<RGBColor> {
    let mut next = 0;
    state
        .groups
        .iter()
        .map(|g| {
            if g.len() > 1 {
                next += 1;
                GROUP_COLOURS[(next - 1) % GROUP_COLOURS.len()]
            } else {
                DESTROYED
            }
        })
        .collect()
}

/// The state table in the legend panel: outcome, groups with their link colour, one row per robot.
fn draw_table<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    geo: &Geometry,
    state: &AuditReport,
    group_colour: &[RGBColor],
) -> anyhow::Result<()> {
    let x = geo.panel_x;
    let mut y = geo.table_y;
    text(area, &format!("outcome: {}", state.outcome), (x, y), &font(13))?;
    y += TABLE_ROW + 2;
    let linked: Vec<(usize, &Vec<String>)> =
        state.groups.iter().enumerate().filter(|(_, g)| g.len() > 1).collect();
    let singles = state.groups.len() - linked.len();
    text(area, &format!("groups (Eq. 4): {} linked, {singles} alone", linked.len()), (x, y), &font(12))?;
    y += TABLE_ROW;
    for (i, members) in linked {
        let colour = group_colour.get(i).copied().unwrap_or(BLACK);
        area.draw(&Rectangle::new([(x + 2, y + 3), (x + 14, y + 11)], colour.filled())).drawn()?;
        text(area, &format!("{i}: {}", members.join(", ")), (x + 20, y), &font(11))?;
        y += TABLE_ROW;
    }
    table_row(area, (x, y), ["robot", "comm", "r_c", "grp", "reward"].map(String::from))?;
    y += TABLE_ROW;
    for r in &state.robots {
        let mode: String =
            if r.destroyed { "destroyed".into() } else { r.comm_mode.chars().take(12).collect() };
        let cells = [
            r.id.clone(),
            mode,
            format!("{:.0}", r.comm_radius),
            r.group.to_string(),
            format!("{:.3}", r.reward_total),
        ];
        table_row(area, (x, y), cells)?;
        y += TABLE_ROW;
    }
    Ok(())
}

/// The state table's columns: width in characters, and whether cells are right-aligned (numbers).
const TABLE_COLUMNS: [(usize, bool); 5] = [(12, false), (13, false), (5, true), (4, true), (9, true)];

/// One row of the state table in monospace, each cell its own text at its column's left edge (or, for
/// numbers, right edge): padding spaces would collapse in browsers' SVG text.
fn table_row<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    at: (i32, i32),
    cells: [String; 5],
) -> anyhow::Result<()> {
    let chars: usize = TABLE_COLUMNS.iter().map(|c| c.0).sum();
    let char_w = f64::from(text_size(&"0".repeat(chars), &mono(11)).0) / chars as f64;
    let mut start = 0;
    for (cell, (width, right)) in cells.iter().zip(TABLE_COLUMNS) {
        let (edge, h) = if right { (start + width, HPos::Right) } else { (start, HPos::Left) };
        let x = at.0 + (edge as f64 * char_w).round() as i32;
        text_aligned(area, cell, (x, at.1), &mono(11), h)?;
        start += width;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const RECT: (f64, f64, f64, f64) = (0.0, 0.0, 10.0, 10.0);

    #[test]
    fn segments_are_cut_at_the_rectangle() {
        assert_eq!(clip_segment((-5.0, 5.0), (5.0, 5.0), RECT), Some(((0.0, 5.0), (5.0, 5.0))));
        assert_eq!(clip_segment((2.0, 2.0), (3.0, 3.0), RECT), Some(((2.0, 2.0), (3.0, 3.0))));
        assert_eq!(clip_segment((-5.0, -1.0), (15.0, -1.0), RECT), None);
        // A diagonal through the corner region: from (-2, 8) to (4, 14) crosses x = 0 at y = 10 only.
        assert_eq!(clip_segment((-2.0, 8.0), (4.0, 14.0), RECT), Some(((0.0, 10.0), (0.0, 10.0))));
    }

    #[test]
    fn polylines_split_into_the_runs_inside() {
        // In, out, back in: two runs, each ending on the boundary.
        let pts = [(2.0, 5.0), (8.0, 5.0), (12.0, 5.0), (12.0, 8.0), (8.0, 8.0), (6.0, 8.0)];
        let runs = clip_polyline(&pts, RECT);
        assert_eq!(runs, vec![vec![(2, 5), (8, 5), (10, 5)], vec![(10, 8), (8, 8), (6, 8)]]);
    }

    #[test]
    fn a_polygon_over_a_corner_keeps_the_part_inside() {
        // Square (5,5)–(15,15) over the corner (10,10): the inside part is the square (5,5)–(10,10).
        let square = [(5.0, 5.0), (15.0, 5.0), (15.0, 15.0), (5.0, 15.0)];
        let mut clipped = clip_polygon(&square, RECT);
        clipped.sort();
        clipped.dedup();
        assert_eq!(clipped, vec![(5, 5), (5, 10), (10, 5), (10, 10)]);
        assert!(clip_polygon(&[(20.0, 20.0), (30.0, 20.0), (30.0, 30.0)], RECT).is_empty());
    }

    fn robot_at(id: &str, role: &str, position: [f32; 2]) -> RobotAudit {
        RobotAudit {
            id: id.into(),
            role: role.into(),
            position,
            comm_mode: "none".into(),
            comm_radius: 0.0,
            group: 0,
            linked: vec![],
            sensed: vec![],
            joint_sensed: vec![],
            jamming: vec![],
            destroyed: false,
            rewards: vec![],
            reward_total: 0.0,
        }
    }

    #[test]
    fn robot_labels_in_a_crowded_state_overlap_no_label_robot_area_name_or_panel() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/scenario3.ron");
        let scenario = crate::scenario::load(&path).expect("scenario 3 loads");
        // Six robots within 6 m (18 px) of each other, two near the world's top-right corner, one on
        // top of the area name `sensitive`.
        let robots = vec![
            robot_at("predator#0", "predator", [100.0, 100.0]),
            robot_at("predator#1", "predator", [103.0, 101.0]),
            robot_at("predator#2", "predator", [101.0, 104.0]),
            robot_at("predator#3", "predator", [104.0, 98.0]),
            robot_at("prey#0", "prey", [98.0, 102.0]),
            robot_at("jammer#0", "jammer", [102.0, 97.0]),
            robot_at("predator#0", "predator", [198.0, 198.0]),
            robot_at("prey#0", "prey", [195.0, 199.0]),
            robot_at("jammer#0", "jammer", [42.0, 196.0]),
        ];
        let state = AuditReport { robots, groups: vec![], outcome: "running".into(), obstacles: vec![] };
        let geo = Geometry::new(&scenario, View::State, 600, state.robots.len());
        let corners = robot_labels(&scenario, &geo, &state);
        let boxes: Vec<Rect> = state
            .robots
            .iter()
            .zip(&corners)
            .map(|(r, &at)| Rect::at(at, text_size(&r.id, &robot_label_font())))
            .collect();
        for (i, a) in boxes.iter().enumerate() {
            for (j, b) in boxes.iter().enumerate().skip(i + 1) {
                assert_eq!(a.overlap(b), 0, "labels {i} {a:?} and {j} {b:?} overlap");
            }
            for r in &state.robots {
                let marker = Rect::around(geo.px(r.position), MARKER_BOX);
                assert_eq!(a.overlap(&marker), 0, "label {i} {a:?} covers {} at {marker:?}", r.id);
            }
            for (name, at) in area_labels(&scenario, &geo) {
                let area_name = Rect::at(at, text_size(name, &area_label_font()));
                assert_eq!(a.overlap(&area_name), 0, "label {i} {a:?} covers area name {name}");
            }
            assert!(a.x1 < geo.panel_x && a.y0 >= geo.origin.1, "label {i} {a:?} leaves the world");
        }
    }

    #[test]
    fn comm_style_follows_the_audited_mode() {
        let cond =
            crate::dsl::compile("true", crate::dsl::Ty::Bool, crate::dsl::Scope::Robot, &Default::default())
                .expect("`true` compiles");
        let mode = |name: &str, radius: f32| crate::scenario::ir::CommMode {
            name: name.into(),
            radius,
            when: cond.clone(),
        };
        let role = Role {
            speed: (0.0, 1.0),
            comm_modes: vec![mode("conventional", 80.0), mode("strong", 60.0), mode("jammed", 0.0)],
            observation: crate::scenario::ir::ObservationKind::Local,
            ..Role::new("predator", "predators", 1, Shape::Circle { center: glam::Vec2::ZERO, radius: 1.0 })
        };
        let robot = |m: &str, r: f32| RobotAudit {
            comm_mode: m.into(),
            comm_radius: r,
            ..robot_at("predator#0", "predator", [0.0, 0.0])
        };
        assert_eq!(comm_style(&role, &robot("conventional", 80.0)), CommStyle::Solid);
        assert_eq!(comm_style(&role, &robot("strong", 60.0)), CommStyle::Dashed);
        assert_eq!(comm_style(&role, &robot("jammed", 0.0)), CommStyle::Jammed);
        assert_eq!(comm_style(&role, &robot("none", 0.0)), CommStyle::None);
    }
}
