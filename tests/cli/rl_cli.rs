//! `mrs train` / `mrs eval` as a user runs them, on scenario 1 with a tiny budget: a run directory, a
//! real kill (SIGKILL) and `--resume`, evaluation JSON with Wilson intervals, and bad input → exit 2.

use std::path::PathBuf;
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

use crate::support::mrs;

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
    // The run records what made it: version, commit (a git checkout here) and the command line.
    let job = mrs::rl::read_job_record(&run).unwrap();
    assert_eq!(job.mrs_version, env!("CARGO_PKG_VERSION"));
    let in_git = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/.git")).exists();
    assert!(!in_git || (job.git_commit.len() == 40 && job.git_commit.chars().all(|c| c.is_ascii_hexdigit())));
    assert_eq!(job.command[1..4], ["train", scenario, "--steps"]);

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
        .args(["--opponents", "scripted", "--rounds", "40", "--format", "json"])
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
    assert!(err.contains("bad.ron:3:") && err.contains("did you mean `gamma`?"), "{err}");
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

/// The tensors of a checkpoint by name, and its meta with the wall time (the one thing that depends on
/// the machine's speed) set to zero.
fn checkpoint_parts(dir: &std::path::Path) -> (Vec<(String, tch::Tensor)>, mrs::rl::CheckpointMeta) {
    let mut v: Vec<_> =
        mrs::run::read_checkpoint(&dir.join(mrs::run::CHECKPOINT)).unwrap().into_iter().collect();
    v.retain(|(k, _)| k != "meta");
    v.sort_by(|a, b| a.0.cmp(&b.0));
    let mut meta = mrs::rl::Policy::load(dir, tch::Device::Cpu).unwrap().meta;
    meta.wall_s = 0.0;
    (v, meta)
}

/// Every metrics line with its wall time set to zero.
fn metrics_without_wall(dir: &std::path::Path) -> Vec<mrs::run::EpisodeRecord> {
    let mut records = mrs::run::read_metrics(dir).unwrap();
    records.iter_mut().for_each(|r| r.wall_s = 0.0);
    records
}

