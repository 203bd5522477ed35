//! DSL compile errors: one test per error class (unit mismatch, missing `??`, unknown names with their
//! suggestion, type errors, scope errors, syntax errors), each checking the span lands on the culprit,
//! plus an insta snapshot of the full messages for review.

use crate::support::dsl_mock;

use mrs::dsl::{DslError, Scope, Ty, compile};

fn error(src: &str, ty: Ty, scope: Scope) -> DslError {
    match compile(src, ty, scope, &dsl_mock::env()) {
        Ok(_) => panic!("`{src}` compiled but should not"),
        Err(e) => e,
    }
}

/// The error for a robot-scope number expression, with the text its span covers.
fn num_err(src: &str) -> (String, &str) {
    let e = error(src, Ty::Number, Scope::Robot);
    (e.message, &src[e.span])
}

#[test]
fn unit_mismatch() {
    let (msg, at) = num_err("1 m + 2 s");
    assert_eq!(msg, "unit mismatch in `+`: `m` and `s`");
    assert_eq!(at, "1 m + 2 s");
    let (msg, at) = num_err("k2 * (nearest_jammer_dist - 3 s)");
    assert!(msg.contains("`m` and `s`"), "{msg}");
    assert_eq!(at, "(nearest_jammer_dist - 3 s)");
    let (msg, at) = num_err("exp(min(dist(predator)) ?? 0)");
    assert_eq!(msg, "`exp` needs a dimensionless argument, found `m`");
    assert_eq!(at, "min(dist(predator)) ?? 0");
    let (msg, at) = num_err("exp(3 m)");
    assert_eq!(msg, "`exp` needs a dimensionless argument, found `m`");
    assert_eq!(at, "3 m");
    let (msg, _) = num_err("if hit_obstacle then 1 m else 2 s");
    assert!(msg.contains("branches of `if`"), "{msg}");
    let e = error("x < 2 s", Ty::Bool, Scope::Robot);
    assert!(e.message.contains("comparison `<`"), "{}", e.message);
    let (msg, _) = num_err("max(comm_dist) ?? 3 s");
    assert!(msg.contains("`??`"), "{msg}");
    let (msg, at) = num_err("sqrt(2 m)");
    assert!(msg.contains("sqrt"), "{msg}");
    assert_eq!(at, "2 m");
    // Units that agree, and a bare number that takes on the unit it meets, are fine.
    assert!(compile("12 m/s * 2 s + x + 3", Ty::Number, Scope::Robot, &dsl_mock::env()).is_ok());
}

#[test]
fn missing_empty_value() {
    for (src, agg) in [
        ("max(comm_dist)", "max(comm_dist)"),
        ("exp(k1 * max(comm_dist)) - 1", "max(comm_dist)"),
        ("k2 * min(dist(joint_sensed(prey)))", "min(dist(joint_sensed(prey)))"),
        ("mean(dist(prey))", "mean(dist(prey))"),
        ("max(p in prey: depth(p, \"protected\"))", "max(p in prey: depth(p, \"protected\"))"),
        ("min(dist(group(predator)))", "min(dist(group(predator)))"),
    ] {
        let (msg, at) = num_err(src);
        assert!(msg.contains("needs its empty value"), "{src}: {msg}");
        assert!(msg.contains("??"), "{src}: {msg}");
        assert_eq!(at, agg, "{src}");
    }
    // `??` on something that is not an aggregate.
    let (msg, at) = num_err("x ?? 1");
    assert!(msg.contains("not an aggregate"), "{msg}");
    assert_eq!(at, "x");
    // Aggregates with natural empty values need none.
    for src in
        ["count(jamming)", "sum(comm_dist)", "count(p in prey: destroyed(p))", "max(p in group: dist(p))"]
    {
        assert!(compile(src, Ty::Number, Scope::Robot, &dsl_mock::env()).is_ok(), "{src}");
    }
    // The group holds self, but its distances leave self out, so they may be empty.
    assert!(compile("max(dist(group))", Ty::Number, Scope::Robot, &dsl_mock::env()).is_err());
}

