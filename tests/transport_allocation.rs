//! Allocations of the daemons' per-cycle paths with the real iceoryx2
//! transport in the loop: the plant runtime (follow clocking) with the sim
//! bridge or the mock bridge in one thread and a controller loop in this
//! one, over shared memory, under a counting global allocator that counts
//! per thread while armed.
//!
//! Stock iceoryx2 0.10 allocates one `Rc` per sample published
//! (`Publisher::loan_uninit`, `chunk_mut_shared_state.rs`): 3 per cycle
//! here. The ports use `transport::rt_service::RtIpc`, which takes that box
//! from a preallocated per-thread pool instead, so the count is zero.
//!
//! One test per file: the arming flag is global.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;

use nncomp::controller::build;
use nncomp::controller::controller_loop::{ControllerLoop, ControllerReport, ControllerSettings};
use nncomp::controller::cycle_law::CycleLaw;
use nncomp::controller::settings::Mode;
use nncomp::experiment::Config;
use nncomp::plant::bridge::Bridge;
use nncomp::plant::mock::{MockBridge, MockConfig};
use nncomp::plant::runtime::{PlantCounters, PlantRuntime};
use nncomp::plant::settings::RuntimeSettings;
use nncomp::plant::sim::SimBridge;
use nncomp::transport::{ControllerPorts, PlantPorts};

struct Counting;

static ARMED: AtomicBool = AtomicBool::new(false);
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    /// Allocations made by this thread while armed.
    static MINE: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
}

fn count() {
    ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
    // `try_with`: the thread-local may already be gone while a thread exits.
    let _ = MINE.try_with(|c| c.set(c.get() + 1));
}

// SAFETY: forwards to the system allocator unchanged; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if ARMED.load(Ordering::Relaxed) {
            count();
        }
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if ARMED.load(Ordering::Relaxed) {
            count();
        }
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn plant_settings(config: &Config) -> RuntimeSettings {
    let mut settings = config.plant.runtime_settings(&config.run);
    // Off: this test is about allocation, and a stall of the machine must
    // not switch the plant to its own clock.
    settings.watchdog_periods = 0;
    settings
}

/// Which bridge the plant thread runs.
#[derive(Debug, Clone, Copy)]
enum Side {
    Sim,
    /// The mock, dropping every 7th read (the runtime's transient path).
    MockDroppingReads,
    /// robust-case1 (compliant wall, every sensor, filters, contact phases)
    /// with 0 N commanded from 1.0 s to 1.6 s: the armed cycles run a
    /// loss of contact, an approach and a switch.
    SimRobust,
    /// A 6-joint arm (issue 20): the built-in UR5 pressing 10 N on a table
    /// while its tool traces a 0.1 m circle, the NN on, both sides sized
    /// for 6 joints.
    Ur5,
}

/// Runs the runtime with `bridge` until `stop`; returns its counters and
/// the allocations of this thread after the ports were opened.
fn serve<B: Bridge<N>, const N: usize>(
    bridge: B,
    instance: &str,
    settings: RuntimeSettings,
    stop: &AtomicBool,
) -> (PlantCounters, usize) {
    let plant_ports = PlantPorts::open(instance).expect("plant ports");
    let mut runtime = PlantRuntime::new(bridge, plant_ports, settings).expect("runtime");
    MINE.with(|c| c.set(0));
    runtime.run(stop).expect("plant runtime");
    (*runtime.counters(), MINE.with(|c| c.get()))
}

/// Allocations while armed: on the controller thread, on the plant thread,
/// and the plant's total of published states.
struct Counts {
    controller: usize,
    plant: usize,
    plant_states_published: u64,
}

const ARMED_CYCLES: u64 = 2000;

/// The controller loop of `law` in this thread: 300 cycles to settle, then
/// [`ARMED_CYCLES`] armed; its report and this thread's allocations while
/// armed.
fn drive<L: CycleLaw>(
    law: L,
    config: &Config,
    side: Side,
    mode: Mode,
    warm_up: bool,
    instance: &str,
) -> (ControllerReport, usize) {
    let controller_ports = ControllerPorts::open(instance).expect("controller ports");
    let mut settings =
        ControllerSettings::from_config(&config.controller, &config.run, mode, 0.0, true);
    if matches!(side, Side::MockDroppingReads) {
        // The mock has no wall.
        settings.plausibility.max_constraint_error_m = 0.0;
    }
    settings.cycles = 2300;
    if warm_up {
        settings.warm_up_ns = 50_000;
        settings.spin_margin_ns = 20_000;
    } else {
        settings.warm_up_ns = 0;
    }
    let mut controller = ControllerLoop::new(&config.run, law, controller_ports, settings);
    let stop = AtomicBool::new(false);
    controller.run_cycles(&stop, 300).expect("settling cycles");

    MINE.with(|c| c.set(0));
    ARMED.store(true, Ordering::SeqCst);
    let result = controller.run_cycles(&stop, 300 + ARMED_CYCLES);
    ARMED.store(false, Ordering::SeqCst);
    let controller_allocations = MINE.with(|c| c.get());
    result.expect("armed cycles");
    assert_eq!(controller.counters().cycles, 2300);
    if warm_up {
        assert!(
            controller.counters().warm_ups >= ARMED_CYCLES,
            "{:?}",
            controller.counters()
        );
    }

    let (report, result) = controller.finish("tuned-case1", Ok(()));
    result.expect("finish");
    (report, controller_allocations)
}

