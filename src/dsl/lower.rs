//! The lowered form of a checked expression, the one the simulator evaluates: a tree of closures, each
//! specialised at compile time on its operator and on constant operands, reading one environment's
//! quantities as [`Columns`] (per-robot columns and `u64` robot sets) instead of through a trait.
//!
//! It computes exactly what the reference tree evaluator ([`super::eval`]) computes, bit for bit: the
//! same `f64` operations in the same order, sets visited in ascending robot index (the order the
//! [`super::Quantities`] slices list them, robots being numbered role by role), the same short cuts of
//! `and`/`or`/`any`/`all`. The property test `tests/core/dsl_lowered.rs` checks it on random
//! expressions and simulator states.

use super::eval::{
    Arith, BoolE, Cmp, MAX_VARS, Math1, NumAgg, NumE, NumSrc, Relation, RobotBool, RobotNum, RobotRef,
    RoleMask, SetE, Tables, Vars,
};
use super::{AreaId, RobotIx};
use glam::Vec2;

/// Area queries of the lowered evaluator (the geometry lives in the scenario layer).
pub trait Areas {
    /// Whether `p` is inside area `area`.
    fn contains(&self, area: AreaId, p: Vec2) -> bool;
    /// Signed depth of `p` in area `area` (positive inside).
    fn depth(&self, area: AreaId, p: Vec2) -> f32;
}

/// One environment's quantities as the lowered evaluator reads them: per-robot columns and robot sets
/// as bit masks (bit `k` = robot `k`; at most 64 robots). Every value is computed by the simulator and
/// only read here; it is the same state the [`super::Quantities`] view of the environment shows.
#[derive(Clone, Copy)]
pub struct Columns<'a> {
    /// Position of each robot after this step's move.
    pub pos: &'a [Vec2],
    /// Comm radius `r_c` of each robot (Eq. 3).
    pub comm_radius: &'a [f32],
    /// The role of each robot.
    pub role_of: &'a [usize],
    /// Per role: the mask of its robots, destroyed or not.
    pub role_robots: &'a [u64],
    /// Robots not destroyed.
    pub live: u64,
    /// Robots whose move was blocked this step (Eq. 6).
    pub hit: u64,
    /// Robots whose group's joint comm scope touches an obstacle (Eq. 7).
    pub scope_hits: u64,
    /// Per robot: opponents sensed (Eq. 1).
    pub sensed: &'a [u64],
    /// Per robot: opponents joint-sensed by its group (Eq. 5).
    pub joint_sensed: &'a [u64],
    /// Per robot: directly linked teammates (Eq. 2).
    pub linked: &'a [u64],
    /// Per robot: its group, itself included (Eq. 4).
    pub group: &'a [u64],
    /// Per jammer: the robots it jams (Eq. 13); 0 for other robots.
    pub jamming: &'a [u64],
    /// Steps taken in the episode.
    pub step: u32,
    pub areas: &'a dyn Areas,
}

/// A lowered expression of value `T` (boxed, not reference counted: a call then needs no offset from
/// the count to the closure's data).
pub type Lowered<T> = Box<dyn Fn(&Columns<'_>, &mut Vars) -> T + Send + Sync>;
/// A lowered number.
pub type NumF = Lowered<f64>;
/// A lowered condition.
pub type BoolF = Lowered<bool>;

#[inline(always)]
fn robot(r: RobotRef, v: &Vars) -> RobotIx {
    match r {
        RobotRef::Me => v.me,
        RobotRef::Var(s) => v.slots[usize::from(s) % MAX_VARS],
    }
}

#[inline(always)]
fn dist(c: &Columns<'_>, a: RobotIx, b: RobotIx) -> f64 {
    f64::from(c.pos[a as usize].distance(c.pos[b as usize]))
}

/// A lowered closure reading robot `r` as `$ix`: `self` read directly, a bound variable through its
/// slot (two closures, so that the common `self` case does not match on the reference).
macro_rules! per_robot {
    ($r:expr, |$c:ident, $v:ident, $ix:ident| $body:expr) => {
        match $r {
            RobotRef::Me => Box::new(move |$c: &Columns<'_>, $v: &mut Vars| {
                let $ix = $v.me;
                $body
            }),
            r => Box::new(move |$c: &Columns<'_>, $v: &mut Vars| {
                let $ix = robot(r, $v);
                $body
            }),
        }
    };
}

