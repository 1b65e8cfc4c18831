//! Stepping and resetting a bound machine never allocate: a counting global allocator watches a few
//! thousand steps of the seed-002 machine on a signal stream of 40 signals (12 read by the machine).
//! Its own binary, because the allocator is process-wide.
#![expect(
    unsafe_code,
    reason = "a GlobalAlloc impl is unsafe by definition; it only counts and delegates"
)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

use reward_fsm::{Counterfactual, Machine};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    /// Only the test's own thread is counted (the test harness allocates on its threads meanwhile).
    static WATCHED: Cell<bool> = const { Cell::new(false) };
}

fn count() {
    if WATCHED.with(Cell::get) {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
    }
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: the layout is the caller's, passed through unchanged.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: ptr was allocated by System with this layout (every allocation goes through alloc).
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        // SAFETY: as for dealloc; the new size is the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn stepping_and_resetting_never_allocate() {
    let machine = Machine::from_ron_str(include_str!("machines/seed002.ron"), "seed002.ron").unwrap();
    let mut names: Vec<String> = machine.signal_names().map(str::to_string).collect();
    names.extend((0..28).map(|i| format!("extra_{i}")));
    names.reverse(); // the environment's order differs from the machine's
    let index = |name: &str| names.iter().position(|n| n == name).unwrap();
    let (red_center, block, green, delivered, distance) = (
        index("red_center"),
        index("block_in_pusher"),
        index("green_center"),
        index("delivered"),
        index("target_distance"),
    );
    let mut bound = machine.bind(&names, 0.99).unwrap();
    let mut values = vec![0.0; names.len()];
    let mut out = vec![Counterfactual::default(); bound.num_phases()];
    let mut one_hot = vec![0.0f32; bound.num_phases()];
    let mut one_hot_f64 = vec![0.0f64; bound.num_phases()];
    let mut named = 0;
    let mut transitions = 0;
    let mut episodes = 0;

    let before = ALLOCATIONS.load(Ordering::Relaxed);
    WATCHED.with(|w| w.set(true));
    for step in 0..5000u32 {
        // A stream that walks the machine through all of its phases.
        let t = f64::from(step % 50);
        values[red_center] = 20.0 + t;
        values[block] = f64::from(u8::from(t > 20.0 && t < 45.0));
        values[green] = if t > 30.0 { t - 28.0 } else { 0.0 };
        values[distance] = 3.0 - t * 0.05;
        values[delivered] = f64::from(u8::from(t > 43.0));
        for (i, v) in values.iter_mut().enumerate().take(10) {
            *v = f64::from((step + i as u32) % 7) * 0.5;
        }
        bound.evaluate_from_every_phase(&values, &mut out).unwrap();
        let counterfactual = bound.counterfactual(step as usize % out.len()).unwrap();
        named += usize::from(counterfactual.transition.is_some() || counterfactual.termination.is_some());
        let outcome = bound.step(&values).unwrap();
        transitions += usize::from(outcome.transition.is_some());
        let ended = outcome.termination.is_some();
        bound.phase_one_hot(&mut one_hot).unwrap();
        bound.phase_one_hot(&mut one_hot_f64).unwrap();
        if ended {
            bound.reset_with(&values).unwrap();
            episodes += 1;
        }
    }
    WATCHED.with(|w| w.set(false));
    let allocations = ALLOCATIONS.load(Ordering::Relaxed) - before;
    assert!(
        transitions > 100 && episodes > 10 && named > 100,
        "the stream must exercise the machine ({transitions}, {episodes}, {named})"
    );
    assert_eq!(allocations, 0, "allocations during 5000 steps");
}

#[test]
fn an_imported_machine_with_automatic_shaping_steps_without_allocating() {
    let text = "0\n[3]\n(0,0,'!a&!n',ConstantRewardFunction(0))\n(0,1,'a&!n',ConstantRewardFunction(0))\n\
                (1,1,'!b&!n',ConstantRewardFunction(0.5))\n(1,2,'b&!n',ConstantRewardFunction(0))\n\
                (2,3,'c',ConstantRewardFunction(1))\n(2,2,'!c',ConstantRewardFunction(0))";
    let options = reward_fsm::ImportOptions::default()
        .with_semantics(reward_fsm::Semantics::Reference)
        .with_automatic_shaping(Some(0.9));
    let machine = Machine::from_reference_str(text, "chain.txt", &options).unwrap();
    let names = ["n", "c", "b", "a", "x"];
    let mut bound = machine.bind(&names, 0.9).unwrap();
    let mut out = vec![Counterfactual::default(); bound.num_phases()];
    let mut values = [0.0; 5];
    let mut episodes = 0;
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    WATCHED.with(|w| w.set(true));
    for step in 0..5000usize {
        for (i, v) in values.iter_mut().enumerate() {
            *v = f64::from(u8::from((step * 7 + i * 3) % 11 < 2));
        }
        bound.evaluate_from_every_phase(&values, &mut out).unwrap();
        let outcome = bound.step(&values).unwrap();
        if outcome.termination.is_some() {
            bound.reset();
            bound.set_phase(step % 3).unwrap();
            episodes += 1;
        }
    }
    WATCHED.with(|w| w.set(false));
    let allocations = ALLOCATIONS.load(Ordering::Relaxed) - before;
    assert!(episodes > 50, "{episodes} episodes");
    assert_eq!(allocations, 0, "allocations during 5000 steps");
}
