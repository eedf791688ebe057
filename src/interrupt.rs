//! SIGINT and SIGTERM stop a run cleanly: the step loop checks a flag every few hundred steps,
//! the recorders are closed and the process exits with 128 + the signal number (130, 143).

use std::sync::Arc;
use std::sync::atomic::AtomicUsize;

/// Install handlers for SIGINT and SIGTERM; the returned flag holds the signal number once one
/// arrived (0 before).
pub fn install() -> std::io::Result<Arc<AtomicUsize>> {
    let flag = Arc::new(AtomicUsize::new(0));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register_usize(sig, Arc::clone(&flag), sig as usize)?;
    }
    Ok(flag)
}
