//! `nncomp relay` (cargo feature `zenoh`): copies an instance's telemetry,
//! joint states and timing events from the local iceoryx2 services to Zenoh
//! keys `nncomp/<instance>/{telemetry,joint_state,timing}`, for monitors on
//! other machines, and the other side of it: [`ZenohSource`], which
//! `nncomp record --zenoh` and `nncomp watch --zenoh` read, and
//! [`instances`] for `nncomp list --zenoh`.
//!
//! **One way only.** The relay is an iceoryx2 subscriber and a Zenoh
//! publisher, nothing else: it declares no Zenoh subscriber and no iceoryx2
//! publisher, so nothing said on the network can reach the plant's
//! `torque_command` (iceoryx2's own Zenoh tunnel mirrors services both
//! ways, docs/MONITORING.md). Torque commands are not relayed either.
//!
//! On Zenoh each sample is the bytes of its payload as docs/CONTRACT.md
//! lays it out (the same bytes as in shared memory), with the encoding
//! `application/octet-stream;nncomp::<Type>`.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use zenoh::handlers::FifoChannelHandler;
use zenoh::pubsub::Subscriber;
use zenoh::sample::Sample;
use zenoh::Wait;

use crate::recording::source::{from_payload_bytes, payload_bytes, Source};
use crate::transport::{Recorded, RecorderPorts};

/// How often the relay drains its iceoryx2 subscribers.
pub const POLL: Duration = Duration::from_millis(1);
/// The relay's default rate for the per-cycle streams, Hz of run time.
pub const DEFAULT_RATE_HZ: f64 = 100.0;
/// Samples a remote subscriber queues before Zenoh drops the oldest.
const REMOTE_QUEUE: usize = 16_384;

/// The three relayed streams' key suffixes, in `Recorded` order.
const KEYS: [&str; 3] = ["telemetry", "joint_state", "timing"];

/// `nncomp/<instance>/<stream>`.
pub fn key(instance: &str, stream: &str) -> String {
    format!("{}/{instance}/{stream}", crate::wire::SERVICE_PREFIX)
}

/// A Zenoh session: peer mode; with `endpoint`, listening on it (the relay)
/// or connecting to it (a remote monitor), and multicast scouting off so
/// that only that endpoint is used; without, Zenoh's own discovery.
pub fn session(endpoint: Option<&str>, listen: bool) -> Result<zenoh::Session, String> {
    let mut config = zenoh::Config::default();
    let set = |c: &mut zenoh::Config, key: &str, value: &str| {
        c.insert_json5(key, value)
            .map_err(|e| format!("Zenoh configuration {key} = {value}: {e}"))
    };
    set(&mut config, "mode", "\"peer\"")?;
    if let Some(endpoint) = endpoint {
        let list = serde_json::to_string(&[endpoint]).map_err(|e| e.to_string())?;
        if listen {
            set(&mut config, "listen/endpoints", &list)?;
        } else {
            set(&mut config, "connect/endpoints", &list)?;
            // Keep trying until the relay is up, rather than fail at once.
            set(&mut config, "connect/exit_on_failure", "false")?;
        }
        set(&mut config, "scouting/multicast/enabled", "false")?;
    }
    zenoh::open(config)
        .wait()
        .map_err(|e| format!("cannot open a Zenoh session on {endpoint:?}: {e}"))
}

/// What a relay sent.
#[derive(Debug, Clone, Copy, Default, serde::Serialize)]
pub struct RelayCounts {
    /// Telemetry samples put on Zenoh.
    pub telemetry: u64,
    /// Joint states put.
    pub joint_state: u64,
    /// Timing events put.
    pub timing: u64,
    /// Samples taken locally and not sent (decimated, commands, repeats).
    pub skipped: u64,
    /// Payload bytes sent.
    pub bytes: u64,
}

/// Keeps one sample per `1/rate` s of run time (`None`: all of them).
#[derive(Debug, Clone, Copy)]
struct Decimator {
    period_s: Option<f64>,
    next_s: f64,
}

impl Decimator {
    fn new(rate_hz: Option<f64>) -> Self {
        Self {
            period_s: rate_hz.map(|r| 1.0 / r),
            next_s: f64::NEG_INFINITY,
        }
    }

    fn keep(&mut self, time_s: f64) -> bool {
        let Some(period) = self.period_s else {
            return true;
        };
        if time_s + 1e-9 < self.next_s - period {
            // The run restarted: start again.
            self.next_s = f64::NEG_INFINITY;
        }
        if time_s + 1e-9 >= self.next_s {
            // The next kept sample is on the next multiple of the period.
            self.next_s = ((time_s + 1e-9) / period).floor() * period + period;
            true
        } else {
            false
        }
    }
}

