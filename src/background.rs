//! Background scheduling: work that must never delay a frame.
//!
//! On Linux, background threads go into the `SCHED_IDLE` class: they run only on a core
//! no ordinary thread wants, and an ordinary thread that wakes up preempts them at once. A
//! nice value alone is not enough: the scheduler lets the running thread finish its slice
//! (a few milliseconds) before a waking one gets the core, and on a 2-core machine that
//! showed as 3–5 ms frames while an analysis ran. Linux keeps the policy per thread, so the
//! rest of the process is left alone.
//!
//! Elsewhere (Windows, macOS, other Unixes), and on a Linux that refuses `SCHED_IDLE`
//! (a sandbox, a container's seccomp profile), the thread gets the lowest priority the
//! `thread-priority` crate can set for its current policy: Windows'
//! `THREAD_PRIORITY_LOWEST`, the minimum `SCHED_OTHER` priority on macOS, nice 19 on
//! Linux. Where that is refused too, the thread keeps its priority and one warning is
//! logged; nothing fails. On wasm32 there are no threads to lower.
//!
//! Short one-off jobs (building a default tone volume) go to [`BackgroundJob::spawn`]: one
//! long-lived worker thread, started with the plugin, that is at background priority
//! before it receives anything. Spawning them on Bevy's async compute pool instead woke a
//! normal-priority thread that took the main thread's core for the whole 2–5 ms build.
//! Where no thread can be started (wasm32 without threads), jobs run inline.

use std::sync::atomic::{AtomicU8, Ordering};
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
                    let _ = lower_thread_priority();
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
    /// A job that runs on the calling thread when [`BackgroundJob::run_deferred`] says so
    /// (the thread-free analysis); `None` once it ran, or for jobs queued elsewhere.
    deferred: Mutex<Option<Job>>,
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

    /// Queues `work` on Bevy's `AsyncComputeTaskPool` (which must exist: the caller checks
    /// with `AsyncComputeTaskPool::try_get`), detached: the handle reports the result.
    pub(crate) fn spawn_async_compute(work: impl FnOnce() -> T + Send + 'static) -> Self {
        let (job, this) = Self::wrap(work);
        bevy::tasks::AsyncComputeTaskPool::get()
            .spawn(async move { job() })
            .detach();
        this
    }

    /// Runs `work` now, on the calling thread (a panic is caught and reported as
    /// [`JobPoll::Failed`], like the queued jobs').
    pub(crate) fn inline(work: impl FnOnce() -> T + Send + 'static) -> Self {
        let (job, this) = Self::wrap(work);
        job();
        this
    }

    /// Keeps `work` until [`BackgroundJob::run_deferred`] runs it on the calling thread;
    /// until then it is [`JobPoll::Pending`].
    pub(crate) fn deferred(work: impl FnOnce() -> T + Send + 'static) -> Self {
        let (job, mut this) = Self::wrap(work);
        this.deferred = Mutex::new(Some(job));
        this
    }

    /// Whether the job is deferred and has not run yet.
    pub(crate) fn is_deferred(&self) -> bool {
        self.deferred
            .lock()
            .is_ok_and(|deferred| deferred.is_some())
    }

    /// Runs a deferred job now, on the calling thread; whether there was one to run.
    pub(crate) fn run_deferred(&self) -> bool {
        let job = self
            .deferred
            .lock()
            .ok()
            .and_then(|mut deferred| deferred.take());
        match job {
            Some(job) => {
                job();
                true
            }
            None => false,
        }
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
            deferred: Mutex::new(None),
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

/// What [`lower_thread_priority`] achieved for the calling thread.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(
    not(target_os = "linux"),
    allow(
        dead_code,
        reason = "`IdleClass` is produced on Linux only, `Lowest` never on wasm32"
    )
)]
pub(crate) enum Lowered {
    /// Linux's `SCHED_IDLE` class.
    IdleClass,
    /// The lowest priority of the thread's current policy (`thread-priority`'s
    /// `ThreadPriority::Min`: nice 19 on Linux, `THREAD_PRIORITY_LOWEST` on Windows, the
    /// policy's minimum on macOS).
    Lowest,
    /// Refused (or no threads on this target): the thread keeps its priority.
    Unchanged,
}

