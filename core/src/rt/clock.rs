//! `CLOCK_MONOTONIC` in nanoseconds and sleeping until an absolute deadline
//! (`clock_nanosleep` with `TIMER_ABSTIME`), behind a trait so that the
//! loops' accounting can be driven by a fake clock in tests.

/// A monotonic clock with absolute-deadline sleep.
pub trait Clock {
    /// Now, in ns since an arbitrary fixed origin.
    fn now_ns(&self) -> u64;
    /// Sleeps until `deadline_ns` (returns at once if it has passed).
    fn sleep_until_ns(&self, deadline_ns: u64);
}

/// The system's `CLOCK_MONOTONIC`. The same clock stamps the wire payloads,
/// so stamps of two processes on one machine compare directly.
#[derive(Debug, Clone, Copy, Default)]
pub struct MonotonicClock;

/// `CLOCK_MONOTONIC` now, in ns.
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid out-pointer; CLOCK_MONOTONIC always exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

impl Clock for MonotonicClock {
    fn now_ns(&self) -> u64 {
        monotonic_ns()
    }

    fn sleep_until_ns(&self, deadline_ns: u64) {
        let ts = libc::timespec {
            tv_sec: (deadline_ns / 1_000_000_000) as libc::time_t,
            tv_nsec: (deadline_ns % 1_000_000_000) as libc::c_long,
        };
        loop {
            // SAFETY: `ts` is valid; a null remainder is allowed with TIMER_ABSTIME.
            let rc = unsafe {
                libc::clock_nanosleep(
                    libc::CLOCK_MONOTONIC,
                    libc::TIMER_ABSTIME,
                    &ts,
                    std::ptr::null_mut(),
                )
            };
            // Interrupted by a signal: sleep again until the same deadline.
            if rc != libc::EINTR {
                break;
            }
        }
    }
}

/// How long a waiting daemon spins (polling) before it sleeps or blocks:
/// long enough to catch a lockstep peer's answer without a wake-up, short
/// enough to leave the CPU to others (and never a long spin under
/// SCHED_FIFO, whose throttling freezes a spinning task).
pub const SPIN_NS: u64 = 50_000;

/// How often a waiting loop looks again after its initial spin, ns.
pub const POLL_INTERVAL_NS: u64 = 100_000;

/// Waits for `ready()` to return true: polls for `spin_ns`, then sleeps
/// [`POLL_INTERVAL_NS`] at a time on `CLOCK_MONOTONIC` and polls again,
/// until `deadline_ns`. Returns whether `ready()` became true. A bounded
/// spin, so it is safe under SCHED_FIFO; the sleep granularity is the
/// machine's wake-up latency (tens of us), unlike iceoryx2's timed waits.
pub fn poll_until(spin_ns: u64, deadline_ns: u64, mut ready: impl FnMut() -> bool) -> bool {
    let clock = MonotonicClock;
    let start = clock.now_ns();
    loop {
        if ready() {
            return true;
        }
        let now = clock.now_ns();
        if now >= deadline_ns {
            return false;
        }
        if now.saturating_sub(start) < spin_ns {
            std::hint::spin_loop();
        } else {
            clock.sleep_until_ns((now + POLL_INTERVAL_NS).min(deadline_ns));
        }
    }
}
