//! DSL evaluation against the hand-made mock in `dsl_mock`: the paper's Eqs. 3, 6–13, every built-in,
//! units, aggregates and `??`, each checked against a value worked out by hand from the mock's table.

use crate::support::dsl_mock;

use dsl_mock::{Mock, env};
use mrs::dsl::{Expr, RobotIx, Scope, Ty, compile};

fn expr(src: &str, ty: Ty, scope: Scope) -> Expr {
    match compile(src, ty, scope, &env()) {
        Ok(e) => e,
        Err(e) => panic!("`{src}` failed to compile: {} at {:?} ({:?})", e.message, e.span, e.help),
    }
}

/// A number for robot `me`.
fn num(src: &str, me: RobotIx) -> f32 {
    expr(src, Ty::Number, Scope::Robot).eval_number(&Mock::new(), Some(me))
}

/// A condition for robot `me`.
fn cond(src: &str, me: RobotIx) -> bool {
    expr(src, Ty::Bool, Scope::Robot).eval_bool(&Mock::new(), Some(me))
}

fn env_num(src: &str, q: &Mock) -> f32 {
    expr(src, Ty::Number, Scope::Environment).eval_number(q, None)
}

fn env_cond(src: &str, q: &Mock) -> bool {
    expr(src, Ty::Bool, Scope::Environment).eval_bool(q, None)
}

fn close(a: f32, b: f32) {
    assert!((a - b).abs() <= 1e-5 * b.abs().max(1.0), "{a} != {b}");
}

const CONVENTIONAL: &str = "nearest_jammer_dist >= r_o";
const STRONG: &str = "nearest_jammer_dist < r_o and nearest_teammate_dist <= nearest_jammer_dist";

#[test]
fn eq3_comm_modes() {
    // Robot 0: nearest jammer 5 at 10 m (< 40), nearest teammate 1 at 5 m → strong.
    assert!(!cond(CONVENTIONAL, 0));
    assert!(cond(STRONG, 0));
    // Robot 2: jammer at sqrt(6²+22²) = 22.8 m, nearest teammate 1 at sqrt(3²+26²) = 26.2 m → jammed.
    assert!(!cond(CONVENTIONAL, 2));
    assert!(!cond(STRONG, 2));
    // Robot 3: jammer at sqrt(24²+92²) = 95.1 m → conventional.
    assert!(cond(CONVENTIONAL, 3));
    assert!(!cond(STRONG, 3));
}

#[test]
fn eq3_nearest_distances() {
    close(num("nearest_jammer_dist", 0), 10.0);
    close(num("nearest_jammer_dist", 2), (36.0f32 + 484.0).sqrt());
    close(num("nearest_teammate_dist", 0), 5.0);
    close(num("nearest_teammate_dist", 2), (9.0f32 + 676.0).sqrt());
    // The prey's only live teammate is the jammer at (66, 8): sqrt(6² + 32²).
    close(num("nearest_teammate_dist", 4), (36.0f32 + 1024.0).sqrt());
    // Evaluated by the jammer (robot 5) itself: it is not its own nearest jammer, nor its own nearest
    // member of `predator`-or-`jammer` sets; robot 0's nearest other predator is robot 1 at 5 m.
    assert_eq!(num("nearest_jammer_dist", 5), f32::INFINITY);
    assert_eq!(num("nearest_dist(jammer)", 5), f32::INFINITY);
    close(num("nearest_dist(predator)", 0), 5.0);
    // No live jammer: inf.
    let mut q = Mock::new();
    q.destroyed[5] = true;
    q.refresh();
    assert_eq!(expr("nearest_jammer_dist", Ty::Number, Scope::Robot).eval_number(&q, Some(0)), f32::INFINITY);
}

#[test]
fn eq6_obstacle() {
    let src = "if hit_obstacle then -a else 0";
    close(num(src, 1), -2.0);
    close(num(src, 0), 0.0);
}

#[test]
fn eq7_group_obstacle() {
    let src = "if group_scope_hits_obstacle then -b else 0";
    close(num(src, 0), -1.0);
    close(num(src, 3), 0.0);
}

