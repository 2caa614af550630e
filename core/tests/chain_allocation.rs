//! The per-state functions of `SerialChain<N>` allocate nothing, at every
//! joint count, counted by a global allocator (the pattern of the root
//! crate's tests/allocation.rs: the counter counts only on the thread that
//! armed it, and the file keeps a single `#[test]`).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::hint::black_box;
use std::sync::atomic::{AtomicUsize, Ordering};

use nalgebra::{Matrix3, SVector, Vector3};
use nncomp_core::model::chain::{ChainDescription, ChainLink, JointKind, SerialChain};
use nncomp_core::model::spatial::{Placement, RigidInertia};
use nncomp_core::random::SplitMix64;

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    static ARMED: Cell<bool> = const { Cell::new(false) };
}

fn count() {
    if ARMED.try_with(Cell::get).unwrap_or(false) {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
    }
}

// SAFETY: every call is forwarded unchanged to the system allocator; the
// wrapper only increments a counter.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: the caller upholds `GlobalAlloc::alloc`'s contract.
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: as above.
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        // SAFETY: as above.
        unsafe { System.realloc(ptr, layout, new_size) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: as above.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations_in(f: impl FnOnce()) -> usize {
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    ARMED.with(|a| a.set(true));
    f();
    ARMED.with(|a| a.set(false));
    ALLOCATIONS.load(Ordering::Relaxed) - before
}

/// An `N`-joint arm with revolute and prismatic joints (set-up: allocates).
fn arm<const N: usize>() -> SerialChain<N> {
    let links = (0..N)
        .map(|i| {
            let x = i as f64;
            ChainLink {
                name: format!("j{i}"),
                kind: if i % 3 == 2 {
                    JointKind::Prismatic
                } else {
                    JointKind::Revolute
                },
                origin: Placement::from_xyz_rpy([0.1, 0.0, 0.3], [0.2 * x, -0.4, 1.0 + x]),
                axis: Vector3::new(0.3, -0.2 * x, 1.0).normalize(),
                inertia: RigidInertia::from_centre_of_mass(
                    1.0 + x,
                    Vector3::new(0.0, 0.05, 0.15),
                    Matrix3::from_diagonal(&Vector3::new(0.02, 0.03, 0.01)),
                ),
            }
        })
        .collect();
    SerialChain::new(&ChainDescription {
        links,
        tool: Placement::from_translation(Vector3::new(0.0, 0.0, 0.1)),
        gravity_m_s2: Vector3::new(0.0, 0.0, -9.81),
    })
    .expect("valid")
}

const STATES: usize = 2000;

/// Allocations of `STATES` calls of every per-state function.
fn per_state_allocations<const N: usize>() -> usize {
    let chain = arm::<N>();
    let mut rng = SplitMix64(N as u64);
    allocations_in(|| {
        for _ in 0..STATES {
            let q = SVector::<f64, N>::from_fn(|_, _| rng.next_unit() * 6.0 - 3.0);
            let dq = SVector::<f64, N>::from_fn(|_, _| rng.next_unit() * 4.0 - 2.0);
            black_box(chain.mass_matrix(black_box(&q)));
            black_box(chain.bias(&q, &dq));
            black_box(chain.gravity_torque(&q));
            black_box(chain.inverse_dynamics(&q, &dq, &dq));
            black_box(chain.tool_placement(&q));
            black_box(chain.tool_jacobian(&q));
            black_box(chain.tool_jacobian_dot_qdot(&q, &dq));
            black_box(chain.evaluate(&q, &dq));
        }
    })
}

#[test]
fn per_state_functions_allocate_nothing_at_any_joint_count() {
    let counts = [
        per_state_allocations::<2>(),
        per_state_allocations::<3>(),
        per_state_allocations::<4>(),
        per_state_allocations::<5>(),
        per_state_allocations::<6>(),
        per_state_allocations::<7>(),
    ];
    assert_eq!(counts, [0; 6], "allocations for N = 2..7");
    // The counter works: a Vec counts.
    assert!(allocations_in(|| drop(black_box(vec![1u8; 16]))) > 0);
}
