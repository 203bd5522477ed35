//! Property test: `scenario::load` never panics on random or mutated scenario files; it returns a
//! scenario or a located `UserError`.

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
    match mrs::scenario::load(&path) {
        Ok(s) => {
            assert!(!s.roles.is_empty());
            Ok(())
        }
        Err(e) => {
            // Located errors name the file they point into.
            if let Some(loc) = &e.location {
                assert!(loc.contains(".ron:"), "location without file: {loc}");
            }
            Ok(())
        }
    }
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
                "extends: \"scenario4.ron\","
            ])
        )
            .prop_map(|(at, t)| Mutation::Insert { at, text: t.to_string() }),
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