#[test]
fn eq8_communication() {
    let src = "exp(k1 * (max(comm_dist) ?? inf)) - 1";
    // c_0 = {5, 30}: exp(-0.1 · 30) - 1.
    close(num(src, 0), (-3.0f32).exp() - 1.0);
    // c_1 = {5}.
    close(num(src, 1), (-0.5f32).exp() - 1.0);
    // Robot 3 has no links: exp(-inf) - 1 = -1, the worst value.
    close(num(src, 3), -1.0);
}

#[test]
fn eq9_task() {
    let src = "k2 * (min(dist(joint_sensed(prey))) ?? 0)";
    // Group {0,1,2} joint-senses prey 4 (and jammer 5, filtered out): d(0,4) = 40.
    close(num(src, 0), -2.0);
    close(num(src, 2), -0.5);
    close(num(src, 3), 0.0);
}

#[test]
fn eq10_patrol() {
    let src = "if in_area(\"sensitive\") and count(joint_sensed(prey)) == 0 then 1 else 0";
    // Robot 0 is in the sensitive band but its group senses prey 4.
    close(num(src, 0), 0.0);
    // Robot 3 (x = 90) is in the band and senses nothing.
    close(num(src, 3), 1.0);
}

#[test]
fn eq11_confrontation() {
    let src = "rho1 * (min(dist(predator)) ?? 0)";
    // Prey 4 at (60, 40): predators at 40, 36.1, 10, 67.1 m → 0.2 · 10.
    close(num(src, 4), 2.0);
}

#[test]
fn eq12_depth_task() {
    // g(p_j): linear in depth; prey 4 at x = 60 is 10 m inside the sensitive band (50..100).
    close(num("0.1 * depth(\"sensitive\")", 4), 1.0);
    close(num("depth(\"protected\")", 4), -10.0);
}

#[test]
fn eq13_jamming() {
    close(num("count(jamming)", 5), 2.0);
    close(num("count(jamming)", 0), 0.0);
}

#[test]
fn outcome_capture() {
    let src = "all(p in prey: destroyed(p))";
    let mut q = Mock::new();
    assert!(!env_cond(src, &q));
    q.destroyed[4] = true;
    q.refresh();
    assert!(env_cond(src, &q));
}

#[test]
fn outcome_intrusion() {
    let src = "any(p in prey: in_area(p, \"protected\"))";
    let mut q = Mock::new();
    assert!(!env_cond(src, &q));
    q.pos[4].x = 20.0;
    assert!(env_cond(src, &q));
    assert!(env_cond("step >= 7", &q));
    assert!(!env_cond("step > 7", &q));
}

#[test]
fn robot_builtins() {
    close(num("x", 0), 60.0);
    close(num("y", 2), 30.0);
    close(num("x(self) + y(self)", 1), 67.0);
    close(num("step", 0), 7.0);
    close(num("comm_radius", 1), 60.0);
    close(num("comm_radius", 3), 0.0);
    assert!(cond("destroyed", 6));
    assert!(!cond("destroyed", 4));
    assert!(cond("hit_obstacle", 1));
    assert!(!cond("group_scope_hits_obstacle", 3));
    assert!(cond("in_area(\"intruding\") == false", 0));
    close(num("depth(\"intruding\")", 0), -40.0);
    close(num("nearest_dist(prey)", 0), 40.0);
}

#[test]
fn sets_and_counts() {
    close(num("count(sensed)", 4), 4.0);
    close(num("count(sensed(predator))", 4), 4.0);
    close(num("count(sensed(jammer))", 4), 0.0);
    close(num("count(linked)", 0), 2.0);
    close(num("count(group)", 3), 1.0);
    close(num("count(joint_sensed)", 1), 2.0);
    close(num("count(joint_sensed(prey, jammer))", 1), 2.0);
    close(num("count(teammates)", 0), 3.0);
    close(num("count(opponents)", 0), 2.0);
    close(num("count(teammates)", 4), 1.0);
    close(num("count(opponents(predator))", 4), 4.0);
    // Destroyed prey 6 is not counted.
    close(num("count(prey)", 0), 1.0);
    close(num("count(dist(predator))", 4), 4.0);
    // Sets of another robot.
    close(num("sum(p in linked: count(linked(p)))", 0), 2.0);
    close(num("count(p in teammates: count(sensed(p, prey)) > 0)", 0), 1.0);
    assert!(cond("any(jamming)", 5));
    assert!(!cond("any(jamming)", 0));
}

