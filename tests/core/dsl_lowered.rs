//! The lowered evaluator (what the simulator runs) equals the reference tree evaluator bit for bit, on
//! random expressions and on simulator states after random steps (captures and obstacles included).

use crate::support::{dsl_mock, sim};

use mrs::dsl::{Expr, Scope, Ty, compile};
use mrs::env::VecEnv;
use mrs::sim::SimEnv;
use mrs::sim::model::View;
use mrs::sim::systems::run_stages;
use proptest::prelude::*;

/// Expressions of the shipped scenarios and a few aggregates with bodies, always checked.
const EXAMPLES: &[&str] = &[
    "exp(k1 * (max(comm_dist) ?? inf)) - 1",
    "k2 * (min(dist(joint_sensed(prey))) ?? 0)",
    "if in_area(\"sensitive\") and count(joint_sensed(prey)) == 0 then 1 else 0",
    "all(p in prey: destroyed(p))",
    "nearest_jammer_dist < r_o and nearest_teammate_dist <= nearest_jammer_dist",
    "any(p in prey: in_area(p, \"protected\"))",
    "if hit_obstacle then -1 else 0",
    "if group_scope_hits_obstacle then -0.5 else 0",
    "count(jamming)",
    "depth(\"protected\")",
    "sum(p in opponents: dist(p) * 0.1) ?? -3",
    "mean(p in group: x(p) - y(p)) ?? 0",
    "count(p in predator: any(q in linked(p): comm_radius(q) > 50)) ?? 0",
    "min(dist(teammates)) ?? 7",
];

/// Simulator states (model and per-environment states) after 0..60 random steps of a scenario-4-like
/// scenario with random obstacles, and some of them with robots destroyed.
fn states() -> (SimEnv, Vec<Vec<mrs::sim::model::EnvState>>) {
    let scenario = sim::scenario(4);
    let mut env = SimEnv::with_threads(&scenario, None, 8, 1).expect("sim builds");
    let spec = env.spec().clone();
    let mut actions = vec![0.0f32; spec.num_envs * spec.agents.len() * spec.act_dim];
    env.reset(3);
    let mut seen = Vec::new();
    let mut h = 0x1234_5678_9ABC_DEF0u64;
    for step in 0..60 {
        for a in actions.iter_mut() {
            h ^= h << 13;
            h ^= h >> 7;
            h ^= h << 17;
            *a = (h >> 40) as f32 / (1u64 << 23) as f32 - 1.0;
        }
        env.step(&actions);
        if step % 6 == 0 {
            let mut batch: Vec<_> = (0..spec.num_envs).map(|b| env.state(b).clone()).collect();
            // A capture ends the episode (the state after the step is the next episode's), so destroyed
            // robots are made by hand: a predator and the prey, and everything after a move derived again.
            let mut lost = batch[step % spec.num_envs].clone();
            lost.destroyed[1] = true;
            lost.destroyed[4] = true;
            run_stages(env.model(), &mut lost, mrs::compile::System::after_move);
            batch.push(lost);
            seen.push(batch);
        }
    }
    (env, seen)
}

thread_local! {
    static STATES: (SimEnv, Vec<Vec<mrs::sim::model::EnvState>>) = states();
}

fn same(a: f32, b: f32) -> bool {
    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
}

/// Evaluates `expr` both ways on every stored state, for every robot (or none in environment scope).
fn compare(src: &str, expr: &Expr, scope: Scope) {
    STATES.with(|(env, states)| {
        let m = env.model();
        for s in states.iter().flatten() {
            let (view, cols) = (View { m, s }, m.columns(s));
            let robots: Vec<Option<u32>> = match scope {
                Scope::Robot => (0..m.n as u32).map(Some).collect(),
                Scope::Environment => vec![None],
            };
            for me in robots {
                match expr.ty {
                    Ty::Number => {
                        let (tree, lowered) = (expr.eval_number(&view, me), expr.number(&cols, me));
                        assert!(same(tree, lowered), "`{src}` for {me:?}: tree {tree}, lowered {lowered}");
                    }
                    Ty::Bool => {
                        let (tree, lowered) = (expr.eval_bool(&view, me), expr.condition(&cols, me));
                        assert_eq!(tree, lowered, "`{src}` for {me:?}");
                    }
                    _ => unreachable!(),
                }
            }
        }
    });
}

fn check(src: &str) -> usize {
    let env = dsl_mock::env();
    let mut compiled = 0;
    for ty in [Ty::Number, Ty::Bool] {
        for scope in [Scope::Robot, Scope::Environment] {
            if let Ok(expr) = compile(src, ty, scope, &env) {
                compare(src, &expr, scope);
                compiled += 1;
            }
        }
    }
    compiled
}

#[test]
fn shipped_expressions_lowered_equal_tree() {
    for src in EXAMPLES {
        assert!(check(src) > 0, "`{src}` should compile");
    }
    // The states hold captures, hits and links, or the comparison would miss those paths.
    STATES.with(|(_, states)| {
        let all: Vec<_> = states.iter().flatten().collect();
        assert!(all.iter().any(|s| s.destroyed.iter().any(|&d| d)), "no capture in the sampled states");
        assert!(all.iter().any(|s| s.hit.iter().any(|&h| h)), "no blocked move in the sampled states");
        assert!(all.iter().any(|s| s.link_mask.iter().any(|&l| l != 0)), "no link in the sampled states");
    });
}

