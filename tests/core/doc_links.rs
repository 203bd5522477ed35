//! Every relative link and image in README.md and docs/ resolves to a file of the repository.

use std::path::{Path, PathBuf};

/// The markdown files the repository ships: README.md and every `.md` under docs/.
fn markdown_files(root: &Path) -> Vec<PathBuf> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                walk(&path, out);
            } else if path.extension().is_some_and(|e| e == "md") {
                out.push(path);
            }
        }
    }
    let mut out = vec![root.join("README.md")];
    walk(&root.join("docs"), &mut out);
    out
}

/// The targets of inline links and images, `[text](target)` and `![alt](target)`, outside code spans and
/// fenced code blocks.
fn link_targets(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut fenced = false;
    for line in text.lines() {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
            continue;
        }
        if fenced {
            continue;
        }
        // Drop code spans so `a](b)` inside backticks is not a link.
        let plain: String = line.split('`').step_by(2).collect::<Vec<_>>().join(" ");
        let mut rest = plain.as_str();
        while let Some(at) = rest.find("](") {
            let tail = &rest[at + 2..];
            let end = tail.find(')').unwrap_or(tail.len());
            out.push(tail[..end].trim().to_string());
            rest = &tail[end..];
        }
    }
    out
}

/// Whether `target` names something outside the repository or only an anchor.
fn external(target: &str) -> bool {
    target.is_empty() || target.starts_with('#') || target.contains("://") || target.starts_with("mailto:")
}

#[test]
fn parser_finds_links_and_images_but_not_code() {
    let text = "see [a](docs/A.md#x) and ![p](p.svg)\n`[no](code.md)`\n```\n[no](fenced.md)\n```\n[w](https://e.org)";
    assert_eq!(link_targets(text), vec!["docs/A.md#x", "p.svg", "https://e.org"]);
    assert!(external("https://e.org") && external("#top") && !external("docs/A.md"));
}

#[test]
fn every_relative_link_in_readme_and_docs_resolves() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut broken = Vec::new();
    let mut checked = 0;
    for file in markdown_files(root) {
        let text = std::fs::read_to_string(&file).unwrap();
        for target in link_targets(&text) {
            if external(&target) {
                continue;
            }
            let path = target.split('#').next().unwrap();
            checked += 1;
            if !file.parent().unwrap().join(path).exists() {
                broken.push(format!("{}: {target}", file.strip_prefix(root).unwrap().display()));
            }
        }
    }
    assert!(checked > 10, "only {checked} links found: the parser is broken");
    assert!(broken.is_empty(), "links that resolve to nothing:\n{}", broken.join("\n"));
}
