//! Trainer end to end on the toy pursuit env: it learns, resumes after a kill, and checkpoints atomically.

use mrs::rl::toy::{Pursuit, PursuitConfig};
use mrs::rl::{Algo, Budget, Config, Policy, RolePolicy, TrainJob, train_env};
use std::path::Path;

fn small_config() -> Config {
    Config {
        batch_size: 256,
        buffer_size: 50_000,
        learning_starts: 1_000,
        update_every: 25,
        num_envs: 8,
        explore_noise: 0.3,
        explore_noise_final: 0.1,
        explore_decay_steps: 20_000,
        checkpoint_every: 2_000,
        torch_threads: 1,
        // Pinned: this toy's tests were sized with openai/maddpg's learning rates and one actor per agent
        // (the defaults before the learning benchmark's recipe).
        actor_lr: 1e-2,
        critic_lr: 1e-2,
        share_params: false,
        ..Config::default()
    }
}

fn job(dir: &Path, algo: Algo, steps: u64, seed: u64) -> TrainJob {
    let mut job = TrainJob::new(None, algo, Budget::Steps(steps), seed, dir.to_path_buf());
    job.config = small_config();
    job.policies.insert("prey".into(), RolePolicy::Scripted);
    job
}

fn env(num_envs: usize) -> Pursuit {
    Pursuit::new(PursuitConfig { num_envs, ..PursuitConfig::default() })
}

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("mrs-rl-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn smoke_train_writes_run_dir() {
    let dir = tmp("smoke");
    let summary = train_env(&job(&dir, Algo::Maddpg, 3_000, 1), &mut env(8)).unwrap();
    assert!(summary.env_steps >= 3_000);
    assert!(summary.update_rounds > 0);
    assert!(dir.join("checkpoint.safetensors").exists());
    assert!(dir.join("config.ron").exists());
    let records = mrs::run::read_metrics(&dir).unwrap();
    assert_eq!(records.len() as u64, summary.episodes);
    let policy = Policy::load(&dir, tch::Device::Cpu).unwrap();
    assert_eq!(policy.meta.agents, vec!["predator#0", "predator#1", "prey#0"]);
}

fn tensors(dir: &Path) -> Vec<(String, tch::Tensor)> {
    let mut v: Vec<_> =
        mrs::run::read_checkpoint(&dir.join("checkpoint.safetensors")).unwrap().into_iter().collect();
    v.retain(|(k, _)| k != "meta");
    v.sort_by(|a, b| a.0.cmp(&b.0));
    v
}

fn same(a: &[(String, tch::Tensor)], b: &[(String, tch::Tensor)]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|((na, ta), (nb, tb))| na == nb && ta.equal(tb))
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
    }
}

/// Same seed → bit-identical networks; a kill after the last checkpoint loses nothing the checkpoint
/// covers; resuming is deterministic given the checkpoint and continues the counters and metrics.
#[test]
fn determinism_kill_and_resume() {
    let (a, b) = (tmp("det-a"), tmp("det-b"));
    train_env(&job(&a, Algo::Maddpg, 2_400, 7), &mut env(8)).unwrap();
    train_env(&job(&b, Algo::Maddpg, 2_400, 7), &mut env(8)).unwrap();
    assert!(same(&tensors(&a), &tensors(&b)), "same seed must give the same weights");

    // Kill at 3 000 steps: the checkpoint (every 2 000) is at 2 000; metrics after it exist on disk.
    let killed = tmp("killed");
    let mut j = job(&killed, Algo::Maddpg, 5_000, 7);
    j.abort_after_steps = Some(3_000);
    let s = train_env(&j, &mut env(8)).unwrap();
    assert_eq!(s.env_steps, 3_000);
    let at_kill = tensors(&killed);
    let meta = mrs::rl::Policy::load(&killed, tch::Device::Cpu).unwrap().meta;
    assert_eq!(meta.env_steps, 2_000);
    // The checkpoint at 2 000 steps equals an unkilled run's state at 2 000 steps.
    let straight = tmp("straight");
    let mut j2k = job(&straight, Algo::Maddpg, 2_000, 7);
    j2k.config.checkpoint_every = 1_000_000;
    train_env(&j2k, &mut env(8)).unwrap();
    assert!(same(&tensors(&straight), &at_kill), "checkpoint must hold the state at its step");

    let copy = tmp("killed-copy");
    copy_dir(&killed, &copy);
    for dir in [&killed, &copy] {
        let mut r = job(dir, Algo::Maddpg, 5_000, 7);
        r.resume = true;
        let s = train_env(&r, &mut env(8)).unwrap();
        assert_eq!(s.env_steps, 5_000);
        let records = mrs::run::read_metrics(dir).unwrap();
        let episodes: Vec<u64> = records.iter().map(|r| r.episode).collect();
        assert_eq!(
            episodes,
            (1..=s.episodes).collect::<Vec<_>>(),
            "episodes continue without gaps or repeats"
        );
        assert!(records.windows(2).all(|w| w[0].env_steps <= w[1].env_steps));
    }
    assert!(same(&tensors(&killed), &tensors(&copy)), "resume is deterministic given the checkpoint");
    assert!(!same(&tensors(&killed), &at_kill), "the resumed run trained further");

    // Resume is exact: the killed-and-resumed run ends where an uninterrupted run of the same seed ends,
    // every tensor (replay buffer, environment states and collection state included) and every metrics
    // line but the wall-clock seconds.
    let whole = tmp("whole");
    train_env(&job(&whole, Algo::Maddpg, 5_000, 7), &mut env(8)).unwrap();
    assert!(same(&tensors(&killed), &tensors(&whole)), "a killed and resumed run must equal an unkilled one");
    let strip = |dir: &Path| {
        let mut r = mrs::run::read_metrics(dir).unwrap();
        r.iter_mut().for_each(|x| x.wall_s = 0.0);
        r
    };
    assert_eq!(strip(&killed), strip(&whole));
    let names: Vec<String> = tensors(&whole).into_iter().map(|(k, _)| k).collect();
    for part in ["replay.obs", "env.state", "pending.obs", "episode.returns", "collect.obs"] {
        assert!(names.iter().any(|k| k == part), "checkpoint lacks `{part}`: {names:?}");
    }
}

