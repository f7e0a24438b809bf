//! The stop flag of a sweep: raised by SIGINT and SIGTERM (ctrlc; a second one quits at once)
//! and by SIGUSR1 (Slurm's `--signal=B:USR1@120`, by signal-hook). Runs in flight checkpoint
//! at their next episode and stop.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, OnceLock};

/// The process's stop flag, its signal handlers installed on the first call.
pub fn stop_flag() -> &'static AtomicBool {
    static STOP: OnceLock<Arc<AtomicBool>> = OnceLock::new();
    STOP.get_or_init(|| {
        let stop = Arc::new(AtomicBool::new(false));
        let on_interrupt = Arc::clone(&stop);
        let _ = ctrlc::set_handler(move || {
            if on_interrupt.swap(true, Ordering::SeqCst) {
                std::process::exit(130);
            }
            eprintln!(
                "\nstopping: runs in flight checkpoint at their next episode (again to quit at once)"
            );
        });
        #[cfg(unix)]
        let _ = signal_hook::flag::register(signal_hook::consts::SIGUSR1, Arc::clone(&stop));
        stop
    })
}