/// Calls `f` on each robot of `mask` in ascending index until it returns `false`.
#[inline(always)]
fn bits(mut mask: u64, mut f: impl FnMut(RobotIx) -> bool) {
    while mask != 0 {
        let r = mask.trailing_zeros();
        mask &= mask - 1;
        if !f(r) {
            return;
        }
    }
}

/// A set, lowered: evaluated to a robot mask.
#[derive(Clone, Copy)]
enum SetL {
    /// Live robots of one role.
    Role(usize),
    /// Live robots of several roles (a role mask, restricted to existing roles).
    Roles(RoleMask),
    /// A relation of a robot, filtered by role.
    Rel { rel: Relation, of: RobotRef, roles: Filter },
    /// `Rel` of `self` (the common case, read without resolving the robot).
    RelMe { rel: Relation, roles: Filter },
    /// Live robots of `of`'s team or the other teams, `of` excluded.
    Team { of: RobotRef, same: bool, roles: RoleMask },
}

/// A role filter on a relation's members.
#[derive(Clone, Copy)]
enum Filter {
    All,
    One(usize),
    Many(RoleMask),
}

/// The robots of the roles of `roles`, destroyed or not.
#[inline(always)]
fn robots_of(c: &Columns<'_>, roles: RoleMask) -> u64 {
    let mut m = 0;
    let mut b = roles;
    while b != 0 {
        let role = b.trailing_zeros() as usize;
        b &= b - 1;
        m |= c.role_robots.get(role).copied().unwrap_or(0);
    }
    m
}

impl SetL {
    fn new(set: &SetE, t: &Tables) -> SetL {
        let all = super::low_bits(t.roles);
        match *set {
            SetE::Roles(mask) if (mask & all).count_ones() == 1 => {
                SetL::Role((mask & all).trailing_zeros() as usize)
            }
            SetE::Roles(mask) => SetL::Roles(mask & all),
            SetE::Rel { rel, of, roles } => {
                let roles = match roles & all {
                    r if r == all => Filter::All,
                    r if r.count_ones() == 1 => Filter::One(r.trailing_zeros() as usize),
                    r => Filter::Many(r),
                };
                match of {
                    RobotRef::Me => SetL::RelMe { rel, roles },
                    RobotRef::Var(_) => SetL::Rel { rel, of, roles },
                }
            }
            SetE::Team { of, same, roles } => SetL::Team { of, same, roles },
        }
    }
}

/// The mask of a lowered set, one type per kind of set (and per relation), so that a closure generic
/// over it computes the mask without matching on the set's kind: [`with_mask!`] picks the type once,
/// when the expression is lowered.
trait MaskFn: Send + Sync + 'static {
    /// The set's robots on state `c` with variables `v`.
    fn mask(&self, c: &Columns<'_>, v: &Vars) -> u64;
}

/// [`SetL::Role`].
struct RoleM(usize);

impl MaskFn for RoleM {
    #[inline(always)]
    fn mask(&self, c: &Columns<'_>, _: &Vars) -> u64 {
        c.live & c.role_robots.get(self.0).copied().unwrap_or(0)
    }
}

/// [`SetL::Roles`].
struct RolesM(RoleMask);

impl MaskFn for RolesM {
    #[inline(always)]
    fn mask(&self, c: &Columns<'_>, _: &Vars) -> u64 {
        c.live & robots_of(c, self.0)
    }
}

/// [`SetL::RelMe`] for relation number `REL` ([`rel_index`]).
struct RelMeM<const REL: u8>(Filter);

impl<const REL: u8> MaskFn for RelMeM<REL> {
    #[inline(always)]
    fn mask(&self, c: &Columns<'_>, v: &Vars) -> u64 {
        filtered(c, relation_of::<REL>(c, v.me as usize), self.0)
    }
}

/// [`SetL::Rel`] for relation number `REL` ([`rel_index`]).
struct RelM<const REL: u8>(RobotRef, Filter);

