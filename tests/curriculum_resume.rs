//! A killed curriculum resumes: finished stages are skipped, the stage that was running continues from
//! its checkpoint, and the run ends with every stage done and the report written.

use mrs::curriculum::{self, run};
use std::path::Path;

#[test]
fn killed_curriculum_skips_finished_stages_and_resumes_the_running_one() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let tmp = tempfile::tempdir().unwrap();
    let s = |name: &str| root.join("scenarios").join(name).display().to_string();
    let text = format!(
        r#"Curriculum(
    stages: [
        (scenario: "{}", budget: Steps(200), replay: 300),
        (scenario: "{}", budget: Steps(600), replay: 300),
    ],
    baseline: (budget: Steps(200)),
    seeds: [3],
    eval_rounds: 2,
    trainer: (batch_size: 32, learning_starts: 64, update_every: 50, num_envs: 2, hidden: [8],
              checkpoint_every: 100),
)"#,
        s("scenario1.ron"),
        s("iras.ron")
    );
    let file = tmp.path().join("resume.ron");
    std::fs::write(&file, text).unwrap();
    let resolved = curriculum::check(&file).unwrap();
    let run_dir = tmp.path().join("run");
    let mut opts = run::Options::new(run_dir.clone());
    let s1 = mrs::report::stage_dir(&run_dir, 3, "1-scenario1");
    let s2 = mrs::report::stage_dir(&run_dir, 3, "2-iras");

    // First run: stage 1 (200 steps) completes, then stage 2 is "killed" at 300 of its 600 env steps
    // (the abort applies to each stage's own steps; checkpoints every 100).
    opts.abort_after_steps = Some(300);
    let err = run::run(&resolved, &opts).unwrap_err();
    assert!(format!("{err:#}").contains("before its budget"), "{err:#}");
    assert!(s1.join(run::STAGE_DONE).exists());
    assert!(!s2.join(run::STAGE_DONE).exists(), "an aborted stage must not count as finished");
    assert!(s2.join(mrs::run::CHECKPOINT).exists(), "the killed stage left a checkpoint");
    let metrics1 = std::fs::read_to_string(s1.join(mrs::run::METRICS)).unwrap();
    let killed_at = mrs::rl::Policy::load(&s2, tch::Device::Cpu).unwrap().meta.env_steps;
    assert!(killed_at > 0 && killed_at < 600, "{killed_at}");

    // Second run: no abort. Finished stages are skipped (stage 1's metrics untouched), the rest resume.
    opts.abort_after_steps = None;
    run::run(&resolved, &opts).unwrap();
    assert_eq!(std::fs::read_to_string(s1.join(mrs::run::METRICS)).unwrap(), metrics1, "stage 1 re-ran");
    for dir in [&s1, &s2, &mrs::report::stage_dir(&run_dir, 3, "baseline")] {
        assert!(dir.join(run::STAGE_DONE).exists(), "{} not done", dir.display());
    }
    let p2 = mrs::rl::Policy::load(&s2, tch::Device::Cpu).unwrap();
    assert!(p2.meta.env_steps >= 600, "stage 2 reached its budget after resuming: {}", p2.meta.env_steps);
    let records = mrs::report::read_records(&s2.join(mrs::run::METRICS)).unwrap();
    let episodes: Vec<u64> = records.iter().map(|r| r.episode).collect();
    assert_eq!(episodes, (1..=episodes.len() as u64).collect::<Vec<_>>(), "no episode counted twice");
    assert!(run_dir.join("report.md").exists());
}
