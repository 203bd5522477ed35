//! Property test: `scenario::load` never panics on random or mutated scenario files (long lines, huge
//! numbers, deep and long expressions, large counts among the mutations); it returns a scenario the
//! simulator can build and step, or a located `UserError` whose rendering does not panic either, within
//! a time bound. Trainer configs and state files are fuzzed the same way.

use mrs::env::VecEnv;
use proptest::prelude::*;
use std::path::{Path, PathBuf};

const SHIPPED: [&str; 5] = ["scenario1", "scenario2", "scenario3", "scenario4", "iras"];

fn shipped(i: usize) -> Vec<u8> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios").join(format!("{}.ron", SHIPPED[i]));
    std::fs::read(path).expect("shipped scenario")
}

/// Writes `bytes` next to the shipped scenarios (so `extends` resolves) and loads it.
fn load_bytes(tag: &str, bytes: &[u8]) -> Result<(), String> {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("scenario_fuzz");
    std::fs::create_dir_all(&dir).map_err(|e| e.to_string())?;
    // Copy the shipped files so mutated files can extend them.
    for name in SHIPPED {
        let dst = dir.join(format!("{name}.ron"));
        if !dst.exists() {
            std::fs::write(&dst, shipped(SHIPPED.iter().position(|n| *n == name).unwrap_or(0)))
                .map_err(|e| e.to_string())?;
        }
    }
    let path: PathBuf = dir.join(format!("mutant_{tag}.ron"));
    std::fs::write(&path, bytes).map_err(|e| e.to_string())?;
    let started = std::time::Instant::now();
    let result = match mrs::scenario::load(&path) {
        Ok(s) => {
            assert!(!s.roles.is_empty());
            // What `mrs check` accepts, `mrs train` can run: no limit is found only later.
            let mut env =
                mrs::sim::SimEnv::new(&s, None, 2).map_err(|e| format!("checked but not runnable: {e:#}"))?;
            let actions = vec![0.5f32; 2 * env.spec().agents.len() * env.spec().act_dim];
            for _ in 0..3 {
                env.step(&actions);
            }
            Ok(())
        }
        Err(e) => {
            // Located errors name the file they point into, and render without panicking.
            if let Some(loc) = &e.location {
                assert!(loc.contains(".ron:"), "location without file: {loc}");
            }
            let text = mrs::diagnostic::render(&e);
            assert!(text.len() < 50_000, "a {} byte diagnostic", text.len());
            Ok(())
        }
    };
    assert!(started.elapsed().as_secs() < 10, "took {:?}", started.elapsed());
    result
}

#[derive(Debug, Clone)]
enum Mutation {
    Delete { at: usize, len: usize },
    Duplicate { at: usize, len: usize, to: usize },
    Flip { at: usize, byte: u8 },
    Insert { at: usize, text: String },
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (any::<usize>(), 1usize..40).prop_map(|(at, len)| Mutation::Delete { at, len }),
        (any::<usize>(), 1usize..60, any::<usize>()).prop_map(|(at, len, to)| Mutation::Duplicate {
            at,
            len,
            to
        }),
        (any::<usize>(), any::<u8>()).prop_map(|(at, byte)| Mutation::Flip { at, byte }),
        (
            any::<usize>(),
            prop::sample::select(vec![
                "(",
                ")",
                "[",
                "]",
                "\"",
                ",",
                ":",
                "-1",
                "0",
                "1e40",
                "r#\"",
                "/*",
                "\\",
                "é",
                "inf",
                "NaN",
                "Some(",
                "extends: \"scenario4.ron\",",
                "99999999999999999999",
                "4294967295",
                "1e38",
                "-1e38",
                "count: 65,",
                "count: 1000000000,",
                "obstacles: (random: [(count: 1000000000, shape: Circle(radius: (1, 2)))]),",
                "Polygon(points: [(0, 0), (10, 10), (10, 0), (0, 10)])",
            ])
        )
            .prop_map(|(at, t)| Mutation::Insert { at, text: t.to_string() }),
        // Long lines, long and deep expressions.
        (
            any::<usize>(),
            prop::sample::select(vec![
                (" ", 70_000),
                ("(", 200),
                ("1 + ", 3_000),
                ("x", 20_000),
                ("not ", 5_000)
            ])
        )
            .prop_map(|(at, (t, n))| Mutation::Insert { at, text: t.repeat(n) }),
    ]
}

fn apply(mut bytes: Vec<u8>, muts: &[Mutation]) -> Vec<u8> {
    for m in muts {
        let n = bytes.len().max(1);
        match m {
            Mutation::Delete { at, len } => {
                let a = at % n;
                let b = (a + len).min(bytes.len());
                if a < b {
                    bytes.drain(a..b);
                }
            }
            Mutation::Duplicate { at, len, to } => {
                let a = at % n;
                let b = (a + len).min(bytes.len());
                let chunk: Vec<u8> = bytes.get(a..b).map(<[u8]>::to_vec).unwrap_or_default();
                let t = to % (bytes.len() + 1);
                bytes.splice(t..t, chunk);
            }
            Mutation::Flip { at, byte } => {
                if !bytes.is_empty() {
                    let a = at % bytes.len();
                    bytes[a] = *byte;
                }
            }
            Mutation::Insert { at, text } => {
                let t = at % (bytes.len() + 1);
                bytes.splice(t..t, text.bytes());
            }
        }
    }
    bytes
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    #[test]
    fn mutated_shipped_scenarios_never_panic(which in 0usize..5, muts in prop::collection::vec(mutation(), 1..6)) {
        let bytes = apply(shipped(which), &muts);
        prop_assert!(load_bytes("mutated", &bytes).is_ok());
    }

    #[test]
    fn random_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..300)) {
        prop_assert!(load_bytes("random", &bytes).is_ok());
    }

    #[test]
    fn random_ron_like_text_never_panics(s in "[ a-z_():,\\[\\]{}\"0-9.\\-]{0,200}") {
        let text = format!("Scenario({s})");
        prop_assert!(load_bytes("ronlike", text.as_bytes()).is_ok());
    }
}

/// A trainer config: mutated defaults either parse and validate or give a located error; never a panic.
fn config_case(bytes: &[u8]) {
    let text = String::from_utf8_lossy(bytes);
    let path = Path::new("fuzz_config.ron");
    match mrs::rl::Config::parse(path, &text) {
        Ok(c) => assert!(c.validate().is_ok()),
        Err(e) => {
            let _ = mrs::diagnostic::render(&e);
        }
    }
}

/// A state file of scenario 3: mutations of the README picture's state load or give an error; never a panic.
fn state_case(bytes: &[u8]) {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("state_fuzz");
    std::fs::create_dir_all(&dir).expect("dir");
    let path = dir.join("state.ron");
    std::fs::write(&path, bytes).expect("write");
    let scenario =
        mrs::scenario::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/scenario3.ron"))
            .expect("scenario 3");
    if let Err(e) = mrs::sim::state::load_env(&scenario, &path)
        && let Some(u) = e.downcast_ref::<mrs::diagnostic::UserError>()
    {
        let _ = mrs::diagnostic::render(u);
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 150, ..ProptestConfig::default() })]

    #[test]
    fn mutated_configs_never_panic(muts in prop::collection::vec(mutation(), 1..6)) {
        let base = mrs::rl::Config::default().to_ron().expect("ron");
        config_case(&apply(base.into_bytes(), &muts));
    }

    #[test]
    fn mutated_states_never_panic(muts in prop::collection::vec(mutation(), 1..6)) {
        let base = std::fs::read(Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/render/state.ron")).expect("state");
        state_case(&apply(base, &muts));
    }
}
