//! A background job whose end is polled, not awaited: the daemons start one (a stiffness
//! table, a healthy reference) and keep publishing or reading frames meanwhile. A job
//! that fails or panics is reported as a [`WorkerError`]; the daemon stays up.

use std::thread::JoinHandle;

/// How a job ended without a result.
#[derive(Debug, thiserror::Error)]
pub enum WorkerError<E> {
    /// The job returned an error.
    #[error("{0}")]
    Failed(E),
    /// The job panicked (the message, when it was a string).
    #[error("the worker panicked: {0}")]
    Panicked(String),
}

/// One job on its own thread.
#[derive(Debug)]
pub struct Worker<T, E> {
    what: String,
    handle: JoinHandle<Result<T, E>>,
}

impl<T: Send + 'static, E: Send + 'static> Worker<T, E> {
    /// Starts `job` on a thread named after `what`.
    pub fn spawn(
        what: impl Into<String>,
        job: impl FnOnce() -> Result<T, E> + Send + 'static,
    ) -> std::io::Result<Self> {
        let what = what.into();
        let handle = std::thread::Builder::new()
            .name(what.chars().take(15).collect())
            .spawn(move || {
                // A daemon pinned for a latency bench spins on its core; the job runs
                // on the others.
                super::unpin_current_thread();
                job()
            })?;
        Ok(Self { what, handle })
    }

    /// What the job does (for logs).
    pub fn what(&self) -> &str {
        &self.what
    }

    /// True once the job has returned or panicked.
    pub fn is_finished(&self) -> bool {
        self.handle.is_finished()
    }

    /// Waits for the job (immediate once [`Worker::is_finished`]).
    pub fn join(self) -> Result<T, WorkerError<E>> {
        match self.handle.join() {
            Ok(Ok(v)) => Ok(v),
            Ok(Err(e)) => Err(WorkerError::Failed(e)),
            Err(payload) => Err(WorkerError::Panicked(panic_message(payload.as_ref()))),
        }
    }
}

/// Takes the result of `slot`'s job if it has finished; leaves a running job in place.
pub fn take_finished<T: Send + 'static, E: Send + 'static>(
    slot: &mut Option<Worker<T, E>>,
) -> Option<Result<T, WorkerError<E>>> {
    slot.take_if(|w| w.is_finished()).map(Worker::join)
}

/// The text of a panic payload (`&str` or `String`), else a placeholder.
pub fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "(no message)".into()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::{Duration, Instant};

    fn finish<T: Send + 'static, E: Send + 'static>(w: Worker<T, E>) -> Result<T, WorkerError<E>> {
        let mut slot = Some(w);
        let t0 = Instant::now();
        loop {
            if let Some(r) = take_finished(&mut slot) {
                return r;
            }
            assert!(t0.elapsed() < Duration::from_secs(10), "worker hangs");
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    #[test]
    fn a_result_an_error_and_a_panic_are_all_reported() {
        let ok = Worker::<u32, String>::spawn("ok", || Ok(7)).unwrap();
        assert_eq!(finish(ok).unwrap(), 7);
        let err = Worker::<u32, String>::spawn("err", || Err("bad table".into())).unwrap();
        assert!(matches!(finish(err), Err(WorkerError::Failed(e)) if e == "bad table"));
        let boom = Worker::<u32, String>::spawn("boom", || panic!("index out of range")).unwrap();
        match finish(boom) {
            Err(WorkerError::Panicked(m)) => assert!(m.contains("index out of range"), "{m}"),
            other => panic!("expected a panic report, got {other:?}"),
        }
    }

    #[test]
    fn a_running_job_stays_in_its_slot() {
        let (tx, rx) = std::sync::mpsc::channel::<()>();
        let mut slot = Some(
            Worker::<(), String>::spawn("wait", move || rx.recv().map_err(|e| e.to_string()))
                .unwrap(),
        );
        assert!(take_finished(&mut slot).is_none());
        assert!(slot.is_some());
        tx.send(()).unwrap();
        let w = slot.take().unwrap();
        assert!(finish(w).is_ok());
    }
}
