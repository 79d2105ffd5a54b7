//! Stepping allocates nothing: a counting global allocator watches `step_block` for both
//! integrators, every MET and both frame types, after the model and buffers exist.

#![allow(clippy::unwrap_used, clippy::expect_used, unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use corti_model::active::{Cochlea, CochleaConfig, Frames, Integrator, Met, Precision, Threads};
use corti_model::stimulus::Stimulus;

/// Counts every allocation of the process (this test binary runs one test).
struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards to the system allocator unchanged; only counts calls.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn step_block_allocates_nothing() {
    let input = Stimulus::tone(1000.0, 70.0, 0.01).render(Default::default(), 1e-5, 1000).unwrap();
    for (integrator, precision, threads) in [
        (Integrator::Trapezoidal, Precision::F64, Threads::One),
        (Integrator::Rk4, Precision::F64, Threads::One),
        (Integrator::Trapezoidal, Precision::F32, Threads::One),
        (Integrator::Trapezoidal, Precision::F64, Threads::Two),
        (Integrator::Trapezoidal, Precision::F32, Threads::Two),
    ] {
        for met in [Met::Boltzmann, Met::Linear, Met::Off] {
            let config = CochleaConfig { integrator, met, precision, threads, ..Default::default() };
            let mut c = Cochlea::new(config).unwrap();
            let mut f64s = Frames::new(c.segments(), 100);
            let mut f32s = Frames::new_f32(c.segments(), 100);
            // One block first: a two-thread model's worker has started (its thread's own
            // set-up is not stepping).
            c.step_block(&input[..100], &mut f64s).unwrap();
            c.reset();
            let saved = c.state().clone();
            let before = ALLOCATIONS.load(Ordering::Relaxed);
            for block in input.chunks(100) {
                c.step_block(block, &mut f64s).unwrap();
            }
            c.restore(&saved).unwrap();
            c.reset();
            for block in input.chunks(50) {
                c.step_block(block, &mut f32s).unwrap();
            }
            let after = ALLOCATIONS.load(Ordering::Relaxed);
            assert_eq!(
                after - before,
                0,
                "{integrator:?} {precision:?} {threads:?} {met:?}: {} allocations while stepping",
                after - before
            );
            assert!(f32s.pressure(49).iter().any(|p| *p != 0.0));
        }
    }
}
