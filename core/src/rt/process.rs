//! Real-time set-up of a process, from its configuration: `mlockall`,
//! SCHED_FIFO, CPU affinity, and holding `/dev/cpu_dma_latency` at 0 (as
//! cyclictest and the latency-performance tuning profiles do). Each request
//! the system refuses is warned about once, with the reason, and the process
//! goes on; [`RealtimeInForce`] says what was actually applied, for the
//! summary.

use std::fs::File;
use std::io::Write;

use serde::{Deserialize, Serialize};

/// What a process asks for (`[plant.realtime]`, `[controller.realtime]`).
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RealtimeConfig {
    /// Lock all current and future pages in memory. Default false.
    pub mlockall: bool,
    /// SCHED_FIFO priority, 1-99; 0 keeps SCHED_OTHER. Default 0.
    pub fifo_priority: u8,
    /// CPUs the process may run on; empty leaves the affinity alone. Default empty.
    pub cpu_affinity: Vec<usize>,
    /// Hold `/dev/cpu_dma_latency` at 0 while running (keeps idle CPUs out
    /// of deep C-states; on these VMs it halves the wake-up latency, at the
    /// cost of an idle vCPU that polls). Default false.
    pub cpu_dma_latency_zero: bool,
    /// Sleep until this many us before each deadline, then spin to it; 0
    /// sleeps straight to the deadline. Default 0. Range [0, 500].
    pub spin_margin_us: u32,
}

/// What was applied.
#[derive(Debug, Default, Serialize)]
pub struct RealtimeInForce {
    /// `mlockall(MCL_CURRENT | MCL_FUTURE)` succeeded.
    pub mlockall: bool,
    /// SCHED_FIFO priority in force, if any.
    pub fifo_priority: Option<u8>,
    /// CPU affinity in force (empty: not set).
    pub cpu_affinity: Vec<usize>,
    /// `/dev/cpu_dma_latency` is held at 0.
    pub cpu_dma_latency_zero: bool,
    /// Spin margin in us.
    pub spin_margin_us: u32,
    /// One line per request the system refused.
    pub refused: Vec<String>,
    /// Keeps the latency request alive; closing it ends the request.
    #[serde(skip)]
    dma_latency: Option<File>,
}

impl RealtimeInForce {
    /// Whether the latency request file is held open.
    pub fn holds_dma_latency(&self) -> bool {
        self.dma_latency.is_some()
    }
}

fn os_error() -> String {
    std::io::Error::last_os_error().to_string()
}

/// Whether the calling thread runs under SCHED_FIFO (one syscall; for a
/// rare log line, not for the loop).
pub fn runs_under_fifo() -> bool {
    // SAFETY: sched_getscheduler(0) reads the calling thread's policy.
    unsafe { libc::sched_getscheduler(0) == libc::SCHED_FIFO }
}

/// Applies `config` to the calling process (the affinity and the scheduler
/// to the calling thread, which is the loop's). Never fails: refusals are
/// logged once and listed in the result.
pub fn apply(config: &RealtimeConfig) -> RealtimeInForce {
    let mut force = RealtimeInForce {
        spin_margin_us: config.spin_margin_us,
        ..RealtimeInForce::default()
    };
    let mut refused = Vec::new();
    let refuse = |what: String| {
        tracing::warn!(refused = %what, "real-time setting not applied; going on without it");
        what
    };

    if config.mlockall {
        // SAFETY: plain syscall with constant flags.
        let rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
        if rc == 0 {
            force.mlockall = true;
        } else {
            refused.push(refuse(format!("mlockall: {}", os_error())));
        }
    }

    let too_high = config
        .cpu_affinity
        .iter()
        .any(|&c| c >= libc::CPU_SETSIZE as usize);
    if too_high {
        refused.push(refuse(format!(
            "cpu_affinity {:?}: CPU number too high",
            config.cpu_affinity
        )));
    } else if !config.cpu_affinity.is_empty() {
        // SAFETY: `set` is a zeroed cpu_set_t filled with CPU_SET; the size
        // passed is its own.
        let rc = unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            for &cpu in &config.cpu_affinity {
                libc::CPU_SET(cpu, &mut set);
            }
            libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
        };
        if rc == 0 {
            force.cpu_affinity = config.cpu_affinity.clone();
        } else {
            refused.push(refuse(format!(
                "cpu_affinity {:?}: {}",
                config.cpu_affinity,
                os_error()
            )));
        }
    }

    if config.fifo_priority > 0 {
        let param = libc::sched_param {
            sched_priority: i32::from(config.fifo_priority),
        };
        // SAFETY: valid param for the calling thread.
        let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
        if rc == 0 {
            force.fifo_priority = Some(config.fifo_priority);
        } else {
            refused.push(refuse(format!(
                "SCHED_FIFO priority {}: {}",
                config.fifo_priority,
                os_error()
            )));
        }
    }

    if config.cpu_dma_latency_zero {
        let opened = std::fs::OpenOptions::new()
            .write(true)
            .open("/dev/cpu_dma_latency")
            .and_then(|mut f| f.write_all(&0i32.to_ne_bytes()).map(|()| f));
        match opened {
            Ok(file) => {
                force.cpu_dma_latency_zero = true;
                force.dma_latency = Some(file);
            }
            Err(e) => refused.push(refuse(format!("/dev/cpu_dma_latency: {e}"))),
        }
    }
    force.refused = refused;
    force
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nothing_asked_nothing_applied() {
        let f = apply(&RealtimeConfig::default());
        assert!(!f.mlockall && f.fifo_priority.is_none() && f.cpu_affinity.is_empty());
        assert!(!f.holds_dma_latency() && f.refused.is_empty());
    }

    #[test]
    fn an_impossible_affinity_is_refused_with_its_reason() {
        // CPU 1000 does not exist on any machine this runs on.
        let f = apply(&RealtimeConfig {
            cpu_affinity: vec![1000],
            ..RealtimeConfig::default()
        });
        assert!(f.cpu_affinity.is_empty());
        assert_eq!(f.refused.len(), 1);
        assert!(
            f.refused[0].contains("cpu_affinity [1000]"),
            "{:?}",
            f.refused
        );
    }
}