impl<const REL: u8> MaskFn for RelM<REL> {
    #[inline(always)]
    fn mask(&self, c: &Columns<'_>, v: &Vars) -> u64 {
        filtered(c, relation_of::<REL>(c, robot(self.0, v) as usize), self.1)
    }
}

/// [`SetL::Team`], with the tables it reads.
struct TeamM {
    of: RobotRef,
    same: bool,
    roles: RoleMask,
    t: Tables,
}

impl MaskFn for TeamM {
    #[inline(always)]
    fn mask(&self, c: &Columns<'_>, v: &Vars) -> u64 {
        let of = robot(self.of, v);
        let team = self.t.team_mask.get(c.role_of[of as usize]).copied().unwrap_or(0);
        let all = super::low_bits(self.t.roles);
        let mask = if self.same { team } else { !team } & self.roles & all;
        c.live & robots_of(c, mask) & !(1u64 << of)
    }
}

/// The number of relation `rel` in [`relation_of`].
const fn rel_index(rel: Relation) -> u8 {
    match rel {
        Relation::Sensed => 0,
        Relation::JointSensed => 1,
        Relation::Linked => 2,
        Relation::Group => 3,
        Relation::Jamming => 4,
    }
}

/// Robot `of`'s relation number `REL` ([`rel_index`]).
#[inline(always)]
fn relation_of<const REL: u8>(c: &Columns<'_>, of: usize) -> u64 {
    match REL {
        0 => c.sensed[of],
        1 => c.joint_sensed[of],
        2 => c.linked[of],
        3 => c.group[of],
        _ => c.jamming[of],
    }
}

/// `m` filtered by role.
#[inline(always)]
fn filtered(c: &Columns<'_>, m: u64, roles: Filter) -> u64 {
    match roles {
        Filter::All => m,
        Filter::One(role) => m & c.role_robots.get(role).copied().unwrap_or(0),
        Filter::Many(roles) => m & robots_of(c, roles),
    }
}

/// `$f($m, args...)` with the const `$k` the number of relation `$rel` ([`rel_index`]), for
/// [`with_mask!`].
macro_rules! by_rel {
    ($rel:expr, $k:ident => $m:expr, $f:ident($($arg:expr),*)) => {
        match $rel {
            Relation::Sensed => {
                const $k: u8 = rel_index(Relation::Sensed);
                $f($m, $($arg),*)
            }
            Relation::JointSensed => {
                const $k: u8 = rel_index(Relation::JointSensed);
                $f($m, $($arg),*)
            }
            Relation::Linked => {
                const $k: u8 = rel_index(Relation::Linked);
                $f($m, $($arg),*)
            }
            Relation::Group => {
                const $k: u8 = rel_index(Relation::Group);
                $f($m, $($arg),*)
            }
            Relation::Jamming => {
                const $k: u8 = rel_index(Relation::Jamming);
                $f($m, $($arg),*)
            }
        }
    };
}

/// `$f(mask, args...)` with the [`MaskFn`] of set `$set` (a `&SetE`) lowered against tables `$t`:
/// one instance of the generic `$f` per kind of set and relation.
macro_rules! with_mask {
    ($set:expr, $t:expr, $f:ident($($arg:expr),*)) => {{
        match SetL::new($set, $t) {
            SetL::Role(role) => $f(RoleM(role), $($arg),*),
            SetL::Roles(roles) => $f(RolesM(roles), $($arg),*),
            SetL::RelMe { rel, roles } => by_rel!(rel, K => RelMeM::<K>(roles), $f($($arg),*)),
            SetL::Rel { rel, of, roles } => by_rel!(rel, K => RelM::<K>(of, roles), $f($($arg),*)),
            SetL::Team { of, same, roles } => $f(TeamM { of, same, roles, t: $t.clone() }, $($arg),*),
        }
    }};
}

/// The value of an empty aggregate, count (`?? k`) or quantifier, lowered: a constant is read without
/// a call.
enum Empty<T> {
    Const(T),
    Expr(Lowered<T>),
}

impl Empty<f64> {
    fn num(e: &NumE, t: &Tables) -> Empty<f64> {
        match e {
            NumE::Const(k) => Empty::Const(*k),
            e => Empty::Expr(num(e, t)),
        }
    }
}

