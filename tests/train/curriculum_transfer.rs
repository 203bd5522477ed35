//! A two-stage curriculum on a tiny budget: the weights really transfer (Eq. 20). Stage 2 (IRAS) makes no
//! update (its `learning_starts` is never reached), so its checkpoint holds its starting networks; on
//! every slot live in both stages they equal stage 1's final actor, critic, targets and Adam state, and
//! the jammer, new in stage 2, starts fresh. One actor per agent (`share_params: false`), so every tensor
//! is per slot.

use mrs::curriculum::{self, run};
use std::collections::HashMap;
use std::path::Path;
use tch::Tensor;

fn curriculum_text(root: &Path) -> String {
    let s = |name: &str| root.join("scenarios").join(name).display().to_string();
    format!(
        r#"Curriculum(
    name: "two-stage",
    stages: [
        (scenario: "{}", budget: Episodes(8), replay: 500,
         trainer: (batch_size: 32, learning_starts: 64, share_params: false, update_every: 25, num_envs: 2, hidden: [16, 16])),
        (scenario: "{}", budget: Episodes(2), replay: 500,
         trainer: (batch_size: 32, learning_starts: 100000, share_params: false, num_envs: 2, hidden: [16, 16])),
    ],
    baseline: None,
    seeds: [7],
    eval_rounds: 4,
    // A fixed best-response budget, other than the target stage's 2 episodes.
    best_response: Episodes(3),
)"#,
        s("scenario1.ron"),
        s("iras.ron")
    )
}

/// A run directory's checkpoint, every tensor by name.
pub(crate) fn checkpoint(dir: &Path) -> HashMap<String, Tensor> {
    mrs::run::read_checkpoint(&dir.join(mrs::run::CHECKPOINT)).unwrap()
}

/// Per-agent tensors: every network and optimiser tensor whose first dimension is the agent slot.
pub(crate) fn per_agent(state: &HashMap<String, Tensor>, agents: i64) -> Vec<String> {
    let mut names: Vec<String> = state
        .iter()
        .filter(|(n, t)| n.as_str() != "meta" && t.dim() >= 1 && t.size()[0] == agents)
        .map(|(n, _)| n.clone())
        .collect();
    names.sort();
    names
}

