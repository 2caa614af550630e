//! A template for a bridge to real hardware: copy this file into your own
//! crate, depend on `nncomp-plant` (default features: no command line, no
//! TOML, no NN) and `nncomp-core`, and fill in the four places marked
//! `YOUR HARDWARE`. docs/BRIDGE.md walks through it; `nncomp conform
//! --instance NAME` checks the result.
//!
//! What you write is the hardware side only: how to read the joints and the
//! force sensor, and how to hand a torque to the drives. Everything that
//! keeps the robot safe (command validation, the watchdog, the safe torque,
//! the clockings, the state's flags and counters) is
//! `nncomp_plant::runtime::PlantRuntime`, which calls your bridge.
//!
//! As shipped, the "device" below is a stand-in that holds the joints still
//! at a fixed pose and records the last torque, so that the template runs
//! and passes `nncomp conform` as it is:
//!
//! ```sh
//! cargo run --release --example bridge_template -- --instance lab1 [--clock free-run]
//! ./target/release/nncomp conform --instance lab1
//! ```

use std::process::ExitCode;

use nncomp_core::rt::process::{self, RealtimeConfig};
use nncomp_core::rt::signals;
use nncomp_core::transport::PlantPorts;
use nncomp_plant::bridge::{Bridge, BridgeError, Fault, Measured};
use nncomp_plant::runtime::PlantRuntime;
use nncomp_plant::settings::{Clocking, RuntimeSettings};

/// YOUR HARDWARE (1 of 4): the handle of your device: an EtherCAT master,
/// a vendor SDK's robot object, a CAN socket. Open it in `configure`, not
/// in `read`.
struct Device {
    /// Encoder counts per revolution of each joint (after the gear).
    counts_per_rev: [f64; 2],
    /// What the stand-in's encoders read.
    counts: [i64; 2],
    /// The last torque handed to the drives, N m.
    last_torque_nm: [f64; 2],
}

/// How the vendor's numbers map onto the contract's (docs/CONTRACT.md,
/// "Units, clocks and signs"). Get these from the robot's data sheet and
/// check each sign by moving one joint by hand.
struct Mapping {
    /// Contract angle = sign * (counts * 2 pi / counts_per_rev) + offset.
    sign: [f64; 2],
    /// Joint angle in rad at zero counts (your calibration).
    offset_rad: [f64; 2],
    /// Drive units per N m at the joint (for example 1 / (k_t * gear ratio)
    /// for a current command in A), with the same sign convention.
    drive_units_per_nm: [f64; 2],
    /// Force sensor: contract force (N, the surface's push on the tool
    /// along `[surface] normal`, positive when pressing) = sensor_sign *
    /// reading.
    sensor_sign: f64,
}

/// The bridge: the device, the mapping, and the bookkeeping of time.
struct TemplateBridge {
    device: Device,
    mapping: Mapping,
    sample_period_s: f64,
    samples: u64,
}

impl Bridge for TemplateBridge {
    fn name(&self) -> &'static str {
        "template"
    }

    /// YOUR HARDWARE (2 of 4): open the device and check it is the robot you
    /// expect (joint count, firmware, calibration). Not real-time: you may
    /// allocate, block and log here. Return an error with a message rather
    /// than panicking.
    fn configure(&mut self) -> Result<(), BridgeError> {
        if self.device.counts_per_rev.iter().any(|c| *c <= 0.0) {
            return Err(BridgeError {
                step: "configure",
                message: "encoder resolution must be positive".into(),
            });
        }
        Ok(())
    }

    /// Enable the drives here (release brakes, switch the drive state
    /// machine to "operation enabled"). The runtime writes only validated
    /// torques from now on, and the safe torque when it has no valid
    /// command.
    fn activate(&mut self) -> Result<(), BridgeError> {
        Ok(())
    }

    /// YOUR HARDWARE (3 of 4): the joints and the force sensor at this
    /// sample. Real-time: no allocation, no locks, no logging, no blocking
    /// beyond your bus cycle. A lost frame is `Fault::Transient` (the
    /// runtime applies the safe torque for a sample and goes on); a device
    /// that is gone is `Fault::Fatal` (the runtime publishes FAULT and
    /// stops). Never return a made-up value: the runtime refuses NaN and
    /// infinite readings as fatal anyway.
    fn read(&mut self) -> Result<Measured, Fault> {
        let m = &self.mapping;
        let d = &self.device;
        let angle = |i: usize| {
            m.sign[i] * (d.counts[i] as f64 * std::f64::consts::TAU / d.counts_per_rev[i])
                + m.offset_rad[i]
        };
        Ok(Measured {
            // Your device's own clock if it has one (distributed clocks);
            // here the count of samples.
            time_s: self.samples as f64 * self.sample_period_s,
            q_rad: [angle(0), angle(1)],
            // Use the drive's velocity if it reports one; the stand-in holds
            // still. Differencing quantised angles is noisy: filter it.
            dq_rad_s: [0.0, 0.0],
            contact_force_n: m.sensor_sign * 0.0,
            // A 6-axis sensor's reading, in the tool frame, if you have one
            // (then `contact_force_n` is the normal dotted with its force);
            // `None` for a sensor along the normal only.
            wrench: None,
            in_contact: false,
        })
    }

    /// YOUR HARDWARE (4 of 4): hand `torque_nm` to the drives, to be held
    /// until the next write. It is finite and within the torque limit
    /// already. Convert units and signs here, and nowhere else.
    fn write(&mut self, torque_nm: [f64; 2]) -> Result<(), Fault> {
        let m = &self.mapping;
        let _drive_command = [
            torque_nm[0] * m.drive_units_per_nm[0],
            torque_nm[1] * m.drive_units_per_nm[1],
        ];
        self.device.last_torque_nm = torque_nm;
        self.samples += 1;
        Ok(())
    }

    /// Against gravity: the torque that holds the robot where it is, which
    /// the runtime adds to its safe torque. A five-bar in a horizontal
    /// plane needs none (this template's answer); an arm under gravity
    /// returns its drive's gravity compensation at the last reading, or
    /// none if its brakes or drive hold it (docs/SAFETY.md).
    fn holding_torque(&self) -> [f64; 2] {
        [0.0; 2]
    }

    /// Disable the drives (brakes on). The runtime wrote the safe torque
    /// just before.
    fn deactivate(&mut self) -> Result<(), BridgeError> {
        self.device.last_torque_nm = [0.0; 2];
        Ok(())
    }
}

