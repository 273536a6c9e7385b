//! Zero heap allocation per frame in the detector's steady state: a counting
//! global allocator around a monitor past learning (`gearwatch::bench::steady`) fed
//! 3000 replayed healthy frames of 1024 samples (about 3750 driven-gear revolutions,
//! each judged: averages, order and matched filters, indicators, alarm state), with
//! each judge (`[detector] method` model and classic). Learning may allocate; the
//! judged path may not.
//!
//! Trend records are off here: a trend record (one per `trend_interval_revolutions`, 50
//! by default) and a state change are outputs that the daemon turns into JSON lines, so
//! they allocate by nature, a few times a minute at most. The test checks no state
//! change happened, so every frame counted took the plain judged path.

use gearwatch::bench::steady::SteadyMonitor;
use gearwatch::config::Config;
use gearwatch::detect::Method;
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

struct Counting;

static COUNTING: AtomicBool = AtomicBool::new(false);
static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

// SAFETY: forwards every call to the system allocator unchanged; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTING.load(Ordering::Relaxed) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: the caller's contract is the system allocator's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: as above.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if COUNTING.load(Ordering::Relaxed) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: as above.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// One test for every method: the counter is global, so two tests in parallel threads
/// would count each other's allocations.
#[test]
#[ignore = "slow tier: cargo test --release -- --ignored"]
fn steady_state_frames_allocate_nothing() {
    for method in gearwatch::detect::ALL_METHODS {
        steady_state_of(method);
    }
    // The counter itself counts (so the zeros are not a dead counter).
    ALLOCATIONS.store(0, Ordering::Relaxed);
    COUNTING.store(true, Ordering::Relaxed);
    let b = std::hint::black_box(vec![1u8; 64]);
    COUNTING.store(false, Ordering::Relaxed);
    drop(b);
    assert_eq!(ALLOCATIONS.load(Ordering::Relaxed), 1);
}

fn steady_state_of(method: Method) {
    let mut cfg = Config::embedded();
    cfg.detector.trend_interval_revolutions = usize::MAX;
    cfg.detector.method = method;
    let mut m = SteadyMonitor::new(&cfg, 1024).expect("steady state");
    // Warm-up in steady state: buffers reach their working size, the slow average fills.
    for _ in 0..200 {
        m.frame();
    }
    let state = m.monitor.status().state;
    let revs0 = m.monitor.revolutions();
    ALLOCATIONS.store(0, Ordering::Relaxed);
    COUNTING.store(true, Ordering::Relaxed);
    let mut events = 0;
    for _ in 0..3000 {
        m.frame();
        events += m.events.len();
    }
    COUNTING.store(false, Ordering::Relaxed);
    let n = ALLOCATIONS.load(Ordering::Relaxed);
    let revs = m.monitor.revolutions() - revs0;
    println!("{method}: 3000 frames, {revs} revolutions judged, {n} allocations, {events} events");
    assert!(revs > 3000, "only {revs} revolutions");
    assert_eq!(
        events, 0,
        "a state change happened: the judged path was not the plain one"
    );
    assert_eq!(m.monitor.status().state, state);
    assert_eq!(
        n, 0,
        "{method}: {n} heap allocations in 3000 steady-state frames"
    );
}