/// Runs `mode` for 300 cycles to settle, then 2000 armed cycles; `warm_up`
/// adds the cache warm-up 50 us before each deadline and a 20 us spin.
fn armed_allocations(side: Side, mode: Mode, warm_up: bool, instance: &str) -> Counts {
    let config = match side {
        Side::SimRobust => {
            let mut c = Config::preset("robust-case1").expect("preset");
            c.trajectory.force_profile = nncomp::trajectory::ForceProfile::Steps;
            c.trajectory.force_steps = vec![[1.0, 0.0], [1.6, 10.0]];
            c
        }
        Side::MockDroppingReads => {
            // The controller above the plant's 50 N m and patient with
            // refusals, so that the plant's refusal path runs as well (a
            // controller clipping at the plant's limit is never refused).
            let mut c = Config::preset("tuned-case1").expect("preset");
            c.controller.torque_limit_nm = 1000.0;
            c.controller.refusals_to_fault = 100_000;
            c
        }
        _ => Config::preset("tuned-case1").expect("preset"),
    };
    let ur5 = nncomp::arm_loop::ur5_on_a_table(
        &config.controller,
        &config.run,
        nncomp::trajectory::PathShape::Circle,
        0.05,
        10.0,
    )
    .expect("the UR5 on a table");
    let stop_plant = Arc::new(AtomicBool::new(false));
    let plant_thread = {
        let stop = Arc::clone(&stop_plant);
        let settings = plant_settings(&config);
        let plant = config.sim_plant();
        let q0 = plant.state().q;
        let period_s = config.run.sample_period_s;
        let instance = instance.to_owned();
        let arm = ur5.plant.clone();
        // iceoryx2 ports are not `Send`: the plant's are opened in its thread.
        std::thread::spawn(move || match side {
            Side::Sim | Side::SimRobust => serve(SimBridge::new(plant), &instance, settings, &stop),
            Side::Ur5 => {
                let mut settings = settings;
                // The UR5's gravity torques reach 60 N m; the preset's limit.
                settings.torque_limit_nm = 150.0;
                serve(arm, &instance, settings, &stop)
            }
            Side::MockDroppingReads => {
                let mock = MockConfig {
                    drop_read_every: 7,
                    ..MockConfig::default()
                };
                let bridge = MockBridge::new(mock, period_s, [q0[0], q0[1]]);
                serve(bridge, &instance, settings, &stop)
            }
        })
    };
    let (report, controller_allocations) = match side {
        Side::Ur5 => drive(
            ur5.controller.clone(),
            &config,
            side,
            mode,
            warm_up,
            instance,
        ),
        _ => {
            let law = build::five_bar_cycle(
                &config.controller,
                &config.kinematics(),
                &config.run,
                &config.trajectory,
            );
            drive(law, &config, side, mode, warm_up, instance)
        }
    };
    if matches!(side, Side::SimRobust) {
        assert_eq!(
            (
                report.run.summary.contacts_made,
                report.run.summary.contacts_lost
            ),
            (2, 1),
            "the armed cycles lost contact and made it again"
        );
    }
    stop_plant.store(true, Ordering::SeqCst);
    let (plant, plant_allocations) = plant_thread.join().expect("plant thread");
    assert!(plant.commands_received >= 2300, "{plant:?}");
    match side {
        Side::Sim | Side::SimRobust | Side::Ur5 => {
            assert!(plant.commands_applied >= 2300, "{plant:?}")
        }
        // The law was tuned for the wall, which the mock lacks: its torque
        // soon exceeds the limit, so the refusal path runs too.
        Side::MockDroppingReads => assert!(
            plant.bridge_transient_faults >= 2300 / 7,
            "the transient path ran: {plant:?}"
        ),
    }
    assert_eq!(
        report.run.samples.len(),
        2300,
        "the recorded samples fit the preallocation"
    );
    Counts {
        controller: controller_allocations,
        plant: plant_allocations,
        plant_states_published: plant.states_published,
    }
}

#[test]
fn controller_and_plant_cycles_over_iceoryx2_allocate_nothing() {
    // The counter sees allocations: a sanity check of the instrument.
    ARMED.store(true, Ordering::SeqCst);
    let probe = vec![1u8; 64];
    ARMED.store(false, Ordering::SeqCst);
    assert!(ALLOCATIONS.load(Ordering::SeqCst) >= 1);
    drop(probe);

    let id = std::process::id();
    for (side, mode, warm_up) in [
        (Side::Sim, Mode::Lockstep, false),
        (Side::Sim, Mode::Realtime, false),
        (Side::Sim, Mode::Realtime, true),
        (Side::MockDroppingReads, Mode::Lockstep, false),
        (Side::SimRobust, Mode::Lockstep, false),
        (Side::Ur5, Mode::Lockstep, false),
        (Side::Ur5, Mode::Realtime, true),
    ] {
        let instance = format!("alloc-{side:?}-{mode:?}-{warm_up}-{id}");
        let counts = armed_allocations(side, mode, warm_up, &instance);
        assert_eq!(
            counts.controller, 0,
            "{side:?} {mode:?} (warm-up {warm_up}): controller thread allocated {} times in {ARMED_CYCLES} cycles",
            counts.controller
        );
        assert_eq!(
            counts.plant, 0,
            "{side:?} {mode:?} (warm-up {warm_up}): plant thread allocated {} times ({} states published in all)",
            counts.plant, counts.plant_states_published
        );
    }
}
