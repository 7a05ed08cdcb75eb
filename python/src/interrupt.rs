//! Long calls that Ctrl-C stops: the work runs on a thread of its own, while the calling thread
//! waits with the interpreter lock released and checks for signals every 50 ms. On a signal the
//! work is told to stop (its runs end, none starts) and the call raises what the signal raised,
//! `KeyboardInterrupt` for Ctrl-C, at once.

use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Condvar, Mutex, PoisonError};
use std::time::Duration;

/// How often the waiting thread checks for signals.
const POLL: Duration = Duration::from_millis(50);

/// Runs `work(stop)` so that a signal stops it: `work` should return soon after `stop` is set.
pub fn interruptible<T: Send>(
    py: Python<'_>,
    work: impl FnOnce(&AtomicBool) -> PyResult<T> + Send,
) -> PyResult<T> {
    let stop = AtomicBool::new(false);
    let done: (Mutex<Option<PyResult<T>>>, Condvar) = (Mutex::new(None), Condvar::new());
    std::thread::scope(|scope| {
        let worker = scope.spawn(|| {
            let result = work(&stop);
            *done.0.lock().unwrap_or_else(PoisonError::into_inner) = Some(result);
            done.1.notify_all();
        });
        loop {
            let got = py.detach(|| {
                let slot = done.0.lock().unwrap_or_else(PoisonError::into_inner);
                let (mut slot, _) = (done.1)
                    .wait_timeout_while(slot, POLL, |r| r.is_none())
                    .unwrap_or_else(PoisonError::into_inner);
                slot.take()
            });
            if let Some(result) = got {
                return result;
            }
            if worker.is_finished() {
                // Finished between the wait and now, or ended without a result.
                let mut slot = done.0.lock().unwrap_or_else(PoisonError::into_inner);
                if let Some(result) = slot.take() {
                    return result;
                }
                return Err(PyRuntimeError::new_err(
                    "the computation ended without a result (it panicked)",
                ));
            }
            if let Err(signal) = py.check_signals() {
                stop.store(true, Ordering::Relaxed);
                // The runs under way end; the scope waits for them, not for the rest.
                return Err(signal);
            }
        }
    })
}
