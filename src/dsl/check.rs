//! Type and unit checking of the syntax tree, name resolution with "did you mean", and lowering to
//! the compiled tree of [`super::eval`] (constants folded on the way).

use super::ast::{BinOp, Kind, Node, Span, UnOp, UnitLit};
use super::eval::{
    Arith, BoolE, Cmp, MAX_VARS, Math1, NumAgg, NumE, NumSrc, Relation, RobotBool, RobotNum, RobotRef,
    RoleMask, SetE,
};
use super::{DslEnv, DslError, Scope};
use crate::diagnostic::suggest;

/// Physical dimension of a number: exponents of metres and seconds, or `Free` for numbers written
/// without a unit (literals and named constants), which take on the unit of what they meet.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dim {
    Free,
    Known { m: i8, s: i8 },
}

pub const METRE: Dim = Dim::Known { m: 1, s: 0 };
pub const SCALAR: Dim = Dim::Known { m: 0, s: 0 };

impl Dim {
    pub fn name(self) -> String {
        match self {
            Dim::Free => "a number without unit".into(),
            Dim::Known { m: 0, s: 0 } => "a dimensionless number".into(),
            Dim::Known { m, s } => {
                let part = |u: &str, e: i8| match e {
                    1 => u.to_string(),
                    e => format!("{u}^{e}"),
                };
                let mut num = Vec::new();
                let mut den = Vec::new();
                for (u, e) in [("m", m), ("s", s)] {
                    if e > 0 {
                        num.push(part(u, e));
                    } else if e < 0 {
                        den.push(part(u, -e));
                    }
                }
                let num = if num.is_empty() { "1".to_string() } else { num.join("·") };
                if den.is_empty() { format!("`{num}`") } else { format!("`{num}/{}`", den.join("·")) }
            }
        }
    }
}

/// A checked sub-expression: its type, its compiled form and (for numbers) its unit.
enum Val {
    /// `plain`: a literal without unit, which scales without changing the other factor's unit.
    Num {
        e: NumE,
        dim: Dim,
        plain: bool,
    },
    Bool(BoolE),
    Robots {
        set: SetE,
        nonempty: bool,
    },
    /// Distances from `from` to each member of `set`.
    Numbers {
        from: RobotRef,
        set: SetE,
        dim: Dim,
        nonempty: bool,
    },
    Robot(RobotRef),
    Str,
}

impl Val {
    fn kind_name(&self) -> &'static str {
        match self {
            Val::Num { .. } => "a number",
            Val::Bool(_) => "a condition (true/false)",
            Val::Robots { .. } => "a set of robots",
            Val::Numbers { .. } => "a set of numbers",
            Val::Robot(_) => "a robot",
            Val::Str => "a string",
        }
    }
}

/// What the checker knows about one compilation.
pub struct Checker<'e> {
    env: &'e DslEnv,
    scope: Scope,
    /// Bound robot variables, innermost last; the slot is the position.
    vars: Vec<String>,
    /// Whether the expression refers to `self`.
    pub uses_self: bool,
    all_roles: RoleMask,
}

/// Built-ins that name a value of `self` when written bare, and take a robot argument otherwise.
const SELF_NAMES: &[&str] = &[
    "self",
    "sensed",
    "joint_sensed",
    "linked",
    "group",
    "jamming",
    "teammates",
    "opponents",
    "comm_dist",
    "comm_radius",
    "x",
    "y",
    "nearest_jammer_dist",
    "nearest_teammate_dist",
    "hit_obstacle",
    "group_scope_hits_obstacle",
    "destroyed",
];

/// Functions that must be called with arguments.
const FUNCTIONS: &[&str] = &[
    "exp",
    "ln",
    "sqrt",
    "abs",
    "min",
    "max",
    "clamp",
    "sum",
    "mean",
    "count",
    "any",
    "all",
    "dist",
    "in_area",
    "depth",
    "nearest_dist",
];

/// Names with a fixed meaning everywhere.
const WORDS: &[&str] = &["true", "false", "inf", "pi", "step"];

/// Names no constant, role or variable may take.
pub fn reserved_names() -> impl Iterator<Item = &'static str> {
    SELF_NAMES
        .iter()
        .chain(FUNCTIONS)
        .chain(WORDS)
        .copied()
        .chain(["if", "then", "else", "and", "or", "not", "in"])
}

fn err(span: &Span, message: impl Into<String>) -> DslError {
    DslError::new(span.clone(), message)
}

fn num(e: NumE, dim: Dim) -> Val {
    Val::Num { e, dim, plain: false }
}

fn konst(e: &NumE) -> Option<f64> {
    if let NumE::Const(c) = e { Some(*c) } else { None }
}

fn arith(op: Arith, a: NumE, b: NumE) -> NumE {
    match (konst(&a), konst(&b)) {
        (Some(x), Some(y)) => NumE::Const(match op {
            Arith::Add => x + y,
            Arith::Sub => x - y,
            Arith::Mul => x * y,
            Arith::Div => x / y,
        }),
        _ => NumE::Arith(op, Box::new(a), Box::new(b)),
    }
}

