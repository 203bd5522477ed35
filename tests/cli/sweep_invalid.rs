//! Every file under tests/invalid_sweeps/ is rejected with its pinned, located diagnostic (file:line:column,
//! the source line with a caret, what was expected), by the library and by `mrs sweep` with exit code 2.

#[test]
fn every_invalid_sweep_has_its_pinned_diagnostic() {
    let files = crate::support::ron_files(&crate::support::root().join("tests/invalid_sweeps"));
    assert!(files.len() >= 15, "only {} cases", files.len());
    for path in files {
        let rel = path.strip_prefix(crate::support::root()).unwrap();
        let err = match mrs::sweep::parse(rel) {
            Ok(_) => panic!("{} was accepted", path.display()),
            Err(e) => e,
        };
        assert!(err.location.is_some(), "{}: error has no location: {}", path.display(), err.message);
        let name = path.file_stem().unwrap().to_string_lossy().into_owned();
        crate::support::assert_snapshot(
            &format!("invalid_sweep__{name}"),
            &crate::support::render_user_error(&err),
        );
    }
}

/// The command line says the same, with exit code 2 and no panic, before anything runs or is written.
#[test]
fn mrs_sweep_exits_2_on_a_bad_file() {
    let out = tempfile::tempdir().unwrap();
    let dir = out.path().join("never");
    for case in ["unknown_config_field", "config_value_wrong_type", "syntax_error"] {
        let file = format!("tests/invalid_sweeps/{case}.ron");
        for on in ["local", "slurm"] {
            let (code, stderr) = crate::support::code_and_stderr(&[
                "sweep",
                &file,
                "--on",
                on,
                "--out",
                dir.to_str().unwrap(),
            ]);
            assert_eq!(code, 2, "{case} --on {on}: {stderr}");
            assert!(stderr.contains(&format!("{file}:")), "{case}: not located: {stderr}");
            assert!(!stderr.contains("panicked"), "{stderr}");
        }
    }
    assert!(!dir.exists(), "a rejected sweep wrote its directory");
}
