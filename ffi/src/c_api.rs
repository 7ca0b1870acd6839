//! The C API: an opaque session handle, one status enum returned by every call, the last
//! error's message per thread, and caller-owned buffers of plain structs. No panic crosses it
//! (`catch_unwind` at every entry point) and every pointer is checked for NULL.

use std::cell::RefCell;
use std::ffi::{CStr, CString, c_char};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::PathBuf;
use std::time::Duration;

use bus::wire::{LAW_VALUES, PlantStateV2};

use crate::session::{Event, FfiError, Options, Session};

/// What a call did. Every function returns one.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HilrigStatus {
    /// Done; for `hilrig_wait`: a state was written to `*state`, answer it with `hilrig_send`.
    Ok = 0,
    /// `hilrig_wait`: no state came within the timeout; wait again.
    Timeout = 1,
    /// `hilrig_wait`: the run is over (its final state was answered, or it was stopped).
    Stop = 2,
    /// A peer (the plant, or the recorder holding the run back) was lost: no more states.
    LostPeer = 3,
    /// The run failed otherwise; `hilrig_last_error` says why.
    Error = 4,
    /// An argument is NULL, out of range, or not what the session was opened for.
    InvalidArgument = 5,
    /// The library itself failed (a bug); the session must not be used again.
    Panic = 6,
}

/// A controller session (opaque).
#[derive(Debug)]
pub struct HilrigSession {
    inner: Session,
}

/// How to open a session; `hilrig_options_default` fills it with the defaults.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct HilrigOptions {
    /// The scenario file (TOML), the same the plant and the recorder run.
    pub config: *const c_char,
    /// The rig's namespace; NULL: `default`.
    pub rig_namespace: *const c_char,
    /// Names of the diagnostic values `hilrig_send` takes: the value fields the scenario's law
    /// declares, in order (the recording names them so), or none.
    pub diagnostic_names: *const *const c_char,
    pub diagnostic_count: usize,
    /// Give up if the peers have not appeared after this many seconds; 0: wait until stopped.
    pub start_timeout: f64,
    /// A peer silent this many seconds is lost; 0: the default (3 s).
    pub peer_timeout: f64,
    /// Nonzero: Ctrl-C, SIGTERM and SIGHUP stop the run; the library blocks them in the calling
    /// thread (call `hilrig_open` before starting threads) and reads them itself.
    pub handle_signals: u8,
}

/// The plant's state at a tick, as the wire type `hilrig::PlantStateV2` carries it (see
/// docs/protocol.md for every field).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct HilrigState {
    pub tick: u64,
    pub q: [f64; 2],
    pub qd: [f64; 2],
    pub qdd: [f64; 2],
    pub force: [f64; 2],
    pub disturbance: [f64; 2],
    pub q_measured: [f64; 2],
    pub qd_measured: [f64; 2],
    pub qdd_measured: [f64; 2],
    pub applied_command: u64,
    pub missed_commands: u64,
    pub late_commands: u64,
    pub published_ns: u64,
    pub scheduled_ns: u64,
    pub status: u32,
    pub watchdog: u32,
    pub statusword: [u16; 2],
    pub error_code: [u16; 2],
    pub drive_state: [u8; 2],
    pub reserved: [u8; 6],
}

/// The reference of a state: the nominal trajectory at its tick, the tracking errors of the
/// reported state, and the PD-type prescription `qdd_desired = qdd_nominal - 2 lambda
/// error_rate - lambda^2 error`, as the built-in laws compute them.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct HilrigReference {
    pub q_nominal: [f64; 2],
    pub qd_nominal: [f64; 2],
    pub qdd_nominal: [f64; 2],
    pub error: [f64; 2],
    pub error_rate: [f64; 2],
    pub qdd_desired: [f64; 2],
    /// The scenario's lambda [1/s].
    pub lambda: f64,
    /// The scenario's period [s].
    pub period: f64,
}

/// The most diagnostic values a command carries.
pub const HILRIG_MAX_DIAGNOSTICS: usize = 16;

