//! The expression language of scenario files: pest grammar → AST → type check → compiled [`Expr`].
//!
//! CONTRACT (shared by the dsl, scenario, sim and audit layers; change only with care):
//! - [`compile`] turns the source text of one expression into an [`Expr`], or a [`DslError`] whose span
//!   points *into that text* (byte offsets); the scenario layer shifts it to file:line:column.
//! - An [`Expr`] is evaluated with no allocation per evaluation, two ways that give the same bits: its
//!   lowered form ([`Expr::number`], [`Expr::condition`]: closures specialised when compiled, reading
//!   one environment as [`Columns`], per-robot columns and `u64` robot sets), which is what the
//!   simulator runs; and the reference tree evaluator against any [`Quantities`] implementation
//!   ([`Expr::eval_number`], [`Expr::eval_bool`]), which tests compare the lowered form with.
//! - The dsl layer knows nothing of ECS, tch or files.

mod ast;
mod check;
mod eval;
mod lower;
mod parse;

use glam::Vec2;
use serde::Serialize;

pub use check::reserved_names;
pub use eval::Vars;
pub use lower::{Areas, BoolF, Columns, NumF};

/// Index of a role: its position in the scenario's roles ([`DslEnv::roles`] order).
pub type RoleId = usize;
/// Index of an area: its position in the scenario's areas ([`DslEnv::areas`] order).
pub type AreaId = usize;

/// Index of a robot inside one environment: robots are numbered role by role, in role order,
/// so robot `k` of role `r` has index `sum(count of roles before r) + k`.
pub type RobotIx = u32;

/// The bit mask of indices `0..n` (robots of an environment, roles of a scenario; `n` ≤ 64, and all 64
/// bits from 64 on): the one place that builds it.
#[inline(always)]
pub fn low_bits(n: usize) -> u64 {
    if n >= 64 { u64::MAX } else { (1u64 << n) - 1 }
}

/// The static type of an expression.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Ty {
    Number,
    Bool,
    /// A set of robots (e.g. `sensed`, `group`, `prey`).
    Robots,
    /// A set of numbers (e.g. `comm_dist`, `dist(joint_sensed(prey))`).
    Numbers,
}

/// Where an expression is evaluated, which decides whether `self`-relative built-ins exist.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Scope {
    /// For one robot (reward terms, comm-mode conditions, terminal rewards): `self` is bound.
    Robot,
    /// For a whole environment (outcome conditions): no `self`; aggregates may bind robots.
    Environment,
}

/// Names an expression may refer to, supplied by the scenario layer.
#[derive(Debug, Clone, Default)]
pub struct DslEnv {
    /// Role names in [`RoleId`] order.
    pub roles: Vec<String>,
    /// Area names in [`AreaId`] order.
    pub areas: Vec<String>,
    /// Named constants with their values (folded at compile time).
    pub constants: Vec<(String, f64)>,
    /// The team of each role, in [`RoleId`] order (roles with the same team name are teammates).
    /// Read by `teammates`, `opponents` and `nearest_teammate_dist`; when empty, each role is its own team.
    pub teams: Vec<String>,
}

/// A compile error inside one expression.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{message}")]
pub struct DslError {
    /// Byte range within the expression text.
    pub span: std::ops::Range<usize>,
    /// What went wrong and what was expected, e.g. "unknown constant `k3`; did you mean `k2`?".
    pub message: String,
    /// Optional extra help line.
    pub help: Option<String>,
}

impl DslError {
    /// An error at byte range `span` of the expression text.
    pub fn new(span: std::ops::Range<usize>, message: impl Into<String>) -> Self {
        DslError { span, message: message.into(), help: None }
    }

    /// Adds a help line.
    pub fn with_help(mut self, help: impl Into<String>) -> Self {
        self.help = Some(help.into());
        self
    }
}