/// Named tensors, as a checkpoint holds them.
type Named = Vec<(String, tch::Tensor)>;

/// A checkpoint whose weights are NaN is refused on load even when its checksum matches (a file
/// written by a broken run or edited on purpose), as is one whose bytes no longer match the checksum.
#[test]
fn checkpoints_are_verified_on_load() {
    let dir = tmp("verify");
    train_env(&job(&dir, Algo::Maddpg, 400, 3), &mut env(8)).unwrap();
    let path = dir.join("checkpoint.safetensors");
    let state = mrs::run::read_checkpoint(&path).unwrap();
    let meta = Policy::load(&dir, tch::Device::Cpu).unwrap().meta;
    let rewrite = |edit: &dyn Fn(&mut Named), reseal: bool| {
        let mut tensors: Named =
            state.iter().filter(|(k, _)| *k != "meta").map(|(k, t)| (k.clone(), t.copy())).collect();
        edit(&mut tensors);
        let mut m = meta.clone();
        if reseal {
            m.checksum = mrs::run::tensor_digest(tensors.iter().map(|(k, t)| (k.as_str(), t))).unwrap();
        }
        let bytes = serde_json::to_string(&m).unwrap();
        tensors.push(("meta".into(), tch::Tensor::from_slice(bytes.as_bytes())));
        mrs::run::write_checkpoint(&path, &tensors, &Default::default()).unwrap();
    };
    let nan = |t: &mut Named| {
        for (k, v) in t.iter_mut() {
            if k == "actor.w0" {
                *v = v.fill(f64::NAN);
            }
        }
    };
    rewrite(&nan, true);
    let err = format!("{:#}", Policy::load(&dir, tch::Device::Cpu).unwrap_err());
    assert!(err.contains("damaged checkpoint: tensor `actor.w0` holds NaN"), "{err}");
    rewrite(&nan, false);
    let err = format!("{:#}", Policy::load(&dir, tch::Device::Cpu).unwrap_err());
    assert!(err.contains("do not match the checksum"), "{err}");
}

/// A checkpoint written before checkpoints held the collection state (no replay buffer, environments or
/// checksum) still resumes, with an empty buffer and fresh environments, as such runs always did.
#[test]
fn older_checkpoints_still_resume() {
    let dir = tmp("older");
    train_env(&job(&dir, Algo::Maddpg, 800, 4), &mut env(8)).unwrap();
    let path = dir.join("checkpoint.safetensors");
    let state = mrs::run::read_checkpoint(&path).unwrap();
    let mut meta = Policy::load(&dir, tch::Device::Cpu).unwrap().meta;
    (meta.exact, meta.checksum) = (false, String::new());
    let new = ["replay.", "env.", "collect.", "pending.", "episode.", "meta"];
    let mut tensors: Named = state
        .iter()
        .filter(|(k, _)| !new.iter().any(|p| k.starts_with(p)))
        .map(|(k, t)| (k.clone(), t.copy()))
        .collect();
    tensors.push(("meta".into(), tch::Tensor::from_slice(serde_json::to_string(&meta).unwrap().as_bytes())));
    mrs::run::write_checkpoint(&path, &tensors, &Default::default()).unwrap();
    let mut resumed = job(&dir, Algo::Maddpg, 1_600, 4);
    resumed.resume = true;
    let s = train_env(&resumed, &mut env(8)).unwrap();
    assert_eq!(s.env_steps, 1_600);
    let meta = Policy::load(&dir, tch::Device::Cpu).unwrap().meta;
    assert!(meta.exact && !meta.checksum.is_empty(), "the resumed run writes full checkpoints again");
}