// The header states the number; the wire holds exactly as many.
const _: () = assert!(HILRIG_MAX_DIAGNOSTICS == LAW_VALUES);

// The same fields in the same order: the C state is the wire type byte for byte, so the offsets
// of docs/protocol.md hold for it too (the struct literals below fail on a missing field).
const _: () = assert!(core::mem::size_of::<HilrigState>() == core::mem::size_of::<PlantStateV2>());
const _: () = assert!(
    core::mem::offset_of!(HilrigState, drive_state)
        == core::mem::offset_of!(PlantStateV2, drive_state)
);

/// Copies every field of one state type into the other: the two have the same fields.
macro_rules! same_fields {
    ($from:ident as $to:ident) => {
        $to {
            tick: $from.tick,
            q: $from.q,
            qd: $from.qd,
            qdd: $from.qdd,
            force: $from.force,
            disturbance: $from.disturbance,
            q_measured: $from.q_measured,
            qd_measured: $from.qd_measured,
            qdd_measured: $from.qdd_measured,
            applied_command: $from.applied_command,
            missed_commands: $from.missed_commands,
            late_commands: $from.late_commands,
            published_ns: $from.published_ns,
            scheduled_ns: $from.scheduled_ns,
            status: $from.status,
            watchdog: $from.watchdog,
            statusword: $from.statusword,
            error_code: $from.error_code,
            drive_state: $from.drive_state,
            reserved: $from.reserved,
        }
    };
}

impl From<PlantStateV2> for HilrigState {
    fn from(s: PlantStateV2) -> Self {
        same_fields!(s as HilrigState)
    }
}

impl From<&HilrigState> for PlantStateV2 {
    fn from(s: &HilrigState) -> Self {
        same_fields!(s as PlantStateV2)
    }
}

thread_local! {
    static LAST_ERROR: RefCell<CString> = RefCell::new(CString::default());
}

fn set_error(message: &str) {
    let text = CString::new(message.replace('\0', " ")).unwrap_or_default();
    LAST_ERROR.with(|e| *e.borrow_mut() = text);
}

fn fail(status: HilrigStatus, message: &str) -> HilrigStatus {
    set_error(message);
    status
}

fn from_error(e: &FfiError) -> HilrigStatus {
    let status = match e {
        FfiError::Invalid(_) => HilrigStatus::InvalidArgument,
        FfiError::LostPeer(_) => HilrigStatus::LostPeer,
        FfiError::Run(_) => HilrigStatus::Error,
    };
    fail(status, &e.to_string())
}

/// Runs `f`, turning a panic into [`HilrigStatus::Panic`] with its message.
fn guarded(f: impl FnOnce() -> HilrigStatus) -> HilrigStatus {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(status) => status,
        Err(panic) => {
            let what = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".into());
            fail(
                HilrigStatus::Panic,
                &format!("internal error in libhilrig: {what}"),
            )
        }
    }
}

/// A string argument: UTF-8, not NULL.
///
/// # Safety
/// `p` is NULL or points to a NUL-terminated string.
unsafe fn text(p: *const c_char, what: &str) -> Result<String, HilrigStatus> {
    if p.is_null() {
        return Err(fail(
            HilrigStatus::InvalidArgument,
            &format!("{what} is NULL"),
        ));
    }
    // SAFETY: not NULL, and NUL-terminated by the caller's contract.
    let s = unsafe { CStr::from_ptr(p) };
    s.to_str().map(str::to_string).map_err(|_| {
        fail(
            HilrigStatus::InvalidArgument,
            &format!("{what} is not UTF-8"),
        )
    })
}

fn seconds(x: f64, what: &str) -> Result<Option<f64>, HilrigStatus> {
    if x == 0.0 {
        Ok(None)
    } else if x.is_finite() && x > 0.0 {
        Ok(Some(x))
    } else {
        Err(fail(
            HilrigStatus::InvalidArgument,
            &format!("{what} {x}: must be 0 (the default) or a positive number of seconds"),
        ))
    }
}

