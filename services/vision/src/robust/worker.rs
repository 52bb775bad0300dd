//! The second colour pass on a thread of its own.
//!
//! The two passes of [`RobustDetector`](super::RobustDetector) share nothing
//! but read-only inputs (the frame's block sums, the parameters, the hint), so they can
//! run side by side. A pool such as rayon's queues every job on a heap
//! block, which breaks the detector's rule of no allocation per frame; this
//! is the one-job version: one long-lived thread, a one-slot channel each
//! way (preallocated), and a caller that always waits for the job before
//! its borrows end.
//!
//! Rules:
//! - [`PassWorker::join`] sends the job, runs the caller's closure, then
//!   waits for the worker's result. It waits even when the caller's closure
//!   panics (a guard waits on unwinding), so the worker never outlives the
//!   borrows it was lent.
//! - A panic in the worker is caught there and re-raised in the caller.
//! - If the worker is gone (it never is, short of a bug), the job runs on
//!   the caller's thread.

use std::panic::{self, AssertUnwindSafe};
use std::thread::JoinHandle;

use crossbeam::channel::{bounded, Receiver, Sender};
use pipetrack_common::StageTimings;

use super::project::{BlockSums, Projection};
use super::{Candidate, HintHalf, Pass, RobustParams};

/// What a pass returns: its best candidate and its stage times.
pub(super) type PassResult = (Option<Candidate>, StageTimings);

/// One pass to run: pointers to the caller's borrowed data (valid until the
/// caller has the result back, see the module doc) and copied small inputs.
pub(super) struct Job {
    pass: *mut Pass,
    params: *const RobustParams,
    sums: *const BlockSums,
    projection: Projection,
    other: Option<Projection>,
    hint: Option<HintHalf>,
}

// SAFETY: the pointers are only dereferenced by the worker while the caller
// is blocked in `PassWorker::join`, which holds the borrows they came from
// (`&mut Pass` exclusively; the rest shared and `Sync`).
unsafe impl Send for Job {}

impl Job {
    /// The job of running `pass` on the frame behind `sums` with
    /// `projection` (and `other`, the other pass's projection).
    pub(super) fn new(
        pass: &mut Pass,
        params: &RobustParams,
        sums: &BlockSums,
        projection: Projection,
        other: Option<Projection>,
        hint: Option<HintHalf>,
    ) -> Self {
        Job {
            pass,
            params,
            sums,
            projection,
            other,
            hint,
        }
    }

    /// Runs the job.
    ///
    /// # Safety
    /// The borrows `new` was given must still be live and not used by
    /// anyone else (the caller is waiting in `join`).
    unsafe fn run(&self) -> PassResult {
        // SAFETY: see the function's contract.
        let (pass, params, sums) = unsafe { (&mut *self.pass, &*self.params, &*self.sums) };
        pass.run(params, sums, &self.projection, self.other.as_ref(), self.hint)
    }
}

/// The worker thread and its two channels.
#[derive(Debug)]
pub(super) struct PassWorker {
    jobs: Option<Sender<Job>>,
    results: Receiver<std::thread::Result<PassResult>>,
    thread: Option<JoinHandle<()>>,
}

impl PassWorker {
    /// Starts the thread (named `robust-pass`).
    pub(super) fn start() -> std::io::Result<Self> {
        let (jobs, job_rx) = bounded::<Job>(1);
        let (result_tx, results) = bounded(1);
        let thread = std::thread::Builder::new().name("robust-pass".into()).spawn(move || {
            for job in job_rx {
                // SAFETY: the sender waits for this result before its
                // borrows end (module doc).
                let r = panic::catch_unwind(AssertUnwindSafe(|| unsafe { job.run() }));
                if result_tx.send(r).is_err() {
                    break;
                }
            }
        })?;
        Ok(PassWorker {
            jobs: Some(jobs),
            results,
            thread: Some(thread),
        })
    }

    /// Runs `job` on the worker and `here` on this thread, and returns both
    /// results once both are done.
    pub(super) fn join(&mut self, here: impl FnOnce() -> PassResult, job: Job) -> (PassResult, PassResult) {
        let sent = match &self.jobs {
            Some(tx) => tx.send(job).map_err(|e| e.into_inner()),
            None => Err(job),
        };
        if let Err(job) = sent {
            // No worker: run both here, in order.
            let a = here();
            // SAFETY: this thread holds the borrows for the whole call.
            let b = unsafe { job.run() };
            return (a, b);
        }
        let pending = Pending(&self.results, true);
        let a = here();
        let b = pending.wait();
        match b {
            Ok(b) => (a, b),
            Err(panic) => panic::resume_unwind(panic),
        }
    }
}

/// A sent job whose result has not been collected: dropping it (on
/// unwinding) waits for the worker, so the job's borrows outlive its use.
struct Pending<'a>(&'a Receiver<std::thread::Result<PassResult>>, bool);

impl Pending<'_> {
    fn wait(mut self) -> std::thread::Result<PassResult> {
        self.1 = false;
        // A closed channel means the worker thread is gone, so it holds no
        // borrow any more.
        self.0
            .recv()
            .unwrap_or_else(|_| Err(Box::new("the robust-pass worker thread exited")))
    }
}

impl Drop for Pending<'_> {
    fn drop(&mut self) {
        if self.1 {
            let _ = self.0.recv();
        }
    }
}

impl Drop for PassWorker {
    fn drop(&mut self) {
        // Closing the job channel ends the worker's loop.
        self.jobs = None;
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