#[test]
fn unknown_names_suggest() {
    let cases = [
        ("rho * 2", "rho", "unknown name `rho`; did you mean `rho1`?"),
        ("count(predatr)", "predatr", "unknown name `predatr`; did you mean `predator`?"),
        ("count(joint_sensd)", "joint_sensd", "unknown name `joint_sensd`; did you mean `joint_sensed`?"),
        ("exq(1)", "exq", "unknown function `exq`; did you mean `exp`?"),
        (
            "nearest_jamer_dist",
            "nearest_jamer_dist",
            "unknown name `nearest_jamer_dist`; did you mean `nearest_jammer_dist`?",
        ),
        ("count(jammming)", "jammming", "unknown name `jammming`; did you mean `jamming`?"),
        ("zzz + 1", "zzz", "unknown name `zzz`"),
    ];
    for (src, at, msg) in cases {
        let (m, a) = num_err(src);
        assert_eq!(m, msg, "{src}");
        assert_eq!(a, at, "{src}");
    }
    let e = error("in_area(\"sensitiv\")", Ty::Bool, Scope::Robot);
    assert_eq!(e.message, "unknown area \"sensitiv\"; did you mean \"sensitive\"?");
    assert_eq!(e.span, 8..18);
    assert_eq!(e.help.as_deref(), Some("areas: \"protected\", \"sensitive\", \"intruding\""));
    let e = error("count(sensed(prei))", Ty::Number, Scope::Robot);
    assert_eq!(e.message, "unknown name `prei`; did you mean `prey`?");
    // A bound variable is a candidate inside its aggregate.
    let e = error("any(pred in predator: destroyed(prde))", Ty::Bool, Scope::Environment);
    assert_eq!(e.message, "unknown name `prde`; did you mean `pred`?");
}

#[test]
fn type_errors() {
    let (msg, at) = num_err("1 + true");
    assert_eq!(msg, "`+` needs numbers: expected a number, found a condition (true/false)");
    assert_eq!(at, "true");
    let e = error("if 1 then 2 else 3", Ty::Number, Scope::Robot);
    assert_eq!((e.message.as_str(), e.span), ("expected a condition (true/false), found a number", 3..4));
    let e = error("count(jamming)", Ty::Bool, Scope::Robot);
    assert_eq!(e.message, "expected a condition (true/false), found a number");
    let e = error("hit_obstacle", Ty::Number, Scope::Robot);
    assert_eq!(e.help.as_deref(), Some("turn a condition into a number with `if COND then 1 else 0`"));
    let (msg, _) = num_err("comm_dist");
    assert_eq!(msg, "expected a number, found a set of numbers");
    let (msg, _) = num_err("prey");
    assert_eq!(msg, "expected a number, found a set of robots");
    let (msg, at) = num_err("dist(3)");
    assert_eq!((msg.as_str(), at), ("`dist` expected a robot or a set of robots, found a number", "3"));
    let (msg, at) = num_err("sum(prey)");
    assert!(msg.starts_with("`sum` expected a set of numbers"), "{msg}");
    assert_eq!(at, "prey");
    let (msg, at) = num_err("prey(1)");
    assert_eq!((msg.as_str(), at), ("`prey` is a role, not a function", "prey"));
    let (msg, _) = num_err("exp");
    assert!(msg.contains("is a function"), "{msg}");
    let (msg, at) = num_err("exp(1, 2)");
    assert_eq!((msg.as_str(), at), ("`exp` takes one number, found 2 argument(s)", "exp(1, 2)"));
    let (msg, _) = num_err("if hit_obstacle then 1 else destroyed");
    assert!(msg.starts_with("expected a number (like the `then` branch)"), "{msg}");
    let e = error("in_area(sensitive)", Ty::Bool, Scope::Robot);
    assert_eq!(e.message, "`in_area` expected an area name in quotes");
    let e = error("any(prey in prey: destroyed(prey))", Ty::Bool, Scope::Environment);
    assert_eq!(
        (e.message.as_str(), e.span),
        ("`prey` already names something; pick another variable name", 4..8)
    );
    let (msg, _) = num_err("\"sensitive\"");
    assert_eq!(msg, "expected a number, found a string");
    let (msg, _) = num_err("self");
    assert_eq!(msg, "expected a number, found a robot");
}