#[test]
fn number_aggregates() {
    close(num("sum(comm_dist)", 0), 35.0);
    close(num("mean(comm_dist) ?? 0", 0), 17.5);
    close(num("min(comm_dist) ?? 0", 0), 5.0);
    close(num("max(comm_dist) ?? -1", 3), -1.0);
    // A fallback that is an aggregate: robot 3 has no links, so the farthest prey counts: prey 4 at sqrt(30² + 60²).
    close(num("max(comm_dist) ?? (max(dist(prey)) ?? 0)", 3), (900.0f32 + 3600.0).sqrt());
    close(num("max(comm_dist) ?? (max(dist(prey)) ?? 0)", 0), 30.0);
    close(num("-max(comm_dist) ?? 1", 3), -1.0);
    close(num("sum(comm_dist)", 3), 0.0);
    // The group always holds self, so no `??` is needed: distances 0, 5, 30.
    close(num("max(p in group: dist(p))", 0), 30.0);
    // A distance set never holds self's own 0: the other members are at 5 and 30 m; a lone robot has none.
    close(num("max(dist(group)) ?? -1", 0), 30.0);
    close(num("min(dist(group)) ?? -1", 0), 5.0);
    close(num("count(dist(group))", 0), 2.0);
    close(num("min(dist(group)) ?? -1", 3), -1.0);
    // Robot 1's only link is 0 (5 m), robot 2's only link is 0 (30 m).
    close(num("sum(p in linked: max(comm_dist(p)) ?? 0)", 0), 35.0);
    close(env_num("max(p in prey: depth(p, \"protected\")) ?? -1", &Mock::new()), -10.0);
    close(env_num("count(p in predator: comm_radius(p) > 0)", &Mock::new()), 3.0);
    close(env_num("sum(p in predator: comm_radius(p))", &Mock::new()), 220.0);
    assert!(env_cond("any(p in predator: hit_obstacle(p))", &Mock::new()));
    assert!(!env_cond("all(p in predator: group_scope_hits_obstacle(p))", &Mock::new()));
    assert!(env_cond("all(p in jammer: count(jamming(p)) == 2)", &Mock::new()));
    // Nested binders: pairs of predators closer than 6 m (0–1 both ways).
    close(
        env_num(
            "sum(p in predator: count(q in predator: dist(p, q) > 0 and dist(p, q) < 6 m))",
            &Mock::new(),
        ),
        2.0,
    );
    // Empty set: count is 0, any false, all true, sum 0; `??` overrides.
    let mut q = Mock::new();
    q.destroyed[4] = true;
    q.refresh();
    close(env_num("count(prey)", &q), 0.0);
    close(env_num("count(prey) ?? -5", &q), -5.0);
    assert!(!env_cond("any(p in prey: true)", &q));
    assert!(env_cond("all(p in prey: false)", &q));
    assert!(env_cond("any(p in prey: true) ?? true", &q));
}

#[test]
fn arithmetic_and_functions() {
    close(num("1 + 2 * 3 - 4 / 2", 0), 5.0);
    close(num("-a", 0), -2.0);
    close(num("- -a", 0), 2.0);
    close(num("(1 + 2) * 3", 0), 9.0);
    close(num("sqrt(16)", 0), 4.0);
    close(num("abs(-3)", 0), 3.0);
    close(num("ln(exp(2))", 0), 2.0);
    close(num("clamp(x, 0, 50)", 0), 50.0);
    close(num("clamp(x, 70, 80)", 0), 70.0);
    close(num("min(x, y, 5)", 0), 0.0);
    close(num("max(1, 2, 3)", 0), 3.0);
    close(num("pi", 0), std::f32::consts::PI);
    close(num("2.5e1", 0), 25.0);
    assert_eq!(num("inf", 0), f32::INFINITY);
    close(num("if x > 50 then 1 else 2", 0), 1.0);
    close(num("if x > 70 then 1 else if y > -1 then 2 else 3", 0), 2.0);
    close(num("2 * if hit_obstacle then 3 else 4", 1), 6.0);
}

#[test]
fn logic() {
    assert!(!cond("not hit_obstacle or destroyed", 1));
    assert!(cond("not not hit_obstacle", 1));
    assert!(cond("hit_obstacle == destroyed", 0));
    assert!(cond("hit_obstacle != destroyed", 1));
    assert!(cond("true and not false", 0));
    assert!(cond("x > 50 and x <= 60 and x != 59", 0));
    assert!(cond("if hit_obstacle then x > 100 else x < 100", 0));
}