/// The default options: no config (it must be set), namespace `default`, no diagnostics, no
/// start timeout, the default peer timeout, no signal handling.
#[unsafe(no_mangle)]
pub extern "C" fn hilrig_options_default() -> HilrigOptions {
    HilrigOptions {
        config: std::ptr::null(),
        rig_namespace: std::ptr::null(),
        diagnostic_names: std::ptr::null(),
        diagnostic_count: 0,
        start_timeout: 0.0,
        peer_timeout: 0.0,
        handle_signals: 0,
    }
}

/// Opens a controller session on the rig that `options` names and writes its handle to
/// `*session` (NULL on failure). The start handshake with the plant and the recorder happens
/// in the first `hilrig_wait` calls.
///
/// # Safety
/// `options` is NULL or valid, its strings NUL-terminated; `session` is NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hilrig_open(
    options: *const HilrigOptions,
    session: *mut *mut HilrigSession,
) -> HilrigStatus {
    guarded(|| {
        if session.is_null() {
            return fail(HilrigStatus::InvalidArgument, "session is NULL");
        }
        // SAFETY: checked not NULL; the caller owns it.
        unsafe { *session = std::ptr::null_mut() };
        if options.is_null() {
            return fail(HilrigStatus::InvalidArgument, "options is NULL");
        }
        // SAFETY: checked not NULL; valid by the caller's contract.
        let o = unsafe { &*options };
        let opened = (|| {
            // SAFETY: the strings are NUL-terminated by the caller's contract.
            let config = unsafe { text(o.config, "options.config") }?;
            let namespace = if o.rig_namespace.is_null() {
                "default".to_string()
            } else {
                // SAFETY: as above.
                unsafe { text(o.rig_namespace, "options.rig_namespace") }?
            };
            let mut diagnostics = Vec::new();
            if o.diagnostic_count > 0 {
                if o.diagnostic_names.is_null() {
                    return Err(fail(
                        HilrigStatus::InvalidArgument,
                        "options.diagnostic_names is NULL with a diagnostic_count",
                    ));
                }
                if o.diagnostic_count > HILRIG_MAX_DIAGNOSTICS {
                    return Err(fail(
                        HilrigStatus::InvalidArgument,
                        &format!(
                            "options.diagnostic_count {}: at most {HILRIG_MAX_DIAGNOSTICS}",
                            o.diagnostic_count
                        ),
                    ));
                }
                for i in 0..o.diagnostic_count {
                    // SAFETY: an array of diagnostic_count pointers by the caller's contract.
                    let name = unsafe { *o.diagnostic_names.add(i) };
                    // SAFETY: as above.
                    diagnostics.push(unsafe { text(name, "a diagnostic name") }?);
                }
            }
            let options = Options {
                config: PathBuf::from(config),
                namespace,
                diagnostics,
                start_timeout: seconds(o.start_timeout, "options.start_timeout")?,
                peer_timeout: seconds(o.peer_timeout, "options.peer_timeout")?,
                handle_signals: o.handle_signals != 0,
            };
            Session::open(&options).map_err(|e| from_error(&e))
        })();
        match opened {
            Ok(inner) => {
                let handle = Box::into_raw(Box::new(HilrigSession { inner }));
                // SAFETY: checked not NULL above.
                unsafe { *session = handle };
                HilrigStatus::Ok
            }
            Err(status) => status,
        }
    })
}

/// The session behind a handle.
///
/// # Safety
/// `session` is NULL or a handle from `hilrig_open` not yet closed.
unsafe fn handle<'a>(session: *mut HilrigSession) -> Result<&'a mut Session, HilrigStatus> {
    if session.is_null() {
        return Err(fail(HilrigStatus::InvalidArgument, "session is NULL"));
    }
    // SAFETY: a live handle by the caller's contract.
    Ok(unsafe { &mut (*session).inner })
}

