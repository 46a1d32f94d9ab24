//! Background scheduling: work that must never delay a frame.
//!
//! On Linux, background threads go into the `SCHED_IDLE` class: they run only on a core
//! no ordinary thread wants, and an ordinary thread that wakes up preempts them at once. A
//! nice value alone is not enough: the scheduler lets the running thread finish its slice
//! (a few milliseconds) before a waking one gets the core, and on a 2-core machine that
//! showed as 3–5 ms frames while an analysis ran. Linux keeps the policy per thread, so the
//! rest of the process is left alone. Elsewhere these functions do nothing.

/// Moves the calling thread to background priority for good (analysis pool threads).
pub(crate) fn lower_thread_priority() {
    let _ = set_policy(SCHED_IDLE);
}

/// Runs `work` on the calling thread at background priority, then restores the thread's
/// previous policy (also on unwind). For one-off jobs on Bevy's task pools, whose threads
/// other tasks share.
pub(crate) fn at_background_priority<T>(work: impl FnOnce() -> T) -> T {
    struct Restore(Option<i32>);
    impl Drop for Restore {
        fn drop(&mut self) {
            if let Some(policy) = self.0 {
                let _ = set_policy(policy);
            }
        }
    }
    let previous = current_policy();
    let _restore = Restore(previous.filter(|_| set_policy(SCHED_IDLE)));
    work()
}

const SCHED_IDLE: i32 = 5;

#[cfg(target_os = "linux")]
mod sys {
    #[repr(C)]
    pub struct SchedParam {
        pub sched_priority: i32,
    }
    unsafe extern "C" {
        pub fn sched_setscheduler(pid: i32, policy: i32, param: *const SchedParam) -> i32;
        pub fn sched_getscheduler(pid: i32) -> i32;
    }
}

/// Sets the calling thread's policy (static priority 0); whether it took effect. A failure
/// (e.g. a sandbox forbidding it) leaves the policy as it was, which is harmless.
fn set_policy(policy: i32) -> bool {
    #[cfg(target_os = "linux")]
    {
        let param = sys::SchedParam { sched_priority: 0 };
        // SAFETY: `param` outlives the call, which only reads it; pid 0 names the calling
        // thread.
        unsafe { sys::sched_setscheduler(0, policy, &param) == 0 }
    }
    #[cfg(not(target_os = "linux"))]
    {
        let _ = policy;
        false
    }
}

/// The calling thread's policy, if it can be read and is one that `set_policy` can
/// restore (a real-time policy would need its priority too, so it is left alone).
fn current_policy() -> Option<i32> {
    #[cfg(target_os = "linux")]
    {
        const SCHED_OTHER: i32 = 0;
        const SCHED_BATCH: i32 = 3;
        // SAFETY: takes and returns plain integers; pid 0 names the calling thread.
        let policy = unsafe { sys::sched_getscheduler(0) };
        matches!(policy, SCHED_OTHER | SCHED_BATCH).then_some(policy)
    }
    #[cfg(not(target_os = "linux"))]
    {
        None
    }
}

#[cfg(all(test, target_os = "linux"))]
mod tests {
    use super::*;

    #[test]
    fn background_priority_is_scoped_to_the_work() {
        std::thread::spawn(|| {
            let before = current_policy();
            let inside = at_background_priority(|| unsafe { sys::sched_getscheduler(0) });
            assert_eq!(inside, SCHED_IDLE);
            assert_eq!(current_policy(), before);
        })
        .join()
        .unwrap();
    }

    #[test]
    fn lowered_threads_stay_idle_class() {
        let policy = std::thread::spawn(|| {
            lower_thread_priority();
            unsafe { sys::sched_getscheduler(0) }
        })
        .join()
        .unwrap();
        assert_eq!(policy, SCHED_IDLE);
    }
}