#[test]
fn stage_two_starts_from_stage_one_and_the_new_role_is_fresh() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("two-stage.ron");
    std::fs::write(&file, curriculum_text(root)).unwrap();
    let resolved = curriculum::check(&file).unwrap();
    let ids = resolved.layout.agent_ids();
    assert_eq!(ids, ["predator#0", "predator#1", "predator#2", "predator#3", "prey#0", "jammer#0"]);
    let map = curriculum::transfer::agent_map(&resolved.transfer[1]);
    assert_eq!(map, [Some(0), Some(1), Some(2), Some(3), Some(4), None]);

    let run_dir = tmp.path().join("run");
    let opts = run::Options::new(run_dir.clone());
    let report = run::run(&resolved, &opts).unwrap();
    assert!(report.exists());
    // report.json beside report.md: every seed's indicators, the win rate against a best response
    // (trained for the curriculum's `best_response` budget against the frozen final policy), the pooled
    // rates.
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run_dir.join("report.json")).unwrap()).unwrap();
    assert_eq!(json["seeds"][0]["seed"], 7);
    assert_eq!(json["seeds"][0]["scl"]["rounds"], 4, "eval_rounds of the file");
    let br = &json["seeds"][0]["scl"]["best_response_win_rate"];
    assert!(br["rate"].as_f64().is_some_and(|r| (0.0..=1.0).contains(&r)), "best response played: {br}");
    // Its outcome split counts every one of its evaluation rounds (4), per seed and pooled.
    let split =
        |v: &serde_json::Value| v.as_object().map(|m| m.values().filter_map(|c| c.as_u64()).sum::<u64>());
    assert_eq!(split(&json["seeds"][0]["scl"]["best_response_outcomes"]), Some(4));
    assert_eq!(split(&json["pooled"]["best_response_outcomes_scl"]), Some(4));
    assert_eq!(json["seeds"][0]["straight"]["rounds"], 0, "no baseline in this curriculum");
    assert_eq!(json["pooled"]["ordering"], "no_rounds", "no baseline, no ordering");
    assert_eq!(json["pooled"]["best_response_ordering"], "no_rounds");
    let br_dir = mrs::report::stage_dir(&run_dir, 7, &mrs::report::best_response_name("2-iras"));
    assert!(br_dir.join("eval_rounds.jsonl").exists(), "the best response's evaluation rounds are kept");
    let br_done = mrs::report::StageDone::read(&br_dir).unwrap().expect("the best response's stage.json");
    assert_eq!(br_done.episodes, 3, "the best response trains the curriculum's `best_response` budget");
    let md = std::fs::read_to_string(run_dir.join("report.md")).unwrap();
    assert!(md.contains("frozen final policy for 3 episodes)"), "report names the budget: {md}");
    assert!(
        md.contains("Ordering against the co-trained opponents: an arm played no evaluation rounds"),
        "report says the ordering: {md}"
    );

    let s1 = mrs::report::stage_dir(&run_dir, 7, "1-scenario1");
    let s2 = mrs::report::stage_dir(&run_dir, 7, "2-iras");
    let p1 = mrs::rl::Policy::load(&s1, tch::Device::Cpu).unwrap();
    let p2 = mrs::rl::Policy::load(&s2, tch::Device::Cpu).unwrap();
    assert!(p1.meta.update_rounds > 0, "stage 1 must have trained, else equality proves nothing");
    assert_eq!(p2.meta.update_rounds, 0, "stage 2 must hold its starting weights");

    let (a, b) = (checkpoint(&s1), checkpoint(&s2));
    let n = ids.len() as i64;
    let names = per_agent(&b, n);
    for prefix in ["actor.", "critic.", "target_actor.", "target_critic.", "actor_opt.", "critic_opt."] {
        assert!(names.iter().any(|x| x.starts_with(prefix)), "no per-agent `{prefix}` tensors in {names:?}");
    }
    for name in &names {
        for (i, source) in map.iter().enumerate() {
            let got = b[name].get(i as i64);
            match source {
                Some(j) => assert!(
                    got.equal(&a[name].get(*j as i64)),
                    "{name}: stage-2 {} differs from stage-1 {}",
                    ids[i],
                    ids[*j]
                ),
                None => {
                    // Fresh: not the masked stage-1 slot's networks, nor any trained agent's.
                    if name.starts_with("actor.w") || name.starts_with("critic.w") {
                        for j in 0..n {
                            assert!(
                                !got.equal(&a[name].get(j)),
                                "{name}: fresh {} equals stage-1 {}",
                                ids[i],
                                ids[j as usize]
                            );
                        }
                    }
                }
            }
        }
    }
    // Stage 1's networks really moved away from their initialisation (its first predator vs. the
    // baseline-free stage-2 fresh jammer would otherwise be meaningless): Adam took steps.
    let steps = &a["actor_opt.step"];
    assert!(steps.get(0).double_value(&[]) > 0.0, "stage 1 predator made no Adam step");

    // The evaluation rounds and the report exist, and stage.json marks both stages done.
    assert_eq!(mrs::report::read_records(&s2.join(mrs::report::EVAL_ROUNDS)).unwrap().len(), 4);
    // The target stage also played them against the scripted prey and jammer (report.json: a rate for
    // SCL, none for the missing baseline).
    assert_eq!(mrs::report::read_records(&s2.join(mrs::report::EVAL_SCRIPTED)).unwrap().len(), 4);
    assert_eq!(split(&json["seeds"][0]["scl"]["scripted_outcomes"]), Some(4));
    assert!(json["seeds"][0]["straight"]["scripted_win_rate"].is_null());
    assert!(s1.join(run::STAGE_DONE).exists() && s2.join(run::STAGE_DONE).exists());
}
