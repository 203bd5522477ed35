//! Pictures from `mrs::render` parsed back: SVG as XML (what is drawn, and where), PNG and GIF by their
//! headers and decoded pixels/frames, HTML by its frames and slider; one small layout SVG pinned by snapshot.

use glam::Vec2;
use mrs::audit::{AuditReport, RobotAudit};
use mrs::dsl::{DslEnv, Scope, Ty};
use mrs::render::episode::{self, Episode, Frame};
use mrs::render::{self, Options};
use mrs::scenario::ir::{
    Area, CommMode, ObservationKind, Obstacles, RandomObstacles, RandomShape, Role, Scenario, Shape, World,
};
use std::path::{Path, PathBuf};

fn cond() -> mrs::dsl::Expr {
    mrs::dsl::compile("true", Ty::Bool, Scope::Robot, &DslEnv::default()).expect("`true` compiles")
}

fn rect(x0: f32, y0: f32, x1: f32, y1: f32) -> Shape {
    Shape::Rect { min: Vec2::new(x0, y0), max: Vec2::new(x1, y1) }
}

/// The paper's scenario 4 shape: 200 × 200 m, three bands, 4 predators, 1 prey, 1 jammer, obstacles.
fn paper_scenario() -> Scenario {
    let mut predator = Role::new("predator", "predators", 4, rect(70.0, 20.0, 120.0, 180.0));
    predator.sensing_radius = Some(40.0);
    predator.capture_radius = Some(10.0);
    predator.captures = vec![1];
    predator.observation = ObservationKind::Local;
    predator.patrol_area = Some(1);
    predator.comm_modes = vec![
        CommMode { name: "conventional".into(), radius: 80.0, when: cond() },
        CommMode { name: "strong".into(), radius: 60.0, when: cond() },
        CommMode { name: "jammed".into(), radius: 0.0, when: cond() },
    ];
    let prey = Role::new("prey", "opponents", 1, rect(150.0, 20.0, 195.0, 180.0));
    let mut jammer = Role::new("jammer", "opponents", 1, rect(150.0, 20.0, 195.0, 180.0));
    jammer.jamming_radius = Some(40.0);
    Scenario {
        name: "paper4".into(),
        source: PathBuf::from("paper4.ron"),
        world: World { size: Vec2::new(200.0, 200.0), dt: 1.0, horizon: 100 },
        areas: vec![
            Area { name: "protected".into(), shape: rect(0.0, 0.0, 60.0, 200.0) },
            Area { name: "sensitive".into(), shape: rect(60.0, 0.0, 130.0, 200.0) },
            Area { name: "intruding".into(), shape: rect(130.0, 0.0, 200.0, 200.0) },
        ],
        obstacles: Obstacles {
            fixed: vec![Shape::Circle { center: Vec2::new(100.0, 100.0), radius: 8.0 }],
            random: vec![RandomObstacles {
                count: 3,
                kind: RandomShape::Circle { radius: (4.0, 10.0) },
                avoid_areas: vec![],
                avoid_spawns: true,
                min_gap: 5.0,
            }],
            block_links: true,
            steer_clear: false,
        },
        constants: vec![],
        roles: vec![predator, prey, jammer],
        outcomes: vec![],
    }
}

fn robot(id: &str, role: &str, position: [f32; 2], mode: &str, r_c: f32, group: usize) -> RobotAudit {
    RobotAudit {
        id: id.into(),
        role: role.into(),
        position,
        comm_mode: mode.into(),
        comm_radius: r_c,
        group,
        linked: vec![],
        sensed: vec![],
        joint_sensed: vec![],
        jamming: vec![],
        destroyed: false,
        rewards: vec![("communication".into(), -0.5)],
        reward_total: -0.5,
    }
}

