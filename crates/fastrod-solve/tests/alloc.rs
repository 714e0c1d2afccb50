//! The per-frame paths allocate nothing once their solver is made: basis LM, full-strain
//! LM, FB, and network + refinement (with an occluded marker), counted by a global
//! allocator.

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use common::*;
use fastrod_core::Arm;
use fastrod_solve::{Basis, BasisLm, FbOptions, ForwardBackward, FullLm, LmOptions, Refiner};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.realloc(ptr, layout, size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn count(f: impl FnOnce()) -> usize {
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    f();
    ALLOCATIONS.load(Ordering::SeqCst) - before
}

#[test]
fn per_frame_solves_do_not_allocate() {
    let arm = Arm::preset("octopus").unwrap();
    let map = cosine_basis(&arm, 4);
    let basis = Basis::new(&arm, &map).unwrap();
    let strains = trajectory(&arm, 60, 4);
    let rec = recording(&arm, &strains[..4], (0.002, 0.01), 5);
    let guess = LinearGuess::fit(&arm, &map, 200, 2);
    let mut lm = BasisLm::new(
        &basis,
        LmOptions {
            huber: Some(0.02),
            covariance: true,
            ..LmOptions::default()
        },
    )
    .unwrap();
    let mut full = FullLm::new(&arm, LmOptions::default()).unwrap();
    let mut full_variance = FullLm::new(
        &arm,
        LmOptions {
            covariance: true,
            ..LmOptions::default()
        },
    )
    .unwrap();
    let mut zv = arm.rest_strain().clone();
    let mut fb = ForwardBackward::new(
        &arm,
        FbOptions {
            max_iterations: 50,
            ..FbOptions::default()
        },
    )
    .unwrap();
    let mut refiner = Refiner::new(&guess, &basis, Some(LmOptions::refinement())).unwrap();
    let mut c = vec![0.0; map.parameters()];
    let mut z = arm.rest_strain().clone();
    let mut w = arm.rest_strain().clone();
    let mut occluded = rec.frames[3].clone();
    occluded.valid[2] = false;
    // first use: buffers settle
    lm.solve(&rec.frames[0], &mut c).unwrap();
    full.solve(&rec.frames[0], &mut z).unwrap();
    full_variance.solve(&rec.frames[0], &mut zv).unwrap();
    fb.solve(&rec.frames[0], &mut w).unwrap();
    refiner.reconstruct(&rec.frames[0], &mut c).unwrap();
    refiner.reconstruct(&occluded, &mut c).unwrap();
    for f in &rec.frames[1..] {
        assert_eq!(
            count(|| {
                lm.solve(f, &mut c).unwrap();
            }),
            0,
            "basis LM"
        );
        assert_eq!(
            count(|| {
                full.solve(f, &mut z).unwrap();
            }),
            0,
            "full-strain LM"
        );
        assert_eq!(
            count(|| {
                full_variance.solve(f, &mut zv).unwrap();
            }),
            0,
            "full-strain LM with variances"
        );
        assert_eq!(
            count(|| {
                fb.solve(f, &mut w).unwrap();
            }),
            0,
            "FB"
        );
        assert_eq!(
            count(|| {
                refiner.reconstruct(f, &mut c).unwrap();
            }),
            0,
            "nn+lm"
        );
    }
    assert_eq!(
        count(|| {
            refiner.reconstruct(&occluded, &mut c).unwrap();
        }),
        0,
        "occluded"
    );
}
