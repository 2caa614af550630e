//! The per-cycle paths allocate nothing: `ControlLaw::update` and
//! `ConstrainedPlant::step`, counted by a global allocator.
//!
//! The counter counts only on the thread that armed it (a thread-local
//! flag), so the test harness's other threads cannot disturb it; the file
//! still keeps a single `#[test]` so that nothing else runs beside it.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::hint::black_box;
use std::sync::atomic::{AtomicUsize, Ordering};

use nncomp::experiment::Config;
use nncomp::model::ConstraintKinematics;
use nncomp::sim;

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    // `const` initialiser and no destructor: reading it never allocates.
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

/// Allocations made by `f` on this thread.
fn allocations_in(f: impl FnOnce()) -> usize {
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    ARMED.with(|a| a.set(true));
    f();
    ARMED.with(|a| a.set(false));
    ALLOCATIONS.load(Ordering::Relaxed) - before
}

const WARM_UP: u64 = 10;
const CYCLES: u64 = 5000;

/// The allocations of `CYCLES` closed-loop cycles of `config` from its
/// start (no warm-up: the first cycles count too), and the law after them.
fn closed_loop_allocations(config: &Config) -> (usize, nncomp::controller::build::FiveBarLaw) {
    let mut plant = config.sim_plant();
    let mut law = config.control_law();
    let n = allocations_in(|| {
        for _ in 0..CYCLES {
            black_box(sim::closed_loop_step(config, &mut plant, &mut law).expect("closed loop"));
        }
    });
    (n, law)
}

/// Builds the plant and law of `preset` (NN on or off), warms up, then
/// counts the allocations of `CYCLES` cycles of `law.update` + `plant.step`.
fn allocations_per_run(preset: &str, nn: bool) -> usize {
    let mut config = Config::preset(preset).expect("preset loads");
    config.controller.nn.enabled = nn;
    let mut plant = config.sim_plant();
    let mut law = config.control_law();
    assert_eq!(law.compensator().is_some(), nn);
    let weights_before = law.nn_weight_norm();

    let mut cycle = || {
        black_box(sim::closed_loop_step(&config, &mut plant, &mut law).expect("closed loop"));
    };
    for _ in 0..WARM_UP {
        cycle();
    }
    let n = allocations_in(|| {
        for _ in 0..CYCLES {
            cycle();
        }
    });

    // The cycles did real work: the robot moved, the NN learned.
    assert!(plant.state().t_s > 4.9, "t = {}", plant.state().t_s);
    if nn {
        assert!(law.nn_frozen().is_none(), "{preset}: NN froze");
        assert_ne!(law.nn_weight_norm(), weights_before, "{preset}: NN learned");
    }
    n
}

