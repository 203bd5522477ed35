//! The scenario file of a run, as `mrs eval`, `mrs render` and `mrs train --resume` find it: `job.json`
//! keeps it absolute, so they work from any directory; a relative path (older runs) is tried from the
//! current directory; a missing file exits 2 naming the path and `--scenario`; a file edited since the
//! run was trained is played with a warning on stderr.

use std::path::{Path, PathBuf};
use std::process::Output;

/// A tiny run: a few episodes of scenario 1 on two environments, nothing to learn.
const TINY: &[&str] = &["--episodes", "3", "--num-envs", "2", "--torch-threads", "1", "--quiet"];

/// What `mrs` prints when the scenario file differs from the run's `scenario.json`.
const CHANGED: &str = "scenario file changed since the run was trained";

/// `mrs ARGS` run from `cwd`.
fn mrs_in(cwd: &Path, args: &[&str]) -> Output {
    crate::support::mrs().current_dir(cwd).args(args).output().expect("run mrs")
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).to_string()
}

fn s(p: &Path) -> String {
    p.display().to_string()
}

/// `work/scenarios/s.ron` (a copy of scenario 1) and a run trained on it from `work` with the relative
/// path `scenarios/s.ron` (and the relative `--out run`); returns `work`, the scenario file and the run.
fn tiny_run(tmp: &Path) -> (PathBuf, PathBuf, PathBuf) {
    let work = tmp.join("work");
    std::fs::create_dir_all(work.join("scenarios")).unwrap();
    let file = work.join("scenarios/s.ron");
    std::fs::copy(crate::support::scenario("scenario1"), &file).unwrap();
    let out = mrs_in(&work, &[&["train", "scenarios/s.ron", "--out", "run"], TINY].concat());
    assert!(out.status.success(), "{}", stderr(&out));
    (work.clone(), file, work.join("run"))
}

/// `mrs eval RUN --rounds 2` from `cwd` (JSON), with `extra` flags.
fn eval(cwd: &Path, run: &Path, extra: &[&str]) -> Output {
    let run = s(run);
    mrs_in(
        cwd,
        &[&["eval", &run, "--rounds", "2", "--num-envs", "2", "--format", "json", "--quiet"], extra].concat(),
    )
}

/// `mrs render RUN -o OUT` from `cwd`, with `extra` flags.
fn render(cwd: &Path, run: &Path, out: &Path, extra: &[&str]) -> Output {
    mrs_in(cwd, &[&["render", &s(run), "-o", &s(out), "--quiet"], extra].concat())
}

/// Scenario 1 with another horizon.
fn edit_horizon(file: &Path) {
    let text = std::fs::read_to_string(file).unwrap();
    assert!(text.contains("horizon: 100,"));
    std::fs::write(file, text.replacen("horizon: 100,", "horizon: 90,", 1)).unwrap();
}

