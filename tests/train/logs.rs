//! `--log tensorboard,csv`: the scalars of a run as TensorBoard event files and `scalars.csv`, and a killed
//! run that resumes logs what an uninterrupted run logs (rows after the checkpoint cut, TensorBoard told
//! to drop them by a `SessionLog.START` at the resumed step).

use mrs::rl::toy::{Pursuit, PursuitConfig};
use mrs::rl::{Algo, Budget, Config, RolePolicy, TrainJob, train_env};
use mrs::run::log::{CSV, LogFormat, masked_crc};
use std::path::{Path, PathBuf};

fn job(dir: &Path, steps: u64) -> TrainJob {
    let mut job = TrainJob::new(None, Algo::Maddpg, Budget::Steps(steps), 5, dir.to_path_buf());
    job.config = Config {
        batch_size: 64,
        learning_starts: 256,
        update_every: 20,
        num_envs: 4,
        checkpoint_every: 1_000,
        torch_threads: 1,
        hidden: vec![16],
        log_every: 5,
        ..Config::default()
    };
    job.policies.insert("prey".into(), RolePolicy::Scripted);
    job.log = vec![LogFormat::Tensorboard, LogFormat::Csv];
    job
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("mrs-log-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// `(step, tag, value)` rows of `scalars.csv`, without the wall-clock throughput.
fn csv_rows(dir: &Path) -> Vec<(u64, String, f64)> {
    let text = std::fs::read_to_string(dir.join(CSV)).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("wall_s,step,tag,value"));
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            assert_eq!(f.len(), 4, "{l}");
            (f[1].parse().unwrap(), f[2].to_string(), f[3].parse().unwrap())
        })
        .filter(|(_, tag, _)| tag != "train/env_steps_per_s")
        .collect()
}

/// One decoded `tensorflow.Event`.
#[derive(Debug, Default)]
struct Event {
    step: u64,
    file_version: Option<String>,
    session_start: bool,
    scalars: Vec<(String, f32)>,
}

fn varint(b: &[u8], at: &mut usize) -> u64 {
    let (mut v, mut shift) = (0u64, 0);
    loop {
        let byte = b[*at];
        *at += 1;
        v |= u64::from(byte & 0x7f) << shift;
        if byte < 0x80 {
            return v;
        }
        shift += 7;
    }
}

/// Fields of one protocol-buffer message: (number, varint or fixed value, bytes).
fn fields(b: &[u8]) -> Vec<(u64, u64, Vec<u8>)> {
    let (mut at, mut out) = (0, Vec::new());
    while at < b.len() {
        let key = varint(b, &mut at);
        let (field, wire) = (key >> 3, key & 7);
        match wire {
            0 => out.push((field, varint(b, &mut at), Vec::new())),
            1 => {
                out.push((field, u64::from_le_bytes(b[at..at + 8].try_into().unwrap()), Vec::new()));
                at += 8;
            }
            2 => {
                let n = varint(b, &mut at) as usize;
                out.push((field, 0, b[at..at + n].to_vec()));
                at += n;
            }
            5 => {
                out.push((
                    field,
                    u64::from(u32::from_le_bytes(b[at..at + 4].try_into().unwrap())),
                    Vec::new(),
                ));
                at += 4;
            }
            w => panic!("wire type {w}"),
        }
    }
    out
}

