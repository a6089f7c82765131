//! SIGINT and SIGTERM during a render: the first signal asks the render to stop after the
//! iteration in flight, so the outputs of the completed iterations are written (marked as
//! interrupted) and the CLI exits with 130; a second signal exits at once with 130, leaving
//! existing outputs untouched (temporaries of an unfinished write are swept by the next
//! write, see [`crate::output`]).
//!
//! The flag is process-wide (a signal is too); [`install`] is called by the CLI only, so a
//! library user's renders never see it set unless they call [`request`].

use std::sync::Arc;
use std::sync::OnceLock;
use std::sync::atomic::{AtomicBool, Ordering};

/// The exit status of an interrupted render (128 + SIGINT, also used for SIGTERM).
pub const EXIT_INTERRUPTED: u8 = 130;

fn flag() -> &'static Arc<AtomicBool> {
    static FLAG: OnceLock<Arc<AtomicBool>> = OnceLock::new();
    FLAG.get_or_init(|| Arc::new(AtomicBool::new(false)))
}

/// A signal handler could not be registered.
#[derive(Debug, thiserror::Error)]
#[error("installing the signal handler: {0}")]
pub struct SignalError(#[source] pub std::io::Error);

/// Installs the handlers for SIGINT and SIGTERM (Unix; elsewhere only SIGINT through the
/// same crate).
///
/// # Errors
/// A [`SignalError`] if a handler cannot be registered.
pub fn install() -> Result<(), SignalError> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    for sig in [SIGINT, SIGTERM] {
        // Order matters: the conditional shutdown sees the flag before this signal sets
        // it, so it fires on the second signal only.
        signal_hook::flag::register_conditional_shutdown(
            sig,
            i32::from(EXIT_INTERRUPTED),
            Arc::clone(flag()),
        )
        .map_err(SignalError)?;
        signal_hook::flag::register(sig, Arc::clone(flag())).map_err(SignalError)?;
    }
    Ok(())
}

/// Whether a stop was asked for.
pub fn requested() -> bool {
    flag().load(Ordering::Relaxed)
}

/// Asks the current render to stop after its iteration in flight (what the first signal
/// does).
pub fn request() {
    flag().store(true, Ordering::Relaxed);
}