/// The last outcome of [`lower_thread_priority`] in this process, for logging once.
static LAST_OUTCOME: AtomicU8 = AtomicU8::new(u8::MAX);

/// Moves the calling thread to background priority for good (analysis pool threads, the
/// background worker). Never fails: a refusal is logged once per kind of outcome and the
/// thread runs on at its priority.
pub(crate) fn lower_thread_priority() -> Lowered {
    #[cfg(target_os = "linux")]
    if set_policy(SCHED_IDLE) {
        return Lowered::IdleClass;
    }
    let outcome = match lower_to_minimum() {
        Ok(()) => Lowered::Lowest,
        Err(error) => {
            report_once(Lowered::Unchanged, || {
                bevy::log::warn!(
                    "bevy_xtoon: the operating system refused a lower priority for background \
                     threads ({error}); they run at normal priority, so while an analysis runs \
                     a frame may wait for a core"
                );
            });
            return Lowered::Unchanged;
        }
    };
    if cfg!(target_os = "linux") {
        report_once(outcome, || {
            bevy::log::info!(
                "bevy_xtoon: SCHED_IDLE was refused; background threads run at nice 19 instead"
            );
        });
    }
    outcome
}

/// Runs `log` the first time `outcome` is seen in this process.
fn report_once(outcome: Lowered, log: impl FnOnce()) {
    if LAST_OUTCOME.swap(outcome as u8, Ordering::Relaxed) != outcome as u8 {
        log();
    }
}

/// The lowest priority of the calling thread's current policy, through `thread-priority`.
#[cfg(not(target_arch = "wasm32"))]
fn lower_to_minimum() -> Result<(), String> {
    thread_priority::set_current_thread_priority(thread_priority::ThreadPriority::Min)
        .map_err(|error| error.to_string())
}

#[cfg(target_arch = "wasm32")]
fn lower_to_minimum() -> Result<(), String> {
    Err("no thread priorities on wasm32".to_owned())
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

#[cfg(target_os = "linux")]
const SCHED_IDLE: libc::c_int = libc::SCHED_IDLE;

#[cfg(test)]
mod tests {
    use super::*;

    #[cfg(target_os = "linux")]
    #[test]
    fn lowered_threads_are_idle_class() {
        let (outcome, policy) = std::thread::spawn(|| {
            let outcome = lower_thread_priority();
            // SAFETY: takes and returns plain integers; pid 0 names the calling thread.
            (outcome, unsafe { libc::sched_getscheduler(0) })
        })
        .join()
        .unwrap();
        assert_eq!(outcome, Lowered::IdleClass);
        assert_eq!(policy, SCHED_IDLE);
    }

    /// The path Windows and macOS take (and Linux where `SCHED_IDLE` is refused): on Linux
    /// `ThreadPriority::Min` under `SCHED_OTHER` is nice 19, for the calling thread only.
    #[cfg(target_os = "linux")]
    #[test]
    fn the_portable_fallback_lowers_only_the_calling_thread() {
        // SAFETY (all three calls): plain integers; on Linux `who = 0` names the calling
        // thread.
        let before = unsafe { libc::getpriority(libc::PRIO_PROCESS, 0) };
        let (lowered, nice) = std::thread::spawn(|| {
            let lowered = lower_to_minimum();
            (lowered, unsafe { libc::getpriority(libc::PRIO_PROCESS, 0) })
        })
        .join()
        .unwrap();
        assert_eq!(lowered, Ok(()));
        assert_eq!(nice, 19);
        assert_eq!(unsafe { libc::getpriority(libc::PRIO_PROCESS, 0) }, before);
    }

    #[test]
    fn deferred_jobs_run_only_when_asked_on_the_calling_thread() {
        let caller = std::thread::current().id();
        let job = BackgroundJob::deferred(move || std::thread::current().id() == caller);
        assert!(job.is_deferred());
        assert!(matches!(job.poll(), JobPoll::Pending));
        assert!(job.run_deferred());
        assert!(!job.is_deferred());
        assert!(!job.run_deferred());
        assert!(matches!(job.poll(), JobPoll::Done(true)));
        let job = BackgroundJob::inline(|| -> u8 { panic!("an inline job that fails") });
        assert!(matches!(job.poll(), JobPoll::Failed));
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