/// The read-only view of one environment's state that expressions are evaluated against.
/// Implemented by the simulator (and by test mocks). Every quantity is computed once, by the
/// simulator, and only read here. Slices are sorted by robot index and exclude destroyed robots.
pub trait Quantities {
    /// Number of robots in the environment.
    fn robot_count(&self) -> usize;
    /// The role of robot `r`.
    fn role_of(&self, r: RobotIx) -> RoleId;
    /// Robots of a role that are not destroyed.
    fn robots_of_role(&self, role: RoleId) -> &[RobotIx];
    /// Whether robot `r` has been destroyed (captured).
    fn destroyed(&self, r: RobotIx) -> bool;
    /// Position after this step's move.
    fn position(&self, r: RobotIx) -> Vec2;
    /// Euclidean distance between two robots.
    fn dist(&self, a: RobotIx, b: RobotIx) -> f32;
    /// Opponents within `r_s` of `r` (Eq. 1), or all opponents under global observation.
    fn sensed(&self, r: RobotIx) -> &[RobotIx];
    /// Opponents sensed by any member of `r`'s group (Eq. 5).
    fn joint_sensed(&self, r: RobotIx) -> &[RobotIx];
    /// Teammates directly linked to `r` (Eq. 2's `c_i` are the distances to these).
    fn linked(&self, r: RobotIx) -> &[RobotIx];
    /// `r`'s group `G^r`, including `r` (Eq. 4, DFS over links).
    fn group(&self, r: RobotIx) -> &[RobotIx];
    /// For a jammer `r`: robots with comm modes within its jamming radius (Eq. 13's set). Empty otherwise.
    fn jamming(&self, r: RobotIx) -> &[RobotIx];
    /// `r`'s current comm radius `r_c` (Eq. 3), 0 for roles without comm.
    fn comm_radius(&self, r: RobotIx) -> f32;
    /// Whether `r`'s move this step was blocked by an obstacle (Eq. 6).
    fn hit_obstacle(&self, r: RobotIx) -> bool;
    /// Whether the union of comm discs of `r`'s group intersects an obstacle (Eq. 7).
    fn group_scope_hits_obstacle(&self, r: RobotIx) -> bool;
    /// Whether `r` is inside the area.
    fn in_area(&self, r: RobotIx, area: AreaId) -> bool;
    /// Signed depth of `r` in the area: distance to the area's boundary, positive inside, negative outside.
    fn depth(&self, r: RobotIx, area: AreaId) -> f32;
    /// Steps taken in the current episode (after this step).
    fn step(&self) -> u32;
}

/// A compiled expression: typed, constants folded, evaluated without allocation.
/// (Internal representation is the dsl layer's business.)
#[derive(Debug, Clone, Serialize)]
pub struct Expr {
    /// The source text, for display in plans and audits.
    pub source: String,
    /// Its static type.
    pub ty: Ty,
    #[serde(skip)]
    compiled: Compiled,
}

/// The checked tree, by type.
#[derive(Debug, Clone)]
enum Root {
    Number(eval::NumE),
    Bool(eval::BoolE),
    Robots(eval::SetE),
    Numbers(eval::NumSrc),
}

#[derive(Debug)]
struct Compiled {
    root: Root,
    /// The lowered form of a number or condition (what the simulator evaluates).
    lowered: Lowered,
    tables: eval::Tables,
    /// Whether evaluation needs `me` (the expression refers to `self`).
    uses_self: bool,
}

/// A clone lowers the tree again (the closures are boxed, not shared): the same closures, built once
/// per clone of a scenario rather than paid for by a reference count's indirection at every call.
impl Clone for Compiled {
    fn clone(&self) -> Self {
        Compiled {
            root: self.root.clone(),
            lowered: Lowered::of(&self.root, &self.tables),
            tables: self.tables.clone(),
            uses_self: self.uses_self,
        }
    }
}

/// The lowered closures of an expression ([`lower`]); sets and number sets are not lowered (the
/// simulator evaluates none).
enum Lowered {
    Number(lower::NumF),
    Bool(lower::BoolF),
    None,
}

impl Lowered {
    /// The lowered form of a checked tree.
    fn of(root: &Root, tables: &eval::Tables) -> Lowered {
        match root {
            Root::Number(e) => Lowered::Number(lower::num(e, tables)),
            Root::Bool(e) => Lowered::Bool(lower::boolean(e, tables)),
            Root::Robots(_) | Root::Numbers(_) => Lowered::None,
        }
    }
}

impl std::fmt::Debug for Lowered {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Lowered::Number(_) => "Lowered::Number",
            Lowered::Bool(_) => "Lowered::Bool",
            Lowered::None => "Lowered::None",
        })
    }
}