/// Predators trained with MADDPG (and DDPG) against the scripted prey capture it clearly more often than
/// random predators do, for every seed tried.
#[test]
fn training_learns_against_scripted_prey() {
    use mrs::rl::eval::{Rounds, Source, evaluate_env};
    let rounds = Rounds::new(256, 99, tch::Device::Cpu);
    let mut baseline_env = env(32);
    let random = evaluate_env(&mut baseline_env, &Source::Random, &Source::Scripted, &rounds).unwrap();
    for (algo, seed) in [(Algo::Maddpg, 1), (Algo::Maddpg, 2), (Algo::Ddpg, 1)] {
        let dir = tmp(&format!("learn-{}-{seed}", algo.name()));
        train_env(&job(&dir, algo, 12_000, seed), &mut env(8)).unwrap();
        let trained =
            evaluate_env(&mut env(32), &Source::Run(dir.clone()), &Source::Scripted, &rounds).unwrap();
        eprintln!("{algo:?} seed {seed}: trained {:.2} vs random {:.2}", trained.wins.rate, random.wins.rate);
        assert!(
            trained.wins.lo > random.wins.hi,
            "{algo:?} seed {seed}: trained win rate {:?} not clearly above random {:?}",
            trained.wins,
            random.wins
        );
    }
}

/// n-step returns (`n_step: 3`) keep resume exact: the open one-step transitions of every environment
/// travel in the checkpoint, so a run killed at 3 000 steps and resumed ends bit-identical to an
/// uninterrupted one, and its buffer holds the per-transition discounts.
#[test]
fn n_step_runs_resume_exactly() {
    let three = |dir: &Path, steps: u64| {
        let mut j = job(dir, Algo::Maddpg, steps, 11);
        j.config.n_step = 3;
        j
    };
    let killed = tmp("nstep-killed");
    let mut j = three(&killed, 5_000);
    j.abort_after_steps = Some(3_000);
    train_env(&j, &mut env(8)).unwrap();
    let mut r = three(&killed, 5_000);
    r.resume = true;
    train_env(&r, &mut env(8)).unwrap();
    let whole = tmp("nstep-whole");
    train_env(&three(&whole, 5_000), &mut env(8)).unwrap();
    assert!(
        same(&tensors(&killed), &tensors(&whole)),
        "a killed and resumed n-step run must equal an unkilled one"
    );
    let t = tensors(&whole);
    let discount = &t.iter().find(|(k, _)| k == "replay.discount").expect("n-step buffers keep discounts").1;
    let d: Vec<f32> = Vec::try_from(discount).unwrap();
    let g = 0.95f32;
    // Mid-episode transitions bootstrap three steps on; the last two of an episode one or two steps on.
    assert!(d.iter().all(|&x| [g, g * g, g * g * g].iter().any(|y| (x - y).abs() < 1e-6)), "{d:?}");
    assert!(d.iter().filter(|&&x| (x - g * g * g).abs() < 1e-6).count() > d.len() / 2);
}

/// Opponent sampling (`pool_teams`): with both teams trained, a share of the prey's episodes is played
/// by its past actors, which the checkpoint carries (`pool.*`), so a run killed at 3 000 steps and
/// resumed ends bit-identical to an uninterrupted one; and the pool changes what is played (the run
/// differs from the same seed without it). A pool whose team nobody learns against is off.
#[test]
fn opponent_pool_plays_past_actors_and_resumes_exactly() {
    let pooled = |dir: &Path, steps: u64, teams: &[&str]| {
        let mut j = job(dir, Algo::Maddpg, steps, 5);
        j.policies.clear();
        j.config.pool_teams = teams.iter().map(|t| t.to_string()).collect();
        j.config.pool_every = 500;
        j.config.pool_size = 3;
        j
    };
    let killed = tmp("pool-killed");
    let mut j = pooled(&killed, 5_000, &["prey"]);
    j.abort_after_steps = Some(3_000);
    train_env(&j, &mut env(8)).unwrap();
    let mut r = pooled(&killed, 5_000, &["prey"]);
    r.resume = true;
    train_env(&r, &mut env(8)).unwrap();
    let whole = tmp("pool-whole");
    train_env(&pooled(&whole, 5_000, &["prey"]), &mut env(8)).unwrap();
    let t = tensors(&whole);
    assert!(same(&tensors(&killed), &t), "a killed and resumed pooled run must equal an unkilled one");
    let names: Vec<&str> = t.iter().map(|(k, _)| k.as_str()).collect();
    for k in ["pool.meta", "pool.playing", "pool.0", "pool.1", "pool.2"] {
        assert!(names.contains(&k), "checkpoint lacks {k}: {names:?}");
    }
    assert!(!names.contains(&"pool.3"), "pool_size 3 keeps three snapshots");
    let meta: Vec<i64> = Vec::try_from(&t.iter().find(|(k, _)| k == "pool.meta").unwrap().1).unwrap();
    // One snapshot at step 0 and one every 500 env steps after it, up to 5 000.
    assert!(meta[0] >= 10 && meta[1] > 5_000 - 500, "{meta:?}");
    let plain = tmp("pool-off");
    train_env(&pooled(&plain, 5_000, &[]), &mut env(8)).unwrap();
    assert!(!same(&tensors(&plain), &t), "playing past actors must change the run");
    // The prey scripted: nobody trained learns against the predators, so pooling them is off and the run
    // is the unpooled one, bit for bit.
    let scripted = |dir: &Path, teams: &[&str]| {
        let mut j = pooled(dir, 2_000, teams);
        j.policies.insert("prey".into(), RolePolicy::Scripted);
        j
    };
    let (a, b) = (tmp("pool-idle"), tmp("pool-none"));
    train_env(&scripted(&a, &["predators"]), &mut env(8)).unwrap();
    train_env(&scripted(&b, &[]), &mut env(8)).unwrap();
    assert!(same(&tensors(&a), &tensors(&b)));
    let mut bad = pooled(&tmp("pool-bad"), 1_000, &["wolves"]);
    bad.policies.clear();
    let err = train_env(&bad, &mut env(8)).unwrap_err().to_string();
    assert!(err.contains("no team `wolves`") && err.contains("predators"), "{err}");
}