fn math(f: Math1, a: NumE) -> NumE {
    match konst(&a) {
        Some(x) => NumE::Const(match f {
            Math1::Exp => x.exp(),
            Math1::Ln => x.ln(),
            Math1::Sqrt => x.sqrt(),
            Math1::Abs => x.abs(),
            Math1::Neg => -x,
        }),
        None => NumE::Math(f, Box::new(a)),
    }
}

impl<'e> Checker<'e> {
    pub fn new(env: &'e DslEnv, scope: Scope) -> Self {
        let n = env.roles.len().min(64);
        let all_roles = super::low_bits(n);
        Checker { env, scope, vars: Vec::new(), uses_self: false, all_roles }
    }

    /// Checks a whole expression as a number.
    pub fn number(&mut self, n: &Node) -> Result<NumE, DslError> {
        let v = self.check(n)?;
        self.expect_num(v, n).map(|(e, _)| e)
    }

    /// Checks a whole expression as a condition.
    pub fn condition(&mut self, n: &Node) -> Result<BoolE, DslError> {
        let v = self.check(n)?;
        self.expect_bool(v, n)
    }

    /// Checks a whole expression as a set of robots.
    pub fn robots(&mut self, n: &Node) -> Result<SetE, DslError> {
        match self.check(n)? {
            Val::Robots { set, .. } => Ok(set),
            other => Err(self.mismatch("a set of robots", &other, n)),
        }
    }

    /// Checks a whole expression as a set of numbers.
    pub fn numbers(&mut self, n: &Node) -> Result<NumSrc, DslError> {
        match self.check(n)? {
            Val::Numbers { from, set, .. } => Ok(NumSrc::Dist { from, set }),
            other => Err(self.mismatch("a set of numbers", &other, n)),
        }
    }

    fn mismatch(&self, expected: &str, found: &Val, n: &Node) -> DslError {
        let help = match (expected, found) {
            ("a number", Val::Bool(_)) => Some("turn a condition into a number with `if COND then 1 else 0`"),
            ("a number", Val::Numbers { .. }) => {
                Some("aggregate the set: `min(S) ?? VALUE`, `max(S) ?? VALUE`, `sum(S)`, `mean(S) ?? VALUE`")
            }
            ("a number", Val::Robots { .. }) => Some("count the set with `count(S)`"),
            ("a condition (true/false)", Val::Num { .. }) => Some("compare the number, e.g. `x > 0`"),
            ("a condition (true/false)", Val::Robots { .. }) => {
                Some("test the set: `any(S)`, `count(S) == 0`, or `any(p in S: ...)`")
            }
            (_, Val::Str) => Some("strings only name areas, as in `in_area(\"sensitive\")`"),
            _ => None,
        };
        let e = err(&n.span, format!("expected {expected}, found {}", found.kind_name()));
        match help {
            Some(h) => e.with_help(h),
            None => e,
        }
    }

    fn expect_num(&self, v: Val, n: &Node) -> Result<(NumE, Dim), DslError> {
        match v {
            Val::Num { e, dim, .. } => Ok((e, dim)),
            other => Err(self.mismatch("a number", &other, n)),
        }
    }

    fn expect_bool(&self, v: Val, n: &Node) -> Result<BoolE, DslError> {
        match v {
            Val::Bool(b) => Ok(b),
            other => Err(self.mismatch("a condition (true/false)", &other, n)),
        }
    }

    fn num_of(&mut self, n: &Node) -> Result<(NumE, Dim), DslError> {
        let v = self.check(n)?;
        self.expect_num(v, n)
    }

    fn bool_of(&mut self, n: &Node) -> Result<BoolE, DslError> {
        let v = self.check(n)?;
        self.expect_bool(v, n)
    }

    fn robot_of(&mut self, n: &Node) -> Result<RobotRef, DslError> {
        match self.check(n)? {
            Val::Robot(r) => Ok(r),
            other => Err(err(
                &n.span,
                format!("expected a robot (`self` or a bound variable), found {}", other.kind_name()),
            )
            .with_help("bind robots with an aggregate, e.g. `any(p in prey: destroyed(p))`")),
        }
    }

    fn unify(&self, a: Dim, b: Dim, span: &Span, what: &str) -> Result<Dim, DslError> {
        match (a, b) {
            (Dim::Free, d) | (d, Dim::Free) => Ok(d),
            (x, y) if x == y => Ok(x),
            (x, y) => Err(err(span, format!("unit mismatch in {what}: {} and {}", x.name(), y.name()))
                .with_help("both sides must have the same unit (m, s, m/s; deg is converted to radians)")),
        }
    }

