//! `mrs sweep`: expansion into tasks with stable ids, the Slurm job scripts of `--dry-run`, and a tiny
//! local sweep end to end (tests/sweeps/tiny.ron: 2 seeds × 2 batch sizes, 240 env steps a task): its
//! resume (finished tasks skipped with their files untouched, an unmarked one completed again to the same
//! result) and `mrs report --sweep`, complete and incomplete; and a task killed mid-training that resumes
//! from its checkpoint to the result of an uninterrupted run.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::SystemTime;

const TINY: &str = "tests/sweeps/tiny.ron";

fn mrs(args: &[&str]) -> std::process::Output {
    let out = crate::support::run(args);
    assert!(out.status.success(), "mrs {args:?}: {}", String::from_utf8_lossy(&out.stderr));
    out
}

fn stdout(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// A sweep file in `dir` over scenario 1 with the given grid and resources.
fn sweep_file(dir: &Path, name: &str, grid: &str, resources: &str) -> PathBuf {
    let scenario = crate::support::scenario("scenario1");
    let text = format!(
        "Sweep(run: Train(scenario: {:?}, budget: Steps(100)), grid: {grid}, resources: {resources})",
        scenario.display().to_string()
    );
    let path = dir.join(format!("{name}.ron"));
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn expansion_is_the_grid_product_with_stable_ids() {
    let dir = tempfile::tempdir().unwrap();
    let grid = r#"(seeds: [3, 1, 2], algos: [maddpg, ddpg], config: {"gamma": [0.9, 0.95, 0.99], "batch_size": [16, 32]})"#;
    let path = sweep_file(dir.path(), "grid", grid, "()");
    let plan = mrs::sweep::expand::plan(&mrs::sweep::parse(&path).unwrap(), 1.0);
    assert_eq!(plan.tasks.len(), 3 * 2 * 3 * 2, "seeds × algos × gamma × batch_size");
    let again = mrs::sweep::expand::plan(&mrs::sweep::parse(&path).unwrap(), 1.0);
    assert_eq!(plan, again, "the same file gives the same tasks");
    let ids: Vec<&str> = plan.tasks.iter().map(|t| t.id.as_str()).collect();
    let mut unique = ids.clone();
    unique.sort();
    unique.dedup();
    assert_eq!(unique.len(), ids.len(), "ids are unique: {ids:?}");
    assert!(plan.tasks.iter().enumerate().all(|(i, t)| t.index == i), "index = position (the array index)");
    // Order: algorithm, then the settings by field name (the last fastest), then the seed (in file order).
    assert_eq!(ids[0], "000__algo-maddpg_batch_size-16_gamma-0.9__seed-3");
    assert_eq!(ids[1], "001__algo-maddpg_batch_size-16_gamma-0.9__seed-1");
    assert_eq!(ids[3], "003__algo-maddpg_batch_size-16_gamma-0.95__seed-3");
    assert_eq!(ids[35], "035__algo-ddpg_batch_size-32_gamma-0.99__seed-2");
    assert_eq!(plan.tasks[35].cell, "algo=ddpg batch_size=32 gamma=0.99");
    let cells: std::collections::BTreeSet<&str> = plan.tasks.iter().map(|t| t.cell.as_str()).collect();
    assert_eq!(cells.len(), 12, "a cell is every grid value but the seed");

    // `--dry-run` lists the same tasks and writes nothing.
    let out_dir = dir.path().join("out");
    let listed =
        stdout(&mrs(&["sweep", path.to_str().unwrap(), "--dry-run", "--out", out_dir.to_str().unwrap()]));
    let lines: Vec<&str> = listed.lines().skip(1).collect();
    assert_eq!(lines.len(), 36, "{listed}");
    assert_eq!(lines[35], format!("35 {}", ids[35]));
    assert!(!out_dir.exists());
    // `--task` takes an index or an id; an unknown one is bad input.
    let one = stdout(&mrs(&["sweep", path.to_str().unwrap(), "--task", ids[7], "--dry-run"]));
    assert!(one.starts_with(&format!("7 {}", ids[7])), "{one}");
    let (code, err) =
        crate::support::code_and_stderr(&["sweep", path.to_str().unwrap(), "--task", "36", "--dry-run"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("tasks 0 to 35"), "{err}");
}

/// The `#SBATCH` value of `option` in `script`.
fn sbatch<'a>(script: &'a str, option: &str) -> Option<&'a str> {
    script.lines().find_map(|l| l.strip_prefix(&format!("#SBATCH --{option}=")))
}

#[test]
fn dry_run_prints_the_array_and_pairings_scripts() {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("sweep");
    let o = mrs(&[
        "sweep",
        TINY,
        "--on",
        "slurm",
        "--jobs",
        "3",
        "--dry-run",
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    let text = stdout(&o);
    let (array, rest) = text.split_once("\n# ").expect("two scripts");
    assert_eq!(sbatch(array, "array"), Some("0-3%3"), "4 tasks, 3 at a time:\n{array}");
    assert_eq!(sbatch(array, "cpus-per-task"), Some("1"));
    assert_eq!(sbatch(array, "mem"), Some("1G"));
    assert_eq!(sbatch(array, "time"), Some("00:10:00"));
    assert_eq!(sbatch(array, "gres"), None, "no GPU asked for");
    assert!(array.contains("#SBATCH --requeue\n"), "{array}");
    let log = sbatch(array, "output").unwrap();
    assert_eq!(log, out_dir.join("logs").join("task-%a.log").display().to_string());
    let run = array.lines().last().unwrap();
    assert!(
        run.starts_with("exec ")
            && run.contains(" sweep ")
            && run.ends_with("--task \"$SLURM_ARRAY_TASK_ID\""),
        "{run}"
    );
    assert!(
        run.contains(&crate::support::root().join(TINY).display().to_string()),
        "absolute sweep file: {run}"
    );
    assert!(run.contains(&format!("--out {}", out_dir.display())), "{run}");
    assert!(rest.contains("--pairings\n"), "{rest}");
    assert!(rest.contains("sbatch --parsable --dependency=afterany:<ARRAY_JOB_ID> "), "{rest}");
    assert!(!out_dir.exists(), "a dry run writes nothing");

    // A GPU per task, more CPUs, another throttle, and the budget scale handed on to every task.
    let gpu = sweep_file(
        dir.path(),
        "gpu",
        "(seeds: [1, 2, 3], algos: [maddpg, ddpg])",
        r#"(cpus: 4, mem: "16G", time: "1-00:00:00", gpu: true)"#,
    );
    let text = stdout(&mrs(&[
        "sweep",
        gpu.to_str().unwrap(),
        "--on",
        "slurm",
        "--dry-run",
        "--budget-scale",
        "0.5",
    ]));
    assert_eq!(sbatch(&text, "array"), Some("0-5%1"), "6 tasks, --jobs 1 by default:\n{text}");
    assert_eq!(sbatch(&text, "cpus-per-task"), Some("4"));
    assert_eq!(sbatch(&text, "mem"), Some("16G"));
    assert_eq!(sbatch(&text, "time"), Some("1-00:00:00"));
    assert_eq!(sbatch(&text, "gres"), Some("gpu:1"));
    assert!(text.contains(" --budget-scale 0.5 --task "), "{text}");
    assert!(sbatch(&text, "output").unwrap().ends_with("runs/sweeps/gpu/logs/task-%a.log"), "default --out");
}

/// Every file under `dir` with its bytes and modification time.
fn snapshot_files(dir: &Path) -> BTreeMap<PathBuf, (Vec<u8>, SystemTime)> {
    let mut out = BTreeMap::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_file() {
            let m = std::fs::metadata(&p).unwrap().modified().unwrap();
            out.insert(p.clone(), (std::fs::read(&p).unwrap(), m));
        }
    }
    out
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn tiny_local_sweep_resumes_and_reports() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("tiny");
    let o = out.to_str().unwrap();
    let first = mrs(&["sweep", TINY, "--jobs", "2", "--out", o, "--quiet"]);
    let plan = json(&out.join("plan.json"));
    let ids: Vec<String> =
        plan["tasks"].as_array().unwrap().iter().map(|t| t["id"].as_str().unwrap().into()).collect();
    assert_eq!(ids.len(), 4);
    assert!(stdout(&first).trim_end().ends_with("sweep.md"), "{}", stdout(&first));
    let mut wins: BTreeMap<String, (u64, u64)> = BTreeMap::new();
    for id in &ids {
        let done = json(&out.join(id).join("task.json"));
        let arm = &done["arms"][0];
        assert_eq!(arm["name"], "self");
        assert_eq!(arm["rounds"], 8, "{id}");
        assert!(arm["indicators"]["return predator"].is_f64(), "{done}");
        let e = wins.entry(done["cell"].as_str().unwrap().to_string()).or_default();
        e.0 += arm["wins"].as_u64().unwrap();
        e.1 += 8;
        // Self-play and one cross-play pairing kept as `mrs eval --save` keeps them.
        let evals = json(&out.join(id).join("evals.json"));
        assert_eq!(evals.as_array().unwrap().len(), 2, "{id}: {evals}");
        assert!(out.join("logs").join(format!("{id}.log")).is_file());
    }

    // The report: both cells over both seeds, pooled wins as the tasks recorded them, the cross-play table.
    let report = json(&out.join("sweep.json"));
    assert_eq!(report["complete"], true);
    let cells = report["cells"].as_array().unwrap();
    assert_eq!(cells.len(), 2);
    for c in cells {
        let (w, n) = wins[c["cell"].as_str().unwrap()];
        assert_eq!((c["win_rate"]["count"].as_u64(), c["rounds"].as_u64()), (Some(w), Some(n)), "{c}");
        assert_eq!(c["seeds"], serde_json::json!([1, 2]));
        assert_eq!(c["win_rate_over_seeds"]["n"], 2);
    }
    let cross = report["cross_play"].as_array().unwrap();
    assert_eq!(cross.len(), 2, "each cell's predators against the other cell's opponents: {cross:?}");
    assert!(cross.iter().all(|x| x["rounds"] == 16 && x["seeds"] == serde_json::json!([1, 2])), "{cross:?}");
    let md = std::fs::read_to_string(out.join("sweep.md")).unwrap();
    assert!(md.contains("Complete: all 4 tasks finished."), "{md}");
    let row =
        md.lines().find(|l| l.starts_with("| algo=maddpg batch_size=16 | self | 1, 2 (2/2) |")).expect(&md);
    let (w, n) = wins["algo=maddpg batch_size=16"];
    assert!(row.contains(&format!("({w}/{n})")), "{row}");
    assert!(md.contains("## Cross-play"), "{md}");
    let svg = std::fs::read_to_string(out.join("plots/sweep-win-rate.svg")).unwrap();
    assert!(svg.matches("<circle").count() >= 4, "a dot per seed and cell");

    // Again: every task is finished, so nothing is trained and their files stay as they are.
    let kept = snapshot_files(&out.join(&ids[0]));
    let again = mrs(&["sweep", TINY, "--jobs", "2", "--out", o, "--quiet"]);
    for id in &ids {
        assert!(stdout(&again).contains(&format!("{id}: already finished, skipped")), "{}", stdout(&again));
    }
    assert_eq!(snapshot_files(&out.join(&ids[0])), kept, "a finished task's files are untouched");

    // A task that lost its marker (killed after training) resumes from its checkpoint to the same result.
    let marker = out.join(&ids[3]).join("task.json");
    let before = std::fs::read_to_string(&marker).unwrap();
    let metrics = std::fs::read(out.join(&ids[3]).join("metrics.jsonl")).unwrap();
    std::fs::remove_file(&marker).unwrap();
    mrs(&["sweep", TINY, "--out", o, "--quiet"]);
    assert_eq!(std::fs::read_to_string(&marker).unwrap(), before);
    assert_eq!(std::fs::read(out.join(&ids[3]).join("metrics.jsonl")).unwrap(), metrics, "not trained again");

    // An incomplete sweep is reported as such, naming what is missing.
    std::fs::remove_file(out.join(&ids[1]).join("task.json")).unwrap();
    let r = crate::support::run(&["report", "--sweep", o]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert!(String::from_utf8_lossy(&r.stderr).contains("incomplete sweep: 3 of 4"));
    let md = std::fs::read_to_string(out.join("sweep.md")).unwrap();
    assert!(md.contains(&format!("**Incomplete**: 3 of 4 tasks finished; missing: {}.", ids[1])), "{md}");
    let report = json(&out.join("sweep.json"));
    assert_eq!(
        (report["complete"].as_bool(), report["missing"][0].as_str()),
        (Some(false), Some(ids[1].as_str()))
    );

    // Another sweep into the same directory is refused.
    let other = sweep_file(dir.path(), "other", "(seeds: [1])", "()");
    let (code, err) = crate::support::code_and_stderr(&["sweep", other.to_str().unwrap(), "--out", o]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("holds another sweep"), "{err}");
    // So is the same grid with other trainer settings for every task (its tasks would resume differently).
    let tiny = std::fs::read_to_string(crate::support::root().join(TINY)).unwrap();
    let scenario = crate::support::scenario("scenario1").display().to_string();
    let edited = tiny
        .replace("\"../../scenarios/scenario1.ron\"", &format!("{scenario:?}"))
        .replace("num_envs: 4", "num_envs: 2");
    assert_ne!(edited, tiny);
    let copy = dir.path().join("tiny.ron");
    std::fs::write(&copy, edited).unwrap();
    let (code, err) = crate::support::code_and_stderr(&["sweep", copy.to_str().unwrap(), "--out", o]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("holds another sweep"), "{err}");
}

/// A task killed mid-training (SIGKILL after its first checkpoint) resumes from its checkpoint when the
/// sweep runs again, and ends exactly as the same task run without a kill.
#[test]
fn a_killed_task_resumes_to_the_same_result() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = crate::support::scenario("scenario1");
    let text = format!(
        r#"Sweep(
    run: Train(scenario: {:?}, budget: Steps(1600), policies: {{"prey": "scripted"}}),
    grid: (seeds: [5]),
    trainer: (num_envs: 4, learning_starts: 64, batch_size: 16, torch_threads: 1, buffer_size: 4000,
              hidden: [16], checkpoint_every: 100),
    eval: (rounds: 8, envs: 4),
)"#,
        scenario.display().to_string()
    );
    let file = dir.path().join("resume.ron");
    std::fs::write(&file, text).unwrap();
    let f = file.to_str().unwrap();
    let (killed, whole) = (dir.path().join("killed"), dir.path().join("whole"));
    let task = killed.join("000__algo-maddpg__seed-5");

    let mut child = crate::support::mrs()
        .args(["sweep", f, "--out", killed.to_str().unwrap(), "--task", "0", "--quiet"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let start = std::time::Instant::now();
    while !task.join("checkpoint.safetensors").exists() {
        assert!(start.elapsed().as_secs() < 120, "no checkpoint within 2 minutes");
        assert!(child.try_wait().unwrap().is_none(), "the task ended before its first checkpoint was seen");
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(!task.join("task.json").exists(), "killed before it finished");
    let job = json(&task.join("job.json"));
    assert!(job.is_object(), "the run record survives the kill");

    let resumed = mrs(&["sweep", f, "--out", killed.to_str().unwrap(), "--quiet"]);
    assert!(stdout(&resumed).trim_end().ends_with("sweep.md"));
    mrs(&["sweep", f, "--out", whole.to_str().unwrap(), "--quiet"]);
    let strip = |p: &Path| -> Vec<String> {
        std::fs::read_to_string(p)
            .unwrap()
            .lines()
            .filter(|l| !l.contains("\"wall s\""))
            .map(String::from)
            .collect()
    };
    let other = whole.join("000__algo-maddpg__seed-5");
    assert_eq!(
        strip(&task.join("task.json")),
        strip(&other.join("task.json")),
        "same result as without the kill"
    );
    let episodes = |p: &Path| -> Vec<(u64, u64)> {
        std::fs::read_to_string(p.join("metrics.jsonl"))
            .unwrap()
            .lines()
            .map(|l| {
                let r: serde_json::Value = serde_json::from_str(l).unwrap();
                (r["episode"].as_u64().unwrap(), r["env_steps"].as_u64().unwrap())
            })
            .collect()
    };
    assert_eq!(episodes(&task), episodes(&other), "every episode once, at the same env steps");
}
