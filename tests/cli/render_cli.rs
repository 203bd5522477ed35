//! `mrs render` end to end on the shipped scenarios: the real binary draws a layout, a state from a
//! STATE.ron (through the simulator) and from audit JSON, episodes of scripted, random and trained
//! policies (a tiny real training run); bad input exits 2 with a message naming the file.

use std::path::{Path, PathBuf};

use crate::support::code_and_stderr as mrs;

fn dir(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join("render_cli").join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn scenario1() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/scenario1.ron").display().to_string()
}

fn s(p: &Path) -> String {
    p.display().to_string()
}

fn svg_texts(path: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(path).unwrap();
    let doc = roxmltree::Document::parse(&text).expect("well-formed SVG");
    doc.descendants()
        .filter(|n| n.has_tag_name("text"))
        .filter_map(|n| n.text())
        .map(|t| t.trim().to_string())
        .collect()
}

#[test]
fn layout_and_state_of_a_shipped_scenario() {
    let d = dir("state");
    let (code, err) = mrs(&["render", &scenario1(), "-o", &s(&d.join("layout.svg"))]);
    assert_eq!(code, 0, "{err}");
    let t = svg_texts(&d.join("layout.svg"));
    assert!(t.iter().any(|x| x.starts_with("scenario1 — layout (200 × 200 m, 5 robots)")), "{t:?}");
    assert!(t.iter().any(|x| x == "protected") && t.iter().any(|x| x == "spawn predator"), "{t:?}");

    let state = d.join("state.ron");
    std::fs::write(&state, "State(robots: {\"predator\": [(60, 100), (100, 120), (120, 60), (150, 150)], \"prey\": [(155, 150)]})")
        .unwrap();
    let (code, err) = mrs(&["render", &scenario1(), "--state", &s(&state), "-o", &s(&d.join("state.svg"))]);
    assert_eq!(code, 0, "{err}");
    let t = svg_texts(&d.join("state.svg"));
    // The prey sits 5 m from predator#3, inside the 10 m capture radius: the simulator says capture.
    assert!(t.iter().any(|x| x == "outcome: capture"), "{t:?}");
    // The state table's row of prey#0 (cells are texts of one row: the same y) says destroyed.
    let svg = std::fs::read_to_string(d.join("state.svg")).unwrap();
    let doc = roxmltree::Document::parse(&svg).expect("well-formed SVG");
    let cell_y = |cell: &str| {
        let mono = doc.descendants().filter(|n| n.attribute("font-family") == Some("monospace"));
        mono.filter(|n| n.text().is_some_and(|x| x.trim() == cell))
            .map(|n| n.attribute("y"))
            .collect::<Vec<_>>()
    };
    assert_eq!(cell_y("prey#0"), cell_y("destroyed"), "{t:?}");
    let (code, err) = mrs(&["render", &scenario1(), "--state", &s(&state), "-o", &s(&d.join("state.png"))]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(&std::fs::read(d.join("state.png")).unwrap()[..4], b"\x89PNG");
}

#[test]
fn layout_shows_the_random_obstacles_the_simulator_places_for_the_seed() {
    let d = dir("layout4");
    // Scenario 4's obstacles, free to land anywhere outside the protected band (the shipped file also
    // keeps them off the spawn regions, which together with `protected` cover the whole world).
    let scenario3 = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/scenario3.ron");
    let file = d.join("obstacles.ron");
    std::fs::write(
        &file,
        format!(
            "Scenario(extends: {:?}, obstacles: (random: [(count: 4, shape: Circle(radius: (6, 12)), \
             avoid_areas: [\"protected\"], avoid_spawns: false, min_gap: 10)], block_links: true))",
            scenario3.display().to_string()
        ),
    )
    .unwrap();
    let scenario4 = s(&file);
    let layout = |seed: &str, name: &str| {
        let (code, err) = mrs(&["render", &scenario4, "--seed", seed, "-o", &s(&d.join(name))]);
        assert_eq!(code, 0, "{err}");
        std::fs::read_to_string(d.join(name)).unwrap()
    };
    let (a, b, c) = (layout("2", "a.svg"), layout("2", "b.svg"), layout("3", "c.svg"));
    assert_eq!(a, b, "same seed, same placement");
    assert_ne!(a, c, "another seed, another placement");
    let t = svg_texts(&d.join("a.svg"));
    assert!(t.iter().any(|x| x.ends_with("random obstacles as placed for seed 2")), "{t:?}");
    // The sampled obstacles are the simulator's: the same shapes an audit of that episode lists.
    let scenario = mrs::scenario::load(Path::new(&scenario4)).unwrap();
    let sample =
        mrs::render::sample_obstacles(&scenario, 2).unwrap().expect("scenario 4 has random obstacles");
    let count: u32 = scenario.obstacles.random.iter().map(|r| r.count).sum();
    assert_eq!(sample.obstacles.len() as u32, count);
    let light = roxmltree::Document::parse(&a)
        .unwrap()
        .descendants()
        .filter(|n| n.has_tag_name("circle") && n.attribute("opacity") == Some("0.35"))
        .count();
    assert_eq!(light as u32, count, "one light disc per sampled obstacle (scenario 4 places circles)");
}

#[test]
fn state_from_audit_json_round_trips_the_simulators_report() {
    let d = dir("json");
    let state = d.join("state.ron");
    std::fs::write(&state, "State(robots: {\"predator\": [(60, 100), (100, 120), (120, 60), (150, 150)], \"prey\": [(180, 20)]})")
        .unwrap();
    let (code, err) =
        mrs(&["render", &scenario1(), "--state", &s(&state), "-o", &s(&d.join("from_ron.svg"))]);
    assert_eq!(code, 0, "{err}");
    let out = crate::support::mrs()
        .args(["audit", &scenario1(), "--state", &s(&state), "--format", "json"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    std::fs::write(d.join("audit.json"), &out.stdout).unwrap();
    let json = s(&d.join("audit.json"));
    let (code, err) = mrs(&["render", &scenario1(), "--state", &json, "-o", &s(&d.join("from_json.svg"))]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(
        std::fs::read_to_string(d.join("from_ron.svg")).unwrap(),
        std::fs::read_to_string(d.join("from_json.svg")).unwrap(),
        "the same state drawn from STATE.ron and from its audit JSON"
    );
    // Broken JSON: exit 2, located.
    std::fs::write(d.join("bad.json"), "{\"robots\": [}").unwrap();
    let (code, err) =
        mrs(&["render", &scenario1(), "--state", &s(&d.join("bad.json")), "-o", &s(&d.join("x.svg"))]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("bad.json:1:") && err.contains("invalid audit JSON"), "{err}");
}

#[test]
fn scripted_episode_is_deterministic_and_random_differs() {
    let d = dir("episode");
    let run = |policy: &str, seed: &str, out: &str| {
        let (code, err) = mrs(&[
            "render",
            &scenario1(),
            "--episode",
            "--policy",
            policy,
            "--seed",
            seed,
            "-o",
            &s(&d.join(out)),
        ]);
        assert_eq!(code, 0, "{err}");
        std::fs::read_to_string(d.join(out)).unwrap()
    };
    let a = run("scripted", "3", "a.svg");
    let b = run("scripted", "3", "b.svg");
    assert_eq!(a, b, "same seed, same picture");
    let c = run("random", "3", "c.svg");
    assert_ne!(a, c);
    let doc = roxmltree::Document::parse(&a).unwrap();
    let frames = doc.descendants().filter(|n| n.attribute("class") == Some("frame")).count();
    assert!(frames >= 2, "initial state plus at least one step: {frames}");
    let (code, err) = mrs(&["render", &scenario1(), "--seed", "1", "-o", &s(&d.join("e.html"))]);
    assert_eq!(code, 0, "{err}");
    let (code, err) = mrs(&[
        "render",
        &scenario1(),
        "--policy",
        "random",
        "--seed",
        "1",
        "--size",
        "200",
        "-o",
        &s(&d.join("e.gif")),
    ]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(&std::fs::read(d.join("e.gif")).unwrap()[..6], b"GIF89a");
}

#[test]
fn bad_input_exits_2_naming_what_was_expected() {
    let d = dir("bad");
    let (code, err) = mrs(&["render", &scenario1(), "-o", &s(&d.join("out.jpg"))]);
    assert_eq!(code, 2);
    assert!(err.contains("out.jpg") && err.contains(".svg, .png, .gif or .html"), "{err}");
    let (code, err) = mrs(&["render", "nope.ron", "-o", &s(&d.join("out.svg"))]);
    assert_eq!(code, 2);
    assert!(err.contains("nope.ron"), "{err}");
    let (code, err) = mrs(&["render", &scenario1(), "-o", &s(&d.join("missing/out.svg"))]);
    assert_eq!(code, 2);
    assert!(err.contains("does not exist"), "{err}");
    let (code, err) = mrs(&["render", &scenario1(), "--episode", "-o", &s(&d.join("out.png"))]);
    assert_eq!(code, 2);
    assert!(err.contains("not .png"), "{err}");
    let (code, err) = mrs(&["render", &s(&d), "-o", &s(&d.join("out.svg"))]);
    assert_eq!(code, 2, "a folder that is not a run directory");
    assert!(err.contains("not a run directory"), "{err}");
}

#[test]
fn episode_of_a_trained_policy_from_its_run_directory() {
    use mrs::rl::{Algo, Budget, Config, RolePolicy, TrainJob};
    let d = dir("trained");
    let run_dir = d.join("run");
    let scenario = mrs::scenario::load(Path::new(&scenario1())).unwrap();
    let mut job = TrainJob::new(Some(scenario), Algo::Maddpg, Budget::Steps(400), 7, run_dir.clone());
    job.config =
        Config { batch_size: 64, learning_starts: 128, update_every: 50, num_envs: 2, ..Config::default() };
    job.policies.insert("prey".into(), RolePolicy::Scripted);
    mrs::rl::train(&job).expect("tiny training run");
    let out = |name: &str| s(&d.join(name));
    let (code, err) = mrs(&["render", &s(&run_dir), "--seed", "5", "-o", &out("a.svg")]);
    assert_eq!(code, 0, "{err}");
    let ckpt = run_dir.join("checkpoint.safetensors");
    let (code, err) = mrs(&["render", &s(&ckpt), "--seed", "5", "-o", &out("b.svg")]);
    assert_eq!(code, 0, "{err}");
    // `--policy` chooses a scenario file's actions; with a run it is refused, not ignored.
    let (code, err) = mrs(&["render", &s(&run_dir), "--policy", "random", "-o", &out("c.svg")]);
    assert_eq!(code, 2);
    assert!(err.contains("--policy random") && err.contains("trained policy"), "{err}");
    let a = std::fs::read_to_string(d.join("a.svg")).unwrap();
    let b = std::fs::read_to_string(d.join("b.svg")).unwrap();
    // Same run, same seed: the same episode, whether named by its folder or its checkpoint.
    assert_eq!(a, b);
    assert!(a.contains("trained policy of run, seed 5"));
    let frames = |svg: &str| svg.split("<g class=\"frame\"").skip(1).map(str::to_string).collect::<Vec<_>>();
    // The trained predators act differently from the scripted ones.
    let (code, err) = mrs(&["render", &scenario1(), "--episode", "--seed", "5", "-o", &out("scripted.svg")]);
    assert_eq!(code, 0, "{err}");
    let c = std::fs::read_to_string(d.join("scripted.svg")).unwrap();
    assert_ne!(frames(&a).get(1), frames(&c).get(1));
    // `--predators scripted` hands the run's predators to the guard: this run's prey is scripted too, so
    // every frame is the scripted episode's, only the title says who played.
    let (code, err) =
        mrs(&["render", &s(&run_dir), "--predators", "scripted", "--seed", "5", "-o", &out("guard.svg")]);
    assert_eq!(code, 0, "{err}");
    let g = std::fs::read_to_string(d.join("guard.svg")).unwrap();
    assert!(g.contains("trained policy of run (predators scripted), seed 5"), "title");
    assert_eq!(frames(&g).len(), frames(&c).len());
    let retitled = g.replace("trained policy of run (predators scripted)", "scripted policy");
    assert_eq!(frames(&retitled), frames(&c), "the scripted episode's frames");
    // The other side can be changed alone: random opponents move the prey differently.
    let (code, err) = mrs(&[
        "render",
        &s(&run_dir),
        "--predators",
        "scripted",
        "--opponents",
        "random",
        "-o",
        &out("r.svg"),
    ]);
    assert_eq!(code, 0, "{err}");
    let r = std::fs::read_to_string(d.join("r.svg")).unwrap();
    assert!(r.contains("(predators scripted, opponents random)"));
    assert_ne!(frames(&r).get(1), frames(&g).get(1));
    // On a scenario file the sides do not exist: refused with exit 2, pointing at --policy.
    let (code, err) = mrs(&["render", &scenario1(), "--predators", "scripted", "-o", &out("x.svg")]);
    assert_eq!(code, 2);
    assert!(err.contains("--predators") && err.contains("--policy"), "{err}");
}

/// A state that cannot be is a located error with exit code 2 in `mrs audit` and `mrs render` alike:
/// a misspelt role key (with "did you mean"), positions that are not numbers, off the world or inside
/// an obstacle, and an obstacle that is not a shape in the world (a radius of 1e38 once hung `render`).
#[test]
fn impossible_states_are_located_errors() {
    let d = dir("bad_states");
    let sc3 = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/scenario3.ron").display().to_string();
    let good = r#""predator": [(105, 110), (125, 118), (165, 150), (85, 40)], "prey": [(150, 62)]"#;
    let cases = [
        (
            "misspelt",
            format!(r#"State(robots: {{{good}, "jamer": [(152, 128)]}})"#),
            "unknown role `jamer`; did you mean `jammer`?",
        ),
        (
            "nan",
            format!(r#"State(robots: {{{good}, "jammer": [(NaN, 128)]}})"#),
            "jammer#0 at (NaN, 128) is not a finite position",
        ),
        (
            "off_world",
            format!(r#"State(robots: {{{good}, "jammer": [(152, 900)]}})"#),
            "lies outside the world",
        ),
        (
            "in_obstacle",
            format!(
                r#"State(robots: {{{good}, "jammer": [(100, 150)]}}, obstacles: Some([Circle(center: (100, 150), radius: 8)]))"#
            ),
            "jammer#0 at (100, 150) lies inside obstacle 1",
        ),
        (
            "huge_radius",
            format!(
                r#"State(robots: {{{good}, "jammer": [(152, 128)]}}, obstacles: Some([Circle(center: (10, 10), radius: 1e38)]))"#
            ),
            "obstacle 1: lies outside the world",
        ),
        (
            "bowtie",
            format!(
                r#"State(robots: {{{good}, "jammer": [(152, 128)]}}, obstacles: Some([Polygon(points: [(0, 0), (10, 10), (10, 0), (0, 10)])]))"#
            ),
            "not simple",
        ),
    ];
    for (name, text, expected) in cases {
        let state = d.join(format!("{name}.ron"));
        std::fs::write(&state, text).unwrap();
        let (code, err) = mrs(&["audit", &sc3, "--state", &s(&state)]);
        assert_eq!(code, 2, "audit {name}: {err}");
        assert!(err.contains(expected) && err.contains(&format!("{name}.ron:1:")), "audit {name}: {err}");
        let (code, err) =
            mrs(&["render", &sc3, "--state", &s(&state), "-o", &s(&d.join(format!("{name}.png")))]);
        assert_eq!(code, 2, "render {name}: {err}");
        assert!(err.contains(expected) && !err.contains("panicked"), "render {name}: {err}");
    }
}