/// predator#0–#1 linked (conventional, strong), predator#2 jammed, predator#3 conventional alone,
/// the jammer jamming #1 and #2, the prey sensed by #3.
fn paper_state() -> AuditReport {
    let mut p0 = robot("predator#0", "predator", [80.0, 100.0], "conventional", 80.0, 0);
    let mut p1 = robot("predator#1", "predator", [120.0, 110.0], "strong", 60.0, 0);
    p0.linked = vec!["predator#1".into()];
    p1.linked = vec!["predator#0".into()];
    let p2 = robot("predator#2", "predator", [140.0, 150.0], "jammed", 0.0, 1);
    let mut p3 = robot("predator#3", "predator", [90.0, 30.0], "conventional", 80.0, 2);
    p3.sensed = vec!["prey#0".into()];
    p3.joint_sensed = vec!["prey#0".into()];
    let prey = robot("prey#0", "prey", [110.0, 40.0], "none", 0.0, 3);
    let mut jammer = robot("jammer#0", "jammer", [145.0, 125.0], "none", 0.0, 4);
    jammer.jamming = vec!["predator#1".into(), "predator#2".into()];
    AuditReport {
        robots: vec![p0, p1, p2, p3, prey, jammer],
        groups: vec![
            vec!["predator#0".into(), "predator#1".into()],
            vec!["predator#2".into()],
            vec!["predator#3".into()],
            vec!["prey#0".into()],
            vec!["jammer#0".into()],
        ],
        outcome: "running".into(),
        obstacles: vec![
            Shape::Circle { center: Vec2::new(100.0, 100.0), radius: 8.0 },
            rect(20.0, 150.0, 35.0, 170.0),
        ],
    }
}

fn attr(node: roxmltree::Node, name: &str) -> String {
    node.attribute(name).unwrap_or_default().to_string()
}

fn circles_with_r(doc: &roxmltree::Document, r: &str) -> Vec<(String, String)> {
    doc.descendants()
        .filter(|n| n.has_tag_name("circle") && n.attribute("r") == Some(r))
        .map(|n| (attr(n, "cx"), attr(n, "cy")))
        .collect()
}

fn texts(doc: &roxmltree::Document) -> Vec<String> {
    doc.descendants()
        .filter(|n| n.has_tag_name("text"))
        .filter_map(|n| n.text())
        .map(|s| s.trim().to_string())
        .collect()
}

fn out_dir() -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("render_pictures");
    std::fs::create_dir_all(&dir).expect("tmp dir");
    dir
}

