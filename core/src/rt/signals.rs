//! One owner for SIGINT and SIGTERM: `ctrlc` (with its `termination`
//! feature) sets a flag that the loops poll. The first signal asks for a
//! clean stop; a second one exits at once with status 130.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// Installs the handler and returns the stop flag. Call once per process,
/// before any iceoryx2 node exists (nodes are built with their own signal
/// handling disabled).
pub fn install() -> Result<Arc<AtomicBool>, String> {
    let stop = Arc::new(AtomicBool::new(false));
    let flag = Arc::clone(&stop);
    ctrlc::set_handler(move || {
        if flag.swap(true, Ordering::SeqCst) {
            // Second signal: the user wants out now.
            std::process::exit(130);
        }
    })
    .map_err(|e| format!("cannot install the SIGINT/SIGTERM handler: {e}"))?;
    Ok(stop)
}
