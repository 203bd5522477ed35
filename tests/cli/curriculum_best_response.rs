//! `best_response_trainer`: the best responses train with their own trainer, not the target stage's, so
//! the exploitability check keeps its strength when the arms' recipe changes; without it they take the
//! target stage's.

use mrs::curriculum::{self, run};
use mrs::rl::ConfigFlags;

fn configs(extra: &str) -> (mrs::rl::Config, mrs::rl::Config) {
    let root = crate::support::root();
    let tmp = tempfile::tempdir().unwrap();
    let text = format!(
        r#"Curriculum(
    stages: [(scenario: "{}", budget: Episodes(10), replay: 400)],
    seeds: [1],
    eval_rounds: 2,
    trainer: (batch_size: 32, update_every: 8, learning_starts: 300),
    {extra}
)"#,
        root.join("scenarios/scenario1.ron").display()
    );
    let file = tmp.path().join("br.ron");
    std::fs::write(&file, text).unwrap();
    let resolved = curriculum::check(&file).unwrap();
    let c = &resolved.curriculum;
    let flags = ConfigFlags::default();
    let stage = run::stage_config(&resolved, &c.stages[0], &flags).unwrap();
    let br = run::stage_config(&resolved, &c.best_response_stage().unwrap(), &flags).unwrap();
    (stage, br)
}

#[test]
fn best_responses_take_their_own_trainer_when_the_file_gives_one() {
    let (stage, br) = configs("best_response_trainer: (batch_size: 64, update_every: 4),");
    assert_eq!((stage.batch_size, stage.update_every, stage.learning_starts), (32, 8, 300));
    // The best responses' trainer replaces the file's (as a stage's own `trainer` does): fields it does
    // not set keep the defaults, not the stages' values; the replay buffer is the target stage's.
    let default = mrs::rl::Config::default();
    assert_eq!((br.batch_size, br.update_every, br.learning_starts), (64, 4, default.learning_starts));
    assert_eq!((stage.buffer_size, br.buffer_size), (400, 400));
    assert_eq!(br.torch_threads, 1, "one libtorch thread per run, as every stage");
}

#[test]
fn best_responses_take_the_target_stages_trainer_by_default() {
    let (stage, br) = configs("");
    assert_eq!((br.batch_size, br.update_every, br.learning_starts), (32, 8, 300));
    assert_eq!(br.buffer_size, stage.buffer_size);
}