    fn me(&mut self, span: &Span, name: &str) -> Result<RobotRef, DslError> {
        match self.scope {
            Scope::Robot => {
                self.uses_self = true;
                Ok(RobotRef::Me)
            }
            Scope::Environment => Err(err(
                span,
                format!(
                    "`{name}` refers to `self`, but this expression is evaluated for the whole environment"
                ),
            )
            .with_help(format!(
                "bind a robot and pass it, e.g. `any(p in {}: ...)`",
                self.env.roles.first().map_or("ROLE", String::as_str)
            ))),
        }
    }

    fn role(&self, name: &str) -> Option<usize> {
        self.env.roles.iter().position(|r| r == name)
    }

    fn area(&self, name: &str, span: &Span) -> Result<usize, DslError> {
        if let Some(a) = self.env.areas.iter().position(|a| a == name) {
            return Ok(a);
        }
        let mut msg = format!("unknown area \"{name}\"");
        if let Some(s) = suggest(name, self.env.areas.iter().map(String::as_str)) {
            msg.push_str(&format!("; did you mean \"{s}\"?"));
        }
        Err(err(span, msg).with_help(format!("areas: {}", quoted_list(&self.env.areas))))
    }

    /// The robots of a named role, with an error naming the roles otherwise.
    fn role_named(&self, name: &str, span: &Span) -> Result<usize, DslError> {
        self.role(name).ok_or_else(|| {
            let mut msg = format!("no role named `{name}`");
            if let Some(s) = suggest(name, self.env.roles.iter().map(String::as_str)) {
                msg.push_str(&format!("; did you mean `{s}`?"));
            }
            err(span, msg).with_help(format!("roles: {}", self.env.roles.join(", ")))
        })
    }

    fn check(&mut self, n: &Node) -> Result<Val, DslError> {
        match &n.kind {
            Kind::Number { value, unit } => Ok(match unit {
                None => Val::Num { e: NumE::Const(*value), dim: Dim::Free, plain: true },
                Some(UnitLit::Metre) => num(NumE::Const(*value), METRE),
                Some(UnitLit::Second) => num(NumE::Const(*value), Dim::Known { m: 0, s: 1 }),
                Some(UnitLit::MetrePerSecond) => num(NumE::Const(*value), Dim::Known { m: 1, s: -1 }),
                Some(UnitLit::Degree) => num(NumE::Const(value.to_radians()), SCALAR),
                Some(UnitLit::Radian) => num(NumE::Const(*value), SCALAR),
            }),
            Kind::Str(_) => Ok(Val::Str),
            Kind::Name(name) => self.name(name, &n.span),
            Kind::Unary(UnOp::Neg, a) => {
                let v = self.check(a)?;
                match v {
                    Val::Num { e, dim, plain } => Ok(Val::Num { e: math(Math1::Neg, e), dim, plain }),
                    other => Err(self.mismatch("a number", &other, a)),
                }
            }
            Kind::Unary(UnOp::Not, a) => {
                let b = self.bool_of(a)?;
                Ok(Val::Bool(match b {
                    BoolE::Const(c) => BoolE::Const(!c),
                    b => BoolE::Not(Box::new(b)),
                }))
            }
            Kind::Binary(op, a, b) => self.binary(*op, a, b, n),
            Kind::If(c, a, b) => {
                let c = self.bool_of(c)?;
                let va = self.check(a)?;
                let vb = self.check(b)?;
                match (va, vb) {
                    (Val::Num { e: ea, dim: da, .. }, Val::Num { e: eb, dim: db, .. }) => {
                        let dim = self.unify(da, db, &n.span, "the branches of `if`")?;
                        Ok(num(
                            match c {
                                BoolE::Const(true) => ea,
                                BoolE::Const(false) => eb,
                                c => NumE::If(Box::new(c), Box::new(ea), Box::new(eb)),
                            },
                            dim,
                        ))
                    }
                    (Val::Bool(ea), Val::Bool(eb)) => Ok(Val::Bool(match c {
                        BoolE::Const(true) => ea,
                        BoolE::Const(false) => eb,
                        c => BoolE::If(Box::new(c), Box::new(ea), Box::new(eb)),
                    })),
                    (Val::Num { .. }, other) => Err(self.mismatch("a number (like the `then` branch)", &other, b)),
                    (Val::Bool(_), other) => {
                        Err(self.mismatch("a condition (like the `then` branch)", &other, b))
                    }
                    (other, _) => Err(err(
                        &a.span,
                        format!("the branches of `if` must be numbers or conditions, found {}", other.kind_name()),
                    )),
                }
            }
            Kind::Coalesce(agg, default) => match &agg.kind {
                Kind::Call { name, args, .. } if is_aggregate(name) => {
                    self.aggregate_call(name, args, &agg.span, Some(default))
                }
                Kind::Binder { name, name_span, var, var_span, set, body } if is_aggregate(name) => {
                    self.binder(name, name_span, var, var_span, set, body, &agg.span, Some(default))
                }
                _ => Err(err(
                    &agg.span,
                    "`??` gives the value of an aggregate over an empty set, but its left side is not an aggregate",
                )
                .with_help("write `??` right after `min(...)`, `max(...)`, `mean(...)`, `sum(...)`, `count(...)`, `any(...)` or `all(...)`")),
            },
            Kind::Call { name, name_span, args } => self.call(name, name_span, args, &n.span),
            Kind::Binder { name, name_span, var, var_span, set, body } => {
                self.binder(name, name_span, var, var_span, set, body, &n.span, None)
            }
        }
    }

