//! Realtime scheduling of the calling thread: `SCHED_FIFO`, CPU pinning, locked memory.
//! Each returns why it failed, so that the caller warns and goes on.

/// Moves the calling thread to `SCHED_FIFO` at `priority` (1-99) so that a busy machine does
/// not preempt the realtime loop. Needs `CAP_SYS_NICE` (root, or an rtprio limit); the error
/// says why it failed so the caller can warn and go on with normal scheduling.
pub fn use_realtime_scheduling(priority: u8) -> Result<(), String> {
    use thread_priority::unix::{
        RealtimeThreadSchedulePolicy, ThreadSchedulePolicy, set_thread_priority_and_policy,
        thread_native_id,
    };
    use thread_priority::{ThreadPriority, ThreadPriorityValue};
    let value = ThreadPriorityValue::try_from(priority.min(99)).map_err(|e| e.to_string())?;
    set_thread_priority_and_policy(
        thread_native_id(),
        ThreadPriority::Crossplatform(value),
        ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo),
    )
    .map_err(|e| format!("{e:?}"))
}

/// Pins the calling thread to `cpu`.
pub fn pin_to_cpu(cpu: usize) -> Result<(), String> {
    let mut set = nix::sched::CpuSet::new();
    set.set(cpu).map_err(|e| e.to_string())?;
    nix::sched::sched_setaffinity(nix::unistd::Pid::from_raw(0), &set).map_err(|e| e.to_string())
}

/// Locks every page the process has and will have (`mlockall(MCL_CURRENT | MCL_FUTURE)`), so
/// that no page fault delays a tick. Needs `CAP_IPC_LOCK` or a large enough `RLIMIT_MEMLOCK`.
pub fn lock_memory() -> Result<(), String> {
    use nix::sys::mman::{MlockAllFlags, mlockall};
    mlockall(MlockAllFlags::MCL_CURRENT | MlockAllFlags::MCL_FUTURE).map_err(|e| e.to_string())
}