/// A MADDPG job of `steps` env steps (seed 5) with both teams pooled and a share `share` of the prey's
/// episodes played by the toy's scripted policy (`pool_scripted`), no snapshot play.
fn scripted_prey_job(dir: &Path, steps: u64, share: f64) -> TrainJob {
    let mut j = job(dir, Algo::Maddpg, steps, 5);
    j.policies.clear();
    j.config.pool_teams = vec!["predators".into(), "prey".into()];
    j.config.pool_share = 0.0;
    j.config.pool_scripted = share;
    j.config.pool_scripted_teams = vec!["prey".into()];
    j
}

/// `pool_scripted` hands a share of a pooled team's episodes to the scenario's scripted policy. With a
/// share of 1 and no exploration noise every prey action in the buffer is the toy's scripted one, a unit
/// vector (the prey's own actor, a tanh layer, gives none: checked on the same run with a share of 0),
/// the checkpoint marks every prey episode as scripted (`pool.playing` −2), and a run killed at 3,000
/// steps and resumed ends bit-identical to an uninterrupted one. A team outside `pool_teams` is refused.
#[test]
fn pool_scripted_plays_the_scripted_policy_for_a_share_of_episodes() {
    let job_with = |dir: &Path, steps: u64, share: f64| {
        let mut j = scripted_prey_job(dir, steps, share);
        j.config.explore_noise = 0.0;
        j.config.explore_noise_final = 0.0;
        j.config.guide_scripted = 0.0;
        j
    };
    // Prey actions (the last agent's two outputs) of every buffered transition, as vector lengths.
    let prey_norms = |dir: &Path| -> Vec<f32> {
        let t = tensors(dir);
        let act: Vec<f32> = Vec::try_from(&t.iter().find(|(k, _)| k == "replay.act").unwrap().1).unwrap();
        let n = PursuitConfig::default().predators + 1;
        act.chunks(n * 2).map(|row| (row[2 * n - 2].powi(2) + row[2 * n - 1].powi(2)).sqrt()).collect()
    };
    let whole = tmp("pool-scripted-whole");
    train_env(&job_with(&whole, 5_000, 1.0), &mut env(8)).unwrap();
    let norms = prey_norms(&whole);
    assert!(norms.len() >= 4_000 && norms.iter().all(|x| (x - 1.0).abs() < 1e-4), "scripted prey moves");
    let t = tensors(&whole);
    let playing: Vec<i64> = Vec::try_from(&t.iter().find(|(k, _)| k == "pool.playing").unwrap().1).unwrap();
    // [B][T]: the predators' column plays their current actors (−1), the prey's the scripted policy (−2).
    assert!(playing.chunks(2).all(|r| r == [-1, -2]), "{playing:?}");
    let own = tmp("pool-scripted-off");
    train_env(&job_with(&own, 2_000, 0.0), &mut env(8)).unwrap();
    assert!(prey_norms(&own).iter().filter(|x| (*x - 1.0).abs() > 1e-3).count() > 1_000, "the prey's actor");
    let killed = tmp("pool-scripted-killed");
    let mut j = job_with(&killed, 5_000, 0.5);
    j.abort_after_steps = Some(3_000);
    train_env(&j, &mut env(8)).unwrap();
    let mut r = job_with(&killed, 5_000, 0.5);
    r.resume = true;
    train_env(&r, &mut env(8)).unwrap();
    let half = tmp("pool-scripted-half");
    train_env(&job_with(&half, 5_000, 0.5), &mut env(8)).unwrap();
    assert!(same(&tensors(&killed), &tensors(&half)), "a killed and resumed run must equal an unkilled one");
    let mut bad = job_with(&tmp("pool-scripted-bad"), 1_000, 0.5);
    bad.config.pool_teams = vec!["predators".into()];
    let err = train_env(&bad, &mut env(8)).unwrap_err().to_string();
    assert!(err.contains("pool_scripted_teams must be teams of pool_teams"), "{err}");
}

/// `pool_scripted_hold` marks a share of the scripted policy's episodes as held back, with the step the
/// prey holds to (1..=horizon) in `pool.playing` as `−2 − w`; with both shares 1 every prey episode is
/// held back, the predators' never, and a run killed at 3,000 steps and resumed ends bit-identical to
/// an uninterrupted one (the held entries survive the checkpoint).
#[test]
fn pool_scripted_hold_marks_held_back_episodes_and_resumes_exactly() {
    let job_with = |dir: &Path| {
        let mut j = scripted_prey_job(dir, 5_000, 1.0);
        j.config.pool_scripted_hold = 1.0;
        j.config.guide_scripted = 0.0;
        j
    };
    let whole = tmp("pool-hold-whole");
    train_env(&job_with(&whole), &mut env(8)).unwrap();
    let t = tensors(&whole);
    let playing: Vec<i64> = Vec::try_from(&t.iter().find(|(k, _)| k == "pool.playing").unwrap().1).unwrap();
    let horizon = i64::from(PursuitConfig::default().horizon);
    assert!(playing.chunks(2).all(|r| r[0] == -1 && (-2 - horizon..-2).contains(&r[1])), "{playing:?}");
    let killed = tmp("pool-hold-killed");
    let mut j = job_with(&killed);
    j.abort_after_steps = Some(3_000);
    train_env(&j, &mut env(8)).unwrap();
    let mut r = job_with(&killed);
    r.resume = true;
    train_env(&r, &mut env(8)).unwrap();
    assert!(same(&tensors(&killed), &tensors(&whole)), "a killed and resumed run must equal an unkilled one");
}