/// A run trained with a relative scenario path records it absolute, and eval, render and resume run
/// from a directory where that relative path means nothing; an older run's relative path is tried from
/// the current directory, and a missing one exits 2 until `--scenario` names the file.
#[test]
fn eval_render_and_resume_from_another_directory() {
    let tmp = tempfile::tempdir().unwrap();
    let (work, file, run) = tiny_run(tmp.path());
    let job = mrs::rl::read_job_record(&run).unwrap();
    assert_eq!(job.scenario_path, file.canonicalize().unwrap(), "job.json keeps the scenario absolute");
    let elsewhere = tmp.path().join("elsewhere");
    std::fs::create_dir_all(&elsewhere).unwrap();

    let out = eval(&elsewhere, &run, &[]);
    assert!(out.status.success(), "{}", stderr(&out));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["rounds"], 2, "{report:#}");
    assert_eq!(report["scenario"], "s");
    assert!(!stderr(&out).contains(CHANGED), "an unchanged file warns of nothing: {}", stderr(&out));
    let picture = elsewhere.join("episode.svg");
    let out = render(&elsewhere, &run, &picture, &[]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(std::fs::read_to_string(&picture).unwrap().contains("trained policy of run"));
    let out = mrs_in(&elsewhere, &["train", "--resume", &s(&run), "--episodes", "4", "--quiet"]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(!stderr(&out).contains(CHANGED), "{}", stderr(&out));
    assert_eq!(mrs::run::read_metrics(&run).unwrap().len(), 4, "the resumed run went on to 4 episodes");

    // A run from before job.json kept absolute paths: the path as it was given.
    let job_file = run.join(mrs::run::JOB);
    let mut json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&job_file).unwrap()).unwrap();
    json["scenario_path"] = "scenarios/s.ron".into();
    std::fs::write(&job_file, serde_json::to_string_pretty(&json).unwrap()).unwrap();
    let out = eval(&work, &run, &[]);
    assert!(out.status.success(), "from the directory it started in: {}", stderr(&out));
    for out in [eval(&elsewhere, &run, &[]), render(&elsewhere, &run, &elsewhere.join("x.svg"), &[])] {
        assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
        let err = stderr(&out);
        assert!(err.contains("scenarios/s.ron") && err.contains("--scenario FILE"), "{err}");
        assert!(err.contains("relative to the current directory"), "{err}");
    }
    assert!(!elsewhere.join("x.svg").exists());
    let out = eval(&elsewhere, &run, &["--scenario", &s(&file)]);
    assert!(out.status.success(), "{}", stderr(&out));
    let out = render(&elsewhere, &run, &elsewhere.join("y.svg"), &["--scenario", &s(&file)]);
    assert!(out.status.success(), "{}", stderr(&out));
    // Another file at the same relative path is not the run's scenario: played, with a warning.
    std::fs::create_dir_all(elsewhere.join("scenarios")).unwrap();
    std::fs::copy(&file, elsewhere.join("scenarios/s.ron")).unwrap();
    edit_horizon(&elsewhere.join("scenarios/s.ron"));
    let out = eval(&elsewhere, &run, &[]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(stderr(&out).contains(CHANGED), "{}", stderr(&out));
}

