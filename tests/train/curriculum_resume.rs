//! A killed curriculum resumes: finished stages are skipped, the stage that was running continues from
//! its checkpoint, and the run ends with every stage done and the report written, every stage's
//! checkpoint and metrics equal to those of the same curriculum never killed, trained with its chains
//! side by side (`jobs: 2`): neither a kill nor parallel chains change a bit.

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
    best_response: Steps(200),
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

    // First run, one chain at a time: the baseline's chain is queued first and completes (the baseline and
    // its best response, 200 steps each); then stage 1 (200 steps) completes, and stage 2 is "killed" at
    // 300 of its 600 env steps (the abort applies to each run's own steps; checkpoints every 100).
    opts.abort_after_steps = Some(300);
    let err = run::run(&resolved, &opts).unwrap_err();
    assert!(format!("{err:#}").contains("before its budget"), "{err:#}");
    assert!(s1.join(run::STAGE_DONE).exists());
    assert!(!s2.join(run::STAGE_DONE).exists(), "an aborted stage must not count as finished");
    assert!(s2.join(mrs::run::CHECKPOINT).exists(), "the killed stage left a checkpoint");
    let metrics1 = std::fs::read_to_string(s1.join(mrs::run::METRICS)).unwrap();
    let killed_at = mrs::rl::Policy::load(&s2, tch::Device::Cpu).unwrap().meta.env_steps;
    assert!(killed_at > 0 && killed_at < 600, "{killed_at}");

    let base = mrs::report::stage_dir(&run_dir, 3, "baseline");
    let base_br = mrs::report::stage_dir(&run_dir, 3, &mrs::run::curriculum::best_response_name("baseline"));
    assert!(base.join(run::STAGE_DONE).exists() && base_br.join(run::STAGE_DONE).exists());
    let metrics_base = std::fs::read_to_string(base.join(mrs::run::METRICS)).unwrap();

    // Second run: no abort. Finished runs are skipped (stage 1's and the baseline's metrics untouched),
    // the rest resume.
    opts.abort_after_steps = None;
    run::run(&resolved, &opts).unwrap();
    assert_eq!(std::fs::read_to_string(s1.join(mrs::run::METRICS)).unwrap(), metrics1, "stage 1 re-ran");
    assert_eq!(
        std::fs::read_to_string(base.join(mrs::run::METRICS)).unwrap(),
        metrics_base,
        "baseline re-ran"
    );
    for dir in [&s1, &s2, &mrs::report::stage_dir(&run_dir, 3, "baseline")] {
        assert!(dir.join(run::STAGE_DONE).exists(), "{} not done", dir.display());
    }
    let p2 = mrs::rl::Policy::load(&s2, tch::Device::Cpu).unwrap();
    assert!(p2.meta.env_steps >= 600, "stage 2 reached its budget after resuming: {}", p2.meta.env_steps);
    let records = mrs::report::read_records(&s2.join(mrs::run::METRICS)).unwrap();
    let episodes: Vec<u64> = records.iter().map(|r| r.episode).collect();
    assert_eq!(episodes, (1..=episodes.len() as u64).collect::<Vec<_>>(), "no episode counted twice");
    assert!(run_dir.join("report.md").exists());
    // Both arms' final runs played the evaluation rounds against the scripted opponents too (eval_rounds
    // of the file, 2), kept beside stage.json; the killed stage 2 wrote them when it finished.
    let scripted = |d: &Path| mrs::report::read_records(&d.join(mrs::report::EVAL_SCRIPTED)).unwrap();
    for dir in [&s2, &base] {
        assert_eq!(scripted(dir).len(), 2, "{}: eval_scripted.jsonl", dir.display());
    }
    assert!(!s1.join(mrs::report::EVAL_SCRIPTED).exists(), "stage 1 is not an arm's final run");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run_dir.join("report.json")).unwrap()).unwrap();
    for arm in ["scl", "straight"] {
        let rate = &json["seeds"][0][arm]["scripted_win_rate"];
        assert!(rate["rate"].as_f64().is_some_and(|r| (0.0..=1.0).contains(&r)), "{arm}: {rate}");
    }

    // Exact: every stage ends as in a curriculum never killed (all tensors; metrics but wall seconds),
    // whose stages and baseline (two chains) trained side by side.
    let straight = tmp.path().join("straight");
    let mut parallel = run::Options::new(straight.clone());
    parallel.jobs = 2;
    run::run(&resolved, &parallel).unwrap();
    let br = mrs::run::curriculum::best_response_name;
    for stage in ["1-scenario1".into(), "2-iras".into(), "baseline".into(), br("2-iras"), br("baseline")] {
        let stage = stage.as_str();
        let (a, b) =
            (mrs::report::stage_dir(&run_dir, 3, stage), mrs::report::stage_dir(&straight, 3, stage));
        let tensors = |d: &Path| {
            let mut v: Vec<_> =
                mrs::run::read_checkpoint(&d.join(mrs::run::CHECKPOINT)).unwrap().into_iter().collect();
            v.retain(|(k, _)| k != "meta");
            v.sort_by(|x, y| x.0.cmp(&y.0));
            v
        };
        let (ta, tb) = (tensors(&a), tensors(&b));
        assert_eq!(ta.len(), tb.len(), "{stage}");
        for ((na, x), (nb, y)) in ta.iter().zip(&tb) {
            assert!(na == nb && x.equal(y), "{stage}: tensor `{na}` differs from the unkilled curriculum");
        }
        let metrics = |d: &Path| {
            let mut r = mrs::report::read_records(&d.join(mrs::run::METRICS)).unwrap();
            r.iter_mut().for_each(|x| x.wall_s = 0.0);
            r
        };
        assert_eq!(metrics(&a), metrics(&b), "{stage}: metrics differ from the unkilled curriculum");
    }
    for stage in ["2-iras", "baseline"] {
        let (a, b) =
            (mrs::report::stage_dir(&run_dir, 3, stage), mrs::report::stage_dir(&straight, 3, stage));
        assert_eq!(scripted(&a), scripted(&b), "{stage}: rounds against the scripted opponents differ");
    }
}
