//! Ctrl-C (SIGINT) and SIGTERM for the commands that train: the first sets a flag that the
//! trainer reads after each update (`learn::train::TrainConfig::stop`), so the run ends saving the
//! model as it stands; a second one quits at once, as a shell user expects of a second Ctrl-C.
//! Slurm's SIGTERM at a job's time limit is the first of these.

use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// The exit code of a command stopped by a signal before its work was done (128 + SIGINT).
pub const STOPPED: u8 = 130;

/// A flag set by the first SIGINT or SIGTERM of this process; the second exits with
/// [`STOPPED`]. If the handlers cannot be installed the flag is never set and the signals keep
/// their default (the process ends at once), which is what they did before.
pub fn stop_flag() -> Arc<AtomicBool> {
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        // The order matters: the shutdown check runs before this signal sets the flag, so it
        // only fires when the flag was set by an earlier one.
        let _ = signal_hook::flag::register_conditional_shutdown(
            sig,
            STOPPED as i32,
            Arc::clone(&stop),
        )
        .and_then(|_| signal_hook::flag::register(sig, Arc::clone(&stop)));
    }
    stop
}