/// The run's scenario file is gone: eval, render and resume exit 2 naming the run, the path and
/// `--scenario FILE` (no panic, nothing written); with `--scenario` they go on.
#[test]
fn missing_scenario_file_exits_2_naming_the_path_and_scenario_flag() {
    let tmp = tempfile::tempdir().unwrap();
    let (work, file, run) = tiny_run(tmp.path());
    let recorded = file.canonicalize().unwrap();
    std::fs::remove_file(&file).unwrap();
    let picture = tmp.path().join("e.svg");
    let resume = |extra: &[&str]| {
        mrs_in(tmp.path(), &[&["train", "--resume", &s(&run), "--episodes", "4", "--quiet"], extra].concat())
    };
    for out in [eval(tmp.path(), &run, &[]), render(tmp.path(), &run, &picture, &[]), resume(&[])] {
        assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
        let err = stderr(&out);
        assert!(err.contains(&s(&run)), "names the run: {err}");
        assert!(err.contains(&s(&recorded)), "names the missing file: {err}");
        assert!(err.contains("--scenario FILE"), "{err}");
        assert!(!err.contains("panicked"), "{err}");
    }
    assert!(!picture.exists());
    assert_eq!(mrs::run::read_metrics(&run).unwrap().len(), 3, "the refused resume trained nothing");
    let other = s(&crate::support::scenario("scenario1"));
    let out = eval(&work, &run, &["--scenario", &other]);
    assert!(out.status.success(), "{}", stderr(&out));
    let out = render(&work, &run, &picture, &["--scenario", &other]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(picture.exists());
    let out = resume(&["--scenario", &other]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert_eq!(mrs::run::read_metrics(&run).unwrap().len(), 4);
    // `--scenario` belongs to a run's episode: with a scenario file it is refused, not ignored.
    let out =
        mrs_in(tmp.path(), &["render", &other, "--scenario", &other, "-o", &s(&tmp.path().join("l.svg"))]);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("--scenario"), "{}", stderr(&out));
}

/// The scenario file edited after training: eval, render and resume play it as it is now and say on
/// stderr what changed (the field and both values); without the run's `scenario.json` nothing is
/// compared.
#[test]
fn an_edited_scenario_file_is_played_with_a_warning() {
    let tmp = tempfile::tempdir().unwrap();
    let (work, file, run) = tiny_run(tmp.path());
    edit_horizon(&file);
    let picture = tmp.path().join("e.svg");
    let outs = [
        eval(&work, &run, &[]),
        render(&work, &run, &picture, &[]),
        mrs_in(&work, &["train", "--resume", &s(&run), "--episodes", "4", "--quiet"]),
    ];
    for out in outs {
        assert!(out.status.success(), "{}", stderr(&out));
        let err = stderr(&out);
        assert!(err.contains(&format!("warning: {CHANGED}")), "{err}");
        assert!(err.contains("`world.horizon`: 100 in the run, 90 now"), "{err}");
        assert!(err.contains(&s(&file.canonicalize().unwrap())), "{err}");
    }
    assert!(picture.exists());
    // A scenario named on purpose is not the run's own file: nothing to compare it with.
    let out = eval(&work, &run, &["--scenario", &s(&file)]);
    assert!(out.status.success() && !stderr(&out).contains(CHANGED), "{}", stderr(&out));
    std::fs::remove_file(run.join(mrs::run::SCENARIO)).unwrap();
    let out = eval(&work, &run, &[]);
    assert!(out.status.success() && !stderr(&out).contains(CHANGED), "{}", stderr(&out));
}

/// Every shipped scenario compares equal to the `scenario.json` a run of it writes (no spurious warning:
/// floats, obstacles, expressions read back the same), a changed value or a removed area is found by its
/// field, and a field missing from an older `scenario.json` is not a change.
#[test]
fn shipped_scenarios_match_their_own_scenario_json() {
    let tmp = tempfile::tempdir().unwrap();
    let files = crate::support::ron_files(&crate::support::root().join("scenarios"));
    assert!(files.len() >= 4);
    for file in files {
        let scenario = mrs::scenario::load(&file).unwrap();
        // As the trainer writes it when a run starts.
        let written = serde_json::to_string_pretty(&scenario).unwrap();
        std::fs::write(tmp.path().join(mrs::run::SCENARIO), &written).unwrap();
        let change = mrs::run::record::scenario_change(tmp.path(), &scenario).unwrap();
        assert_eq!(change, None, "{}", file.display());
        let mut edited = scenario.clone();
        edited.world.dt *= 2.0;
        let change = mrs::run::record::scenario_change(tmp.path(), &edited).unwrap().expect("a difference");
        assert!(change.starts_with("`world.dt`: "), "{}: {change}", file.display());
        let mut fewer = scenario.clone();
        let areas = fewer.areas.len();
        fewer.areas.pop();
        let change = mrs::run::record::scenario_change(tmp.path(), &fewer).unwrap().expect("a difference");
        assert_eq!(
            change,
            format!("`areas`: {areas} items in the run, {} items now", areas - 1),
            "{}",
            file.display()
        );
        // A field an older `mrs` did not write is not a change.
        let mut older: serde_json::Value = serde_json::from_str(&written).unwrap();
        older.as_object_mut().unwrap().remove("constants").expect("a top-level field");
        std::fs::write(tmp.path().join(mrs::run::SCENARIO), older.to_string()).unwrap();
        assert_eq!(mrs::run::record::scenario_change(tmp.path(), &scenario).unwrap(), None);
    }
}

/// With `--scenario` and every side scripted, `mrs eval` needs no run directory at all (`-` names
/// none): the Python package's check of its outcomes against `mrs eval` plays it this way.
#[test]
fn eval_of_scripted_sides_needs_no_run() {
    let tmp = tempfile::tempdir().unwrap();
    let file = s(&crate::support::scenario("scenario1"));
    let args = ["eval", "-", "--scenario", &file, "--predators", "scripted", "--opponents", "scripted"];
    let out =
        mrs_in(tmp.path(), &[&args[..], &["--rounds", "4", "--num-envs", "2", "--format", "json"]].concat());
    assert!(out.status.success(), "{}", stderr(&out));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["rounds"], 4, "{report:#}");
    // Without `--scenario` there is no run to take one from: a user error, not a panic.
    let out = mrs_in(tmp.path(), &["eval", "-", "--predators", "scripted", "--opponents", "scripted"]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(stderr(&out).contains("not a run directory"), "{}", stderr(&out));
}