    fn binary(&mut self, op: BinOp, a: &Node, b: &Node, n: &Node) -> Result<Val, DslError> {
        match op {
            BinOp::And | BinOp::Or => {
                let x = self.bool_of(a)?;
                let y = self.bool_of(b)?;
                Ok(Val::Bool(match (op, x, y) {
                    (BinOp::And, BoolE::Const(false), _) | (BinOp::Or, BoolE::Const(true), _) => {
                        BoolE::Const(op == BinOp::Or)
                    }
                    (_, BoolE::Const(_), y) => y,
                    (BinOp::And, x, y) => BoolE::And(Box::new(x), Box::new(y)),
                    (_, x, y) => BoolE::Or(Box::new(x), Box::new(y)),
                }))
            }
            BinOp::Add | BinOp::Sub | BinOp::Mul | BinOp::Div => {
                let va = self.check(a)?;
                let (ea, da, pa) = match va {
                    Val::Num { e, dim, plain } => (e, dim, plain),
                    other => return Err(self.arith_operand(op, &other, a)),
                };
                let vb = self.check(b)?;
                let (eb, db, pb) = match vb {
                    Val::Num { e, dim, plain } => (e, dim, plain),
                    other => return Err(self.arith_operand(op, &other, b)),
                };
                let what = format!("`{}`", op.symbol());
                let (aop, dim) = match op {
                    BinOp::Add => (Arith::Add, self.unify(da, db, &n.span, &what)?),
                    BinOp::Sub => (Arith::Sub, self.unify(da, db, &n.span, &what)?),
                    BinOp::Mul => (Arith::Mul, product(da, pa, db, pb, 1)),
                    _ => (Arith::Div, product(da, pa, db, pb, -1)),
                };
                Ok(Val::Num { e: arith(aop, ea, eb), dim, plain: pa && pb })
            }
            BinOp::Eq | BinOp::Ne | BinOp::Lt | BinOp::Le | BinOp::Gt | BinOp::Ge => {
                let va = self.check(a)?;
                let vb = self.check(b)?;
                match (va, vb) {
                    (Val::Num { e: ea, dim: da, .. }, Val::Num { e: eb, dim: db, .. }) => {
                        self.unify(da, db, &n.span, &format!("the comparison `{}`", op.symbol()))?;
                        let c = match op {
                            BinOp::Eq => Cmp::Eq,
                            BinOp::Ne => Cmp::Ne,
                            BinOp::Lt => Cmp::Lt,
                            BinOp::Le => Cmp::Le,
                            BinOp::Gt => Cmp::Gt,
                            _ => Cmp::Ge,
                        };
                        Ok(Val::Bool(match (konst(&ea), konst(&eb)) {
                            (Some(x), Some(y)) => BoolE::Const(match c {
                                Cmp::Eq => x == y,
                                Cmp::Ne => x != y,
                                Cmp::Lt => x < y,
                                Cmp::Le => x <= y,
                                Cmp::Gt => x > y,
                                Cmp::Ge => x >= y,
                            }),
                            _ => BoolE::Cmp(c, Box::new(ea), Box::new(eb)),
                        }))
                    }
                    (Val::Bool(x), Val::Bool(y)) if matches!(op, BinOp::Eq | BinOp::Ne) => {
                        Ok(Val::Bool(BoolE::BoolEq(op == BinOp::Eq, Box::new(x), Box::new(y))))
                    }
                    (Val::Num { .. }, other) => Err(self.mismatch("a number to compare with", &other, b)),
                    (Val::Bool(_), other) if matches!(op, BinOp::Eq | BinOp::Ne) => {
                        Err(self.mismatch("a condition to compare with", &other, b))
                    }
                    (other, _) => Err(err(
                        &a.span,
                        format!("`{}` compares numbers, found {}", op.symbol(), other.kind_name()),
                    )),
                }
            }
        }
    }

    fn arith_operand(&self, op: BinOp, found: &Val, n: &Node) -> DslError {
        let e = self.mismatch("a number", found, n);
        DslError { message: format!("`{}` needs numbers: {}", op.symbol(), e.message), ..e }
    }