#[test]
fn state_svg_draws_every_disc_link_and_label_where_the_audit_says() {
    let scenario = paper_scenario();
    let state = paper_state();
    let svg = render::state_svg(&scenario, &state, &Options::default()).expect("draws");
    let doc = roxmltree::Document::parse(&svg).expect("SVG is well-formed XML");
    let root = doc.root_element();
    assert_eq!(root.tag_name().name(), "svg");
    let (w, h): (u32, u32) = (attr(root, "width").parse().unwrap(), attr(root, "height").parse().unwrap());
    // 600 px of world plus the legend panel to its right; the header above the world.
    assert!(w > 600 + 300 && h > 600, "canvas {w}×{h}");

    // 600 px for 200 m: 3 px per metre; world (x, y) → (16 + 3x, 62 + 3(200 − y)).
    let px = |x: f32, y: f32| {
        (format!("{}", 16 + (3.0 * x) as i32), format!("{}", 62 + (3.0 * (200.0 - y)) as i32))
    };
    // Capture discs (10 m → 30 px): fill + outline for each of the 4 predators, at their positions.
    let capture = circles_with_r(&doc, "30");
    assert_eq!(capture.len(), 8, "{capture:?}");
    for p in &state.robots[..4] {
        assert!(capture.contains(&px(p.position[0], p.position[1])), "capture disc of {}", p.id);
    }
    // Solid comm discs (conventional, 80 m → 240 px): predator#0 and #3 only; strong is dashed, jammed none.
    let comm = circles_with_r(&doc, "240");
    assert_eq!(comm, vec![px(80.0, 100.0)]);
    // predator#3's (at y = 30) crosses the world's lower edge: drawn clipped, every point inside the world.
    let clipped: Vec<String> = doc
        .descendants()
        .filter(|n| n.has_tag_name("polyline") && n.attribute("stroke") == Some("#2850AA"))
        .filter(|n| n.attribute("stroke-width") == Some("1"))
        .map(|n| attr(n, "points"))
        .collect();
    assert!(!clipped.is_empty());
    for p in clipped.iter().flat_map(|pts| pts.split_whitespace()) {
        let (x, y) = p.split_once(',').unwrap();
        let (x, y): (i32, i32) = (x.parse().unwrap(), y.parse().unwrap());
        assert!(
            (16..=616).contains(&x) && (62..=662).contains(&y),
            "comm outline point {x},{y} outside the world"
        );
    }
    assert!(clipped.iter().any(|pts| pts.contains(",662")), "runs end on the lower edge: {clipped:?}");
    // Jamming disc (r_o 40 m → 120 px, purple): fill + outline around the jammer. Sensing discs
    // (r_s 40 m, red): predators #0–#2; #3's crosses the lower edge and is clipped.
    let r120 = |colour: &str| -> Vec<(String, String)> {
        doc.descendants()
            .filter(|n| n.has_tag_name("circle") && n.attribute("r") == Some("120"))
            .filter(|n| n.attribute("fill") == Some(colour) || n.attribute("stroke") == Some(colour))
            .map(|n| (attr(n, "cx"), attr(n, "cy")))
            .collect()
    };
    assert_eq!(r120("#9467BD"), vec![px(145.0, 125.0), px(145.0, 125.0)]);
    assert_eq!(r120("#D62728"), vec![px(80.0, 100.0), px(120.0, 110.0), px(140.0, 150.0)]);
    // The one link predator#0–predator#1, drawn once.
    let (a, b) = (px(80.0, 100.0), px(120.0, 110.0));
    let link = format!("{},{} {},{}", a.0, a.1, b.0, b.1);
    let links =
        doc.descendants().filter(|n| n.has_tag_name("polyline") && attr(*n, "points").trim() == link).count();
    assert_eq!(links, 1, "link polyline {link}");
    // Labels: every robot id, the comm modes in the legend, the outcome, the area names.
    let t = texts(&doc);
    for id in ["predator#0", "predator#1", "predator#2", "predator#3", "prey#0", "jammer#0"] {
        assert!(t.iter().any(|s| s == id), "label {id} missing: {t:?}");
    }
    for needle in
        ["comm conventional", "comm strong", "comm jammed", "jamming disc", "outcome: running", "protected"]
    {
        assert!(t.iter().any(|s| s.contains(needle)), "text `{needle}` missing: {t:?}");
    }
    // The group table lists the linked group.
    assert!(t.iter().any(|s| s.contains("0: predator#0, predator#1")), "{t:?}");
}

#[test]
fn the_state_table_positions_every_cell_so_browsers_keep_it_aligned() {
    // Browsers collapse runs of spaces in SVG text: each cell must be its own `<text>` at its column.
    let state = paper_state();
    let svg = render::state_svg(&paper_scenario(), &state, &Options::default()).expect("draws");
    let doc = roxmltree::Document::parse(&svg).expect("SVG is well-formed XML");
    let mono: Vec<roxmltree::Node> = doc
        .descendants()
        .filter(|n| n.has_tag_name("text") && n.attribute("font-family") == Some("monospace"))
        .collect();
    let cell = |n: &roxmltree::Node| n.text().unwrap_or_default().trim().to_string();
    for n in &mono {
        assert!(!n.text().unwrap_or_default().contains("  "), "a cell padded with spaces: {:?}", n.text());
    }
    let header = ["robot", "comm", "r_c", "grp", "reward"];
    let columns: Vec<(String, String)> = header
        .iter()
        .map(|h| {
            let n = mono.iter().find(|n| cell(n) == *h).unwrap_or_else(|| panic!("header cell {h}"));
            (attr(*n, "x"), attr(*n, "text-anchor"))
        })
        .collect();
    assert_eq!(
        columns.iter().map(|c| c.1.as_str()).collect::<Vec<_>>(),
        ["start", "start", "end", "end", "end"]
    );
    // Every robot's row: one cell per column, at the header's x with the header's anchor.
    for r in &state.robots {
        let id = mono.iter().find(|n| cell(n) == r.id).unwrap_or_else(|| panic!("row of {}", r.id));
        let y = attr(*id, "y");
        let row: Vec<(String, String)> = mono
            .iter()
            .filter(|n| attr(**n, "y") == y)
            .map(|n| (attr(*n, "x"), attr(*n, "text-anchor")))
            .collect();
        assert_eq!(row, columns, "row of {}", r.id);
    }
}

