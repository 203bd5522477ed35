//! `mrs train` / `mrs eval` as a user runs them, on scenario 1 with a tiny budget: a run directory, a
//! real kill (SIGKILL) and `--resume`, evaluation JSON with Wilson intervals, and bad input → exit 2.

use std::path::PathBuf;
use std::process::Command;
use std::time::{Duration, Instant};

const FAST: &[&str] = &[
    "--learning-starts",
    "512",
    "--batch-size",
    "128",
    "--torch-threads",
    "1",
    "--num-envs",
    "8",
    "--checkpoint-every",
    "800",
];

fn mrs() -> Command {
    Command::new(env!("CARGO_BIN_EXE_mrs"))
}

fn runs_root(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("mrs-rl-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn train_kill_resume_eval() {
    let root = runs_root("kill");
    let scenario = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/scenario1.ron");
    let mut child = mrs()
        .args(["train", scenario, "--steps", "1000000", "--seed", "3", "--policy", "prey=scripted", "--runs"])
        .arg(&root)
        .args(FAST)
        .spawn()
        .unwrap();
    // Kill it for real once it has written a checkpoint and some more steps.
    let start = Instant::now();
    let run = loop {
        if let Ok(mut dirs) = std::fs::read_dir(&root)
            && let Some(Ok(d)) = dirs.next()
            && d.path().join("checkpoint.safetensors").exists()
        {
            break d.path();
        }
        assert!(start.elapsed() < Duration::from_secs(120), "no checkpoint written");
        std::thread::sleep(Duration::from_millis(50));
    };
    std::thread::sleep(Duration::from_millis(300));
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(run.file_name().unwrap().to_string_lossy().starts_with("scenario1__maddpg__3__"));
    for f in ["config.ron", "scenario.json", "job.json"] {
        assert!(run.join(f).exists(), "{f} missing");
    }

    // Resume to 2000 steps past the last checkpoint the killed run left (however far it got: the machine's
    // speed decides that), a multiple of the 8 environments.
    let killed_at = mrs::rl::Policy::load(&run, tch::Device::Cpu).unwrap().meta.env_steps;
    let target = killed_at + 2000;
    let out =
        mrs().args(["train", "--resume"]).arg(&run).args(["--steps", &target.to_string()]).output().unwrap();
    assert!(out.status.success(), "resume failed: {}", String::from_utf8_lossy(&out.stderr));
    let records = mrs::run::read_metrics(&run).unwrap();
    let episodes: Vec<u64> = records.iter().map(|r| r.episode).collect();
    assert_eq!(episodes, (1..=records.len() as u64).collect::<Vec<_>>(), "no lost or repeated episodes");
    assert!(records.last().unwrap().env_steps <= target);
    let meta = mrs::rl::Policy::load(&run, tch::Device::Cpu).unwrap().meta;
    assert_eq!(meta.env_steps, target);
    assert_eq!(meta.episodes, records.len() as u64);
    assert_eq!(meta.agents, ["predator#0", "predator#1", "predator#2", "predator#3", "prey#0"]);

    let out = mrs()
        .arg("eval")
        .arg(&run)
        .args(["--opponents", "scripted", "--rounds", "40", "--json"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["rounds"], 40);
    let count = |k: &str| report[k]["count"].as_u64().unwrap();
    assert_eq!(count("wins") + count("draws") + count("losses"), 40);
    let (lo, hi, rate) = (
        report["wins"]["lo"].as_f64().unwrap(),
        report["wins"]["hi"].as_f64().unwrap(),
        report["wins"]["rate"].as_f64().unwrap(),
    );
    assert!(lo <= rate && rate <= hi && hi <= 1.0);
}

#[test]
fn bad_input_exits_2() {
    let root = runs_root("bad");
    let scenario = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/scenario1.ron");
    let out =
        mrs().args(["train", scenario, "--policy", "wolf=random", "--runs"]).arg(&root).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("wolf"));
    let cfg = root.join("bad.ron");
    std::fs::create_dir_all(&root).unwrap();
    std::fs::write(&cfg, "(\n  gamma: 0.9,\n  gamam: 1,\n)\n").unwrap();
    let out =
        mrs().args(["train", scenario, "--config"]).arg(&cfg).arg("--runs").arg(&root).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bad.ron:3:"), "{err}");
    let out = mrs().args(["eval", "/nonexistent-run"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
}

/// `mrs eval RUN_DIR` plays the opponents the run trained against: a run trained against the scripted
/// prey is evaluated against the scripted prey, exactly as with `--opponents scripted`, while its own
/// predators act through its actors.
#[test]
fn eval_defaults_follow_the_run() {
    let root = runs_root("defaults");
    let scenario = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/scenario1.ron");
    let out = mrs()
        .args(["train", scenario, "--steps", "1600", "--seed", "5", "--policy", "prey=scripted", "--runs"])
        .arg(&root)
        .args(FAST)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let run = std::fs::read_dir(&root).unwrap().next().unwrap().unwrap().path();
    let eval = |extra: &[&str]| -> serde_json::Value {
        let out = mrs()
            .arg("eval")
            .arg(&run)
            .args(["--rounds", "24", "--envs", "8", "--json"])
            .args(extra)
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        serde_json::from_slice(&out.stdout).unwrap()
    };
    let default = eval(&[]);
    assert_eq!(default["roles"]["prey"], "scripted", "{default:#}");
    assert_eq!(default["roles"]["predator"], format!("actor of {}", run.display()));
    let scripted = eval(&["--opponents", "scripted"]);
    for k in ["wins", "draws", "losses", "outcomes"] {
        assert_eq!(default[k], scripted[k], "{k}: default opponents play as --opponents scripted");
    }
}
