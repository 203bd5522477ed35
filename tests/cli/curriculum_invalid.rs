//! Every file under tests/invalid_curricula/ is rejected with its pinned, located diagnostic
//! (file:line:column, the source line with a caret, what was expected).

use std::path::Path;

#[test]
fn every_invalid_curriculum_has_its_pinned_diagnostic() {
    let files = crate::support::ron_files(Path::new("tests/invalid_curricula"));
    assert!(files.len() >= 15, "only {} cases", files.len());
    for path in files {
        let err = match mrs::curriculum::check(Path::new(&path)) {
            Ok(_) => panic!("{} was accepted", path.display()),
            Err(e) => e,
        };
        assert!(err.location.is_some(), "{}: error has no location: {}", path.display(), err.message);
        let name = path.file_stem().unwrap().to_string_lossy().into_owned();
        let cwd = regex_lite_escape(&std::env::current_dir().unwrap().display().to_string());
        let mut settings = crate::support::snapshot_settings();
        settings.add_filter(&cwd, "[ROOT]");
        settings.bind(|| {
            insta::assert_snapshot!(
                format!("invalid_curriculum__{name}"),
                crate::support::render_user_error(&err)
            )
        });
    }
}

/// A literal string as a regex.
fn regex_lite_escape(s: &str) -> String {
    s.chars().flat_map(|c| if "\\.+*?()|[]{}^$".contains(c) { vec!['\\', c] } else { vec![c] }).collect()
}

/// A misspelt field of a curriculum file, and of its trainer overrides, gets the same "did you mean"
/// as every other file `mrs` reads.
#[test]
fn misspelt_fields_get_a_suggestion() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = crate::support::scenario("scenario1").display().to_string();
    let cases = [
        (
            format!(
                r#"Curriculum(name: "t", stages: [(scenario: "{scenario}", bugdet: Episodes(10), replay: 500)], seeds: [1], eval_rounds: 1)"#
            ),
            "did you mean `budget`?",
        ),
        (
            format!(
                r#"Curriculum(name: "t", stages: [(scenario: "{scenario}", budget: Episodes(10), replay: 500, trainer: (gamam: 0.9))], seeds: [1], eval_rounds: 1)"#
            ),
            "did you mean `gamma`?",
        ),
    ];
    for (k, (text, expected)) in cases.iter().enumerate() {
        let path = dir.path().join(format!("typo{k}.ron"));
        std::fs::write(&path, text).unwrap();
        let err = match mrs::curriculum::check(&path) {
            Ok(r) => {
                match mrs::curriculum::run::stage_config(&r, &r.curriculum.stages[0], &Default::default()) {
                    Ok(_) => panic!("case {k} was accepted"),
                    Err(e) => e,
                }
            }
            Err(e) => e,
        };
        assert!(
            err.help.as_deref().is_some_and(|h| h.contains(expected)),
            "case {k}: {}",
            crate::support::render_user_error(&err)
        );
    }
}
