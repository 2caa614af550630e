//! A lockstep pair started by hand as two processes, with the plant's
//! default settings (watchdog and hold stage on), under full CPU load:
//! the controller's commands say it has no deadline (`NO_DEADLINE`), so
//! the follow plant never takes the clock, and the run is `nncomp sim` to
//! the last bit (issue 19, item 12). Before the flag, stalls of a few ms
//! made the plant hold and step on its own, and every run gave another
//! number.

mod support;

use std::process::{Child, Command, Stdio};
use std::time::Duration;

use support::{
    assert_same_tracking, instance, shared, sim, u64_of, Proc, Scratch, CONTROLLER, PLANT,
};

/// Busy loops on every core, ended (by PID) and reaped when dropped.
struct Load(Vec<Child>);

impl Load {
    fn on_every_core() -> Self {
        let cores = std::thread::available_parallelism().map_or(2, usize::from);
        Self(
            (0..cores)
                .map(|_| {
                    Command::new("sh")
                        .args(["-c", "while :; do :; done"])
                        .stdin(Stdio::null())
                        .spawn()
                        .expect("a busy loop")
                })
                .collect(),
        )
    }
}

impl Drop for Load {
    fn drop(&mut self) {
        for child in &mut self.0 {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

#[test]
fn a_hand_started_lockstep_pair_under_load_equals_the_simulation() {
    let _ipc = shared();
    let name = instance("loaded");
    let scratch = Scratch::new(&name);
    let duration = "600";
    let reference = sim(&scratch, "sim", &["--duration", duration]);

    let load = Load::on_every_core();
    let mut plant = Proc::spawn(
        &scratch,
        "plant",
        PLANT,
        &["--instance", &name, "--json", "--log-format", "json"],
    );
    plant.wait_for_log("plant running", |l| l.contains("plant running"));
    let mut controller = Proc::spawn(
        &scratch,
        "controller",
        CONTROLLER,
        &[
            "--instance",
            &name,
            "--lockstep",
            "--duration",
            duration,
            "--json",
            "--log-format",
            "json",
        ],
    );
    // About 85 s here (60 s took 8.5 s with both cores busy), so more
    // than the usual limit.
    let status = controller.wait_within(Duration::from_secs(600));
    drop(load);
    assert_eq!(status.code(), Some(0), "{}", controller.dump());
    plant.signal(libc::SIGTERM);
    plant.wait_for_code(0);

    assert_same_tracking(
        &reference,
        &controller.json_line(),
        "a loaded lockstep pair",
    );
    let c = controller.json();
    assert_eq!(u64_of(&c, "plant_own_clock_samples"), 0, "{c}");
    let p = plant.json();
    for key in ["watchdog_trips", "held_cycles"] {
        assert_eq!(u64_of(&p, key), 0, "{key}: {p}");
    }
    assert_eq!(u64_of(&p, "samples"), u64_of(&c, "cycles") + 1, "{p}");
}