#[test]
fn a_jammed_robot_gets_a_cross_and_no_disc_and_moving_it_moves_the_cross() {
    let scenario = paper_scenario();
    let mut state = paper_state();
    let count_crosses = |svg: &str, at: (i32, i32)| {
        let doc = roxmltree::Document::parse(svg).unwrap();
        let want = format!("{},{} {},{}", at.0 - 8, at.1 - 8, at.0 + 8, at.1 + 8);
        doc.descendants().filter(|n| n.has_tag_name("polyline") && attr(*n, "points").trim() == want).count()
    };
    let svg = render::state_svg(&scenario, &state, &Options::default()).unwrap();
    assert_eq!(count_crosses(&svg, (16 + 420, 62 + 150)), 1, "cross on predator#2 at (140, 150)");
    state.robots[2].position = [100.0, 120.0];
    let svg = render::state_svg(&scenario, &state, &Options::default()).unwrap();
    assert_eq!(count_crosses(&svg, (16 + 420, 62 + 150)), 0);
    assert_eq!(count_crosses(&svg, (16 + 300, 62 + 240)), 1);
    // Un-jamming it (conventional, 80 m) gives it a solid comm disc instead.
    state.robots[2].comm_mode = "conventional".into();
    state.robots[2].comm_radius = 80.0;
    let svg = render::state_svg(&scenario, &state, &Options::default()).unwrap();
    let doc = roxmltree::Document::parse(&svg).unwrap();
    assert_eq!(circles_with_r(&doc, "240").len(), 2, "predator#0 and now predator#2");
    assert_eq!(count_crosses(&svg, (16 + 300, 62 + 240)), 0);
}

#[test]
fn destroyed_robots_lose_their_discs() {
    let scenario = paper_scenario();
    let mut state = paper_state();
    state.robots[3].destroyed = true;
    let svg = render::state_svg(&scenario, &state, &Options::default()).unwrap();
    let doc = roxmltree::Document::parse(&svg).unwrap();
    assert_eq!(circles_with_r(&doc, "30").len(), 6, "3 live predators keep capture discs");
    assert_eq!(circles_with_r(&doc, "240").len(), 1, "predator#0's solid comm disc");
    assert!(
        !doc.descendants().any(|n| n.has_tag_name("polyline")
            && n.attribute("stroke") == Some("#2850AA")
            && n.attribute("stroke-width") == Some("1")),
        "destroyed predator#3 has no (clipped) comm outline"
    );
    assert!(texts(&doc).iter().any(|s| s.contains("destroyed")));
}

#[test]
fn a_state_from_another_scenario_is_a_user_error() {
    let scenario = paper_scenario();
    let mut state = paper_state();
    state.robots[0].role = "hunter".into();
    let err = render::check_state(&scenario, &state, Path::new("s.json")).unwrap_err();
    assert!(
        err.message.contains("`hunter`") && err.message.contains("predator, prey, jammer"),
        "{}",
        err.message
    );
    let mut state = paper_state();
    state.robots[0].group = 9;
    assert!(render::check_state(&scenario, &state, Path::new("s.json")).is_err());
}

#[test]
fn unknown_output_format_is_a_user_error() {
    let err = render::Format::from_path(Path::new("out.jpg")).unwrap_err();
    assert!(err.message.contains(".svg, .png, .gif or .html"), "{}", err.message);
    assert_eq!(render::Format::from_path(Path::new("A.SVG")).unwrap(), render::Format::Svg);
}

