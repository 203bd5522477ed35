//! Checkpoints others can read: the meta lives in safetensors' own `__metadata__` header (one key per
//! field, JSON values) beside the actors' `[group, in, out]` weights; checkpoints written before, with
//! the meta as a uint8 `meta` tensor, still evaluate and resume.

use crate::support::mrs;

const TINY: &[&str] = &["--learning-starts", "64", "--batch-size", "32", "--num-envs", "4", "--hidden", "8"];

/// The JSON header of a safetensors file, read by hand as the format defines it (8-byte little-endian
/// length, then JSON).
fn header(path: &std::path::Path) -> serde_json::Value {
    let bytes = std::fs::read(path).unwrap();
    let n = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    serde_json::from_slice(&bytes[8..8 + n]).unwrap()
}

#[test]
fn checkpoint_meta_is_safetensors_metadata_and_old_checkpoints_still_load() {
    let root = std::env::temp_dir().join(format!("mrs-ckpt-format-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let run = root.join("run");
    let scenario = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/scenario1.ron");
    let out = mrs()
        .args(["train", scenario, "--steps", "400", "--seed", "2", "--quiet", "-o"])
        .arg(&run)
        .args(TINY)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));

    // job.json names the version, commit and command line that made the run.
    let job: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("job.json")).unwrap()).unwrap();
    assert!(!job["mrs_version"].as_str().unwrap().is_empty());
    assert!(!job["command"].as_array().unwrap().is_empty());
    if std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/.git")).exists() {
        assert!(!job["git_commit"].as_str().unwrap().is_empty());
    }

    let ckpt = run.join(mrs::run::CHECKPOINT);
    let h = header(&ckpt);
    assert!(h.get("meta").is_none(), "no meta tensor any more");
    let meta = h["__metadata__"].as_object().unwrap();
    let field = |k: &str| -> serde_json::Value { serde_json::from_str(meta[k].as_str().unwrap()).unwrap() };
    assert_eq!(field("algo"), "maddpg");
    let (obs, groups) = (
        field("obs_dim").as_u64().unwrap(),
        field("group_of").as_array().unwrap().iter().map(|g| g.as_u64().unwrap()).max().unwrap() + 1,
    );
    assert_eq!(h["actor.w0"]["shape"], serde_json::json!([groups, obs, 8]));
    assert_eq!(h["actor.b0"]["shape"], serde_json::json!([groups, 1, 8]));
    assert_eq!(h["actor.w0"]["dtype"], "F32");
    let loaded = mrs::rl::Policy::load(&run, tch::Device::Cpu).unwrap().meta;
    assert_eq!(serde_json::to_value(&loaded).unwrap()["agents"], field("agents"));

    // The same checkpoint in the older layout: meta as the JSON bytes of a uint8 tensor, no metadata.
    let old = root.join("old");
    std::fs::create_dir_all(&old).unwrap();
    for f in ["job.json", "config.ron", "scenario.json", "metrics.jsonl"] {
        std::fs::copy(run.join(f), old.join(f)).unwrap();
    }
    let mut tensors: Vec<(String, tch::Tensor)> =
        mrs::run::read_checkpoint(&ckpt).unwrap().into_iter().collect();
    let json = serde_json::to_string(&loaded).unwrap();
    tensors.push(("meta".into(), tch::Tensor::from_slice(json.as_bytes())));
    let old_ckpt = old.join(mrs::run::CHECKPOINT);
    mrs::run::write_checkpoint(&old_ckpt, &tensors, &Default::default()).unwrap();
    assert!(header(&old_ckpt).get("__metadata__").is_none());
    assert_eq!(mrs::rl::Policy::load(&old, tch::Device::Cpu).unwrap().meta, loaded);

    let eval = |dir: &std::path::Path| {
        let o = mrs()
            .arg("eval")
            .arg(dir)
            .args(["--rounds", "8", "--num-envs", "4", "--format", "json", "--quiet"])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8(o.stdout).unwrap().replace(dir.to_str().unwrap(), "RUN")
    };
    assert_eq!(eval(&run), eval(&old), "the old layout evaluates as the new one");
    let resumed = mrs().args(["train", "--quiet", "--steps", "800", "--resume"]).arg(&old).output().unwrap();
    assert!(resumed.status.success(), "{}", String::from_utf8_lossy(&resumed.stderr));
    assert!(header(&old_ckpt)["__metadata__"].is_object(), "a resumed run writes the new layout");
}