/// Resume is exact: a run killed with SIGKILL at random moments several times and resumed each time
/// (from scratch when it died before its first checkpoint) ends with a checkpoint whose every tensor
/// (networks, targets, Adam state, replay buffer, environment states, pending transitions, episode
/// accumulators) and every metrics line equal those of an uninterrupted run with the same seed; only
/// the wall-clock seconds differ.
#[test]
fn random_kills_resume_bit_identical() {
    use rand::{Rng, SeedableRng};
    let root = runs_root("exact");
    std::fs::create_dir_all(&root).unwrap();
    let scenario = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/scenario1.ron");
    let config = root.join("tiny.ron");
    std::fs::write(
        &config,
        "(batch_size: 32, buffer_size: 600, learning_starts: 64, update_every: 8, num_envs: 4, hidden: [16], \
         checkpoint_every: 200, torch_threads: 1, stats_window: 20)",
    )
    .unwrap();
    let train = |dir: &std::path::Path| {
        let mut c = mrs();
        c.args([
            "train",
            scenario,
            "--steps",
            "6000",
            "--seed",
            "11",
            "--policy",
            "prey=scripted",
            "--config",
        ])
        .arg(&config)
        .arg("--run-dir")
        .arg(dir)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null());
        c
    };
    let straight = root.join("straight");
    let t0 = Instant::now();
    assert!(train(&straight).status().unwrap().success());
    let wall = t0.elapsed().as_secs_f64();

    let killed = root.join("killed");
    // The first kill lands at a random moment, often before the first checkpoint (the run then starts
    // over); each later one a random moment after the process wrote a new checkpoint, so the kills land
    // mid-run however fast or loaded the machine is.
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(12);
    let modified = || std::fs::metadata(killed.join(mrs::run::CHECKPOINT)).and_then(|m| m.modified()).ok();
    let (mut kills, mut after_checkpoint) = (0, 0);
    loop {
        let mut cmd = if killed.join(mrs::run::JOB).exists() {
            let mut c = mrs();
            c.args(["train", "--resume"]).arg(&killed).stdout(std::process::Stdio::null());
            c
        } else {
            train(&killed)
        };
        let before = modified();
        let mut child = cmd.spawn().unwrap();
        if kills == 5 {
            assert!(child.wait().unwrap().success(), "the last resume failed");
            break;
        }
        if kills == 0 {
            std::thread::sleep(Duration::from_secs_f64(rng.random_range(0.05..0.5)));
        } else {
            let t0 = Instant::now();
            while modified() == before && child.try_wait().unwrap().is_none() {
                assert!(t0.elapsed() < Duration::from_secs(60), "no new checkpoint");
                std::thread::sleep(Duration::from_millis(5));
            }
            std::thread::sleep(Duration::from_secs_f64(rng.random_range(0.0..0.15)));
        }
        if child.try_wait().unwrap().is_none() {
            let had_checkpoint = killed.join(mrs::run::CHECKPOINT).exists();
            child.kill().unwrap();
            kills += 1;
            after_checkpoint += usize::from(had_checkpoint);
        }
        if child.wait().unwrap().success() {
            break;
        }
    }
    eprintln!("{kills} kills ({after_checkpoint} after a checkpoint), uninterrupted run {wall:.2} s");
    assert!(kills == 5 && after_checkpoint >= 4, "{kills} kills, {after_checkpoint} after a checkpoint");

    let ((ta, ma), (tb, mb)) = (checkpoint_parts(&straight), checkpoint_parts(&killed));
    assert_eq!(ma, mb, "checkpoint meta (counters, RNG) differs");
    assert!(ma.update_rounds > 100, "the run trained: {} update rounds", ma.update_rounds);
    assert_eq!(ta.len(), tb.len());
    for ((na, a), (nb, b)) in ta.iter().zip(&tb) {
        assert_eq!(na, nb);
        assert!(a.equal(b), "tensor `{na}` differs after the kills");
    }
    assert!(ta.iter().any(|(n, _)| n == "replay.obs") && ta.iter().any(|(n, _)| n == "env.state"));
    let (ra, rb) = (metrics_without_wall(&straight), metrics_without_wall(&killed));
    assert_eq!(ra.len() as u64, ma.episodes);
    assert_eq!(ra, rb, "metrics differ after the kills");
    let leftovers: Vec<_> = std::fs::read_dir(&killed)
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
        .map(|e| e.file_name())
        .collect();
    assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");
}

/// Flags and files that make no sense stop `mrs train` with exit code 2 before it writes anything.
#[test]
fn train_rejects_bad_flags_before_writing() {
    let root = runs_root("flags");
    let scenario = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/scenario1.ron");
    let cases: [(&[&str], &str); 9] = [
        (&["--steps", "0"], "--steps 0"),
        (&["--episodes", "0"], "--episodes 0"),
        (&["--hidden", "1000000"], "hidden"),
        (&["--num-envs", "100000000"], "num_envs"),
        (&["--adam-eps=-1"], "adam_eps"),
        (&["--explore-noise", "NaN"], "explore_noise"),
        (&["--explore-noise-final=-0.1"], "explore_noise_final"),
        (&["--grad-clip", "inf"], "grad_clip"),
        (&["--config", "/dev/zero"], "larger than 16 MiB"),
    ];
    for (flags, expected) in cases {
        let out = mrs().args(["train", scenario, "--runs"]).arg(&root).args(flags).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{flags:?}: {err}");
        assert!(err.contains(expected) && !err.contains("panicked"), "{flags:?}: {err}");
    }
    assert!(!root.exists(), "a rejected run wrote {}", root.display());
    // Networks or a replay buffer too large for memory are refused before anything is allocated, and
    // leave no directory behind.
    // One actor per agent, as the bound was sized (shared actors would make this network fit).
    let big = [
        "--hidden",
        "4096",
        "--hidden",
        "4096",
        "--hidden",
        "4096",
        "--hidden",
        "4096",
        "--hidden",
        "4096",
        "--share-params",
        "false",
    ];
    for (flags, expected) in [(&big[..], "would take"), (&["--buffer-size", "100000000"][..], "would take")] {
        let out = mrs().args(["train", scenario, "--runs"]).arg(&root).args(flags).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{flags:?}: {err}");
        assert!(err.contains(expected), "{flags:?}: {err}");
    }
    let left: Vec<_> =
        std::fs::read_dir(&root).map(|d| d.flatten().map(|e| e.path()).collect()).unwrap_or_default();
    assert!(left.is_empty(), "refused runs left {left:?}");
    // The same bound wherever environments are built (bench, eval, render).
    let out = mrs().args(["bench", scenario, "--envs", "100000000", "--steps", "1"]).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("at most 65536"), "{err}");
}

