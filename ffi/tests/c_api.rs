//! The C API's refusals, called as a C program calls it: a NULL handle or buffer, a scenario
//! that does not load, diagnostic names the scenario's law does not declare. Each returns a
//! status and leaves a message for `hilrig_last_error`; none crashes.
#![allow(unsafe_code)]

use std::ffi::{CStr, CString};
use std::ptr;

use hilrig::c_api::*;

fn last_error() -> String {
    // SAFETY: the library returns a NUL-terminated string valid until the next call.
    unsafe { CStr::from_ptr(hilrig_last_error()) }
        .to_string_lossy()
        .into_owned()
}

fn workspace() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("the workspace")
        .to_path_buf()
}

#[test]
fn null_handles_and_buffers_are_refused_with_a_message() {
    let mut state = HilrigState::default();
    let force = [0.0; 2];
    // SAFETY: NULL is what is being tested; every other pointer is valid.
    unsafe {
        assert_eq!(
            hilrig_wait(ptr::null_mut(), 0.0, &mut state),
            HilrigStatus::InvalidArgument
        );
        assert_eq!(last_error(), "session is NULL");
        assert_eq!(
            hilrig_send(ptr::null_mut(), force.as_ptr(), ptr::null(), 0),
            HilrigStatus::InvalidArgument
        );
        assert_eq!(hilrig_close(ptr::null_mut()), HilrigStatus::InvalidArgument);
        assert_eq!(
            hilrig_request_stop(ptr::null_mut()),
            HilrigStatus::InvalidArgument
        );
        let mut reference = HilrigReference::default();
        assert_eq!(
            hilrig_reference(ptr::null_mut(), &state, &mut reference),
            HilrigStatus::InvalidArgument
        );
        let mut out = [0.0; 2];
        assert_eq!(
            hilrig_inverse_dynamics(
                ptr::null_mut(),
                force.as_ptr(),
                force.as_ptr(),
                force.as_ptr(),
                out.as_mut_ptr()
            ),
            HilrigStatus::InvalidArgument
        );
        let mut session = ptr::null_mut();
        assert_eq!(
            hilrig_open(ptr::null(), &mut session),
            HilrigStatus::InvalidArgument
        );
        assert_eq!(last_error(), "options is NULL");
        assert!(session.is_null());
        let options = hilrig_options_default();
        assert_eq!(
            hilrig_open(&options, ptr::null_mut()),
            HilrigStatus::InvalidArgument
        );
        assert_eq!(
            hilrig_open(&options, &mut session),
            HilrigStatus::InvalidArgument
        );
        assert_eq!(last_error(), "options.config is NULL");
        let name = CStr::from_ptr(hilrig_status_name(HilrigStatus::LostPeer as i32));
        assert_eq!(name.to_str(), Ok("lost peer"));
        let name = CStr::from_ptr(hilrig_status_name(99));
        assert_eq!(name.to_str(), Ok("unknown"));
    }
}

#[test]
fn a_scenario_that_does_not_load_or_undeclared_diagnostics_are_refused() {
    let missing = CString::new("/nonexistent/scenario.toml").unwrap();
    let ns = CString::new(format!("ffi-t-{}", std::process::id())).unwrap();
    let mut options = hilrig_options_default();
    options.config = missing.as_ptr();
    options.rig_namespace = ns.as_ptr();
    let mut session = ptr::null_mut();
    // SAFETY: every pointer is valid.
    let status = unsafe { hilrig_open(&options, &mut session) };
    assert_eq!(status, HilrigStatus::InvalidArgument);
    assert!(
        last_error().contains("/nonexistent/scenario.toml"),
        "{}",
        last_error()
    );
    assert!(session.is_null());

    let pd = CString::new(workspace().join("configs/paper/pd.toml").to_str().unwrap()).unwrap();
    let name = CString::new("sliding_surface").unwrap();
    let names = [name.as_ptr()];
    options.config = pd.as_ptr();
    options.diagnostic_names = names.as_ptr();
    options.diagnostic_count = 1;
    // SAFETY: every pointer is valid.
    let status = unsafe { hilrig_open(&options, &mut session) };
    assert_eq!(status, HilrigStatus::InvalidArgument);
    assert!(
        last_error().contains("sliding_surface") && last_error().contains("`pd` declares []"),
        "{}",
        last_error()
    );
    assert!(session.is_null());
}