fn png_size(bytes: &[u8]) -> (u32, u32) {
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "PNG signature");
    assert_eq!(&bytes[12..16], b"IHDR");
    let be = |i: usize| u32::from_be_bytes([bytes[i], bytes[i + 1], bytes[i + 2], bytes[i + 3]]);
    (be(16), be(20))
}

#[test]
fn state_png_has_the_svg_size_and_shows_the_robots_and_text() {
    let scenario = paper_scenario();
    let state = paper_state();
    let opts = Options { plot_px: 300, ..Options::default() };
    let svg = render::state_svg(&scenario, &state, &opts).unwrap();
    let doc = roxmltree::Document::parse(&svg).unwrap();
    let size = (
        attr(doc.root_element(), "width").parse().unwrap(),
        attr(doc.root_element(), "height").parse().unwrap(),
    );
    let path = out_dir().join("state.png");
    render::write_state(&scenario, &state, &path, &opts).expect("writes PNG");
    let bytes = std::fs::read(&path).unwrap();
    assert_eq!(png_size(&bytes), size);
    let img = image::load_from_memory(&bytes).expect("decodes").to_rgb8();
    // The predator marker colour (214, 39, 40) at predator#0's pixel (world 80, 100 at 1.5 px/m).
    let (x, y) = (16 + 120, 62 + 150);
    assert_eq!(img.get_pixel(x, y).0, [214, 39, 40], "predator#0 marker");
    // Text was rasterised: the legend panel (right of the world) holds dark glyph pixels.
    let panel_dark = (16 + 300 + 16..size.0)
        .flat_map(|x| (62..size.1).map(move |y| (x, y)))
        .filter(|&(x, y)| img.get_pixel(x, y).0.iter().all(|&c| c < 90))
        .count();
    assert!(panel_dark > 500, "legend text pixels: {panel_dark}");
    // Discs are clipped to the world: below its lower edge (y = 362) the picture is white.
    let below: Vec<(u32, u32)> = (0..16 + 300 + 8)
        .flat_map(|x| (362 + 3..size.1).map(move |y| (x, y)))
        .filter(|&(x, y)| img.get_pixel(x, y).0 != [255, 255, 255])
        .collect();
    assert!(below.is_empty(), "{} drawn pixels below the world, e.g. {:?}", below.len(), below.first());
}

/// `state_rgb` (the Python package's `render()`) holds exactly the pixels of the PNG `write_state` writes.
#[test]
fn state_rgb_is_the_png_in_memory() {
    let scenario = paper_scenario();
    let state = paper_state();
    let opts = Options { plot_px: 300, ..Options::default() };
    let path = out_dir().join("state-rgb.png");
    render::write_state(&scenario, &state, &path, &opts).expect("writes PNG");
    let png = image::load_from_memory(&std::fs::read(&path).unwrap()).expect("decodes").to_rgb8();
    let (w, h, rgb) = render::state_rgb(&scenario, &state, &opts).unwrap();
    assert_eq!((w, h), png.dimensions());
    assert_eq!(rgb.len(), (w * h * 3) as usize);
    assert!(rgb == png.as_raw().as_slice(), "the in-memory pixels differ from the PNG's");
    assert!(rgb.chunks(3).any(|p| p == [214, 39, 40]), "a predator marker is drawn");
}

#[test]
fn layout_png_and_svg_write_files() {
    let scenario = paper_scenario();
    let dir = out_dir();
    render::write_layout(&scenario, None, &dir.join("layout.svg"), &Options::default()).unwrap();
    render::write_layout(&scenario, None, &dir.join("layout.png"), &Options::default()).unwrap();
    let svg = std::fs::read_to_string(dir.join("layout.svg")).unwrap();
    let doc = roxmltree::Document::parse(&svg).unwrap();
    let t = texts(&doc);
    for needle in [
        "spawn predator",
        "spawn prey, jammer",
        "patrol area of predator (sensitive, Eq. 10)",
        "3 random circles r 4–10 per episode",
    ] {
        assert!(t.iter().any(|s| s.contains(needle)), "`{needle}` missing: {t:?}");
    }
    // The fixed obstacle (8 m → 24 px) at the centre; no robots.
    assert_eq!(circles_with_r(&doc, "24").len(), 2, "fill + outline");
    assert!(!t.iter().any(|s| s == "predator#0"));
    let png = std::fs::read(dir.join("layout.png")).unwrap();
    let (w, h) = png_size(&png);
    assert_eq!(
        (w.to_string(), h.to_string()),
        (attr(doc.root_element(), "width"), attr(doc.root_element(), "height"))
    );
    let err =
        render::write_layout(&scenario, None, &dir.join("nope/layout.svg"), &Options::default()).unwrap_err();
    assert!(err.to_string().contains("does not exist"), "{err}");
}