/// `pool_scripted_hold_learn: false`: with every prey episode played by the held-back scripted prey,
/// the prey's transitions are masked out of its own losses, so its actor and critic end exactly as they
/// started (a run too short to update gives those weights, from the same seed), while the predators
/// learn from the same episodes. With it true (the default) the prey learns from them too.
#[test]
fn a_held_back_prey_team_does_not_learn_from_its_waiting_when_told_not_to() {
    let job_with = |dir: &Path, steps: u64, learn: bool| {
        let mut j = scripted_prey_job(dir, steps, 1.0);
        j.config.pool_scripted_hold = 1.0;
        j.config.pool_scripted_hold_learn = learn;
        j.config.guide_scripted = 0.0;
        j
    };
    let run = |name: &str, steps: u64, learn: bool| {
        let dir = tmp(name);
        train_env(&job_with(&dir, steps, learn), &mut env(8)).unwrap();
        tensors(&dir)
    };
    let start = run("hold-learn-start", 8, true);
    let (kept, learnt) = (run("hold-learn-off", 3_000, false), run("hold-learn-on", 3_000, true));
    let nets = |t: &[(String, tch::Tensor)]| -> Vec<(String, tch::Tensor)> {
        t.iter()
            .filter(|(k, _)| k.starts_with("actor.") || k.starts_with("critic."))
            .map(|(k, v)| (k.clone(), v.shallow_clone()))
            .collect()
    };
    let (start, kept, learnt) = (nets(&start), nets(&kept), nets(&learnt));
    assert!(!start.is_empty(), "no actor or critic tensors found");
    let prey = PursuitConfig::default().predators as i64; // the prey is the agent after the predators
    for ((name, s), ((_, k), (_, l))) in start.iter().zip(kept.iter().zip(&learnt)) {
        assert!(k.get(prey).equal(&s.get(prey)), "{name}: the prey must not learn from held-back episodes");
        assert!(!k.get(0).equal(&s.get(0)), "{name}: the predators learn from them");
        assert!(!l.get(prey).equal(&s.get(prey)), "{name}: by default the prey learns from them");
    }
}

/// `pool_share_teams` limits snapshot play to the teams it names: with `pool_share` 1 and
/// `["prey"]`, the prey's episodes are played by its snapshots while the predators always play their
/// current actors (their snapshots only kept); without it both teams' columns hold snapshots. A team
/// outside `pool_teams` is refused.
#[test]
fn pool_share_teams_limits_snapshot_play_to_the_teams_named() {
    let job_with = |dir: &Path, teams: Vec<String>| {
        let mut j = job(dir, Algo::Maddpg, 4_000, 5);
        j.policies.clear();
        j.config.pool_teams = vec!["predators".into(), "prey".into()];
        j.config.pool_share = 1.0;
        j.config.pool_share_teams = teams;
        j.config.pool_every = 500;
        j.config.guide_scripted = 0.0;
        j
    };
    let playing = |dir: &Path| -> Vec<i64> {
        let t = tensors(dir);
        Vec::try_from(&t.iter().find(|(k, _)| k == "pool.playing").unwrap().1).unwrap()
    };
    let prey_only = tmp("pool-share-prey");
    train_env(&job_with(&prey_only, vec!["prey".into()]), &mut env(8)).unwrap();
    // [B][T]: the predators' column, then the prey's.
    let p = playing(&prey_only);
    assert!(p.chunks(2).all(|r| r[0] == -1 && r[1] >= 0), "{p:?}");
    let both = tmp("pool-share-both");
    train_env(&job_with(&both, Vec::new()), &mut env(8)).unwrap();
    let p = playing(&both);
    assert!(p.chunks(2).all(|r| r[0] >= 0 && r[1] >= 0), "{p:?}");
    let mut bad = job_with(&tmp("pool-share-bad"), vec!["prey".into()]);
    bad.config.pool_teams = vec!["predators".into()];
    let err = train_env(&bad, &mut env(8)).unwrap_err().to_string();
    assert!(err.contains("pool_share_teams must be teams of pool_teams"), "{err}");
}

