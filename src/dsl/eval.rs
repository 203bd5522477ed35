//! The compiled form of an expression (an enum tree built once by the checker) and its evaluation
//! against a [`Quantities`]: no allocation, aggregates loop directly over the slices `Quantities` returns.

use super::{AreaId, RoleId};
use super::{Quantities, RobotIx};

/// How many robot variables (`p in prey: ...`) may be bound at once.
pub const MAX_VARS: usize = 8;

/// A set of roles as a bit mask (bit `r` = role `r`).
pub type RoleMask = u64;

/// A robot an expression refers to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RobotRef {
    /// `self`.
    Me,
    /// A robot bound by an aggregate, by slot.
    Var(u8),
}

/// Sets given by the model relative to one robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Relation {
    /// Eq. 1.
    Sensed,
    /// Eq. 5.
    JointSensed,
    /// Eq. 2's linked teammates.
    Linked,
    /// Eq. 4's `G^i`.
    Group,
    /// Eq. 13's set.
    Jamming,
}

#[derive(Debug, Clone)]
pub enum SetE {
    /// Live robots of the roles in the mask.
    Roles(RoleMask),
    /// A model set relative to a robot, filtered by role.
    Rel { rel: Relation, of: RobotRef, roles: RoleMask },
    /// Live robots of `of`'s team (`same`) or of the other teams, `of` itself excluded, filtered by role.
    Team { of: RobotRef, same: bool, roles: RoleMask },
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Arith {
    Add,
    Sub,
    Mul,
    Div,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Math1 {
    Exp,
    Ln,
    Sqrt,
    Abs,
    Neg,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Cmp {
    Eq,
    Ne,
    Lt,
    Le,
    Gt,
    Ge,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RobotNum {
    CommRadius,
    X,
    Y,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RobotBool {
    HitObstacle,
    GroupScopeHitsObstacle,
    Destroyed,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NumAgg {
    Min,
    Max,
    Sum,
    Mean,
    /// How many numbers the source yields (`count(dist(S))`: the members of `S` other than `from`).
    Count,
}

/// Where an aggregate's numbers come from.
#[derive(Debug, Clone)]
pub enum NumSrc {
    /// Distances from a robot to each member of a set (`dist(S)`, `comm_dist`).
    Dist { from: RobotRef, set: SetE },
    /// A body evaluated with each member of a set bound to a slot.
    Bind { slot: u8, set: SetE, body: Box<NumE> },
}

#[derive(Debug, Clone)]
pub enum NumE {
    Const(f64),
    Arith(Arith, Box<NumE>, Box<NumE>),
    Math(Math1, Box<NumE>),
    Min(Box<NumE>, Box<NumE>),
    Max(Box<NumE>, Box<NumE>),
    Clamp(Box<NumE>, Box<NumE>, Box<NumE>),
    If(Box<BoolE>, Box<NumE>, Box<NumE>),
    Robot(RobotNum, RobotRef),
    Dist(RobotRef, RobotRef),
    Depth(RobotRef, AreaId),
    Step,
    /// `min/max/sum/mean` over numbers; `empty` is the value for an empty set.
    Agg {
        op: NumAgg,
        src: NumSrc,
        empty: Box<NumE>,
    },
    /// The number of members of `set` (satisfying `cond` when given, with the member in `slot`).
    Count {
        set: SetE,
        cond: Option<(u8, Box<BoolE>)>,
        empty: Box<NumE>,
    },
}

#[derive(Debug, Clone)]
pub enum BoolE {
    Const(bool),
    Not(Box<BoolE>),
    And(Box<BoolE>, Box<BoolE>),
    Or(Box<BoolE>, Box<BoolE>),
    Cmp(Cmp, Box<NumE>, Box<NumE>),
    /// `==`/`!=` between conditions.
    BoolEq(bool, Box<BoolE>, Box<BoolE>),
    If(Box<BoolE>, Box<BoolE>, Box<BoolE>),
    Robot(RobotBool, RobotRef),
    InArea(RobotRef, AreaId),
    /// `any`/`all` over a set, with a condition on each member (or none: `any(S)` = non-empty).
    Quant {
        all: bool,
        set: SetE,
        cond: Option<(u8, Box<BoolE>)>,
        empty: Box<BoolE>,
    },
}

/// Pushes onto `out` (once each) the areas of the `in_area` tests in `e`.
pub fn areas_in_bool(e: &BoolE, out: &mut Vec<AreaId>) {
    match e {
        BoolE::Const(_) | BoolE::Robot(..) => {}
        BoolE::InArea(_, area) => {
            if !out.contains(area) {
                out.push(*area);
            }
        }
        BoolE::Not(a) => areas_in_bool(a, out),
        BoolE::And(a, b) | BoolE::Or(a, b) | BoolE::BoolEq(_, a, b) => {
            areas_in_bool(a, out);
            areas_in_bool(b, out);
        }
        BoolE::If(c, a, b) => {
            for x in [c, a, b] {
                areas_in_bool(x, out);
            }
        }
        BoolE::Cmp(_, a, b) => {
            areas_in_num(a, out);
            areas_in_num(b, out);
        }
        BoolE::Quant { cond, empty, .. } => {
            if let Some((_, c)) = cond {
                areas_in_bool(c, out);
            }
            areas_in_bool(empty, out);
        }
    }
}

/// [`areas_in_bool`] for the conditions inside a number.
pub fn areas_in_num(e: &NumE, out: &mut Vec<AreaId>) {
    match e {
        NumE::Const(_) | NumE::Robot(..) | NumE::Dist(..) | NumE::Depth(..) | NumE::Step => {}
        NumE::Math(_, a) => areas_in_num(a, out),
        NumE::Arith(_, a, b) | NumE::Min(a, b) | NumE::Max(a, b) => {
            areas_in_num(a, out);
            areas_in_num(b, out);
        }
        NumE::Clamp(a, b, c) => {
            for x in [a, b, c] {
                areas_in_num(x, out);
            }
        }
        NumE::If(c, a, b) => {
            areas_in_bool(c, out);
            areas_in_num(a, out);
            areas_in_num(b, out);
        }
        NumE::Agg { src, empty, .. } => {
            if let NumSrc::Bind { body, .. } = src {
                areas_in_num(body, out);
            }
            areas_in_num(empty, out);
        }
        NumE::Count { cond, empty, .. } => {
            if let Some((_, c)) = cond {
                areas_in_bool(c, out);
            }
            areas_in_num(empty, out);
        }
    }
}

/// Evaluation state: `self` and the bound robot variables.
pub struct Vars {
    pub me: RobotIx,
    pub slots: [RobotIx; MAX_VARS],
}

impl Vars {
    /// `self` is robot `me` (any robot in environment scope), no variable bound yet.
    #[inline]
    pub fn new(me: RobotIx) -> Vars {
        Vars { me, slots: [0; MAX_VARS] }
    }
}

/// Static data every evaluation needs besides the tree.
#[derive(Debug, Clone, Default)]
pub struct Tables {
    /// Number of roles.
    pub roles: usize,
    /// For each role, the mask of roles on its team.
    pub team_mask: Vec<RoleMask>,
}

#[inline]
fn robot(r: RobotRef, v: &Vars) -> RobotIx {
    match r {
        RobotRef::Me => v.me,
        RobotRef::Var(s) => v.slots[usize::from(s) % MAX_VARS],
    }
}

#[inline]
fn has_role(mask: RoleMask, role: RoleId) -> bool {
    role < 64 && mask & (1u64 << role) != 0
}

/// Calls `f` on each member of `set` until it returns `false`.
pub fn for_each<Q: Quantities + ?Sized>(
    set: &SetE,
    t: &Tables,
    q: &Q,
    v: &mut Vars,
    mut f: impl FnMut(RobotIx, &mut Vars) -> bool,
) {
    match set {
        SetE::Roles(mask) => {
            for role in 0..t.roles.min(64) {
                if has_role(*mask, role) {
                    for &r in q.robots_of_role(role) {
                        if !f(r, v) {
                            return;
                        }
                    }
                }
            }
        }
        SetE::Rel { rel, of, roles } => {
            let of = robot(*of, v);
            let members = match rel {
                Relation::Sensed => q.sensed(of),
                Relation::JointSensed => q.joint_sensed(of),
                Relation::Linked => q.linked(of),
                Relation::Group => q.group(of),
                Relation::Jamming => q.jamming(of),
            };
            for &r in members {
                if has_role(*roles, q.role_of(r)) && !f(r, v) {
                    return;
                }
            }
        }
        SetE::Team { of, same, roles } => {
            let of = robot(*of, v);
            let team = t.team_mask.get(q.role_of(of)).copied().unwrap_or(0);
            let mask = if *same { team } else { !team } & roles;
            for role in 0..t.roles.min(64) {
                if has_role(mask, role) {
                    for &r in q.robots_of_role(role) {
                        if r != of && !f(r, v) {
                            return;
                        }
                    }
                }
            }
        }
    }
}

/// Calls `f` on each number of `src`.
pub fn each_number<Q: Quantities + ?Sized>(
    src: &NumSrc,
    t: &Tables,
    q: &Q,
    v: &mut Vars,
    mut f: impl FnMut(f64),
) {
    match src {
        NumSrc::Dist { from, set } => {
            // A robot's distance to itself (0) is never a member: `dist(group)`, `nearest_dist(jammer)`
            // and `nearest_jammer_dist` evaluated by a jammer mean the *other* robots.
            let from = robot(*from, v);
            for_each(set, t, q, v, |r, _| {
                if r != from {
                    f(f64::from(q.dist(from, r)));
                }
                true
            });
        }
        NumSrc::Bind { slot, set, body } => {
            let s = usize::from(*slot) % MAX_VARS;
            for_each(set, t, q, v, |r, v| {
                v.slots[s] = r;
                f(num(body, t, q, v));
                true
            });
        }
    }
}

pub fn num<Q: Quantities + ?Sized>(e: &NumE, t: &Tables, q: &Q, v: &mut Vars) -> f64 {
    match e {
        NumE::Const(c) => *c,
        NumE::Arith(op, a, b) => {
            let (a, b) = (num(a, t, q, v), num(b, t, q, v));
            match op {
                Arith::Add => a + b,
                Arith::Sub => a - b,
                Arith::Mul => a * b,
                Arith::Div => a / b,
            }
        }
        NumE::Math(f, a) => {
            let a = num(a, t, q, v);
            match f {
                Math1::Exp => a.exp(),
                Math1::Ln => a.ln(),
                Math1::Sqrt => a.sqrt(),
                Math1::Abs => a.abs(),
                Math1::Neg => -a,
            }
        }
        NumE::Min(a, b) => num(a, t, q, v).min(num(b, t, q, v)),
        NumE::Max(a, b) => num(a, t, q, v).max(num(b, t, q, v)),
        NumE::Clamp(x, lo, hi) => {
            let (x, lo, hi) = (num(x, t, q, v), num(lo, t, q, v), num(hi, t, q, v));
            x.max(lo).min(hi)
        }
        NumE::If(c, a, b) => {
            if boolean(c, t, q, v) {
                num(a, t, q, v)
            } else {
                num(b, t, q, v)
            }
        }
        NumE::Robot(which, r) => {
            let r = robot(*r, v);
            match which {
                RobotNum::CommRadius => f64::from(q.comm_radius(r)),
                RobotNum::X => f64::from(q.position(r).x),
                RobotNum::Y => f64::from(q.position(r).y),
            }
        }
        NumE::Dist(a, b) => f64::from(q.dist(robot(*a, v), robot(*b, v))),
        NumE::Depth(r, area) => f64::from(q.depth(robot(*r, v), *area)),
        NumE::Step => f64::from(q.step()),
        NumE::Agg { op, src, empty } => {
            let mut n = 0usize;
            let mut acc = match op {
                NumAgg::Min => f64::INFINITY,
                NumAgg::Max => f64::NEG_INFINITY,
                NumAgg::Sum | NumAgg::Mean | NumAgg::Count => 0.0,
            };
            let mut add = |x: f64| {
                n += 1;
                acc = match op {
                    NumAgg::Min => acc.min(x),
                    NumAgg::Max => acc.max(x),
                    NumAgg::Sum | NumAgg::Mean => acc + x,
                    NumAgg::Count => acc + 1.0,
                };
            };
            each_number(src, t, q, v, &mut add);
            if n == 0 {
                num(empty, t, q, v)
            } else if *op == NumAgg::Mean {
                acc / n as f64
            } else {
                acc
            }
        }
        NumE::Count { set, cond, empty } => {
            let mut n = 0u32;
            let mut any = false;
            match cond {
                None => for_each(set, t, q, v, |_, _| {
                    any = true;
                    n += 1;
                    true
                }),
                Some((slot, c)) => {
                    let s = usize::from(*slot) % MAX_VARS;
                    for_each(set, t, q, v, |r, v| {
                        any = true;
                        v.slots[s] = r;
                        if boolean(c, t, q, v) {
                            n += 1;
                        }
                        true
                    })
                }
            }
            if any { f64::from(n) } else { num(empty, t, q, v) }
        }
    }
}

pub fn boolean<Q: Quantities + ?Sized>(e: &BoolE, t: &Tables, q: &Q, v: &mut Vars) -> bool {
    match e {
        BoolE::Const(b) => *b,
        BoolE::Not(a) => !boolean(a, t, q, v),
        BoolE::And(a, b) => boolean(a, t, q, v) && boolean(b, t, q, v),
        BoolE::Or(a, b) => boolean(a, t, q, v) || boolean(b, t, q, v),
        BoolE::Cmp(op, a, b) => {
            let (a, b) = (num(a, t, q, v), num(b, t, q, v));
            match op {
                Cmp::Eq => a == b,
                Cmp::Ne => a != b,
                Cmp::Lt => a < b,
                Cmp::Le => a <= b,
                Cmp::Gt => a > b,
                Cmp::Ge => a >= b,
            }
        }
        BoolE::BoolEq(eq, a, b) => (boolean(a, t, q, v) == boolean(b, t, q, v)) == *eq,
        BoolE::If(c, a, b) => {
            if boolean(c, t, q, v) {
                boolean(a, t, q, v)
            } else {
                boolean(b, t, q, v)
            }
        }
        BoolE::Robot(which, r) => {
            let r = robot(*r, v);
            match which {
                RobotBool::HitObstacle => q.hit_obstacle(r),
                RobotBool::GroupScopeHitsObstacle => q.group_scope_hits_obstacle(r),
                RobotBool::Destroyed => q.destroyed(r),
            }
        }
        BoolE::InArea(r, area) => q.in_area(robot(*r, v), *area),
        BoolE::Quant { all, set, cond, empty } => {
            let mut seen = false;
            // `any` stops at the first true member, `all` at the first false one.
            let mut result = *all;
            match cond {
                None => for_each(set, t, q, v, |_, _| {
                    seen = true;
                    result = true;
                    false
                }),
                Some((slot, c)) => {
                    let s = usize::from(*slot) % MAX_VARS;
                    for_each(set, t, q, v, |r, v| {
                        seen = true;
                        v.slots[s] = r;
                        let holds = boolean(c, t, q, v);
                        if holds != *all {
                            result = holds;
                            return false;
                        }
                        true
                    })
                }
            }
            if seen { result } else { boolean(empty, t, q, v) }
        }
    }
}