    fn name(&mut self, name: &str, span: &Span) -> Result<Val, DslError> {
        if let Some(slot) = self.vars.iter().rposition(|v| v == name) {
            return Ok(Val::Robot(RobotRef::Var(slot as u8)));
        }
        match name {
            "true" => return Ok(Val::Bool(BoolE::Const(true))),
            "false" => return Ok(Val::Bool(BoolE::Const(false))),
            "inf" => return Ok(Val::Num { e: NumE::Const(f64::INFINITY), dim: Dim::Free, plain: true }),
            "pi" => return Ok(Val::Num { e: NumE::Const(std::f64::consts::PI), dim: SCALAR, plain: true }),
            "step" => return Ok(num(NumE::Step, SCALAR)),
            _ => {}
        }
        if let Some((_, c)) = self.env.constants.iter().find(|(k, _)| k == name) {
            return Ok(num(NumE::Const(*c), Dim::Free));
        }
        if let Some(r) = self.role(name) {
            return Ok(Val::Robots { set: SetE::Roles(1u64 << r.min(63)), nonempty: false });
        }
        if SELF_NAMES.contains(&name) {
            let me = self.me(span, name)?;
            return self.of_robot(name, me, self.all_roles, span);
        }
        if FUNCTIONS.contains(&name) {
            return Err(err(
                span,
                format!("`{name}` is a function: call it with arguments, as in `{name}(...)`"),
            ));
        }
        let candidates = self
            .vars
            .iter()
            .map(String::as_str)
            .chain(self.env.constants.iter().map(|(k, _)| k.as_str()))
            .chain(self.env.roles.iter().map(String::as_str))
            .chain(SELF_NAMES.iter().copied())
            .chain(WORDS.iter().copied());
        let mut msg = format!("unknown name `{name}`");
        if let Some(s) = suggest(name, candidates) {
            msg.push_str(&format!("; did you mean `{s}`?"));
        }
        Err(err(span, msg).with_help(
            "expected a constant of the scenario, a role, a bound variable or a built-in (see GRAMMAR.md)",
        ))
    }

    /// A self-relative built-in applied to robot `r` (with a role filter for sets).
    fn of_robot(&mut self, name: &str, r: RobotRef, roles: RoleMask, span: &Span) -> Result<Val, DslError> {
        let rel = |rel, nonempty| Ok(Val::Robots { set: SetE::Rel { rel, of: r, roles }, nonempty });
        let group_nonempty = roles == self.all_roles;
        match name {
            "self" => Ok(Val::Robot(r)),
            "sensed" => rel(Relation::Sensed, false),
            "joint_sensed" => rel(Relation::JointSensed, false),
            "linked" => rel(Relation::Linked, false),
            "group" => rel(Relation::Group, group_nonempty),
            "jamming" => rel(Relation::Jamming, false),
            "teammates" | "opponents" => Ok(Val::Robots {
                set: SetE::Team { of: r, same: name == "teammates", roles },
                nonempty: false,
            }),
            "comm_dist" => Ok(Val::Numbers {
                from: r,
                set: SetE::Rel { rel: Relation::Linked, of: r, roles },
                dim: METRE,
                nonempty: false,
            }),
            "comm_radius" => Ok(num(NumE::Robot(RobotNum::CommRadius, r), METRE)),
            "x" => Ok(num(NumE::Robot(RobotNum::X, r), METRE)),
            "y" => Ok(num(NumE::Robot(RobotNum::Y, r), METRE)),
            "nearest_jammer_dist" => {
                let jammer = self.role_named("jammer", span).map_err(|e| DslError {
                    message: format!("`nearest_jammer_dist` needs a role named `jammer`: {}", e.message),
                    ..e
                })?;
                Ok(num(nearest(r, SetE::Roles(1u64 << jammer.min(63))), METRE))
            }
            "nearest_teammate_dist" => Ok(num(nearest(r, SetE::Team { of: r, same: true, roles }), METRE)),
            "hit_obstacle" => Ok(Val::Bool(BoolE::Robot(RobotBool::HitObstacle, r))),
            "group_scope_hits_obstacle" => Ok(Val::Bool(BoolE::Robot(RobotBool::GroupScopeHitsObstacle, r))),
            "destroyed" => Ok(Val::Bool(BoolE::Robot(RobotBool::Destroyed, r))),
            _ => Err(err(span, format!("unknown built-in `{name}`"))),
        }
    }

    fn arity(&self, name: &str, args: &[Node], want: &str, ok: bool, span: &Span) -> Result<(), DslError> {
        if ok {
            Ok(())
        } else {
            Err(err(span, format!("`{name}` takes {want}, found {} argument(s)", args.len())))
        }
    }