impl Empty<bool> {
    fn boolean(e: &BoolE, t: &Tables) -> Empty<bool> {
        match e {
            BoolE::Const(b) => Empty::Const(*b),
            e => Empty::Expr(boolean(e, t)),
        }
    }
}

impl<T: Copy> Empty<T> {
    #[inline(always)]
    fn value(&self, c: &Columns<'_>, v: &mut Vars) -> T {
        match self {
            Empty::Const(k) => *k,
            Empty::Expr(f) => f(c, v),
        }
    }
}

/// Lowers a number.
pub fn num(e: &NumE, t: &Tables) -> NumF {
    match e {
        NumE::Const(k) => {
            let k = *k;
            Box::new(move |_, _| k)
        }
        NumE::Arith(op, a, b) => arith(*op, a, b, t),
        NumE::Math(f, a) => {
            let a = num(a, t);
            match f {
                Math1::Exp => Box::new(move |c, v| a(c, v).exp()),
                Math1::Ln => Box::new(move |c, v| a(c, v).ln()),
                Math1::Sqrt => Box::new(move |c, v| a(c, v).sqrt()),
                Math1::Abs => Box::new(move |c, v| a(c, v).abs()),
                Math1::Neg => Box::new(move |c, v| -a(c, v)),
            }
        }
        NumE::Min(a, b) => {
            let (a, b) = (num(a, t), num(b, t));
            Box::new(move |c, v| {
                let x = a(c, v);
                x.min(b(c, v))
            })
        }
        NumE::Max(a, b) => {
            let (a, b) = (num(a, t), num(b, t));
            Box::new(move |c, v| {
                let x = a(c, v);
                x.max(b(c, v))
            })
        }
        NumE::Clamp(x, lo, hi) => {
            let (x, lo, hi) = (num(x, t), num(lo, t), num(hi, t));
            Box::new(move |c, v| {
                let (x, lo, hi) = (x(c, v), lo(c, v), hi(c, v));
                x.max(lo).min(hi)
            })
        }
        NumE::If(cond, a, b) => match (&**cond, &**a, &**b) {
            (BoolE::Robot(which, RobotRef::Me), NumE::Const(a), NumE::Const(b)) => {
                let (a, b) = (*a, *b);
                match which {
                    RobotBool::HitObstacle => {
                        Box::new(move |c, v| if c.hit >> v.me & 1 != 0 { a } else { b })
                    }
                    RobotBool::GroupScopeHitsObstacle => {
                        Box::new(move |c, v| if c.scope_hits >> v.me & 1 != 0 { a } else { b })
                    }
                    RobotBool::Destroyed => Box::new(move |c, v| if c.live >> v.me & 1 == 0 { a } else { b }),
                }
            }
            (BoolE::Robot(which, r), NumE::Const(a), NumE::Const(b)) => {
                let (r, a, b) = (*r, *a, *b);
                match which {
                    RobotBool::HitObstacle => {
                        Box::new(move |c, v| if c.hit >> robot(r, v) & 1 != 0 { a } else { b })
                    }
                    RobotBool::GroupScopeHitsObstacle => {
                        Box::new(move |c, v| if c.scope_hits >> robot(r, v) & 1 != 0 { a } else { b })
                    }
                    RobotBool::Destroyed => {
                        Box::new(move |c, v| if c.live >> robot(r, v) & 1 == 0 { a } else { b })
                    }
                }
            }
            (_, NumE::Const(a), NumE::Const(b)) => {
                let (cond, a, b) = (boolean(cond, t), *a, *b);
                Box::new(move |c, v| if cond(c, v) { a } else { b })
            }
            _ => {
                let (cond, a, b) = (boolean(cond, t), num(a, t), num(b, t));
                Box::new(move |c, v| if cond(c, v) { a(c, v) } else { b(c, v) })
            }
        },
        NumE::Robot(which, r) => match which {
            RobotNum::CommRadius => per_robot!(*r, |c, v, k| f64::from(c.comm_radius[k as usize])),
            RobotNum::X => per_robot!(*r, |c, v, k| f64::from(c.pos[k as usize].x)),
            RobotNum::Y => per_robot!(*r, |c, v, k| f64::from(c.pos[k as usize].y)),
        },
        NumE::Dist(a, b) => {
            let (a, b) = (*a, *b);
            Box::new(move |c, v| dist(c, robot(a, v), robot(b, v)))
        }
        NumE::Depth(r, area) => {
            let area = *area;
            per_robot!(*r, |c, v, k| f64::from(c.areas.depth(area, c.pos[k as usize])))
        }
        NumE::Step => Box::new(|c, _| f64::from(c.step)),
        NumE::Agg { op, src, empty } => agg(*op, src, empty, t),
        NumE::Count { set, cond, empty } => {
            let empty = Empty::num(empty, t);
            match cond {
                None => with_mask!(set, t, count_all(empty)),
                Some((slot, cond)) => {
                    let (s, cond) = (usize::from(*slot) % MAX_VARS, boolean(cond, t));
                    with_mask!(set, t, count_where(s, cond, empty))
                }
            }
        }
    }
}

