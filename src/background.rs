//! Background scheduling: work that must never delay a frame.
//!
//! On Linux, background threads go into the `SCHED_IDLE` class: they run only on a core
//! no ordinary thread wants, and an ordinary thread that wakes up preempts them at once. A
//! nice value alone is not enough: the scheduler lets the running thread finish its slice
//! (a few milliseconds) before a waking one gets the core, and on a 2-core machine that
//! showed as 3–5 ms frames while an analysis ran. Linux keeps the policy per thread, so the
//! rest of the process is left alone. Elsewhere the priority functions do nothing.
//!
//! Short one-off jobs (building a default tone volume) go to [`BackgroundJob::spawn`]: one
//! long-lived worker thread, started with the plugin, that is in `SCHED_IDLE` before it
//! receives anything. Spawning them on Bevy's async compute pool instead woke a
//! normal-priority thread that took the main thread's core for the whole 2–5 ms build.

use std::sync::mpsc::{self, Receiver, Sender, TryRecvError};
use std::sync::{Mutex, OnceLock};

type Job = Box<dyn FnOnce() + Send>;

/// The worker's job queue; `None` when no thread could be started (jobs then run inline).
fn worker() -> Option<&'static Sender<Job>> {
    static WORKER: OnceLock<Option<Sender<Job>>> = OnceLock::new();
    WORKER
        .get_or_init(|| {
            let (sender, jobs) = mpsc::channel::<Job>();
            std::thread::Builder::new()
                .name("xtoon-background".into())
                .spawn(move || {
                    lower_thread_priority();
                    for job in jobs {
                        job();
                    }
                })
                .ok()
                .map(|_| sender)
        })
        .as_ref()
}

/// Starts the worker thread now (the plugin does this while building the app), so that
/// no frame pays for creating it.
pub(crate) fn start_worker() {
    let _ = worker();
}

/// A job's result, polled each frame.
pub(crate) struct BackgroundJob<T> {
    /// In a mutex only so that jobs can live in resources (`Receiver` is not `Sync`).
    result: Mutex<Receiver<std::thread::Result<T>>>,
}

/// What [`BackgroundJob::poll`] found.
pub(crate) enum JobPoll<T> {
    Pending,
    Done(T),
    /// The job panicked (or its thread is gone); the payload is dropped.
    Failed,
}

impl<T: Send + 'static> BackgroundJob<T> {
    /// Queues `work` on the background worker.
    pub(crate) fn spawn(work: impl FnOnce() -> T + Send + 'static) -> Self {
        let (job, this) = Self::wrap(work);
        match worker() {
            Some(queue) => {
                if let Err(mpsc::SendError(job)) = queue.send(job) {
                    job();
                }
            }
            None => job(),
        }
        this
    }

    /// Queues `work` on `pool` (rayon's global pool for `None`) without waiting: unlike
    /// `install` from a Bevy task, no thread outside the pool is woken.
    pub(crate) fn spawn_on(
        pool: Option<&rayon::ThreadPool>,
        work: impl FnOnce() -> T + Send + 'static,
    ) -> Self {
        let (job, this) = Self::wrap(work);
        match pool {
            Some(pool) => pool.spawn(job),
            None => rayon::spawn(job),
        }
        this
    }

    /// `work` as a job that reports its result (or its panic, which rayon would otherwise
    /// turn into an abort) to the returned handle.
    fn wrap(work: impl FnOnce() -> T + Send + 'static) -> (Job, Self) {
        let (sender, result) = mpsc::sync_channel(1);
        let job: Job = Box::new(move || {
            let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(work));
            let _ = sender.send(outcome);
        });
        let this = BackgroundJob {
            result: Mutex::new(result),
        };
        (job, this)
    }

    /// The result, once there is one.
    pub(crate) fn poll(&self) -> JobPoll<T> {
        let Ok(result) = self.result.lock() else {
            return JobPoll::Failed;
        };
        match result.try_recv() {
            Ok(Ok(value)) => JobPoll::Done(value),
            Ok(Err(_)) | Err(TryRecvError::Disconnected) => JobPoll::Failed,
            Err(TryRecvError::Empty) => JobPoll::Pending,
        }
    }
}

/// Moves the calling thread to background priority for good (analysis pool threads).
pub(crate) fn lower_thread_priority() {
    let _ = set_policy(SCHED_IDLE);
}

/// Sets the calling thread's policy (static priority 0); whether it took effect. A failure
/// (e.g. a sandbox forbidding it) leaves the policy as it was, which is harmless.
#[cfg(target_os = "linux")]
fn set_policy(policy: libc::c_int) -> bool {
    let param = libc::sched_param { sched_priority: 0 };
    // SAFETY: `param` outlives the call, which only reads it; pid 0 names the calling
    // thread.
    unsafe { libc::sched_setscheduler(0, policy, &param) == 0 }
}

#[cfg(not(target_os = "linux"))]
fn set_policy(_policy: i32) -> bool {
    false
}

#[cfg(target_os = "linux")]
const SCHED_IDLE: libc::c_int = libc::SCHED_IDLE;
#[cfg(not(target_os = "linux"))]
const SCHED_IDLE: i32 = 0;

#[cfg(test)]
mod tests {
    use super::*;

    #[cfg(target_os = "linux")]
    #[test]
    fn lowered_threads_are_idle_class() {
        let policy = std::thread::spawn(|| {
            lower_thread_priority();
            // SAFETY: takes and returns plain integers; pid 0 names the calling thread.
            unsafe { libc::sched_getscheduler(0) }
        })
        .join()
        .unwrap();
        assert_eq!(policy, SCHED_IDLE);
    }

    fn wait<T: Send + 'static>(job: &BackgroundJob<T>) -> JobPoll<T> {
        for _ in 0..2000 {
            match job.poll() {
                JobPoll::Pending => std::thread::sleep(std::time::Duration::from_millis(1)),
                other => return other,
            }
        }
        JobPoll::Pending
    }

    #[test]
    fn jobs_run_off_the_calling_thread_and_report_panics() {
        let caller = std::thread::current().id();
        let job = BackgroundJob::spawn(move || std::thread::current().id() != caller);
        assert!(matches!(wait(&job), JobPoll::Done(true)));
        let job = BackgroundJob::spawn(|| -> u8 { panic!("a job that fails") });
        assert!(matches!(wait(&job), JobPoll::Failed));
        // The worker survives a panicking job.
        let job = BackgroundJob::spawn(|| 7);
        assert!(matches!(wait(&job), JobPoll::Done(7)));
    }

    #[cfg(target_os = "linux")]
    #[test]
    fn the_worker_runs_in_the_idle_class() {
        // SAFETY: takes and returns plain integers; pid 0 names the calling thread.
        let job = BackgroundJob::spawn(|| unsafe { libc::sched_getscheduler(0) });
        assert!(matches!(wait(&job), JobPoll::Done(SCHED_IDLE)));
    }
}
