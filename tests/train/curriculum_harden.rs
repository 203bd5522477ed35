//! `harden`: one PSRO-style step per arm. A one-stage curriculum on scenario 1 with a baseline, on a tiny
//! budget. After each arm, a best response is trained against its final predators
//! (`harden-br-<arm>`), then the arm trains on (`harden-<arm>`) with its predators starting from its
//! final run and its prey from that best response. The hardening run is shorter than `learning_starts`,
//! so it makes no update and its checkpoint holds its starting networks: the predators' every
//! per-agent tensor (actor, critic, targets, Adam state) equals the arm's, the prey's equals the best
//! response's (which did train, so it differs from the arm's prey). The evaluation rounds, the
//! exploitability checks (`br-harden-<arm>`, `br2-harden-<arm>`: `best_responses: 2`, each from its
//! own seed) and the report are the hardening run's, and the arm's computation time counts both
//! further runs.

use super::curriculum_transfer::{checkpoint, per_agent};
use mrs::curriculum::{self, run};
use mrs::report::{self, stage_dir};
use std::path::Path;

fn curriculum_text(root: &Path) -> String {
    format!(
        r#"Curriculum(
    name: "harden",
    stages: [
        (scenario: "{}", budget: Episodes(10), replay: 1000),
    ],
    // Every run's trainer, the arms', their best responses' and their hardening runs'.
    trainer: (batch_size: 32, learning_starts: 250, share_params: false, update_every: 25, num_envs: 2, hidden: [16, 16]),
    seeds: [5],
    eval_rounds: 4,
    best_response: Steps(600),
    // Two exploitability checks per arm, each from its own seed.
    best_responses: 2,
    // Longer than an episode (100 steps, two environments), shorter than `learning_starts`.
    harden: Steps(240),
)"#,
        root.join("scenarios/scenario1.ron").display()
    )
}

#[test]
fn each_arm_trains_on_against_a_best_response_to_it_and_is_judged_as_hardened() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("harden.ron");
    std::fs::write(&file, curriculum_text(root)).unwrap();
    let resolved = curriculum::check(&file).unwrap();
    let ids = resolved.layout.agent_ids();
    assert_eq!(ids, ["predator#0", "predator#1", "predator#2", "predator#3", "prey#0"]);
    let run_dir = tmp.path().join("run");
    run::run(&resolved, &run::Options::new(run_dir.clone())).unwrap();
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run_dir.join("report.json")).unwrap()).unwrap();

    for (arm, key) in [("1-scenario1", "scl"), ("baseline", "straight")] {
        let final_dir = stage_dir(&run_dir, 5, arm);
        let br_dir = stage_dir(&run_dir, 5, &report::harden_best_response_name(arm));
        let hard_dir = stage_dir(&run_dir, 5, &report::hardened_name(arm));
        let check_dir = stage_dir(&run_dir, 5, &report::best_response_name(&report::hardened_name(arm)));
        for d in [&final_dir, &br_dir, &hard_dir, &check_dir] {
            assert!(d.join(run::STAGE_DONE).exists(), "{} finished", d.display());
        }
        let policy = |d: &Path| mrs::rl::Policy::load(d, tch::Device::Cpu).unwrap();
        assert!(policy(&final_dir).meta.update_rounds > 0, "{arm} trained, else equality proves nothing");
        assert!(policy(&br_dir).meta.update_rounds > 0, "{arm}'s best response trained");
        assert_eq!(policy(&hard_dir).meta.update_rounds, 0, "{arm}'s hardening holds its start");
        assert_eq!(policy(&hard_dir).meta.env_steps, 240, "the `harden` budget");

        let (a, b, h) = (checkpoint(&final_dir), checkpoint(&br_dir), checkpoint(&hard_dir));
        let names = per_agent(&h, ids.len() as i64);
        for prefix in ["actor.", "critic.", "target_actor.", "target_critic.", "actor_opt.", "critic_opt."] {
            assert!(names.iter().any(|x| x.starts_with(prefix)), "no per-agent `{prefix}` tensors");
        }
        for name in &names {
            for (i, id) in ids.iter().enumerate() {
                let got = h[name].get(i as i64);
                // The predators from the arm's final run, the prey from the best response.
                let (from, source) =
                    if id.starts_with("predator") { (&a, arm) } else { (&b, "its best response") };
                assert!(
                    got.equal(&from[name].get(i as i64)),
                    "{arm}: hardening {name} of {id} is not {source}'s"
                );
            }
        }
        let prey = ids.len() as i64 - 1;
        assert!(!b["actor.w0"].get(prey).equal(&a["actor.w0"].get(prey)), "the best response's prey is new");
        // The best response played the arm's own, frozen, predators.
        assert!(b["actor.w0"].get(0).equal(&a["actor.w0"].get(0)), "{arm}: best response against the arm");

        // The arm is judged as hardened: its rounds are the hardening run's (its own co-trained opponents,
        // the scripted ones) and its exploitability check is trained against the hardening run.
        let wins = |d: &Path, file: &str| {
            let records = report::read_records(&d.join(file)).unwrap();
            (records.iter().filter(|r| r.winner.as_deref() == Some("predators")).count(), records.len())
        };
        let seed = &json["seeds"][0][key];
        assert_eq!(wins(&hard_dir, report::EVAL_ROUNDS).1, 4);
        assert_eq!(seed["win_rate"]["count"], wins(&hard_dir, report::EVAL_ROUNDS).0 as u64);
        assert_eq!(seed["scripted_win_rate"]["count"], wins(&hard_dir, report::EVAL_SCRIPTED).0 as u64);
        let second = stage_dir(&run_dir, 5, &report::nth_best_response_name(&report::hardened_name(arm), 1));
        let (w1, w2) = (wins(&check_dir, report::EVAL_ROUNDS).0, wins(&second, report::EVAL_ROUNDS).0);
        assert_eq!(seed["best_response_win_rate"]["count"], (w1 + w2) as u64, "pooled over both");
        assert_eq!(seed["best_response_worst_win_rate"]["count"], w1.min(w2) as u64);
        let (c1, c2) = (checkpoint(&check_dir), checkpoint(&second));
        for (d, c) in [(&check_dir, &c1), (&second, &c2)] {
            assert!(c["actor.w0"].get(0).equal(&h["actor.w0"].get(0)), "{arm}: the check plays the hardened");
            assert!(policy(d).meta.update_rounds > 0);
        }
        assert_ne!(policy(&check_dir).meta.seed, policy(&second).meta.seed, "each check from its own seed");
        assert!(!c1["actor.w0"].get(prey).equal(&c2["actor.w0"].get(prey)), "two different best responses");
        // Computation time: the arm's runs, its best response for hardening and its hardening run.
        let wall = |d: &Path| {
            let records = report::read_records(&d.join(report::METRICS)).unwrap();
            assert!(!records.is_empty(), "{}: no finished episode", d.display());
            records.last().unwrap().wall_s
        };
        let expected = wall(&final_dir) + wall(&br_dir) + wall(&hard_dir);
        let got = seed["computation_s"].as_f64().unwrap();
        assert!((got - expected).abs() < 1e-9, "{arm}: computation {got} s, runs {expected} s");
    }
    let manifest = report::Manifest::read(&run_dir).unwrap();
    assert_eq!(manifest.final_name("baseline"), "harden-baseline");
}