/// `count(S) ?? k`: the members of `set`, or the empty value.
fn count_all<M: MaskFn>(set: M, empty: Empty<f64>) -> NumF {
    Box::new(move |c, v| {
        let m = set.mask(c, v);
        if m != 0 { f64::from(m.count_ones()) } else { empty.value(c, v) }
    })
}

/// `count(x in S: cond) ?? k`: the members of `set` (bound to slot `s`) for which `cond` holds.
fn count_where<M: MaskFn>(set: M, s: usize, cond: BoolF, empty: Empty<f64>) -> NumF {
    Box::new(move |c, v| {
        let m = set.mask(c, v);
        if m == 0 {
            return empty.value(c, v);
        }
        let mut n = 0u32;
        bits(m, |r| {
            v.slots[s] = r;
            n += u32::from(cond(c, v));
            true
        });
        f64::from(n)
    })
}

/// `a op b`, with a constant operand folded into the closure.
fn arith(op: Arith, a: &NumE, b: &NumE, t: &Tables) -> NumF {
    macro_rules! by_op {
        ($x:ident, $y:ident, $ex:expr, $ey:expr) => {
            match op {
                Arith::Add => Box::new(move |c, v| {
                    let ($x, $y) = ($ex(c, v), $ey(c, v));
                    $x + $y
                }),
                Arith::Sub => Box::new(move |c, v| {
                    let ($x, $y) = ($ex(c, v), $ey(c, v));
                    $x - $y
                }),
                Arith::Mul => Box::new(move |c, v| {
                    let ($x, $y) = ($ex(c, v), $ey(c, v));
                    $x * $y
                }),
                Arith::Div => Box::new(move |c, v| {
                    let ($x, $y) = ($ex(c, v), $ey(c, v));
                    $x / $y
                }),
            }
        };
    }
    match (a, b) {
        (NumE::Const(k), b) => {
            let (k, b) = (*k, num(b, t));
            by_op!(x, y, |_: &Columns<'_>, _: &mut Vars| k, b)
        }
        (a, NumE::Const(k)) => {
            let (a, k) = (num(a, t), *k);
            by_op!(x, y, a, |_: &Columns<'_>, _: &mut Vars| k)
        }
        (a, b) => {
            let (a, b) = (num(a, t), num(b, t));
            by_op!(x, y, a, b)
        }
    }
}

/// An aggregate over numbers: one closure per operator, source and kind of set, so that evaluating it
/// matches on none of them. Members are visited in ascending robot index.
fn agg(op: NumAgg, src: &NumSrc, empty: &NumE, t: &Tables) -> NumF {
    let empty = Empty::num(empty, t);
    match src {
        NumSrc::Dist { from, set } => with_mask!(set, t, dist_agg(op, *from, empty)),
        NumSrc::Bind { slot, set, body } => {
            let (slot, body) = (usize::from(*slot) % MAX_VARS, num(body, t));
            with_mask!(set, t, bind_agg(op, slot, body, empty))
        }
    }
}

/// `op(dist(from, S))`: the distances from `from` to the members of `set` (`from` itself never one,
/// see `eval::each_number`).
// The fold's step is written once for every operator (`acc = acc + x`, `acc = acc.min(x)`, ...).
#[allow(clippy::assign_op_pattern)]
fn dist_agg<M: MaskFn>(set: M, op: NumAgg, from: RobotRef, empty: Empty<f64>) -> NumF {
    // Folds the distances from `$from` (the robot the given expression resolves) from `$init` with
    // `$step`; no member gives the empty value.
    macro_rules! fold {
        ($init:expr, |$acc:ident, $x:ident| $step:expr, |$n:ident, $res:ident| $finish:expr) => {{
            macro_rules! dist {
                (|$v:ident| $from:expr) => {
                    Box::new(move |c, $v| {
                        let (mut $n, mut $acc) = (0usize, $init);
                        let from = $from;
                        let m = set.mask(c, $v) & !(1u64 << from);
                        let p = c.pos[from as usize];
                        bits(m, |r| {
                            let $x = f64::from(p.distance(c.pos[r as usize]));
                            $n += 1;
                            $acc = $step;
                            true
                        });
                        if $n == 0 {
                            empty.value(c, $v)
                        } else {
                            let $res = $acc;
                            $finish
                        }
                    })
                };
            }
            match from {
                RobotRef::Me => dist!(|v| v.me),
                from => dist!(|v| robot(from, v)),
            }
        }};
    }
    match op {
        NumAgg::Min => fold!(f64::INFINITY, |acc, x| acc.min(x), |n, r| r),
        NumAgg::Max => fold!(f64::NEG_INFINITY, |acc, x| acc.max(x), |n, r| r),
        NumAgg::Sum => fold!(0.0f64, |acc, x| acc + x, |n, r| r),
        NumAgg::Mean => fold!(0.0f64, |acc, x| acc + x, |n, r| r / n as f64),
        NumAgg::Count => fold!(0.0f64, |acc, _x| acc + 1.0, |n, r| r),
    }
}

/// `op(x in S: body)`: `body` for each member of `set` bound to slot `slot`.
#[allow(clippy::assign_op_pattern)]
fn bind_agg<M: MaskFn>(set: M, op: NumAgg, slot: usize, body: NumF, empty: Empty<f64>) -> NumF {
    macro_rules! fold {
        ($init:expr, |$acc:ident, $x:ident| $step:expr, |$n:ident, $res:ident| $finish:expr) => {
            Box::new(move |c, v| {
                let (mut $n, mut $acc) = (0usize, $init);
                let m = set.mask(c, v);
                bits(m, |r| {
                    v.slots[slot] = r;
                    let $x = body(c, v);
                    $n += 1;
                    $acc = $step;
                    true
                });
                if $n == 0 {
                    empty.value(c, v)
                } else {
                    let $res = $acc;
                    $finish
                }
            })
        };
    }
    match op {
        NumAgg::Min => fold!(f64::INFINITY, |acc, x| acc.min(x), |n, r| r),
        NumAgg::Max => fold!(f64::NEG_INFINITY, |acc, x| acc.max(x), |n, r| r),
        NumAgg::Sum => fold!(0.0f64, |acc, x| acc + x, |n, r| r),
        NumAgg::Mean => fold!(0.0f64, |acc, x| acc + x, |n, r| r / n as f64),
        NumAgg::Count => fold!(0.0f64, |acc, _x| acc + 1.0, |n, r| r),
    }
}

/// Lowers a condition.
pub fn boolean(e: &BoolE, t: &Tables) -> BoolF {
    match e {
        BoolE::Const(b) => {
            let b = *b;
            Box::new(move |_, _| b)
        }
        BoolE::Not(a) => {
            let a = boolean(a, t);
            Box::new(move |c, v| !a(c, v))
        }
        BoolE::And(a, b) => {
            let (a, b) = (boolean(a, t), boolean(b, t));
            Box::new(move |c, v| a(c, v) && b(c, v))
        }
        BoolE::Or(a, b) => {
            let (a, b) = (boolean(a, t), boolean(b, t));
            Box::new(move |c, v| a(c, v) || b(c, v))
        }
        BoolE::Cmp(op, a, b) => cmp(*op, a, b, t),
        BoolE::BoolEq(eq, a, b) => {
            let (eq, a, b) = (*eq, boolean(a, t), boolean(b, t));
            Box::new(move |c, v| {
                let x = a(c, v);
                (x == b(c, v)) == eq
            })
        }
        BoolE::If(cond, a, b) => {
            let (cond, a, b) = (boolean(cond, t), boolean(a, t), boolean(b, t));
            Box::new(move |c, v| if cond(c, v) { a(c, v) } else { b(c, v) })
        }
        BoolE::Robot(which, r) => match which {
            RobotBool::HitObstacle => per_robot!(*r, |c, v, k| c.hit >> k & 1 != 0),
            RobotBool::GroupScopeHitsObstacle => per_robot!(*r, |c, v, k| c.scope_hits >> k & 1 != 0),
            RobotBool::Destroyed => per_robot!(*r, |c, v, k| c.live >> k & 1 == 0),
        },
        BoolE::InArea(r, area) => {
            let area = *area;
            per_robot!(*r, |c, v, k| c.areas.contains(area, c.pos[k as usize]))
        }
        BoolE::Quant { all, set, cond, empty } => {
            let (all, empty) = (*all, Empty::boolean(empty, t));
            match cond {
                None => with_mask!(set, t, nonempty(empty)),
                Some((slot, cond)) => {
                    let (s, cond) = (usize::from(*slot) % MAX_VARS, boolean(cond, t));
                    with_mask!(set, t, quantified(all, s, cond, empty))
                }
            }
        }
    }
}

/// `any(S)` / `all(S)` without a condition: whether `set` has a member, else the empty value.
fn nonempty<M: MaskFn>(set: M, empty: Empty<bool>) -> BoolF {
    Box::new(move |c, v| if set.mask(c, v) != 0 { true } else { empty.value(c, v) })
}

/// `any(x in S: cond)` (`all` false) or `all(x in S: cond)`: `cond` for the members of `set` bound to
/// slot `s`; `any` stops at the first true member, `all` at the first false one.
fn quantified<M: MaskFn>(set: M, all: bool, s: usize, cond: BoolF, empty: Empty<bool>) -> BoolF {
    Box::new(move |c, v| {
        let m = set.mask(c, v);
        if m == 0 {
            return empty.value(c, v);
        }
        let mut result = all;
        bits(m, |r| {
            v.slots[s] = r;
            let holds = cond(c, v);
            if holds != all {
                result = holds;
                return false;
            }
            true
        });
        result
    })
}

/// `a op b` on numbers, with a constant operand folded into the closure.
fn cmp(op: Cmp, a: &NumE, b: &NumE, t: &Tables) -> BoolF {
    macro_rules! by_op {
        ($ex:expr, $ey:expr) => {
            match op {
                Cmp::Eq => Box::new(move |c, v| {
                    let (x, y) = ($ex(c, v), $ey(c, v));
                    x == y
                }),
                Cmp::Ne => Box::new(move |c, v| {
                    let (x, y) = ($ex(c, v), $ey(c, v));
                    x != y
                }),
                Cmp::Lt => Box::new(move |c, v| {
                    let (x, y) = ($ex(c, v), $ey(c, v));
                    x < y
                }),
                Cmp::Le => Box::new(move |c, v| {
                    let (x, y) = ($ex(c, v), $ey(c, v));
                    x <= y
                }),
                Cmp::Gt => Box::new(move |c, v| {
                    let (x, y) = ($ex(c, v), $ey(c, v));
                    x > y
                }),
                Cmp::Ge => Box::new(move |c, v| {
                    let (x, y) = ($ex(c, v), $ey(c, v));
                    x >= y
                }),
            }
        };
    }
    match (a, b) {
        (a, NumE::Const(k)) => {
            let (a, k) = (num(a, t), *k);
            by_op!(a, |_: &Columns<'_>, _: &mut Vars| k)
        }
        (NumE::Const(k), b) => {
            let (k, b) = (*k, num(b, t));
            by_op!(|_: &Columns<'_>, _: &mut Vars| k, b)
        }
        (a, b) => {
            let (a, b) = (num(a, t), num(b, t));
            by_op!(a, b)
        }
    }
}
