//! Property tests: `dsl::compile` never panics on any text, every error span lies inside the text on
//! character boundaries, and whatever compiles evaluates against the mock without panicking.

use crate::support::dsl_mock;

use mrs::dsl::{Scope, Ty, compile};
use proptest::prelude::*;

/// Tokens beside the mock's [`dsl_mock::WORDS`]: units, names the mock lacks and near misses, so that the
/// checker's errors are exercised too.
const NEAR_MISSES: &[&str] =
    &["3 s", "12 m/s", "90 deg", "pi", "a", "rho1", "k9", "\"nowhere\"", "\"", "é", "ρ1", "$"];

/// Words and punctuation of the language and the near misses.
fn tokens() -> Vec<&'static str> {
    dsl_mock::WORDS.iter().chain(NEAR_MISSES).copied().collect()
}

fn token_soup() -> impl Strategy<Value = String> {
    prop::collection::vec(prop::sample::select(tokens()), 0..24).prop_map(|t| t.join(" "))
}

/// Compiles `src` every way and evaluates what compiles, for every robot of the mock.
fn exercise(src: &str) {
    let env = dsl_mock::env();
    let q = dsl_mock::Mock::new();
    for ty in [Ty::Number, Ty::Bool, Ty::Robots, Ty::Numbers] {
        for scope in [Scope::Robot, Scope::Environment] {
            match compile(src, ty, scope, &env) {
                Err(e) => {
                    assert!(
                        e.span.start <= e.span.end && e.span.end <= src.len(),
                        "{src:?}: span {:?}",
                        e.span
                    );
                    assert!(
                        src.is_char_boundary(e.span.start) && src.is_char_boundary(e.span.end),
                        "{src:?}"
                    );
                    assert!(!e.message.is_empty());
                }
                Ok(expr) => {
                    let robots: Vec<Option<u32>> = match scope {
                        Scope::Robot => (0..7).map(Some).collect(),
                        Scope::Environment => vec![None],
                    };
                    for me in robots {
                        match ty {
                            Ty::Number => {
                                expr.eval_number(&q, me);
                            }
                            Ty::Bool => {
                                expr.eval_bool(&q, me);
                            }
                            Ty::Robots => expr.eval_robots(&q, me, |r| assert!(r < 7)),
                            Ty::Numbers => expr.eval_numbers(&q, me, |_| {}),
                        }
                    }
                }
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    #[test]
    fn random_text_never_panics(src in any::<String>()) {
        exercise(&src);
    }

    #[test]
    fn token_soup_never_panics(src in token_soup()) {
        exercise(&src);
    }

    #[test]
    fn mutated_examples_never_panic(
        i in 0usize..6,
        at in any::<prop::sample::Index>(),
        cut in 0usize..4,
        insert in prop::sample::select(tokens()),
    ) {
        let examples = [
            "exp(k1 * (max(comm_dist) ?? inf)) - 1",
            "k2 * (min(dist(joint_sensed(prey))) ?? 0)",
            "if in_area(\"sensitive\") and count(joint_sensed(prey)) == 0 then 1 else 0",
            "all(p in prey: destroyed(p))",
            "nearest_jammer_dist < r_o and nearest_teammate_dist <= nearest_jammer_dist",
            "any(p in prey: in_area(p, \"protected\"))",
        ];
        let src = examples[i];
        let mut pos = at.index(src.len() + 1);
        while !src.is_char_boundary(pos) { pos -= 1; }
        let end = (pos + cut).min(src.len());
        let end = (end..=src.len()).find(|&e| src.is_char_boundary(e)).unwrap_or(src.len());
        let mutated = format!("{}{insert}{}", &src[..pos], &src[end..]);
        exercise(&mutated);
    }
}

#[test]
fn token_soup_reaches_the_evaluator() {
    // The soup must produce valid expressions too, or the properties above never evaluate anything.
    use proptest::strategy::ValueTree;
    let mut runner = proptest::test_runner::TestRunner::deterministic();
    let env = dsl_mock::env();
    let compiled = (0..5000)
        .filter(|_| {
            let src = token_soup().new_tree(&mut runner).map(|t| t.current()).unwrap_or_default();
            [Ty::Number, Ty::Bool].iter().any(|ty| compile(&src, *ty, Scope::Robot, &env).is_ok())
        })
        .count();
    assert!(compiled >= 50, "only {compiled} of 5000 token soups compiled");
}

#[test]
fn deepest_accepted_expressions_evaluate() {
    // 40 nested `if`s and parentheses, and a 120-term chain: accepted, and evaluated on a test thread's
    // default stack.
    let ifs = format!("{}1{}", "if true then ".repeat(20), " else 0".repeat(20));
    let parens = format!("{}x{}", "(".repeat(20), " + 1)".repeat(20));
    let chain =
        vec!["dist(group(predator)) ?? 1"; 60].iter().map(|t| format!("(max({t}))")).collect::<Vec<_>>();
    let chain =
        chain.join(" + ").replace("(max(dist(group(predator)) ?? 1))", "(max(dist(group(predator))) ?? 1)");
    let sum = vec!["x"; 120].join(" + ");
    let q = dsl_mock::Mock::new();
    for (src, want) in [(ifs, 1.0), (parens, 80.0), (chain, 60.0 * 30.0), (sum, 120.0 * 60.0)] {
        let e = compile(&src, Ty::Number, Scope::Robot, &dsl_mock::env())
            .unwrap_or_else(|e| panic!("{src}: {} at {:?}", e.message, e.span));
        assert_eq!(e.eval_number(&q, Some(0)), want, "{src}");
    }
}