    fn call(&mut self, name: &str, name_span: &Span, args: &[Node], span: &Span) -> Result<Val, DslError> {
        if is_aggregate(name) {
            return self.aggregate_call(name, args, span, None);
        }
        match name {
            "exp" | "ln" | "sqrt" | "abs" => {
                self.arity(name, args, "one number", args.len() == 1, span)?;
                let (e, dim) = self.num_of(&args[0])?;
                let f = match name {
                    "exp" => Math1::Exp,
                    "ln" => Math1::Ln,
                    "sqrt" => Math1::Sqrt,
                    _ => Math1::Abs,
                };
                let dim = match (f, dim) {
                    (Math1::Abs, d) => d,
                    (Math1::Exp | Math1::Ln, Dim::Free | Dim::Known { m: 0, s: 0 }) => SCALAR,
                    (Math1::Exp | Math1::Ln, d) => {
                        return Err(err(
                            &args[0].span,
                            format!("`{name}` needs a dimensionless argument, found {}", d.name()),
                        )
                        .with_help("multiply by a constant to cancel the unit, as in `exp(k1 * d)`"));
                    }
                    (_, Dim::Free) => Dim::Free,
                    (_, Dim::Known { m, s }) if m % 2 == 0 && s % 2 == 0 => Dim::Known { m: m / 2, s: s / 2 },
                    (_, d) => {
                        return Err(err(&args[0].span, format!("`sqrt` of {} has no unit", d.name())));
                    }
                };
                Ok(num(math(f, e), dim))
            }
            "clamp" => {
                self.arity(name, args, "three numbers (x, low, high)", args.len() == 3, span)?;
                let (x, dx) = self.num_of(&args[0])?;
                let (lo, dl) = self.num_of(&args[1])?;
                let (hi, dh) = self.num_of(&args[2])?;
                let d = self.unify(dx, dl, span, "`clamp`")?;
                let d = self.unify(d, dh, span, "`clamp`")?;
                let e = match (konst(&x), konst(&lo), konst(&hi)) {
                    (Some(x), Some(l), Some(h)) => NumE::Const(x.max(l).min(h)),
                    _ => NumE::Clamp(Box::new(x), Box::new(lo), Box::new(hi)),
                };
                Ok(num(e, d))
            }
            "dist" => {
                self.arity(
                    name,
                    args,
                    "a robot or a set of robots, optionally after a robot",
                    (1..=2).contains(&args.len()),
                    span,
                )?;
                let (from, target) = if args.len() == 2 {
                    (self.robot_of(&args[0])?, &args[1])
                } else {
                    (self.me(name_span, name)?, &args[0])
                };
                match self.check(target)? {
                    Val::Robot(r) => Ok(num(NumE::Dist(from, r), METRE)),
                    // The distances leave `from` itself out, so even `dist(group)` may be empty.
                    Val::Robots { set, .. } => Ok(Val::Numbers { from, set, dim: METRE, nonempty: false }),
                    other => Err(err(
                        &target.span,
                        format!("`dist` expected a robot or a set of robots, found {}", other.kind_name()),
                    )),
                }
            }
            "nearest_dist" => {
                self.arity(name, args, "a set of robots", args.len() == 1, span)?;
                let me = self.me(name_span, name)?;
                match self.check(&args[0])? {
                    Val::Robots { set, .. } => Ok(num(nearest(me, set), METRE)),
                    other => Err(self.mismatch("a set of robots", &other, &args[0])),
                }
            }
            "in_area" | "depth" => {
                self.arity(
                    name,
                    args,
                    "an area name, optionally after a robot",
                    (1..=2).contains(&args.len()),
                    span,
                )?;
                let r = if args.len() == 2 { self.robot_of(&args[0])? } else { self.me(name_span, name)? };
                let area_node = &args[args.len() - 1];
                let area = match &area_node.kind {
                    Kind::Str(s) => self.area(s, &area_node.span)?,
                    _ => {
                        return Err(err(
                            &area_node.span,
                            format!("`{name}` expected an area name in quotes"),
                        )
                        .with_help(format!("areas: {}", quoted_list(&self.env.areas))));
                    }
                };
                Ok(if name == "in_area" {
                    Val::Bool(BoolE::InArea(r, area))
                } else {
                    num(NumE::Depth(r, area), METRE)
                })
            }
            _ if SELF_NAMES.contains(&name) && name != "self" => {
                // `sensed(p)`, `joint_sensed(prey)`, `joint_sensed(p, prey)`, `destroyed(p)`, ...
                let is_set = matches!(
                    name,
                    "sensed"
                        | "joint_sensed"
                        | "linked"
                        | "group"
                        | "jamming"
                        | "teammates"
                        | "opponents"
                        | "comm_dist"
                        | "nearest_teammate_dist"
                );
                let mut robot = None;
                let mut roles: RoleMask = 0;
                for (i, a) in args.iter().enumerate() {
                    match self.check(a)? {
                        Val::Robot(r) if i == 0 && robot.is_none() => robot = Some(r),
                        Val::Robots { set: SetE::Roles(m), .. } if is_set => roles |= m,
                        other => {
                            let want = if is_set {
                                "a robot (first) or role names"
                            } else {
                                "one robot (`self` or a bound variable)"
                            };
                            return Err(err(
                                &a.span,
                                format!("`{name}` expected {want}, found {}", other.kind_name()),
                            ));
                        }
                    }
                }
                if !is_set && args.len() != 1 {
                    return Err(err(
                        span,
                        format!("`{name}` takes one robot, found {} arguments", args.len()),
                    ));
                }
                let r = match robot {
                    Some(r) => r,
                    None => self.me(name_span, name)?,
                };
                let roles = if roles == 0 { self.all_roles } else { roles };
                self.of_robot(name, r, roles, span)
            }
            _ => {
                if self.role(name).is_some() {
                    return Err(err(name_span, format!("`{name}` is a role, not a function")).with_help(format!(
                        "filter a set by role as in `joint_sensed({name})`, or bind its robots: `any(p in {name}: ...)`"
                    )));
                }
                let mut msg = format!("unknown function `{name}`");
                let cands = FUNCTIONS.iter().chain(SELF_NAMES).copied();
                if let Some(s) = suggest(name, cands) {
                    msg.push_str(&format!("; did you mean `{s}`?"));
                }
                Err(err(name_span, msg).with_help(format!("functions: {}", FUNCTIONS.join(", "))))
            }
        }
    }

