//! Early advance: a stage whose `until` criterion must hold as soon as it can ends at its minimum
//! episodes (episodes finishing later in the same env step are not counted), one whose criterion cannot
//! hold trains its full budget, `stage.json` and report.md say which, and a curriculum killed after the
//! early stage's trainer stopped but before `stage.json` was written resumes without training it again.

use mrs::curriculum::{self, run};
use std::path::Path;

fn curriculum_text(root: &Path) -> String {
    let s = |name: &str| root.join("scenarios").join(name).display().to_string();
    format!(
        r#"Curriculum(
    stages: [
        // Any return passes: the stage ends after episode 5 of 40 (its minimum; smoothing 3 ≤ 5).
        (scenario: "{}", budget: Episodes(40), replay: 300,
         until: (metric: "return", threshold: -1e9, min_episodes: 5, smoothing: 3)),
        // No return reaches 1e9: the stage trains its whole budget of 6 episodes.
        (scenario: "{}", budget: Episodes(6), replay: 300,
         until: (metric: "return", threshold: 1e9, min_episodes: 1, smoothing: 1)),
    ],
    baseline: None,
    seeds: [5],
    eval_rounds: 2,
    trainer: (batch_size: 32, learning_starts: 64, update_every: 50, num_envs: 4, hidden: [8],
              checkpoint_every: 100),
)"#,
        s("scenario1.ron"),
        s("iras.ron")
    )
}

fn episodes(dir: &Path) -> Vec<u64> {
    mrs::run::read_metrics(dir).unwrap().iter().map(|r| r.episode).collect()
}

fn stage_done(dir: &Path) -> run::StageDone {
    mrs::report::StageDone::read(dir).unwrap().expect("stage.json")
}

#[test]
fn a_met_criterion_ends_the_stage_at_its_minimum_and_an_unmet_one_runs_the_budget() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("early.ron");
    std::fs::write(&file, curriculum_text(root)).unwrap();
    let resolved = curriculum::check(&file).unwrap();
    let run_dir = tmp.path().join("run");
    let opts = run::Options::new(run_dir.clone());
    run::run(&resolved, &opts).unwrap();
    let s1 = mrs::report::stage_dir(&run_dir, 5, "1-scenario1");
    let s2 = mrs::report::stage_dir(&run_dir, 5, "2-iras");

    // Stage 1: exactly its 5 minimum episodes, although 4 environments finish episodes together.
    assert_eq!(episodes(&s1), [1, 2, 3, 4, 5]);
    let done1 = stage_done(&s1);
    let last = mrs::run::read_metrics(&s1).unwrap().pop().unwrap();
    let early = done1.advanced_early.expect("stage 1 advanced early");
    assert_eq!((early.episode, early.env_steps), (5, last.env_steps));
    assert_eq!((done1.episodes, done1.env_steps), (5, last.env_steps));
    let p1 = mrs::rl::Policy::load(&s1, tch::Device::Cpu).unwrap();
    assert_eq!(p1.meta.episodes, 5, "the final checkpoint is the early stop's");
    assert!(last.env_steps < 40 * 100, "stage 1 stopped long before its budget");

    // Stage 2: the criterion never holds, so the whole budget.
    assert_eq!(episodes(&s2), [1, 2, 3, 4, 5, 6]);
    assert_eq!(stage_done(&s2).advanced_early, None);

    let md = std::fs::read_to_string(run_dir.join("report.md")).unwrap();
    let row1 = md.lines().find(|l| l.starts_with("| 1-scenario1 |")).expect("stage 1 row");
    assert!(
        row1.contains(&format!("seed 5: at episode 5 (env step {}, ", last.env_steps)),
        "stage 1 row: {row1}"
    );
    let row2 = md.lines().find(|l| l.starts_with("| 2-iras |")).expect("stage 2 row");
    assert!(row2.contains("seed 5: full budget"), "stage 2 row: {row2}");
    assert!(md.contains("not carried over"), "{md}");

    // Killed after stage 1's trainer stopped but before stage.json was written: resuming does not train
    // stage 1 again (its checkpoint's records already meet the criterion), then stage 2 runs afresh.
    let metrics1 = std::fs::read_to_string(s1.join(mrs::run::METRICS)).unwrap();
    std::fs::remove_file(s1.join(run::STAGE_DONE)).unwrap();
    std::fs::remove_dir_all(&s2).unwrap();
    run::run(&resolved, &opts).unwrap();
    assert_eq!(
        std::fs::read_to_string(s1.join(mrs::run::METRICS)).unwrap(),
        metrics1,
        "stage 1 trained again"
    );
    assert_eq!(stage_done(&s1).advanced_early, Some(early));
    assert_eq!(mrs::rl::Policy::load(&s1, tch::Device::Cpu).unwrap().meta.episodes, 5);
    assert_eq!(episodes(&s2), [1, 2, 3, 4, 5, 6]);

    // A finished curriculum resumed again re-runs nothing.
    let metrics2 = std::fs::read_to_string(s2.join(mrs::run::METRICS)).unwrap();
    run::run(&resolved, &opts).unwrap();
    assert_eq!(std::fs::read_to_string(s1.join(mrs::run::METRICS)).unwrap(), metrics1);
    assert_eq!(std::fs::read_to_string(s2.join(mrs::run::METRICS)).unwrap(), metrics2);
}