/// Opponents that held their weights (`finish_teams`) are the same networks in several candidates: the
/// final choice plays them once (`same_as`, `rounds_against`) instead of replaying identical rounds, for
/// `select_rounds` or, with `select_pool_rounds`, those candidates' rounds pooled. Here the prey holds
/// from env step 400 on, so the three snapshots (at 2,500, 3,000 and 3,500) and the latest actors share
/// one prey: every predator candidate plays 8 (pooled: 4 × 8) rounds against it, its score the same in
/// every column.
#[test]
fn final_choice_plays_opponents_that_held_their_weights_once() {
    let once = held_choice("select-held", false);
    assert_eq!((once.same_as.clone(), once.rounds_against.clone()), (vec![0; 4], vec![8; 4]));
    let pooled = held_choice("select-held-pooled", true);
    assert_eq!((pooled.same_as.clone(), pooled.rounds_against.clone()), (vec![0; 4], vec![32; 4]));
    for (s, rounds) in [(&once, 8.0), (&pooled, 32.0)] {
        for (row, m) in s.scores.iter().zip(&s.mean) {
            assert!(row.iter().all(|v| v == &row[0] && (v * rounds).fract() == 0.0), "{row:?}");
            assert_eq!(*m, row[0]);
        }
    }
}

/// A 4,000-step run of every role trained whose predators and prey keep three snapshots (one every 500
/// env steps) without playing them (`pool_share: 0`), and whose predators' final actors are chosen among
/// them in 8 rounds per pair.
fn select_job(dir: &Path) -> TrainJob {
    let mut j = job(dir, Algo::Maddpg, 4_000, 5);
    j.policies.clear();
    j.config.pool_teams = vec!["predators".into(), "prey".into()];
    j.config.pool_every = 500;
    j.config.pool_size = 3;
    j.config.pool_share = 0.0;
    j.config.select_teams = vec!["predators".into()];
    j.config.select_rounds = 8;
    j
}

/// The final choice of a run whose prey holds from env step 400 on (see the test above); also checks
/// that the predators' snapshots differ while the prey's are one network.
fn held_choice(name: &str, pool_rounds: bool) -> mrs::rl::pool::Selection {
    let dir = tmp(name);
    let mut j = select_job(&dir);
    j.config.finish_teams = vec!["predators".into()];
    j.config.finish_share = 0.9;
    j.config.select_pool_rounds = pool_rounds;
    train_env(&j, &mut env(8)).unwrap();
    let text = std::fs::read_to_string(dir.join("selection.json")).unwrap();
    let mut sel: Vec<mrs::rl::pool::Selection> = serde_json::from_str(&text).unwrap();
    assert_eq!(sel.len(), 1, "{text}");
    assert_eq!(sel[0].candidates.len(), 4, "{text}");
    // The predators kept learning, so their candidates differ: the choice still has something to pick.
    let t = tensors(&dir);
    let pool: Vec<_> = (0..3)
        .map(|k| t.iter().find(|(n, _)| *n == format!("pool.{k}")).unwrap().1.shallow_clone())
        .collect();
    assert!(!pool[0].get(0).equal(&pool[1].get(0)), "the predators' snapshots should differ");
    assert!(pool[0].get(2).equal(&pool[1].get(2)) && pool[1].get(2).equal(&pool[2].get(2)), "the prey held");
    sel.remove(0)
}

/// With `pool_scripted`, the final choice also scores every candidate against the scripted policy of
/// the team whose episodes it shares (here half of the prey's): `selection.json` holds one win rate per
/// candidate against it (multiples of 1/8 for 8 rounds), and each candidate's mean is the expected win
/// rate over the prey's training mixture, half the scripted prey and half the mean over the prey's
/// candidates. The kept candidate has the best such mean, the newest on a tie.
#[test]
fn final_choice_scores_the_scripted_opponents_with_their_share() {
    let dir = tmp("select-scripted");
    let mut j = select_job(&dir);
    j.config.pool_scripted = 0.5;
    j.config.pool_scripted_teams = vec!["prey".into()];
    train_env(&j, &mut env(8)).unwrap();
    let text = std::fs::read_to_string(dir.join("selection.json")).unwrap();
    let sel: Vec<mrs::rl::pool::Selection> = serde_json::from_str(&text).unwrap();
    let s = &sel[0];
    assert_eq!((s.candidates.len(), s.scripted.len(), s.scripted_share), (4, 4, 0.5), "{text}");
    assert!(s.scripted.iter().all(|v| (0.0..=1.0).contains(v) && (v * 8.0).fract() == 0.0), "{text}");
    for ((row, w), m) in s.scores.iter().zip(&s.scripted).zip(&s.mean) {
        let history = row.iter().sum::<f64>() / row.len() as f64;
        assert!((0.5 * w + 0.5 * history - m).abs() < 1e-12, "{text}");
    }
    let best = s.mean.iter().cloned().fold(f64::MIN, f64::max);
    assert_eq!(s.mean[s.chosen], best);
    assert!(s.mean[s.chosen + 1..].iter().all(|&m| m < best), "ties go to the newest: {:?}", s.mean);
}