#[test]
fn self_in_environment_scope() {
    for (src, at) in [
        ("hit_obstacle", "hit_obstacle"),
        ("count(jamming) > 0", "jamming"),
        ("in_area(\"protected\")", "in_area"),
        ("any(p in prey: dist(p) < 10)", "dist"),
        ("nearest_jammer_dist < 1", "nearest_jammer_dist"),
    ] {
        let e = error(src, Ty::Bool, Scope::Environment);
        assert!(e.message.contains("refers to `self`"), "{src}: {}", e.message);
        assert_eq!(&src[e.span], at, "{src}");
    }
    // The same built-ins with a bound robot are fine.
    assert!(
        compile("any(p in prey: in_area(p, \"protected\"))", Ty::Bool, Scope::Environment, &dsl_mock::env())
            .is_ok()
    );
}

#[test]
fn syntax_errors() {
    let cases = [
        ("1 +", 3..3, "syntax error: expected an expression, found the end of the expression"),
        ("(1 + 2", 6..6, "syntax error: expected `)` or an operator, found the end of the expression"),
        ("1 $ 2", 2..3, "syntax error: expected an operator or end of expression, found `$`"),
        ("", 0..0, "syntax error: expected an expression, found the end of the expression"),
        ("x y", 2..3, "syntax error: expected an operator or end of expression, found `y`"),
        ("10 mm", 3..5, "syntax error: expected an operator or end of expression, found `mm`"),
        ("1 < 2 < 3", 6..7, "syntax error: expected an operator or end of expression, found `<`"),
        ("\"abc", 0..1, "syntax error: unterminated string"),
        (
            "if x > 1 then 2",
            15..15,
            "syntax error: expected `else` or an operator, found the end of the expression",
        ),
    ];
    for (src, span, msg) in cases {
        let e = error(src, Ty::Number, Scope::Robot);
        assert_eq!((e.message.as_str(), e.span.clone()), (msg, span), "{src}");
    }
    let deep = format!("{}1{}", "(".repeat(200), ")".repeat(200));
    let e = error(&deep, Ty::Number, Scope::Robot);
    assert!(e.message.contains("nested too deeply"), "{}", e.message);
    // `??` does not chain (its fallback is a primary), so a long run of them is a syntax error, not a
    // deep recursion.
    let chain = format!("max(comm_dist){}", " ?? 1".repeat(1500));
    let e = error(&chain, Ty::Number, Scope::Robot);
    assert_eq!(
        (e.message.as_str(), e.span.start),
        ("syntax error: expected an operator or end of expression, found `?`", 20)
    );
    let long = vec!["1"; 1000].join(" + ");
    let e = error(&long, Ty::Number, Scope::Robot);
    assert!(e.message.contains("too deep"), "{}", e.message);
}

#[test]
fn error_messages_snapshot() {
    let cases: &[(&str, Ty, Scope)] = &[
        ("1 m + 2 s", Ty::Number, Scope::Robot),
        ("max(comm_dist)", Ty::Number, Scope::Robot),
        ("k3 * 2", Ty::Number, Scope::Robot),
        ("in_area(\"sensitiv\")", Ty::Bool, Scope::Robot),
        ("hit_obstacle", Ty::Bool, Scope::Environment),
        ("count(jamming)", Ty::Bool, Scope::Robot),
        ("comm_dist", Ty::Number, Scope::Robot),
        ("min(1, 2", Ty::Number, Scope::Robot),
        ("any(p in prey destroyed(p))", Ty::Bool, Scope::Environment),
        ("x ?? 1", Ty::Number, Scope::Robot),
        ("10 mm", Ty::Number, Scope::Robot),
        ("1 < 2 < 3", Ty::Bool, Scope::Robot),
    ];
    let mut out = String::new();
    for (src, ty, scope) in cases {
        let e = error(src, *ty, *scope);
        out.push_str(&format!(
            "{src}\n{}{}\nerror: {}\n",
            " ".repeat(src[..e.span.start].chars().count()),
            "^".repeat(src[e.span.clone()].chars().count().max(1)),
            e.message
        ));
        if let Some(h) = &e.help {
            out.push_str(&format!("help: {h}\n"));
        }
        out.push('\n');
    }
    crate::support::assert_snapshot("dsl__errors", &out);
}