/// `--instance NAME [--clock follow|free-run]`, with no argument parser so
/// that the template depends on nothing else.
fn arguments() -> Result<(String, Clocking), String> {
    let mut args = std::env::args().skip(1);
    let (mut instance, mut clocking) = (None, Clocking::FreeRun);
    while let Some(arg) = args.next() {
        match arg.as_str() {
            "--instance" => instance = args.next(),
            "--clock" => {
                clocking = match args.next().as_deref() {
                    Some("follow") => Clocking::Follow,
                    Some("free-run") => Clocking::FreeRun,
                    other => return Err(format!("--clock {other:?}: use follow or free-run")),
                }
            }
            other => return Err(format!("unknown argument `{other}`")),
        }
    }
    let instance = instance.ok_or("--instance NAME is required")?;
    Ok((instance, clocking))
}

/// The runtime reports through `tracing`: pairing with a controller, the
/// watchdog's trips and clearing, refused commands (over the limit, not
/// finite, of another joint count, stale from an unpaired sender) and
/// commands of foreign publishers, each rate-limited. Without a subscriber
/// these events go nowhere: set one up first. `RUST_LOG` chooses the
/// level (default `info`); `tracing-subscriber` with its `env-filter`
/// feature is the only extra dependency.
fn init_logging() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .try_init();
}

fn main() -> ExitCode {
    init_logging();
    let (instance, clocking) = match arguments() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("bridge_template: {e}");
            return ExitCode::from(2);
        }
    };
    // One owner for SIGINT/SIGTERM, before any iceoryx2 node exists.
    let stop = match signals::install() {
        Ok(stop) => stop,
        Err(e) => {
            eprintln!("bridge_template: {e}");
            return ExitCode::from(2);
        }
    };
    // The contract's defaults (1 ms, 50 N m, watchdog 3 periods, damping
    // safe torque). Hardware keeps its own clock: free-run is the default
    // here. Set a lower torque limit for first runs on a real robot.
    let settings = RuntimeSettings {
        clocking,
        ..RuntimeSettings::default()
    };
    let bridge = TemplateBridge {
        device: Device {
            counts_per_rev: [131_072.0; 2],
            // The stand-in's pose: about the simulator's start on the wall.
            counts: [35_826, 63_966],
            last_torque_nm: [0.0; 2],
        },
        mapping: Mapping {
            sign: [1.0, 1.0],
            offset_rad: [0.0, 0.0],
            drive_units_per_nm: [1.0, 1.0],
            sensor_sign: 1.0,
        },
        sample_period_s: settings.period_ns as f64 * 1e-9,
        samples: 0,
    };
    let ports = match PlantPorts::open(&instance) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("bridge_template: {e}");
            return ExitCode::from(1);
        }
    };
    // The real-time set-up of the loop's thread (deploy/PREPARING.md).
    // Each field is a request; what the system refuses is logged and
    // listed, not fatal. The values are a hardware bridge's usual ones
    // (the template as shipped leaves them off, so that it runs anywhere):
    let realtime = process::apply(&RealtimeConfig {
        // Lock every page in memory: no page fault in the loop. Typical: true.
        mlockall: false,
        // SCHED_FIFO priority 1-99 (0: SCHED_OTHER, which a shared machine
        // preempts for milliseconds). Typical: 80, above the controller's
        // if both share a CPU; needs root or LimitRTPRIO.
        fifo_priority: 0,
        // CPUs the loop may run on: one of its own, away from the
        // controller's (isolcpus, deploy/PREPARING.md). Typical: vec![2].
        cpu_affinity: Vec::new(),
        // Hold /dev/cpu_dma_latency at 0 (no deep C-states: faster
        // wake-ups, at the cost of an idle CPU that polls). Typical: true
        // on hardware with a 1 ms bus cycle.
        cpu_dma_latency_zero: false,
        // Sleep to this many us before each deadline and spin the rest;
        // 0 sleeps straight to it. Typical: 0 to 50.
        spin_margin_us: 0,
    });
    if !realtime.refused.is_empty() {
        eprintln!("bridge_template: refused: {:?}", realtime.refused);
    }
    let mut runtime = match PlantRuntime::new(bridge, ports, settings) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("bridge_template: {e}");
            return ExitCode::from(1);
        }
    };
    tracing::info!(%instance, ?clocking, "bridge_template: ready");
    let result = runtime.run(&stop);
    let c = runtime.counters();
    eprintln!(
        "bridge_template: {} samples, {} commands applied, {} refused, {} watchdog trips",
        c.samples,
        c.commands_applied,
        c.commands_rejected_nonfinite
            + c.commands_rejected_limit
            + c.commands_rejected_stale
            + c.commands_rejected_version
            + c.commands_rejected_joint_count,
        c.watchdog_trips
    );
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("bridge_template: stopped on a fault: {e}");
            ExitCode::from(1)
        }
    }
}