/// Sets of robots, relative to `self` or to the bound robot `p`.
const SETS: &[&str] = &[
    "sensed",
    "joint_sensed",
    "linked",
    "group",
    "jamming",
    "teammates",
    "opponents",
    "prey",
    "predator",
    "jammer",
    "joint_sensed(prey)",
    "sensed(predator)",
    "linked(p)",
    "group(p)",
    "sensed(p)",
    "opponents(p)",
];

/// Numbers and conditions of one robot (`self`, or `p` inside an aggregate's body).
const LEAVES: &[&str] = &[
    "1",
    "0",
    "2.5",
    "-1",
    "40 m",
    "inf",
    "k1",
    "k2",
    "r_o",
    "x",
    "y",
    "comm_radius",
    "step",
    "nearest_jammer_dist",
    "nearest_teammate_dist",
    "depth(\"protected\")",
    "count(jamming)",
    "dist(p)",
    "x(p)",
    "comm_radius(p)",
    "depth(p, \"sensitive\")",
    "nearest_dist(prey)",
];
const FLAGS: &[&str] = &[
    "true",
    "false",
    "hit_obstacle",
    "group_scope_hits_obstacle",
    "in_area(\"sensitive\")",
    "destroyed(p)",
    "in_area(p, \"protected\")",
    "hit_obstacle(p)",
];

/// Random expression text, mostly well typed: numbers built from leaves, arithmetic, `if`, functions
/// and aggregates over sets (with bodies binding `p`), conditions from flags, comparisons and
/// quantifiers. Some texts do not compile (an unbound `p`, a type error); those are skipped.
fn number() -> BoxedStrategy<String> {
    let leaf = prop::sample::select(LEAVES).prop_map(str::to_string);
    leaf.prop_recursive(4, 24, 3, |inner| {
        let set = prop::sample::select(SETS);
        let agg = prop::sample::select(&["min", "max", "sum", "mean", "count"][..]);
        prop_oneof![
            (inner.clone(), prop::sample::select(&["+", "-", "*", "/"][..]), inner.clone())
                .prop_map(|(a, op, b)| format!("({a} {op} {b})")),
            (prop::sample::select(&["exp", "ln", "sqrt", "abs"][..]), inner.clone())
                .prop_map(|(f, a)| format!("{f}({a})")),
            (prop::sample::select(&["min", "max"][..]), inner.clone(), inner.clone())
                .prop_map(|(f, a, b)| format!("{f}({a}, {b})")),
            (inner.clone(), inner.clone(), inner.clone())
                .prop_map(|(a, b, c)| format!("clamp({a}, {b}, {c})")),
            (condition_leaf(), inner.clone(), inner.clone())
                .prop_map(|(c, a, b)| format!("(if {c} then {a} else {b})")),
            (agg.clone(), set.clone(), inner.clone())
                .prop_map(|(f, s, e)| format!("({f}(dist({s})) ?? {e})")),
            (agg, set.clone(), inner.clone(), inner.clone())
                .prop_map(|(f, s, b, e)| format!("({f}(p in {s}: {b}) ?? {e})")),
            (set.clone(), condition_leaf(), inner.clone())
                .prop_map(|(s, c, e)| format!("(count(p in {s}: {c}) ?? {e})")),
            set.prop_map(|s| format!("count({s})")),
        ]
    })
    .boxed()
}

fn condition_leaf() -> BoxedStrategy<String> {
    prop::sample::select(FLAGS).prop_map(str::to_string).boxed()
}

fn condition() -> BoxedStrategy<String> {
    let cmp = prop::sample::select(&["<", "<=", ">", ">=", "==", "!="][..]);
    let base = prop_oneof![
        condition_leaf(),
        (number(), cmp, number()).prop_map(|(a, op, b)| format!("({a} {op} {b})")),
    ];
    base.prop_recursive(3, 12, 2, |inner| {
        prop_oneof![
            (inner.clone(), prop::sample::select(&["and", "or", "==", "!="][..]), inner.clone())
                .prop_map(|(a, op, b)| format!("({a} {op} {b})")),
            inner.clone().prop_map(|a| format!("not ({a})")),
            (prop::sample::select(&["any", "all"][..]), prop::sample::select(SETS), inner.clone())
                .prop_map(|(q, s, c)| format!("{q}(p in {s}: {c})")),
            (prop::sample::select(&["any", "all"][..]), prop::sample::select(SETS))
                .prop_map(|(q, s)| format!("{q}({s})")),
            (inner.clone(), inner.clone(), inner).prop_map(|(c, a, b)| format!("(if {c} then {a} else {b})")),
        ]
    })
    .boxed()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 1000, ..ProptestConfig::default() })]

    #[test]
    fn random_numbers_lowered_equal_tree(src in number()) {
        check(&src);
    }

    #[test]
    fn random_conditions_lowered_equal_tree(src in condition()) {
        check(&src);
    }

    #[test]
    fn token_soup_lowered_equals_tree(tokens in prop::collection::vec(prop::sample::select(dsl_mock::WORDS), 1..20)) {
        check(&tokens.join(" "));
    }
}

#[test]
fn generated_expressions_mostly_compile() {
    // The properties above compare only what compiles: most generated texts must.
    use proptest::strategy::ValueTree;
    let mut runner = proptest::test_runner::TestRunner::deterministic();
    let (mut nums, mut conds) = (0, 0);
    for _ in 0..300 {
        let n = number().new_tree(&mut runner).map(|t| t.current()).unwrap_or_default();
        nums += usize::from(check(&n) > 0);
        let c = condition().new_tree(&mut runner).map(|t| t.current()).unwrap_or_default();
        conds += usize::from(check(&c) > 0);
    }
    assert!(nums >= 50 && conds >= 50, "only {nums} numbers and {conds} conditions of 300 compiled");
}