    /// `min/max/sum/mean/count/any/all(S)` with an optional `?? default`; `min`/`max` of two or more
    /// numbers are the plain minimum/maximum.
    fn aggregate_call(
        &mut self,
        name: &str,
        args: &[Node],
        span: &Span,
        default: Option<&Node>,
    ) -> Result<Val, DslError> {
        if matches!(name, "min" | "max") && args.len() >= 2 {
            if let Some(d) = default {
                return Err(err(&d.span, format!("`{name}` of numbers is never empty; remove `??`")));
            }
            let (mut acc, mut dim) = self.num_of(&args[0])?;
            for a in &args[1..] {
                let (e, d) = self.num_of(a)?;
                dim = self.unify(dim, d, span, &format!("`{name}`"))?;
                acc = match (konst(&acc), konst(&e), name) {
                    (Some(x), Some(y), "min") => NumE::Const(x.min(y)),
                    (Some(x), Some(y), _) => NumE::Const(x.max(y)),
                    (_, _, "min") => NumE::Min(Box::new(acc), Box::new(e)),
                    _ => NumE::Max(Box::new(acc), Box::new(e)),
                };
            }
            return Ok(num(acc, dim));
        }
        if args.len() != 1 {
            let want = if matches!(name, "min" | "max") {
                "a set (`S`, `p in S: ...`) or two or more numbers"
            } else {
                "one set (`S` or `p in S: ...`)"
            };
            return Err(err(span, format!("`{name}` takes {want}, found {} argument(s)", args.len())));
        }
        let arg = &args[0];
        let v = self.check(arg)?;
        match (name, v) {
            ("count", Val::Robots { set, .. }) => {
                let empty = self.default_num(default, SCALAR, span)?;
                Ok(num(NumE::Count { set, cond: None, empty: Box::new(empty) }, SCALAR))
            }
            // The numbers of `dist(S)` leave `from` out; count them as `min` and `max` see them.
            ("count", Val::Numbers { from, set, .. }) => {
                let empty = self.default_num(default, SCALAR, span)?;
                Ok(num(
                    NumE::Agg { op: NumAgg::Count, src: NumSrc::Dist { from, set }, empty: Box::new(empty) },
                    SCALAR,
                ))
            }
            ("any", Val::Robots { set, .. }) => {
                let empty = self.default_bool(default, false)?;
                Ok(Val::Bool(BoolE::Quant { all: false, set, cond: None, empty: Box::new(empty) }))
            }
            ("min" | "max" | "sum" | "mean", Val::Numbers { from, set, dim, nonempty }) => {
                let op = agg_op(name);
                let empty = self.agg_default(name, op, nonempty, default, dim, span)?;
                Ok(num(NumE::Agg { op, src: NumSrc::Dist { from, set }, empty: Box::new(empty) }, dim))
            }
            (_, Val::Num { .. }) if matches!(name, "min" | "max") => Err(err(
                span,
                format!("`{name}` of a single number; expected a set of numbers or two or more numbers"),
            )),
            (_, other) => {
                let want = match name {
                    "count" => "a set of robots or numbers",
                    "any" => "a set of robots (or `p in S: condition`)",
                    "all" => "`p in S: condition`",
                    _ => "a set of numbers (like `dist(S)` or `comm_dist`) or `p in S: number`",
                };
                Err(err(&arg.span, format!("`{name}` expected {want}, found {}", other.kind_name())))
            }
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn binder(
        &mut self,
        name: &str,
        name_span: &Span,
        var: &str,
        var_span: &Span,
        set: &Node,
        body: &Node,
        span: &Span,
        default: Option<&Node>,
    ) -> Result<Val, DslError> {
        if !is_aggregate(name) {
            let mut msg = format!("`{name}(v in S: ...)` is not an aggregate");
            if let Some(s) = suggest(name, AGGREGATES.iter().copied()) {
                msg.push_str(&format!("; did you mean `{s}`?"));
            }
            return Err(err(name_span, msg).with_help(format!("aggregates: {}", AGGREGATES.join(", "))));
        }
        let (set, nonempty) = match self.check(set)? {
            Val::Robots { set, nonempty } => (set, nonempty),
            other => return Err(self.mismatch("a set of robots", &other, set)),
        };
        if self.role(var).is_some()
            || self.env.constants.iter().any(|(k, _)| k == var)
            || reserved_names().any(|r| r == var)
        {
            return Err(err(
                var_span,
                format!("`{var}` already names something; pick another variable name"),
            ));
        }
        if self.vars.len() >= MAX_VARS {
            return Err(err(
                var_span,
                format!("too many nested aggregates (at most {MAX_VARS} bound variables)"),
            ));
        }
        let slot = self.vars.len() as u8;
        self.vars.push(var.to_string());
        let body_val = self.check(body);
        self.vars.pop();
        let body_val = body_val?;
        match name {
            "count" | "any" | "all" => {
                let cond = self.expect_bool(body_val, body)?;
                let cond = Some((slot, Box::new(cond)));
                if name == "count" {
                    let empty = self.default_num(default, SCALAR, span)?;
                    Ok(num(NumE::Count { set, cond, empty: Box::new(empty) }, SCALAR))
                } else {
                    let all = name == "all";
                    let empty = self.default_bool(default, all)?;
                    Ok(Val::Bool(BoolE::Quant { all, set, cond, empty: Box::new(empty) }))
                }
            }
            _ => {
                let (e, dim) = self.expect_num(body_val, body)?;
                let op = agg_op(name);
                let empty = self.agg_default(name, op, nonempty, default, dim, span)?;
                Ok(num(
                    NumE::Agg {
                        op,
                        src: NumSrc::Bind { slot, set, body: Box::new(e) },
                        empty: Box::new(empty),
                    },
                    dim,
                ))
            }
        }
    }

    fn default_num(&mut self, default: Option<&Node>, dim: Dim, span: &Span) -> Result<NumE, DslError> {
        match default {
            None => Ok(NumE::Const(0.0)),
            Some(d) => {
                let (e, dd) = self.num_of(d)?;
                self.unify(dim, dd, span, "`??`")?;
                Ok(e)
            }
        }
    }

    fn default_bool(&mut self, default: Option<&Node>, natural: bool) -> Result<BoolE, DslError> {
        match default {
            None => Ok(BoolE::Const(natural)),
            Some(d) => self.bool_of(d),
        }
    }

    fn agg_default(
        &mut self,
        name: &str,
        op: NumAgg,
        nonempty: bool,
        default: Option<&Node>,
        dim: Dim,
        span: &Span,
    ) -> Result<NumE, DslError> {
        match (op, default) {
            (NumAgg::Sum, None) => Ok(NumE::Const(0.0)),
            (_, None) if nonempty => Ok(NumE::Const(f64::NAN)),
            (_, None) => Err(err(
                span,
                format!("`{name}` over a set that can be empty needs its empty value: write `{name}(...) ?? VALUE`"),
            )
            .with_help(format!(
                "e.g. `{name}(comm_dist) ?? -1`; `??` binds tighter than arithmetic, so `k * {name}(S) ?? 0` is `k * ({name}(S) ?? 0)`"
            ))),
            (_, Some(d)) => {
                let (e, dd) = self.num_of(d)?;
                self.unify(dim, dd, span, "`??`")?;
                Ok(e)
            }
        }
    }
}

const AGGREGATES: &[&str] = &["min", "max", "sum", "mean", "count", "any", "all"];

fn is_aggregate(name: &str) -> bool {
    AGGREGATES.contains(&name)
}

fn agg_op(name: &str) -> NumAgg {
    match name {
        "min" => NumAgg::Min,
        "max" => NumAgg::Max,
        "sum" => NumAgg::Sum,
        _ => NumAgg::Mean,
    }
}

/// Distance from `from` to the nearest member of `set`, `inf` when it is empty.
fn nearest(from: RobotRef, set: SetE) -> NumE {
    NumE::Agg {
        op: NumAgg::Min,
        src: NumSrc::Dist { from, set },
        empty: Box::new(NumE::Const(f64::INFINITY)),
    }
}

/// The unit of `a * b` (`sign` 1) or `a / b` (`sign` -1).
fn product(a: Dim, a_plain: bool, b: Dim, b_plain: bool, sign: i8) -> Dim {
    match (a, b) {
        (Dim::Known { m: am, s: as_ }, Dim::Known { m: bm, s: bs }) => Dim::Known {
            m: am.saturating_add(sign.saturating_mul(bm)),
            s: as_.saturating_add(sign.saturating_mul(bs)),
        },
        (Dim::Free, Dim::Known { m, s }) if a_plain => {
            Dim::Known { m: sign.saturating_mul(m), s: sign.saturating_mul(s) }
        }
        (Dim::Known { .. }, Dim::Free) if b_plain => a,
        _ => Dim::Free,
    }
}

fn quoted_list(names: &[String]) -> String {
    if names.is_empty() {
        return "(none declared)".into();
    }
    names.iter().map(|a| format!("\"{a}\"")).collect::<Vec<_>>().join(", ")
}