#[test]
fn small_layout_svg_snapshot() {
    let mut scenario = paper_scenario();
    scenario.name = "tiny".into();
    scenario.world.size = Vec2::new(40.0, 20.0);
    scenario.areas = vec![
        Area { name: "left".into(), shape: rect(0.0, 0.0, 20.0, 20.0) },
        Area { name: "right".into(), shape: rect(20.0, 0.0, 40.0, 20.0) },
    ];
    scenario.obstacles = Obstacles {
        fixed: vec![Shape::Polygon {
            points: vec![Vec2::new(18.0, 8.0), Vec2::new(22.0, 8.0), Vec2::new(20.0, 12.0)],
        }],
        ..Obstacles::default()
    };
    scenario.roles.truncate(2);
    scenario.roles[0].spawn = rect(2.0, 2.0, 8.0, 18.0);
    scenario.roles[0].patrol_area = Some(0);
    scenario.roles[1].spawn = Shape::Circle { center: Vec2::new(32.0, 10.0), radius: 4.0 };
    let svg = render::layout_svg(&scenario, None, &Options { plot_px: 120, fps: 5.0 }).unwrap();
    roxmltree::Document::parse(&svg).expect("well-formed");
    crate::support::assert_snapshot("render__tiny_layout__svg", &svg);
}

/// Three frames: the prey runs left, predator#0 chases it and captures it on the last frame.
fn paper_episode() -> Episode {
    let mut frames = Vec::new();
    for t in 0..3u32 {
        let mut state = paper_state();
        let dx = 10.0 * t as f32;
        state.robots[4].position = [110.0 - dx, 40.0];
        state.robots[0].position = [80.0, 100.0 - 20.0 * t as f32];
        if t == 2 {
            state.robots[4].destroyed = true;
            state.outcome = "capture".into();
        }
        let returns =
            vec![("predator".to_string(), -0.5 * f64::from(t)), ("prey".to_string(), 0.25 * f64::from(t))];
        frames.push(Frame { step: t, state, returns });
    }
    Episode { title: "test policy, seed 0".into(), horizon: 100, frames }
}

