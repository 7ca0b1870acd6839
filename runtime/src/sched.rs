//! Realtime scheduling of the calling thread.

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