/// Waits for the next state, at most `timeout` seconds (negative: without limit), and says
/// why it returned: `HILRIG_STATUS_OK` with the state in `*state`, `HILRIG_STATUS_TIMEOUT`,
/// `HILRIG_STATUS_STOP` when the run is over, `HILRIG_STATUS_LOST_PEER` or
/// `HILRIG_STATUS_ERROR`.
///
/// # Safety
/// `session` is NULL or a live handle; `state` is NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hilrig_wait(
    session: *mut HilrigSession,
    timeout: f64,
    state: *mut HilrigState,
) -> HilrigStatus {
    guarded(|| {
        // SAFETY: the caller's contract.
        let s = match unsafe { handle(session) } {
            Ok(s) => s,
            Err(status) => return status,
        };
        if state.is_null() {
            return fail(HilrigStatus::InvalidArgument, "state is NULL");
        }
        if timeout.is_nan() {
            return fail(HilrigStatus::InvalidArgument, "timeout is NaN");
        }
        let timeout = (timeout >= 0.0).then(|| Duration::from_secs_f64(timeout.min(1e9)));
        match s.wait(timeout) {
            Ok(Event::State(x)) => {
                // SAFETY: checked not NULL; writable by the caller's contract.
                unsafe { *state = x.into() };
                HilrigStatus::Ok
            }
            Ok(Event::Timeout) => HilrigStatus::Timeout,
            Ok(Event::Stop) => HilrigStatus::Stop,
            Err(e) => from_error(&e),
        }
    })
}

/// Answers the state `hilrig_wait` returned last: `force[2]` per axis, sent as zero until
/// both drives are operation-enabled, and `diagnostic_count` values (as many as names were
/// given at open; `diagnostics` may be NULL for none).
///
/// # Safety
/// `session` is NULL or a live handle; `force` is NULL or two doubles; `diagnostics` is NULL
/// or `diagnostic_count` doubles.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hilrig_send(
    session: *mut HilrigSession,
    force: *const f64,
    diagnostics: *const f64,
    diagnostic_count: usize,
) -> HilrigStatus {
    guarded(|| {
        // SAFETY: the caller's contract.
        let s = match unsafe { handle(session) } {
            Ok(s) => s,
            Err(status) => return status,
        };
        if force.is_null() {
            return fail(HilrigStatus::InvalidArgument, "force is NULL");
        }
        if diagnostic_count > 0 && diagnostics.is_null() {
            return fail(
                HilrigStatus::InvalidArgument,
                "diagnostics is NULL with a diagnostic_count",
            );
        }
        if diagnostic_count > HILRIG_MAX_DIAGNOSTICS {
            return fail(
                HilrigStatus::InvalidArgument,
                &format!("diagnostic_count {diagnostic_count}: at most {HILRIG_MAX_DIAGNOSTICS}"),
            );
        }
        // SAFETY: two doubles by the caller's contract.
        let force = unsafe { [*force, *force.add(1)] };
        let values: &[f64] = if diagnostic_count == 0 {
            &[]
        } else {
            // SAFETY: diagnostic_count doubles by the caller's contract, checked not NULL.
            unsafe { std::slice::from_raw_parts(diagnostics, diagnostic_count) }
        };
        match s.send(force, values) {
            Ok(()) => HilrigStatus::Ok,
            Err(e) => from_error(&e),
        }
    })
}

/// Writes the reference of `*state` (a state `hilrig_wait` returned) to `*reference`.
///
/// # Safety
/// `session` is NULL or a live handle; `state` NULL or valid; `reference` NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hilrig_reference(
    session: *mut HilrigSession,
    state: *const HilrigState,
    reference: *mut HilrigReference,
) -> HilrigStatus {
    guarded(|| {
        // SAFETY: the caller's contract.
        let s = match unsafe { handle(session) } {
            Ok(s) => s,
            Err(status) => return status,
        };
        if state.is_null() || reference.is_null() {
            return fail(HilrigStatus::InvalidArgument, "state or reference is NULL");
        }
        // SAFETY: checked not NULL; valid by the caller's contract.
        let state = PlantStateV2::from(unsafe { &*state });
        let r = s.reference(&state);
        let out = HilrigReference {
            q_nominal: r.q_nominal.into(),
            qd_nominal: r.qd_nominal.into(),
            qdd_nominal: r.qdd_nominal.into(),
            error: r.error.into(),
            error_rate: r.error_rate.into(),
            qdd_desired: r.qdd_desired.into(),
            lambda: s.lambda(),
            period: s.period(),
        };
        // SAFETY: checked not NULL; writable by the caller's contract.
        unsafe { *reference = out };
        HilrigStatus::Ok
    })
}