/// Run directories are exclusive: two runs started together with the same scenario and seed get
/// two directories (a suffix on the second), `--run-dir` names one exactly and refuses one that holds a
/// run, a run directory being trained cannot be resumed by a second process (exit 2), a scenario name
/// cannot lead a run outside `--runs`, and a damaged checkpoint is refused.
#[test]
fn run_directories_are_exclusive_and_contained() {
    let root = runs_root("exclusive");
    let scenario = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/scenario1.ron");
    let tiny = ["--learning-starts", "64", "--batch-size", "32", "--num-envs", "4", "--hidden", "8"];
    let same = || {
        mrs()
            .args(["train", scenario, "--steps", "400", "--seed", "1", "--runs"])
            .arg(root.join("same"))
            .args(tiny)
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap()
    };
    let (a, b) = (same(), same());
    let mut summaries = String::new();
    for child in [a, b] {
        let out = child.wait_with_output().unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        summaries.push_str(&String::from_utf8_lossy(&out.stdout));
    }
    let dirs: Vec<PathBuf> =
        std::fs::read_dir(root.join("same")).unwrap().map(|e| e.unwrap().path()).collect();
    assert_eq!(dirs.len(), 2, "{dirs:?}");
    for d in &dirs {
        let records = mrs::run::read_metrics(d).unwrap();
        // The summary speaks of the episodes it saw, not of a 100-episode window it never filled.
        let head = format!("{}: {} episodes", d.display(), records.len());
        let tail = match records.len() {
            0 => "no episode finished".to_string(),
            k => format!("(last {k} episodes)"),
        };
        let line = summaries.lines().find(|l| l.starts_with(&head));
        assert!(line.is_some_and(|l| l.ends_with(&tail)), "`{head}` … `{tail}` in {summaries}");
        let episodes: Vec<u64> = records.iter().map(|r| r.episode).collect();
        assert_eq!(episodes, (1..=records.len() as u64).collect::<Vec<_>>(), "{}", d.display());
        assert!(records.windows(2).all(|w| w[0].env_steps <= w[1].env_steps));
    }

    // --run-dir, and the lock: a second process may neither resume nor start over the running one.
    let dir = root.join("exact-name");
    let mut child = mrs()
        .args(["train", scenario, "--steps", "10000000", "--checkpoint-every", "40", "--run-dir"])
        .arg(&dir)
        .args(tiny)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while !dir.join(mrs::run::JOB).exists() {
        assert!(start.elapsed() < Duration::from_secs(60), "no job.json");
        std::thread::sleep(Duration::from_millis(20));
    }
    let resume = mrs().args(["train", "--resume"]).arg(&dir).output().unwrap();
    let err = String::from_utf8_lossy(&resume.stderr);
    assert_eq!(resume.status.code(), Some(2), "{err}");
    assert!(err.contains("another mrs process"), "{err}");
    let again = mrs().args(["train", scenario, "--run-dir"]).arg(&dir).output().unwrap();
    let err = String::from_utf8_lossy(&again.stderr);
    assert_eq!(again.status.code(), Some(2), "{err}");
    assert!(err.contains("already holds a run"), "{err}");
    while !dir.join(mrs::run::CHECKPOINT).exists() {
        assert!(start.elapsed() < Duration::from_secs(60), "no checkpoint");
        std::thread::sleep(Duration::from_millis(20));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    // What the checkpoint's state depends on cannot change on resume.
    for flag in [["--num-envs", "8"], ["--buffer-size", "5000"]] {
        let out = mrs().args(["train", "--resume"]).arg(&dir).args(flag).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{flag:?}: {err}");
        assert!(err.contains("must not change on resume"), "{flag:?}: {err}");
    }
    // Once the holder is gone (killed: the kernel drops its lock) the run resumes.
    let steps = mrs::rl::Policy::load(&dir, tch::Device::Cpu).map_or(0, |p| p.meta.env_steps) + 40;
    let out =
        mrs().args(["train", "--resume"]).arg(&dir).args(["--steps", &steps.to_string()]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));

    // Scenario names that are paths stay one component under --runs.
    for name in ["../../escaped", "/tmp/absolute-escape", "..", "a/b c"] {
        let file = root.join("named.ron");
        std::fs::write(&file, format!("Scenario(extends: \"{scenario}\", name: \"{name}\")")).unwrap();
        let runs = root.join("contained");
        let out = mrs()
            .args(["train"])
            .arg(&file)
            .args(["--steps", "8", "--runs"])
            .arg(&runs)
            .args(tiny)
            .output()
            .unwrap();
        assert!(out.status.success(), "{name}: {}", String::from_utf8_lossy(&out.stderr));
    }
    let made: Vec<PathBuf> =
        std::fs::read_dir(root.join("contained")).unwrap().map(|e| e.unwrap().path()).collect();
    assert_eq!(made.len(), 4, "{made:?}");
    for d in &made {
        assert_eq!(d.parent(), Some(root.join("contained").as_path()));
        assert!(d.join(mrs::run::CHECKPOINT).exists(), "{}", d.display());
    }
    assert!(!root.join("escaped").exists() && !std::path::Path::new("/tmp/absolute-escape").exists());

    // A flipped byte in the checkpoint is caught by its checksum.
    let ckpt = made[0].join(mrs::run::CHECKPOINT);
    let mut bytes = std::fs::read(&ckpt).unwrap();
    let at = bytes.len() / 2;
    bytes[at] ^= 0x40;
    std::fs::write(&ckpt, bytes).unwrap();
    let out = mrs().arg("eval").arg(&made[0]).args(["--rounds", "2"]).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("damaged checkpoint"), "{err}");
}

/// A reward that overflows to infinity stops the run like a NaN loss does (exit 2, naming the agent,
/// the term and the step); no return is ever written as `null`.
#[test]
fn infinite_reward_stops_the_run() {
    let root = runs_root("inf");
    std::fs::create_dir_all(&root).unwrap();
    let file = root.join("inf.ron");
    let base = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/scenario1.ron");
    std::fs::write(
        &file,
        format!(
            "Scenario(extends: \"{base}\", roles: [(name: \"prey\", rewards: [(name: \"task\", \
             expr: \"(min(dist(predator)) ?? 0) * 1e38 * 1e38\")])])"
        ),
    )
    .unwrap();
    let out = mrs()
        .arg("train")
        .arg(&file)
        .args(["--steps", "200", "--num-envs", "2", "--hidden", "8", "--run-dir"])
        .arg(root.join("run"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("reward of agent `prey#0` is inf (term `task`)"), "{err}");
    let metrics = std::fs::read_to_string(root.join("run").join(mrs::run::METRICS)).unwrap_or_default();
    assert!(!metrics.contains("null"), "{metrics}");
}