/// Every record of a TensorBoard event file, its framing and both CRCs checked.
fn events(path: &Path) -> Vec<Event> {
    let b = std::fs::read(path).unwrap();
    let (mut at, mut out) = (0usize, Vec::new());
    while at < b.len() {
        let len_bytes = &b[at..at + 8];
        let len = u64::from_le_bytes(len_bytes.try_into().unwrap()) as usize;
        assert_eq!(u32::from_le_bytes(b[at + 8..at + 12].try_into().unwrap()), masked_crc(len_bytes));
        let data = &b[at + 12..at + 12 + len];
        assert_eq!(u32::from_le_bytes(b[at + 12 + len..at + 16 + len].try_into().unwrap()), masked_crc(data));
        at += 16 + len;
        let mut e = Event::default();
        for (field, v, bytes) in fields(data) {
            match field {
                2 => e.step = v,
                3 => e.file_version = Some(String::from_utf8(bytes).unwrap()),
                5 => {
                    for (_, _, value) in fields(&bytes).into_iter().filter(|f| f.0 == 1) {
                        let vf = fields(&value);
                        let tag =
                            vf.iter().find(|f| f.0 == 1).map(|f| String::from_utf8(f.2.clone()).unwrap());
                        let x = vf.iter().find(|f| f.0 == 2).map(|f| f32::from_bits(f.1 as u32));
                        e.scalars.push((tag.unwrap(), x.unwrap()));
                    }
                }
                6 => e.session_start = fields(&bytes).iter().any(|f| f.0 == 1 && f.1 == 1),
                _ => {}
            }
        }
        out.push(e);
    }
    out
}

fn event_files(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.file_name().unwrap().to_string_lossy().starts_with("events.out.tfevents."))
        .collect();
    v.sort();
    v
}

#[test]
fn logs_hold_every_scalar_and_a_resumed_run_logs_like_an_uninterrupted_one() {
    let whole = tmp("whole");
    train_env(&job(&whole, 3_000), &mut Pursuit::new(PursuitConfig { num_envs: 4, ..Default::default() }))
        .unwrap();
    let rows = csv_rows(&whole);
    let tags: std::collections::BTreeSet<&str> = rows.iter().map(|r| r.1.as_str()).collect();
    for tag in [
        "return/predator",
        "win_rate/predators",
        "loss/critic/predator",
        "loss/actor/predator",
        "q/predator",
        "grad_norm/critic/predator",
        "train/noise",
        "train/update_rounds",
    ] {
        assert!(tags.contains(tag), "no `{tag}` in {tags:?}");
    }
    assert!(
        !tags.iter().any(|t| t.ends_with("/prey") && t.starts_with("loss/")),
        "the scripted prey has no losses"
    );
    // Update statistics every `log_every` (5) rounds, one round every 20 env steps from 256 stored.
    let rounds: Vec<f64> = rows.iter().filter(|r| r.1 == "train/update_rounds").map(|r| r.2).collect();
    assert!(rounds.len() >= 20 && rounds.iter().all(|r| r % 5.0 == 0.0), "{rounds:?}");
    assert!(rows.windows(2).all(|w| w[0].0 <= w[1].0), "steps never go back");

    // The event file holds the same scalars, as f32.
    let files = event_files(&whole);
    assert_eq!(files.len(), 1);
    let evs = events(&files[0]);
    assert_eq!(evs[0].file_version.as_deref(), Some("brain.Event:2"));
    let tb: Vec<(u64, String, f32)> = evs
        .iter()
        .flat_map(|e| e.scalars.iter().map(move |(t, v)| (e.step, t.clone(), *v)))
        .filter(|(_, t, _)| t != "train/env_steps_per_s")
        .collect();
    let csv32: Vec<(u64, String, f32)> = rows.iter().map(|(s, t, v)| (*s, t.clone(), *v as f32)).collect();
    assert_eq!(tb, csv32);

    // Killed at 2 500 env steps (checkpoint at 2 000), then resumed to 3 000.
    let killed = tmp("killed");
    let mut j = job(&killed, 3_000);
    j.abort_after_steps = Some(2_500);
    train_env(&j, &mut Pursuit::new(PursuitConfig { num_envs: 4, ..Default::default() })).unwrap();
    assert!(csv_rows(&killed).iter().any(|r| r.0 > 2_000), "the killed run logged past its checkpoint");
    let mut r = job(&killed, 3_000);
    r.resume = true;
    train_env(&r, &mut Pursuit::new(PursuitConfig { num_envs: 4, ..Default::default() })).unwrap();
    assert_eq!(csv_rows(&killed), rows, "resumed CSV differs from the uninterrupted run's");
    let files = event_files(&killed);
    assert_eq!(files.len(), 2, "{files:?}");
    let second = events(&files[1]);
    assert!(
        second.iter().any(|e| e.session_start && e.step == 2_000),
        "no SessionLog.START at the checkpoint"
    );
}
