//! Real-time machinery: the monotonic clock and absolute-deadline sleep,
//! timing statistics, and the signal flag the daemons share.

pub mod clock;
pub mod deadline;
pub mod process;
pub mod signals;
pub mod stats;