/// The scenario's rough model's inverse dynamics `H^(q) qdd + C^(q, qd) qd + g^(q)`, written
/// to `force[2]`: the same floating-point operations as the built-in laws.
///
/// # Safety
/// `session` is NULL or a live handle; `q`, `qd`, `qdd` NULL or two doubles each; `force` NULL
/// or room for two doubles.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hilrig_inverse_dynamics(
    session: *mut HilrigSession,
    q: *const f64,
    qd: *const f64,
    qdd: *const f64,
    force: *mut f64,
) -> HilrigStatus {
    guarded(|| {
        // SAFETY: the caller's contract.
        let s = match unsafe { handle(session) } {
            Ok(s) => s,
            Err(status) => return status,
        };
        if q.is_null() || qd.is_null() || qdd.is_null() || force.is_null() {
            return fail(HilrigStatus::InvalidArgument, "q, qd, qdd or force is NULL");
        }
        // SAFETY: two doubles each by the caller's contract, checked not NULL.
        let pair = |p: *const f64| unsafe { [*p, *p.add(1)] };
        let f = s.inverse_dynamics(pair(q), pair(qd), pair(qdd));
        // SAFETY: room for two doubles by the caller's contract, checked not NULL.
        unsafe {
            *force = f[0];
            *force.add(1) = f[1];
        }
        HilrigStatus::Ok
    })
}

/// Asks the run to stop, as Ctrl-C does: the plant ends it at its next tick and `hilrig_wait`
/// then returns `HILRIG_STATUS_STOP`. Safe to call from another thread.
///
/// # Safety
/// `session` is NULL or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hilrig_request_stop(session: *mut HilrigSession) -> HilrigStatus {
    guarded(|| {
        // SAFETY: the caller's contract.
        match unsafe { handle(session) } {
            Ok(s) => {
                s.request_stop();
                HilrigStatus::Ok
            }
            Err(status) => status,
        }
    })
}

/// Closes the session and frees its handle. With a state unanswered it leaves as a crashed
/// controller would (the drives' watchdog faults them); while the run goes on otherwise it
/// asks the run to stop. `HILRIG_STATUS_ERROR` when the run ended early, with the reason.
///
/// # Safety
/// `session` is NULL or a live handle; it is invalid afterwards.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hilrig_close(session: *mut HilrigSession) -> HilrigStatus {
    guarded(|| {
        if session.is_null() {
            return fail(HilrigStatus::InvalidArgument, "session is NULL");
        }
        // SAFETY: a live handle from hilrig_open by the caller's contract; freed once here.
        let s = unsafe { Box::from_raw(session) };
        match s.inner.close() {
            Ok(()) => HilrigStatus::Ok,
            Err(e) => from_error(&e),
        }
    })
}

/// The message of the last failed call on this thread (empty if none); valid until the next
/// call on this thread.
#[unsafe(no_mangle)]
pub extern "C" fn hilrig_last_error() -> *const c_char {
    LAST_ERROR.with(|e| e.borrow().as_ptr())
}

/// The name of a status (a `HilrigStatus` value), e.g. `"lost peer"`; `"unknown"` for
/// another number.
#[unsafe(no_mangle)]
pub extern "C" fn hilrig_status_name(status: i32) -> *const c_char {
    let name: &'static CStr = match status {
        0 => c"ok",
        1 => c"timeout",
        2 => c"stop",
        3 => c"lost peer",
        4 => c"error",
        5 => c"invalid argument",
        6 => c"panic",
        _ => c"unknown",
    };
    name.as_ptr()
}