/// `select_hold`: every candidate also plays `select_rounds` rounds against the prey's scripted policy
/// holding back, which count in its mean with that weight; the rest of the mean is as without it, and the
/// training before the choice is untouched (the scores against the pool are the same as a run without
/// `select_hold`). The toy pursuit's scripted prey has no holding back (`TrainEnv`'s default ignores
/// it), so there the held rounds are the scripted ones, round for round.
#[test]
fn final_choice_weighs_rounds_against_a_held_back_scripted_prey_with_select_hold() {
    let choice = |name: &str, hold: f64| {
        let dir = tmp(name);
        let mut j = select_job(&dir);
        j.config.pool_scripted = 0.5;
        j.config.pool_scripted_teams = vec!["prey".into()];
        j.config.select_hold = hold;
        train_env(&j, &mut env(8)).unwrap();
        let text = std::fs::read_to_string(dir.join("selection.json")).unwrap();
        let mut sel: Vec<mrs::rl::pool::Selection> = serde_json::from_str(&text).unwrap();
        sel.remove(0)
    };
    let (plain, s) = (choice("select-hold-off", 0.0), choice("select-hold-on", 0.25));
    assert!(plain.held.is_empty() && plain.held_share == 0.0);
    assert_eq!((s.held.len(), s.held_share), (4, 0.25));
    assert_eq!(
        (&s.scores, &s.scripted),
        (&plain.scores, &plain.scripted),
        "training before the choice is the same"
    );
    assert_eq!(s.held, s.scripted, "the toy's scripted prey does not hold back");
    for (((row, w), h), m) in s.scores.iter().zip(&s.scripted).zip(&s.held).zip(&s.mean) {
        let history = row.iter().sum::<f64>() / row.len() as f64;
        assert!((0.25 * h + 0.75 * (0.5 * w + 0.5 * history) - m).abs() < 1e-12, "{:?}", s.mean);
    }
    let best = s.mean.iter().cloned().fold(f64::MIN, f64::max);
    assert_eq!(s.mean[s.chosen], best);
    let bad = Config { select_hold: 1.5, ..Config::default() };
    assert!(bad.validate().unwrap_err().contains("select_hold must be in 0..=1"));
}

/// The final choice among snapshots (`select_teams`): `selection.json` scores every predator candidate
/// (each snapshot, then the latest actors) against every candidate of the prey, and the run keeps the one
/// with the best mean score. Against the same run without the choice, only the predators' actors and
/// their targets differ, and they are bit for bit the chosen snapshot from the pool (the training
/// environments, replay, critics and pool are untouched: the rounds are played on the environments and
/// their state put back). Reopening the finished run chooses nothing again; `pool_share: 0` keeps the
/// snapshots without changing training; a choice without a pool is a config error.
#[test]
fn final_actors_are_the_snapshot_that_scores_best_against_the_pool() {
    let run = |dir: &Path, select: bool| {
        let mut j = job(dir, Algo::Maddpg, 4_000, 5);
        j.policies.clear();
        j.config.pool_teams = vec!["predators".into(), "prey".into()];
        j.config.pool_every = 500;
        j.config.pool_size = 3;
        if select {
            j.config.select_teams = vec!["predators".into()];
            j.config.select_rounds = 8;
        }
        j
    };
    let (chosen_dir, plain_dir) = (tmp("select-on"), tmp("select-off"));
    train_env(&run(&chosen_dir, true), &mut env(8)).unwrap();
    train_env(&run(&plain_dir, false), &mut env(8)).unwrap();
    assert!(!plain_dir.join("selection.json").exists());
    let text = std::fs::read_to_string(chosen_dir.join("selection.json")).unwrap();
    let sel: Vec<mrs::rl::pool::Selection> = serde_json::from_str(&text).unwrap();
    assert_eq!(sel.len(), 1, "{text}");
    let s = &sel[0];
    assert_eq!((s.team.as_str(), s.rounds_per_pair), ("predators", 8));
    // Three snapshots held (pool_size 3), then the latest actors.
    assert_eq!(s.candidates.len(), 4, "{:?}", s.candidates);
    assert_eq!(s.candidates.last().map(String::as_str), Some("latest"));
    assert!(s.scores.len() == 4 && s.scores.iter().all(|r| r.len() == 4));
    // The prey learns throughout, so every candidate's prey is its own: each pair plays its 8 rounds.
    assert_eq!((s.same_as.clone(), s.rounds_against.clone()), (vec![0, 1, 2, 3], vec![8; 4]));
    for (row, m) in s.scores.iter().zip(&s.mean) {
        assert!(row.iter().all(|v| (0.0..=1.0).contains(v) && (v * 8.0).fract() == 0.0), "{row:?}");
        assert!((row.iter().sum::<f64>() / 4.0 - m).abs() < 1e-12);
    }
    // No episode went to the prey's scripted policy, so the choice plays no rounds against it.
    assert!(s.scripted.is_empty() && s.scripted_share == 0.0, "{text}");
    let best = s.mean.iter().cloned().fold(f64::MIN, f64::max);
    assert_eq!(s.mean[s.chosen], best);
    assert!(s.mean[s.chosen + 1..].iter().all(|&m| m < best), "ties go to the newest: {:?}", s.mean);
    // This seed's choice is a snapshot, so the check below compares real copies.
    assert_ne!(s.chosen, 3, "{:?}", s.mean);

    let (on, off) = (tensors(&chosen_dir), tensors(&plain_dir));
    let get =
        |t: &[(String, tch::Tensor)], k: &str| t.iter().find(|(n, _)| n == k).unwrap().1.shallow_clone();
    for (k, t) in &off {
        let predator_actor = k.starts_with("actor.") || k.starts_with("target_actor.");
        let o = get(&on, k);
        if !predator_actor {
            assert!(o.equal(t), "{k} changed by the choice");
            continue;
        }
        // Agents 0 and 1 are the predators (one network each), 2 the prey.
        assert!(o.get(2).equal(&t.get(2)), "{k}: the prey's actor changed");
        assert!(!o.narrow(0, 0, 2).equal(&t.narrow(0, 0, 2)), "{k}: the predators kept the latest actors");
    }
    let number: u64 = s.candidates[s.chosen].strip_prefix("snapshot ").unwrap().parse().unwrap();
    let snap = get(&on, &format!("pool.{}", number % 3));
    for prefix in ["actor", "target_actor"] {
        let w0 = get(&on, &format!("{prefix}.w0"));
        let len = w0.size()[1] * w0.size()[2];
        for g in 0..2 {
            assert!(
                w0.get(g).reshape([-1]).equal(&snap.get(g).narrow(0, 0, len)),
                "{prefix} of predator {g}"
            );
        }
    }

    let mut again = run(&chosen_dir, true);
    again.resume = true;
    train_env(&again, &mut env(8)).unwrap();
    assert!(same(&tensors(&chosen_dir), &on), "reopening a finished run must not choose again");
    assert_eq!(std::fs::read_to_string(chosen_dir.join("selection.json")).unwrap(), text);

    // `pool_share: 0` keeps snapshots without playing them: the training is the run without a pool.
    let (kept, none) = (tmp("select-share0"), tmp("select-nopool"));
    let mut k = run(&kept, false);
    k.config.pool_share = 0.0;
    let mut o = run(&none, false);
    o.config.pool_teams.clear();
    train_env(&k, &mut env(8)).unwrap();
    train_env(&o, &mut env(8)).unwrap();
    let mut learned = tensors(&kept);
    learned.retain(|(n, _)| !n.starts_with("pool."));
    assert!(same(&learned, &tensors(&none)), "pool_share 0 must not change training");

    let mut bad = run(&tmp("select-bad"), true);
    bad.config.pool_teams.clear();
    let err = train_env(&bad, &mut env(8)).unwrap_err().to_string();
    assert!(err.contains("select_teams") && err.contains("pool_teams"), "{err}");
    // An unknown team is refused when the run opens, before any training.
    let typo_dir = tmp("select-typo");
    let mut typo = run(&typo_dir, true);
    typo.config.select_teams = vec!["wolves".into()];
    let err = train_env(&typo, &mut env(8)).unwrap_err().to_string();
    assert!(err.contains("no team `wolves`") && err.contains("predators"), "{err}");
    assert!(!typo_dir.join("checkpoint.safetensors").exists(), "nothing may be trained for a typo");
}