#[test]
fn control_cycle_does_not_allocate() {
    // The counter works: an allocation on this thread while armed counts.
    let probe = allocations_in(|| {
        black_box(vec![1u8; 64]);
    });
    assert!(
        probe >= 1,
        "the counting allocator counted {probe} allocations"
    );

    // The compliant wall, stepped under a push into it (the paper's law is
    // not made for it yet): impact from a gap, then steady contact.
    let config = Config::from_toml(
        "[plant]\ninitial_gap_m = 0.002\n[plant.contact]\nmodel = \"compliant\"\nstiffness_n_per_m = 1e6\n",
    )
    .expect("config");
    let mut plant = config.sim_plant();
    let q0 = plant.state().q;
    // A Cartesian push of 10 N into the wall, held.
    let push = plant.kinematics().constraint_jacobian(&q0).transpose() * -10.0;
    let n = allocations_in(|| {
        for _ in 0..CYCLES {
            black_box(plant.step(&push).expect("step"));
        }
    });
    assert!(plant.in_contact(), "the push reached the wall");
    assert_eq!(n, 0, "compliant wall: {n} allocations in {CYCLES} samples");

    // Every sensor, filter and the rate limit on, in the closed loop.
    let config = Config::from_toml(
        "[plant.sensors]\nforce_noise_sigma_n = 0.05\nforce_resolution_n = 0.003125\nencoder_counts_per_rev = 131072\nvelocity = \"differenced\"\n[controller]\ntorque_rate_limit_nm_per_s = 1000.0\n[controller.filters]\nforce_cutoff_hz = 100.0\nvelocity_cutoff_hz = 200.0\n",
    )
    .expect("config");
    let (n, _) = closed_loop_allocations(&config);
    assert_eq!(
        n, 0,
        "sensors, filters and rate limit on: {n} allocations in {CYCLES} cycles"
    );

    // The contact phases through an approach, a switch, a loss and a second
    // approach and switch, on the compliant wall with every sensor and
    // filter of robust-case1 on (0 N commanded from 1 s to 2 s).
    let mut config = Config::preset("robust-case1").expect("preset");
    config.trajectory.force_profile = nncomp::trajectory::ForceProfile::Steps;
    config.trajectory.force_steps = vec![[1.0, 0.0], [2.0, 10.0]];
    let (n, law) = closed_loop_allocations(&config);
    let phases = law.phases().expect("robust-case1 runs the phases");
    assert_eq!(
        (phases.contacts_made(), phases.contacts_lost()),
        (2, 1),
        "the counted cycles went through both switches and the loss"
    );
    assert_eq!(n, 0, "contact phases: {n} allocations in {CYCLES} cycles");

    // The robust update laws of the NN, all on.
    let config = Config::from_toml(
        "[controller.nn]\ne_mod_kappa = 1.0\nsigma_mod = 0.1\ndead_zone = 1e-4\nweight_norm_max = 1.0\n",
    )
    .expect("config");
    let (n, law) = closed_loop_allocations(&config);
    assert!(law.nn_weight_norm() > 0.0 && law.nn_weight_norm() <= 1.0);
    assert_eq!(n, 0, "robust NN update: {n} allocations in {CYCLES} cycles");

    // A 6-joint arm (issue 20): the built-in UR5 pressing 10 N
    // on a table while sliding 5 cm, its orientation held; the law with the
    // NN and the plant's constrained RK4, after a warm-up.
    let config = Config::preset("tuned-case1").expect("preset");
    let mut ur5 = nncomp::arm_loop::ur5_on_a_table(
        &config.controller,
        &config.run,
        nncomp::trajectory::PathShape::Circle,
        0.05,
        10.0,
    )
    .expect("the UR5 on a table");
    for _ in 0..WARM_UP {
        black_box(ur5.step().expect("UR5 cycle"));
    }
    let weights_before = ur5.controller.law.nn_weight_norm();
    let n = allocations_in(|| {
        for _ in 0..CYCLES {
            black_box(ur5.step().expect("UR5 cycle"));
        }
    });
    assert_ne!(
        ur5.controller.law.nn_weight_norm(),
        weights_before,
        "UR5: the NN learned"
    );
    assert_eq!(n, 0, "UR5 law + plant: {n} allocations in {CYCLES} cycles");
    // The plant's safe torque of an arm: the holding torque against gravity
    // (`Bridge::holding_torque`, RNEA at rest) the runtime adds to it, and a
    // sample integrated under it.
    let n = allocations_in(|| {
        use nncomp::plant::bridge::Bridge;
        for _ in 0..CYCLES {
            let hold = black_box(ur5.plant.holding_torque());
            ur5.plant.write(hold).expect("a held sample");
            black_box(ur5.plant.state());
        }
    });
    assert_eq!(n, 0, "UR5 safe torque: {n} allocations in {CYCLES} cycles");

    for preset in [
        "tuned-case1",
        "paper-case1",
        "tuned-case2",
        "paper-case2",
        "robust-case1",
        "robust-case2",
    ] {
        for nn in [true, false] {
            let n = allocations_per_run(preset, nn);
            assert_eq!(
                n, 0,
                "{preset} (nn = {nn}): {n} allocations in {CYCLES} cycles"
            );
        }
    }
}