/// Relays `instance` until `stop`; `rate_hz` `None` is full rate. `ready`
/// is called once the subscriptions and publishers exist.
pub fn relay(
    instance: &str,
    endpoint: Option<&str>,
    rate_hz: Option<f64>,
    stop: &AtomicBool,
    ready: impl FnOnce(),
) -> Result<RelayCounts, String> {
    let mut ports = RecorderPorts::open_as(instance, "relay").map_err(|e| e.to_string())?;
    let session = session(endpoint, true)?;
    let encoding = |ty: &str| {
        zenoh::bytes::Encoding::APPLICATION_OCTET_STREAM.with_schema(format!("nncomp::{ty}"))
    };
    let mut publishers = Vec::new();
    for (stream, ty) in KEYS.iter().zip(["Telemetry", "JointState", "TimingWindow"]) {
        publishers.push(
            session
                .declare_publisher(key(instance, stream))
                .encoding(encoding(ty))
                .wait()
                .map_err(|e| format!("Zenoh publisher on {stream}: {e}"))?,
        );
    }
    // Lets `nncomp list --zenoh` find this instance.
    let _token = session
        .liveliness()
        .declare_token(key(instance, "relay"))
        .wait()
        .map_err(|e| format!("Zenoh liveliness token: {e}"))?;
    ready();
    let mut counts = RelayCounts::default();
    let (mut telemetry_rate, mut state_rate) = (Decimator::new(rate_hz), Decimator::new(rate_hz));
    let mut last_state: Option<u64> = None;
    let mut failure = None;
    while !stop.load(Ordering::Relaxed) {
        let started = Instant::now();
        Source::drain(&mut ports, &mut |sample| {
            let index = match &sample {
                Recorded::Telemetry(t) if telemetry_rate.keep(t.time_s) => 0,
                Recorded::State(s)
                    if last_state != Some(s.sequence) && state_rate.keep(s.time_s) =>
                {
                    last_state = Some(s.sequence);
                    1
                }
                Recorded::Timing(_) => 2,
                _ => {
                    counts.skipped += 1;
                    return;
                }
            };
            let bytes = payload_bytes(&sample);
            if let Err(e) = publishers[index].put(bytes.to_vec()).wait() {
                failure.get_or_insert(format!("Zenoh put on {}: {e}", KEYS[index]));
                return;
            }
            counts.bytes += bytes.len() as u64;
            match index {
                0 => counts.telemetry += 1,
                1 => counts.joint_state += 1,
                _ => counts.timing += 1,
            }
        })?;
        if let Some(e) = failure {
            return Err(e);
        }
        std::thread::sleep(POLL.saturating_sub(started.elapsed()));
    }
    Ok(counts)
}

/// A relay's streams, received on another machine: what `nncomp record
/// --zenoh` and `nncomp watch --zenoh` read.
pub struct ZenohSource {
    subscribers: Vec<Subscriber<FifoChannelHandler<Sample>>>,
    /// Samples that were not a payload of this build (size, magic, layout).
    pub refused: u64,
    _session: zenoh::Session,
}

impl ZenohSource {
    /// Subscribes to the three keys of `instance`.
    pub fn open(instance: &str, endpoint: Option<&str>) -> Result<Self, String> {
        let session = session(endpoint, false)?;
        let mut subscribers = Vec::new();
        for stream in KEYS {
            subscribers.push(
                session
                    .declare_subscriber(key(instance, stream))
                    .with(zenoh::handlers::FifoChannel::new(REMOTE_QUEUE))
                    .wait()
                    .map_err(|e| format!("Zenoh subscriber on {stream}: {e}"))?,
            );
        }
        Ok(Self {
            subscribers,
            refused: 0,
            _session: session,
        })
    }
}

impl Source for ZenohSource {
    fn drain(&mut self, sink: &mut dyn FnMut(Recorded)) -> Result<usize, String> {
        let mut n = 0;
        for sub in &self.subscribers {
            while let Some(sample) = sub.try_recv().map_err(|e| e.to_string())? {
                match from_payload_bytes(&sample.payload().to_bytes()) {
                    Some(r) => {
                        sink(r);
                        n += 1;
                    }
                    None => self.refused += 1,
                }
            }
        }
        Ok(n)
    }
}

/// The instances whose relay is visible from here (their liveliness
/// tokens), sorted.
pub fn instances(endpoint: Option<&str>, wait: Duration) -> Result<Vec<String>, String> {
    let session = session(endpoint, false)?;
    // Give the session time to reach the relay before asking.
    std::thread::sleep(wait);
    let replies = session
        .liveliness()
        .get(key("*", "relay"))
        .timeout(wait.max(Duration::from_millis(500)))
        .wait()
        .map_err(|e| format!("Zenoh liveliness query: {e}"))?;
    let mut names = Vec::new();
    while let Ok(reply) = replies.recv() {
        if let Ok(sample) = reply.result() {
            let k = sample.key_expr().as_str();
            if let Some(name) = k.split('/').nth(1) {
                names.push(name.to_owned());
            }
        }
    }
    names.sort();
    names.dedup();
    Ok(names)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_decimator_keeps_one_sample_per_period_of_run_time() {
        let mut d = Decimator::new(Some(100.0));
        let kept: Vec<u64> = (0..1000u64).filter(|k| d.keep(*k as f64 * 1e-3)).collect();
        assert_eq!(kept.len(), 100);
        assert!(
            kept.iter().enumerate().all(|(i, k)| *k == 10 * i as u64),
            "{kept:?}"
        );
        let mut all = Decimator::new(None);
        assert!((0..10).all(|k| all.keep(f64::from(k) * 1e-3)));
        // A restart (time back to 0) is kept at once.
        assert!(d.keep(0.0));
    }
}