/// The last word (`finish_teams`): over the run's last `finish_share` (here from 2 500 of 5 000 env
/// steps) only the predators learn, so the prey's actor and critic are the same in the checkpoint at
/// 3 000 steps as at the end while the predators' are not, and they are the prey's of a run without the
/// option stopped at 2 496 steps (8 environments: the last step before the stretch); and a run killed
/// inside that stretch and resumed ends bit-identical to an uninterrupted one (the stretch follows from
/// the counters alone).
#[test]
fn finish_teams_alone_learn_at_the_end_and_resume_exactly() {
    let finish = |dir: &Path| {
        let mut j = job(dir, Algo::Maddpg, 5_000, 6);
        j.policies.clear();
        j.config.finish_teams = vec!["predators".into()];
        j.config.finish_share = 0.5;
        j.config.checkpoint_every = 1_000;
        j
    };
    let killed = tmp("finish-killed");
    let mut j = finish(&killed);
    j.abort_after_steps = Some(3_500);
    train_env(&j, &mut env(8)).unwrap();
    let at_kill = tensors(&killed);
    let mut r = finish(&killed);
    r.resume = true;
    train_env(&r, &mut env(8)).unwrap();
    let end = tensors(&killed);
    let whole = tmp("finish-whole");
    train_env(&finish(&whole), &mut env(8)).unwrap();
    assert!(same(&end, &tensors(&whole)), "a killed and resumed run must equal an unkilled one");
    // Networks are stacked per agent (no parameter sharing): predator#0, predator#1, prey#0.
    let net = |t: &[(String, tch::Tensor)], name: &str, g: i64| {
        t.iter().find(|(k, _)| k == name).unwrap_or_else(|| panic!("no {name}")).1.select(0, g)
    };
    let before = tmp("finish-before");
    let mut plain = finish(&before);
    plain.config.finish_teams.clear();
    plain.budget = Budget::Steps(2_496);
    train_env(&plain, &mut env(8)).unwrap();
    let before = tensors(&before);
    for name in ["actor.w0", "critic.w0"] {
        assert!(net(&at_kill, name, 2).equal(&net(&end, name, 2)), "the prey's {name} holds its weights");
        assert!(net(&before, name, 2).equal(&net(&end, name, 2)), "the prey's {name} is held from 2 500 on");
        assert!(!net(&at_kill, name, 0).equal(&net(&end, name, 0)), "predator#0's {name} keeps learning");
    }
    let mut bad = finish(&tmp("finish-bad"));
    bad.config.finish_teams = vec!["wolves".into()];
    let err = train_env(&bad, &mut env(8)).unwrap_err().to_string();
    assert!(err.contains("no team `wolves`"), "{err}");
}
