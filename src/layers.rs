//! The test that keeps the crate's layers one-way: the order written in the crate doc (`src/lib.rs`)
//! against every `crate::…` path in the code of `src/`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Layer of each top-level module, from the numbered list of the crate doc (`//! 3. `a`, `b` — ...`).
fn layer_order(lib: &str) -> BTreeMap<String, usize> {
    let mut out = BTreeMap::new();
    for line in lib.lines() {
        let Some(item) = line.strip_prefix("//! ") else { continue };
        let Some((num, rest)) = item.split_once(". ") else { continue };
        let Ok(layer) = num.parse::<usize>() else { continue };
        let names = rest.split(" — ").next().unwrap_or("");
        for name in names.split(',') {
            out.insert(name.trim().trim_matches('`').to_string(), layer);
        }
    }
    out
}

/// The top-level module a file under `src/` belongs to (`sim` for `src/sim/model.rs`), or `None`
/// for the crate root and the binary.
fn module_of(src: &Path, file: &Path) -> Option<String> {
    let rel = file.strip_prefix(src).ok()?;
    let first = rel.components().next()?.as_os_str().to_str()?;
    let name = first.strip_suffix(".rs").unwrap_or(first);
    (!matches!(name, "lib" | "main" | "layers")).then(|| name.to_string())
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).expect("read src/") {
        let path = entry.expect("dir entry").path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// The modules named by `crate::NAME` in the code of `text` (comments skipped), with their line numbers.
fn crate_paths(text: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let code = line.split("//").next().unwrap_or("");
        let mut rest = code;
        while let Some(at) = rest.find("crate::") {
            let tail = &rest[at + "crate::".len()..];
            let name: String = tail.chars().take_while(|c| c.is_ascii_alphanumeric() || *c == '_').collect();
            // `crate::{a, b}` groups are not used in this crate; a path names one module.
            if !name.is_empty() {
                out.push((i + 1, name));
            }
            rest = tail;
        }
    }
    out
}

#[test]
fn imports_go_down() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let src = root.join("src");
    let lib = std::fs::read_to_string(src.join("lib.rs")).expect("src/lib.rs");
    let layers = layer_order(&lib);
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    files.sort();
    let mut wrong = Vec::new();
    for file in &files {
        let Some(module) = module_of(&src, file) else { continue };
        let Some(&own) = layers.get(&module) else {
            wrong.push(format!(
                "{}: module `{module}` is missing from the crate doc's layers",
                file.display()
            ));
            continue;
        };
        let text = std::fs::read_to_string(file).expect("source file");
        for (line, used) in crate_paths(&text) {
            if used == module {
                continue;
            }
            match layers.get(&used) {
                Some(&l) if l < own => {}
                Some(&l) => wrong.push(format!(
                    "{}:{line}: `{module}` (layer {own}) uses `crate::{used}` (layer {l}): imports must go down",
                    file.strip_prefix(root).unwrap_or(file).display()
                )),
                None => wrong.push(format!(
                    "{}:{line}: `crate::{used}` is not a module of the crate doc's layers",
                    file.strip_prefix(root).unwrap_or(file).display()
                )),
            }
        }
    }
    assert!(wrong.is_empty(), "layer violations:\n{}", wrong.join("\n"));
}

#[test]
fn the_checker_sees_an_upward_import() {
    let layers = layer_order("//! 1. `dsl` — x\n//! 2. `sim`, `audit` — y\n");
    assert_eq!(layers["dsl"], 1);
    assert_eq!(layers["audit"], 2);
    let found = crate_paths("use crate::sim::Model; // crate::rl in a comment\nlet x = crate::dsl::f();");
    assert_eq!(found, vec![(1, "sim".to_string()), (2, "dsl".to_string())]);
}