#[test]
fn episode_svg_animates_one_frame_per_step_with_trails_and_returns() {
    let scenario = paper_scenario();
    let ep = paper_episode();
    let svg = episode::episode_svg(&scenario, &ep, &Options::default()).unwrap();
    let doc = roxmltree::Document::parse(&svg).expect("well-formed");
    let frames: Vec<_> =
        doc.descendants().filter(|n| n.has_tag_name("g") && n.attribute("class") == Some("frame")).collect();
    assert_eq!(frames.len(), 3);
    for (i, f) in frames.iter().enumerate() {
        let anim = f.children().find(|c| c.has_tag_name("animate")).expect("SMIL animate");
        assert_eq!(anim.attribute("attributeName"), Some("visibility"));
        assert_eq!(anim.attribute("calcMode"), Some("discrete"));
        assert_eq!(anim.attribute("dur"), Some("0.600s"), "3 frames at 5 fps");
        let times: Vec<f64> = attr(anim, "keyTimes").split(';').map(|t| t.parse().unwrap()).collect();
        assert_eq!(times.len(), 3);
        assert!((times[1] - i as f64 / 3.0).abs() < 1e-5 && (times[2] - (i + 1) as f64 / 3.0).abs() < 1e-5);
        assert_eq!(f.attribute("data-step"), Some(i.to_string().as_str()));
    }
    let frame_text = |i: usize| -> Vec<String> {
        frames[i]
            .descendants()
            .filter(|n| n.has_tag_name("text"))
            .filter_map(|n| n.text())
            .map(|s| s.trim().to_string())
            .collect()
    };
    assert!(frame_text(0).iter().any(|s| s.contains("step 0/100") && s.contains("running")));
    assert!(frame_text(2).iter().any(|s| s.contains("step 2/100") && s.contains("capture")));
    assert!(frame_text(2).iter().any(|s| s == "returns: predator -1.00 · prey +0.50"), "{:?}", frame_text(2));
    // predator#0's trail on the last frame passes through its three positions (y 100, 80, 60).
    let trail = "256,362 256,422 256,482";
    let has_trail =
        frames[2].descendants().any(|n| n.has_tag_name("polyline") && attr(n, "points").trim() == trail);
    assert!(has_trail, "trail {trail}");
    // The background (areas, legend) is drawn once, outside the frames.
    let legend_titles = doc
        .descendants()
        .filter(|n| n.has_tag_name("text") && n.text().map(str::trim) == Some("Legend"))
        .count();
    assert_eq!(legend_titles, 1);
}

#[test]
fn episode_html_has_a_slider_over_every_frame() {
    let scenario = paper_scenario();
    let ep = paper_episode();
    let html = episode::episode_html(&scenario, &ep, &Options::default()).unwrap();
    assert!(html.starts_with("<!DOCTYPE html>"));
    assert!(html.contains(r#"<input id="step" type="range" min="0" max="2" value="0">"#));
    let frames: Vec<&str> = html.split("<div class=\"frame\"").skip(1).collect();
    assert_eq!(frames.len(), 3);
    for (i, f) in frames.iter().enumerate() {
        assert!(f.starts_with(&format!(" data-step=\"{i}\"")), "{}", &f[..40]);
        let start = f.find("<svg").expect("inline svg");
        let end = f.find("</svg>").expect("svg end") + "</svg>".len();
        roxmltree::Document::parse(&f[start..end]).expect("inline frame SVG is well-formed");
    }
    assert!(frames[2].contains("data-outcome=\"capture\""));
    assert!(!html.contains("src=\"http"), "self-contained: no external resources");
}

#[test]
fn episode_gif_has_one_frame_per_step_of_the_picture_size() {
    let scenario = paper_scenario();
    let ep = paper_episode();
    let opts = Options { plot_px: 200, fps: 4.0 };
    let path = out_dir().join("episode.gif");
    episode::write(&scenario, &ep, &path, &opts).expect("writes GIF");
    let svg = episode::episode_svg(&scenario, &ep, &opts).unwrap();
    let doc = roxmltree::Document::parse(&svg).unwrap();
    let (w, h): (u16, u16) = (
        attr(doc.root_element(), "width").parse().unwrap(),
        attr(doc.root_element(), "height").parse().unwrap(),
    );
    let bytes = std::fs::read(&path).unwrap();
    assert_eq!(&bytes[..6], b"GIF89a");
    assert_eq!((u16::from_le_bytes([bytes[6], bytes[7]]), u16::from_le_bytes([bytes[8], bytes[9]])), (w, h));
    let mut opts = gif::DecodeOptions::new();
    opts.set_color_output(gif::ColorOutput::RGBA);
    let mut decoder = opts.read_info(std::fs::File::open(&path).unwrap()).unwrap();
    let mut frames = Vec::new();
    while let Some(frame) = decoder.read_next_frame().unwrap() {
        assert_eq!(frame.delay, 25, "4 fps = 25 centiseconds");
        frames.push(frame.buffer.to_vec());
    }
    assert_eq!(frames.len(), 3);
    assert_ne!(frames[0], frames[1], "robots move between frames");
    let err = episode::write(&scenario, &ep, &out_dir().join("e.png"), &Options::default()).unwrap_err();
    assert!(err.to_string().contains("not .png"), "{err}");
}