impl Expr {
    /// The areas this expression tests robots for being in (`in_area`), in first-use order: what an
    /// outcome's condition names as the place a team must reach (the scripted policies' goals).
    pub fn areas_entered(&self) -> Vec<AreaId> {
        let mut out = Vec::new();
        match &self.compiled.root {
            Root::Number(e) => eval::areas_in_num(e, &mut out),
            Root::Bool(e) => eval::areas_in_bool(e, &mut out),
            Root::Numbers(eval::NumSrc::Bind { body, .. }) => eval::areas_in_num(body, &mut out),
            Root::Numbers(eval::NumSrc::Dist { .. }) | Root::Robots(_) => {}
        }
        out
    }
}

/// Compiles one expression's text, checking it has type `expected` in `scope`.
pub fn compile(source: &str, expected: Ty, scope: Scope, env: &DslEnv) -> Result<Expr, DslError> {
    if env.roles.len() > 64 {
        return Err(DslError::new(
            0..0,
            format!("at most 64 roles are supported, found {}", env.roles.len()),
        ));
    }
    let tree = parse::parse(source)?;
    let mut checker = check::Checker::new(env, scope);
    let root = match expected {
        Ty::Number => Root::Number(checker.number(&tree)?),
        Ty::Bool => Root::Bool(checker.condition(&tree)?),
        Ty::Robots => Root::Robots(checker.robots(&tree)?),
        Ty::Numbers => Root::Numbers(checker.numbers(&tree)?),
    };
    // Without team names each role is a team of its own.
    let team_mask = if env.teams.is_empty() {
        (0..env.roles.len()).map(|r| 1u64 << r).collect()
    } else if env.teams.len() == env.roles.len() {
        env.teams
            .iter()
            .map(|t| {
                env.teams.iter().enumerate().filter(|(_, u)| *u == t).fold(0u64, |m, (i, _)| m | (1 << i))
            })
            .collect()
    } else {
        return Err(DslError::new(
            0..0,
            format!("{} team names given for {} roles", env.teams.len(), env.roles.len()),
        ));
    };
    let tables = eval::Tables { roles: env.roles.len(), team_mask };
    let lowered = Lowered::of(&root, &tables);
    Ok(Expr {
        source: source.to_string(),
        ty: expected,
        compiled: Compiled { root, lowered, tables, uses_self: checker.uses_self },
    })
}

/// The value of a constant expression: numbers (with units), the constants of `env` and arithmetic on
/// them, folded when compiled (what a scenario's `constants` and its radii accept, e.g. `"r_l - 20"`).
/// An expression that reads the simulator's state is an error.
pub fn constant(source: &str, env: &DslEnv) -> Result<f64, DslError> {
    let e = compile(source, Ty::Number, Scope::Environment, env)?;
    match e.compiled.root {
        Root::Number(eval::NumE::Const(c)) if c.is_finite() => Ok(c),
        Root::Number(eval::NumE::Const(c)) => {
            Err(DslError::new(0..source.len(), format!("its value is {c}")))
        }
        _ => Err(DslError::new(
            0..source.len(),
            "not a constant expression: only numbers, constants declared before it and arithmetic on them",
        )),
    }
}

impl Expr {
    fn vars(&self, me: Option<RobotIx>) -> eval::Vars {
        let me = match me {
            Some(me) => me,
            None if self.compiled.uses_self => {
                panic!("`{}` refers to `self` but was evaluated without a robot", self.source)
            }
            None => 0,
        };
        eval::Vars { me, slots: [0; eval::MAX_VARS] }
    }

    /// The value of a `Number` expression for the state `c`, by its lowered form: what the simulator
    /// computes (bit for bit the value [`Expr::eval_number`] gives on the same state). `me` is `self`
    /// (`None` in environment scope).
    ///
    /// Panics if the expression is not a `Number`, or refers to `self` and `me` is `None` (both are
    /// bugs of the caller: check [`Expr::ty`] and the [`Scope`] it was compiled for).
    #[inline]
    pub fn number(&self, c: &Columns<'_>, me: Option<RobotIx>) -> f32 {
        let mut v = self.vars(me);
        match &self.compiled.lowered {
            Lowered::Number(f) => f(c, &mut v) as f32,
            _ => panic!("`{}` is a {:?}, not a number", self.source, self.ty),
        }
    }

