//! Evaluating a compiled expression allocates nothing: a counting global allocator (per thread, so
//! other tests running in parallel do not disturb it) watches every evaluation of the paper's terms.

#[path = "support/dsl_mock.rs"]
mod dsl_mock;

use mrs::dsl::{Scope, Ty, compile};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    static ALLOCS: Cell<u64> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> u64 {
    ALLOCS.with(Cell::get)
}

#[test]
fn evaluation_does_not_allocate() {
    let env = dsl_mock::env();
    let q = dsl_mock::Mock::new();
    let robot_numbers = [
        "if hit_obstacle then -a else 0",
        "if group_scope_hits_obstacle then -b else 0",
        "exp(k1 * (max(comm_dist) ?? inf)) - 1",
        "k2 * (min(dist(joint_sensed(prey))) ?? 0)",
        "if in_area(\"sensitive\") and count(joint_sensed(prey)) == 0 then 1 else 0",
        "rho1 * (min(dist(predator)) ?? 0)",
        "count(jamming)",
        "sum(p in teammates: count(q in opponents(p): dist(p, q) < 50 m))",
        "mean(p in group: nearest_teammate_dist(p)) ?? 0",
    ];
    let robot_conditions = [
        "nearest_jammer_dist >= r_o",
        "nearest_jammer_dist < r_o and nearest_teammate_dist <= nearest_jammer_dist",
    ];
    let env_conditions = ["all(p in prey: destroyed(p))", "any(p in prey: in_area(p, \"protected\"))"];
    let numbers: Vec<_> =
        robot_numbers.iter().map(|s| compile(s, Ty::Number, Scope::Robot, &env).expect(s)).collect();
    let conditions: Vec<_> =
        robot_conditions.iter().map(|s| compile(s, Ty::Bool, Scope::Robot, &env).expect(s)).collect();
    let outcomes: Vec<_> =
        env_conditions.iter().map(|s| compile(s, Ty::Bool, Scope::Environment, &env).expect(s)).collect();

    let before = allocations();
    let mut total = 0.0f32;
    let mut holds = 0u32;
    for _ in 0..100 {
        for me in 0..7 {
            for e in &numbers {
                total += e.eval_number(&q, Some(me));
            }
            for e in &conditions {
                holds += u32::from(e.eval_bool(&q, Some(me)));
            }
        }
        for e in &outcomes {
            holds += u32::from(e.eval_bool(&q, None));
        }
    }
    let after = allocations();
    assert_eq!(after - before, 0, "evaluation allocated {} times", after - before);
    // The evaluations did work (and the counter does count: compiling allocates).
    assert!(total.is_finite() && holds > 0);
    let c = allocations();
    let _ = compile("count(jamming)", Ty::Number, Scope::Robot, &env);
    assert!(allocations() > c, "the counting allocator must see compile's allocations");
}
