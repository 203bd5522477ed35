//! Checkpoints are written atomically: a failed or interrupted write leaves the previous one readable.

use mrs::run::{read_checkpoint, temp_path, write_checkpoint};
use tch::Tensor;

fn dir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("mrs-run-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn interrupted_or_failed_write_keeps_previous_checkpoint() {
    let d = dir("atomic");
    let path = d.join("checkpoint.safetensors");
    write_checkpoint(&path, &[("x".to_string(), Tensor::from_slice(&[1.0f32, 2.0]))], &Default::default())
        .unwrap();
    assert!(!temp_path(&path).exists(), "no temporary file left after a successful write");

    // A kill mid-write leaves a torn temporary file; the checkpoint itself is untouched.
    std::fs::write(temp_path(&path), b"torn").unwrap();
    let old = read_checkpoint(&path).unwrap();
    assert!(old["x"].equal(&Tensor::from_slice(&[1.0f32, 2.0])));

    // A write that fails (its temporary path cannot be a file) reports an error and keeps the old one.
    std::fs::remove_file(temp_path(&path)).unwrap();
    std::fs::create_dir(temp_path(&path)).unwrap();
    let err =
        write_checkpoint(&path, &[("x".to_string(), Tensor::from_slice(&[9.0f32]))], &Default::default());
    assert!(err.is_err());
    assert!(read_checkpoint(&path).unwrap()["x"].equal(&Tensor::from_slice(&[1.0f32, 2.0])));

    // Once the obstacle is gone the new checkpoint replaces the old one.
    std::fs::remove_dir(temp_path(&path)).unwrap();
    write_checkpoint(&path, &[("x".to_string(), Tensor::from_slice(&[9.0f32]))], &Default::default())
        .unwrap();
    assert!(read_checkpoint(&path).unwrap()["x"].equal(&Tensor::from_slice(&[9.0f32])));
}

fn rec(episode: u64) -> mrs::run::EpisodeRecord {
    mrs::run::EpisodeRecord {
        episode,
        env_steps: episode * 10,
        wall_s: 0.0,
        returns: Default::default(),
        term_returns: Default::default(),
        outcome: "timeout".into(),
        winner: None,
    }
}

#[test]
fn metrics_truncate_to_checkpoint() {
    let d = dir("metrics");
    mrs::run::append_metrics(&d, &[rec(1), rec(2), rec(3)]).unwrap();
    // A torn last line from a kill is ignored.
    use std::io::Write;
    std::fs::OpenOptions::new()
        .append(true)
        .open(d.join("metrics.jsonl"))
        .unwrap()
        .write_all(b"{\"episode\":4,")
        .unwrap();
    assert_eq!(mrs::run::read_metrics(&d).unwrap().len(), 3);
    mrs::run::truncate_metrics(&d, 2).unwrap();
    assert_eq!(mrs::run::read_metrics(&d).unwrap(), vec![rec(1), rec(2)]);
}

/// Resume reads metrics back through the one reader: the f64s are exactly those written (so a rewrite
/// after truncation changes no byte, and an early-advance rule sees the same values), and a corrupt line
/// that is not a torn last line stops the resume with file:line:column.
#[test]
fn metrics_read_back_exactly_and_corruption_is_an_error() {
    let d = dir("exact");
    let mut r = rec(1);
    // serde_json without `float_roundtrip` reads this back one ulp off (…943).
    r.returns.insert("predator".into(), -127.131_545_014_679_45);
    mrs::run::append_metrics(&d, &[r.clone(), rec(2), rec(3)]).unwrap();
    let before = std::fs::read(d.join("metrics.jsonl")).unwrap();
    assert_eq!(mrs::run::read_metrics(&d).unwrap()[0], r);
    mrs::run::truncate_metrics(&d, 3).unwrap();
    assert_eq!(std::fs::read(d.join("metrics.jsonl")).unwrap(), before, "a no-op truncation rewrote bytes");

    let text = String::from_utf8(before).unwrap().replacen("\"episode\":2", "\"episode\":2x", 1);
    std::fs::write(d.join("metrics.jsonl"), text).unwrap();
    let err = mrs::run::truncate_metrics(&d, 3).unwrap_err();
    let msg = format!("{err:#}");
    assert!(msg.contains("metrics.jsonl:2:13: malformed episode record"), "{msg}");
    assert!(
        err.chain().any(|e| e.downcast_ref::<mrs::diagnostic::UserError>().is_some()),
        "not a user error"
    );
}

/// A write that fails after its temporary file was made (here: the target is a directory, so the
/// rename fails) removes the temporary file.
#[test]
fn failed_write_leaves_no_temporary_file() {
    let d = dir("leftover");
    let target = d.join("config.ron");
    std::fs::create_dir(&target).unwrap();
    std::fs::write(target.join("keep"), b"x").unwrap();
    assert!(mrs::run::write_atomic(&target, b"data").is_err());
    assert!(!temp_path(&target).exists(), "a failed atomic write left its temporary file");
    let ckpt = d.join("checkpoint.safetensors");
    std::fs::create_dir(&ckpt).unwrap();
    std::fs::write(ckpt.join("keep"), b"x").unwrap();
    assert!(
        write_checkpoint(&ckpt, &[("x".to_string(), Tensor::from_slice(&[1.0f32]))], &Default::default())
            .is_err()
    );
    assert!(!temp_path(&ckpt).exists(), "a failed checkpoint write left its temporary file");
}