    /// The value of a `Bool` expression for the state `c`, by its lowered form (see [`Expr::number`]).
    ///
    /// Panics if the expression is not a `Bool`, or refers to `self` and `me` is `None`.
    #[inline]
    pub fn condition(&self, c: &Columns<'_>, me: Option<RobotIx>) -> bool {
        let mut v = self.vars(me);
        match &self.compiled.lowered {
            Lowered::Bool(f) => f(c, &mut v),
            _ => panic!("`{}` is a {:?}, not a condition", self.source, self.ty),
        }
    }

    /// The lowered closure of a `Number` expression (what [`Expr::number`] calls), for callers that
    /// evaluate many expressions per state with one [`Vars`] (`Vars::new(me)`).
    ///
    /// Panics if the expression is not a `Number`.
    pub fn lowered_number(&self) -> &NumF {
        match &self.compiled.lowered {
            Lowered::Number(f) => f,
            _ => panic!("`{}` is a {:?}, not a number", self.source, self.ty),
        }
    }

    /// The lowered closure of a `Bool` expression (what [`Expr::condition`] calls).
    ///
    /// Panics if the expression is not a `Bool`.
    pub fn lowered_condition(&self) -> &BoolF {
        match &self.compiled.lowered {
            Lowered::Bool(f) => f,
            _ => panic!("`{}` is a {:?}, not a condition", self.source, self.ty),
        }
    }

    /// Evaluates a `Number` expression with the reference tree evaluator; `me` is `self` (`None` in
    /// environment scope). The simulator evaluates [`Expr::number`]; this is what tests compare it to.
    ///
    /// Panics if the expression is not a `Number`, or refers to `self` and `me` is `None` (both are
    /// bugs of the caller: check [`Expr::ty`] and the [`Scope`] it was compiled for).
    pub fn eval_number<Q: Quantities>(&self, q: &Q, me: Option<RobotIx>) -> f32 {
        let mut v = self.vars(me);
        match &self.compiled.root {
            Root::Number(e) => eval::num(e, &self.compiled.tables, q, &mut v) as f32,
            _ => panic!("`{}` is a {:?}, not a number", self.source, self.ty),
        }
    }

    /// Evaluates a `Bool` expression with the reference tree evaluator (see [`Expr::eval_number`]);
    /// `me` is `self` (`None` in environment scope).
    ///
    /// Panics if the expression is not a `Bool`, or refers to `self` and `me` is `None`.
    pub fn eval_bool<Q: Quantities>(&self, q: &Q, me: Option<RobotIx>) -> bool {
        let mut v = self.vars(me);
        match &self.compiled.root {
            Root::Bool(e) => eval::boolean(e, &self.compiled.tables, q, &mut v),
            _ => panic!("`{}` is a {:?}, not a condition", self.source, self.ty),
        }
    }

    /// Calls `f` on each member of a `Robots` expression, in the order the sets list them.
    ///
    /// Panics if the expression is not `Robots`, or refers to `self` and `me` is `None`.
    pub fn eval_robots<Q: Quantities>(&self, q: &Q, me: Option<RobotIx>, mut f: impl FnMut(RobotIx)) {
        let mut v = self.vars(me);
        match &self.compiled.root {
            Root::Robots(set) => eval::for_each(set, &self.compiled.tables, q, &mut v, |r, _| {
                f(r);
                true
            }),
            _ => panic!("`{}` is a {:?}, not a set of robots", self.source, self.ty),
        }
    }

    /// Calls `f` on each member of a `Numbers` expression.
    ///
    /// Panics if the expression is not `Numbers`, or refers to `self` and `me` is `None`.
    pub fn eval_numbers<Q: Quantities>(&self, q: &Q, me: Option<RobotIx>, mut f: impl FnMut(f32)) {
        let mut v = self.vars(me);
        match &self.compiled.root {
            Root::Numbers(src) => eval::each_number(src, &self.compiled.tables, q, &mut v, |x| f(x as f32)),
            _ => panic!("`{}` is a {:?}, not a set of numbers", self.source, self.ty),
        }
    }
}