#[test]
fn units() {
    close(num("90 deg", 0), std::f32::consts::FRAC_PI_2);
    close(num("1 rad", 0), 1.0);
    close(num("40 m + 2 m", 0), 42.0);
    close(num("40m", 0), 40.0);
    close(num("12 m/s * 2 s", 0), 24.0);
    // 24 m is farther than the jammer at 10 m.
    assert!(!cond("12 m/s * 2 s < nearest_jammer_dist", 0));
    assert!(cond("nearest_jammer_dist < 20 m", 0));
    close(num("sqrt(4 m * 4 m)", 0), 4.0);
    close(num("x / 1 s", 0), 60.0);
}

#[test]
fn robots_and_numbers_types() {
    let q = Mock::new();
    let mut seen = Vec::new();
    expr("joint_sensed(prey)", Ty::Robots, Scope::Robot).eval_robots(&q, Some(0), |r| seen.push(r));
    assert_eq!(seen, vec![4]);
    let mut ds = Vec::new();
    expr("comm_dist", Ty::Numbers, Scope::Robot).eval_numbers(&q, Some(0), |d| ds.push(d));
    assert_eq!(ds, vec![5.0, 30.0]);
    let mut all = Vec::new();
    expr("predator", Ty::Robots, Scope::Environment).eval_robots(&q, None, |r| all.push(r));
    assert_eq!(all, vec![0, 1, 2, 3]);
}

#[test]
fn expr_keeps_source_and_type() {
    let e = expr("count(jamming)", Ty::Number, Scope::Robot);
    assert_eq!(e.source, "count(jamming)");
    assert_eq!(e.ty, Ty::Number);
}

/// Every expression in GRAMMAR.md's table of the paper's equations compiles (outcomes in environment
/// scope, the rest for a robot), so the documentation cannot drift from the language.
#[test]
fn grammar_md_examples_compile() {
    let doc =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/GRAMMAR.md")).expect("GRAMMAR.md");
    let table = doc.split("## The paper's equations").nth(1).expect("equations section");
    let table = table.split("\n## ").next().unwrap_or(table);
    let mut n = 0;
    for row in
        table.lines().filter(|l| l.starts_with('|') && !l.starts_with("|--") && !l.starts_with("| eq."))
    {
        let cells: Vec<&str> = row.split('|').map(str::trim).collect();
        let (label, cell) = (cells[1], cells[2]);
        let src = cell.split('`').nth(1).unwrap_or_else(|| panic!("no expression in row {row}"));
        let (ty, scope) = if label.contains("outcome") {
            (Ty::Bool, Scope::Environment)
        } else if label.starts_with('3') {
            (Ty::Bool, Scope::Robot)
        } else {
            (Ty::Number, Scope::Robot)
        };
        expr(src, ty, scope);
        n += 1;
    }
    assert_eq!(n, 14, "rows found in GRAMMAR.md's equation table");
}

#[test]
fn eq3_jammed_mode_and_eq12() {
    let jammed = "nearest_jammer_dist < r_o and nearest_teammate_dist > nearest_jammer_dist";
    assert!(cond(jammed, 2));
    assert!(!cond(jammed, 0));
    // Prey 4 at x = 60: depth in the protected band [0, 50) is -10 → 0.1 · -10.
    close(num("g_slope * depth(\"protected\")", 4), -1.0);
    assert!(!env_cond("step >= horizon", &Mock::new()));
}

#[test]
fn without_team_names_each_role_is_a_team() {
    let env = mrs::dsl::DslEnv { teams: Vec::new(), ..env() };
    let q = Mock::new();
    let e = compile("count(teammates)", Ty::Number, Scope::Robot, &env).expect("compiles");
    // Prey 4's teammates are now the other live prey (none) instead of the jammer.
    assert_eq!(e.eval_number(&q, Some(4)), 0.0);
    assert_eq!(e.eval_number(&q, Some(0)), 3.0);
    let e = compile("count(opponents)", Ty::Number, Scope::Robot, &env).expect("compiles");
    assert_eq!(e.eval_number(&q, Some(4)), 5.0);
    let bad = mrs::dsl::DslEnv { teams: vec!["x".into()], ..dsl_mock::env() };
    assert!(compile("1", Ty::Number, Scope::Robot, &bad).is_err());
}
