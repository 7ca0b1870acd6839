//! The Python package `hilrig`: a small pyo3 layer over `hilrig-ffi`'s [`hilrig::Session`],
//! with no logic of its own beyond turning its values into Python objects and its errors
//! into exceptions. The GIL is released around every wait; Ctrl-C is looked at between waits
//! and stops the run cleanly (the plant ends it, the recording is finished) before
//! `KeyboardInterrupt` reaches the caller.

// One `unsafe impl Send`: see `Unshared`.
#![allow(unsafe_code)]

use std::path::PathBuf;
use std::time::Duration;

use bus::wire::PlantStateV2;
use hilrig::{Event, FfiError, Options, Session};
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyKeyboardInterrupt, PyTypeError};
use pyo3::prelude::*;
use pyo3::types::PyTuple;

create_exception!(
    _hilrig,
    HilrigError,
    PyException,
    "A run of the rig failed; the message says why."
);
create_exception!(
    _hilrig,
    LostPeerError,
    HilrigError,
    "A peer of the controller (the plant, or a recorder holding the run back) was lost."
);
create_exception!(
    _hilrig,
    ConfigError,
    HilrigError,
    "The scenario, the namespace, a timeout or the diagnostic names cannot be used."
);

fn to_py(e: FfiError) -> PyErr {
    match e {
        FfiError::Invalid(m) => ConfigError::new_err(m),
        FfiError::LostPeer(m) => LostPeerError::new_err(m),
        FfiError::Run(m) => HilrigError::new_err(m),
    }
}

/// How long one wait lasts at most before Python's signals are looked at.
const SIGNAL_LOOK: Duration = Duration::from_millis(20);

/// The session, moved into a closure that runs while the GIL is released.
///
/// iceoryx2's ports are not `Send`, so neither is the session; but `Python::detach` runs its
/// closure on the calling thread, only without the GIL, so the session never changes thread
/// (and `Controller` is `unsendable`: pyo3 refuses to use it from another thread).
struct Unshared<'a>(&'a mut Session);

// SAFETY: see the type's documentation: the value is used on the thread that owns it.
unsafe impl Send for Unshared<'_> {}

/// The plant's state at a tick, as the wire type `hilrig::PlantStateV2` names its fields, with
/// the scenario's reference for it (nominal trajectory, errors, `qdd_desired`) and its rough
/// model.
#[pyclass(frozen, module = "hilrig")]
struct State {
    state: PlantStateV2,
    reference: controller::Reference,
    lam: f64,
    model: Py<Model>,
}

fn pair<T: Copy>(v: [T; 2]) -> (T, T) {
    (v[0], v[1])
}

fn vec2(v: nalgebra::Vector2<f64>) -> (f64, f64) {
    (v[0], v[1])
}

#[pymethods]
impl State {
    #[getter]
    fn tick(&self) -> u64 {
        self.state.tick
    }
    #[getter]
    fn q(&self) -> (f64, f64) {
        pair(self.state.q)
    }
    #[getter]
    fn qd(&self) -> (f64, f64) {
        pair(self.state.qd)
    }
    #[getter]
    fn qdd(&self) -> (f64, f64) {
        pair(self.state.qdd)
    }
    #[getter]
    fn force(&self) -> (f64, f64) {
        pair(self.state.force)
    }
    #[getter]
    fn disturbance(&self) -> (f64, f64) {
        pair(self.state.disturbance)
    }
    #[getter]
    fn q_measured(&self) -> (f64, f64) {
        pair(self.state.q_measured)
    }
    #[getter]
    fn qd_measured(&self) -> (f64, f64) {
        pair(self.state.qd_measured)
    }
    #[getter]
    fn qdd_measured(&self) -> (f64, f64) {
        pair(self.state.qdd_measured)
    }
    #[getter]
    fn applied_command(&self) -> u64 {
        self.state.applied_command
    }
    #[getter]
    fn missed_commands(&self) -> u64 {
        self.state.missed_commands
    }
    #[getter]
    fn late_commands(&self) -> u64 {
        self.state.late_commands
    }
    #[getter]
    fn published_ns(&self) -> u64 {
        self.state.published_ns
    }
    #[getter]
    fn scheduled_ns(&self) -> u64 {
        self.state.scheduled_ns
    }
    #[getter]
    fn status(&self) -> u32 {
        self.state.status
    }
    #[getter]
    fn watchdog(&self) -> u32 {
        self.state.watchdog
    }
    #[getter]
    fn statusword(&self) -> (u16, u16) {
        pair(self.state.statusword)
    }
    #[getter]
    fn error_code(&self) -> (u16, u16) {
        pair(self.state.error_code)
    }
    #[getter]
    fn drive_state(&self) -> (u8, u8) {
        pair(self.state.drive_state)
    }
    /// Both drives are operation-enabled: the force sent is applied (else it is sent as 0).
    #[getter]
    fn enabled(&self) -> bool {
        (0..2).all(|a| self.state.drive(a) == Some(bus::cia402::DriveState::OperationEnabled))
    }
    /// The last state of the run.
    #[getter]
    fn is_final(&self) -> bool {
        self.state.is_final()
    }
    #[getter]
    fn q_nominal(&self) -> (f64, f64) {
        vec2(self.reference.q_nominal)
    }
    #[getter]
    fn qd_nominal(&self) -> (f64, f64) {
        vec2(self.reference.qd_nominal)
    }
    #[getter]
    fn qdd_nominal(&self) -> (f64, f64) {
        vec2(self.reference.qdd_nominal)
    }
    #[getter]
    fn error(&self) -> (f64, f64) {
        vec2(self.reference.error)
    }
    #[getter]
    fn error_rate(&self) -> (f64, f64) {
        vec2(self.reference.error_rate)
    }
    #[getter]
    fn qdd_desired(&self) -> (f64, f64) {
        vec2(self.reference.qdd_desired)
    }
    /// The scenario's lambda of the prescription [1/s].
    #[getter]
    fn lam(&self) -> f64 {
        self.lam
    }
    /// The scenario's rough model.
    #[getter]
    fn model(&self, py: Python<'_>) -> Py<Model> {
        self.model.clone_ref(py)
    }
    fn __repr__(&self) -> String {
        format!(
            "State(tick={}, q={:?}, qd={:?}, status={:#x}, drive_state={:?})",
            self.state.tick, self.state.q, self.state.qd, self.state.status, self.state.drive_state
        )
    }
}

/// The scenario's rough model of the plant.
#[pyclass(frozen, module = "hilrig")]
struct Model {
    model: model::WheelModel,
}

#[pymethods]
impl Model {
    /// `H^(q) qdd + C^(q, qd) qd + g^(q)`: the same floating-point operations as the
    /// built-in laws.
    fn inverse_dynamics(&self, q: (f64, f64), qd: (f64, f64), qdd: (f64, f64)) -> (f64, f64) {
        let v = |x: (f64, f64)| nalgebra::Vector2::new(x.0, x.1);
        vec2(self.model.inverse_dynamics(&v(q), &v(qd), &v(qdd)))
    }
}

/// A controller on a running rig: an iterator of the plant's states; answer each with
/// `send` before taking the next.
#[pyclass(unsendable, module = "hilrig")]
struct Controller {
    session: Option<Session>,
    model: Py<Model>,
    lam: f64,
}

impl Controller {
    fn session(&mut self) -> PyResult<&mut Session> {
        self.session
            .as_mut()
            .ok_or_else(|| HilrigError::new_err("the controller is closed"))
    }

    /// The next state, `None` when the run is over. Waits without the GIL, in slices, looking
    /// at Python's signals between them.
    fn next_state(&mut self, py: Python<'_>) -> PyResult<Option<State>> {
        let lam = self.lam;
        let model = self.model.clone_ref(py);
        let session = self.session()?;
        loop {
            let unshared = Unshared(&mut *session);
            let event = py.detach(move || {
                let s = unshared;
                s.0.wait(Some(SIGNAL_LOOK))
            });
            match event.map_err(to_py)? {
                Event::State(state) => {
                    return Ok(Some(State {
                        reference: session.reference(&state),
                        state,
                        lam,
                        model,
                    }));
                }
                Event::Stop => return Ok(None),
                Event::Timeout => {
                    if let Err(e) = py.check_signals() {
                        if e.is_instance_of::<PyKeyboardInterrupt>(py) {
                            // Ctrl-C: the run ends cleanly before the exception goes on.
                            let unshared = Unshared(&mut *session);
                            let _ = py.detach(move || {
                                let s = unshared;
                                s.0.stop_and_drain()
                            });
                        }
                        return Err(e);
                    }
                }
            }
        }
    }
}

/// Force and diagnostics from what `step` returned (or `send` was given).
fn force_of(value: &Bound<'_, PyAny>, what: &str) -> PyResult<[f64; 2]> {
    let wrong = || {
        PyTypeError::new_err(format!(
            "{what} must be the force per axis, a pair of floats (f1, f2); got {}",
            describe(value)
        ))
    };
    let (a, b): (Bound<'_, PyAny>, Bound<'_, PyAny>) = value.extract().map_err(|_| wrong())?;
    Ok([
        a.extract::<f64>().map_err(|_| wrong())?,
        b.extract::<f64>().map_err(|_| wrong())?,
    ])
}

fn describe(value: &Bound<'_, PyAny>) -> String {
    let ty = value
        .get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "?".into());
    match value.repr() {
        Ok(r) => {
            let r = r.to_string();
            let r = if r.chars().count() > 60 {
                format!("{}...", r.chars().take(60).collect::<String>())
            } else {
                r
            };
            format!("{ty} {r}")
        }
        Err(_) => ty,
    }
}

fn diagnostics_of(value: Option<&Bound<'_, PyAny>>, n: usize) -> PyResult<Vec<f64>> {
    let Some(value) = value.filter(|v| !v.is_none()) else {
        return Ok(Vec::new());
    };
    let values: Vec<f64> = value.extract().map_err(|_| {
        PyTypeError::new_err(format!(
            "diagnostics must be a sequence of {n} floats; got {}",
            describe(value)
        ))
    })?;
    Ok(values)
}

#[pymethods]
impl Controller {
    /// Joins the rig running `config` on `namespace` as its controller. `diagnostics` names
    /// the values each `send` carries: the value fields the scenario's law declares, or none.
    #[new]
    #[pyo3(signature = (config, namespace = "default", diagnostics = Vec::new(), start_timeout = None, peer_timeout = None))]
    fn new(
        py: Python<'_>,
        config: PathBuf,
        namespace: &str,
        diagnostics: Vec<String>,
        start_timeout: Option<f64>,
        peer_timeout: Option<f64>,
    ) -> PyResult<Self> {
        let options = Options {
            config,
            namespace: namespace.to_string(),
            diagnostics,
            start_timeout,
            peer_timeout,
            handle_signals: false,
        };
        let session = Session::open(&options).map_err(to_py)?;
        let lam = session.lambda();
        let model = Py::new(
            py,
            Model {
                model: session.model(),
            },
        )?;
        Ok(Self {
            session: Some(session),
            model,
            lam,
        })
    }

    fn __iter__(slf: PyRef<'_, Self>) -> PyRef<'_, Self> {
        slf
    }

    fn __next__(&mut self, py: Python<'_>) -> PyResult<Option<State>> {
        self.next_state(py)
    }

    /// Answers the state taken last: the force per axis (sent as 0 until both drives are
    /// operation-enabled) and the declared diagnostic values.
    #[pyo3(signature = (force, diagnostics = None))]
    fn send(
        &mut self,
        force: &Bound<'_, PyAny>,
        diagnostics: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<()> {
        let force = force_of(force, "force")?;
        let session = self.session()?;
        let values = diagnostics_of(diagnostics, session.diagnostic_values())?;
        session.send(force, &values).map_err(to_py)
    }

    /// The scenario's rough model.
    #[getter]
    fn model(&self, py: Python<'_>) -> Py<Model> {
        self.model.clone_ref(py)
    }

    /// Asks the run to stop, as Ctrl-C does; the iteration ends once the plant has ended it.
    fn stop(&mut self) -> PyResult<()> {
        self.session()?.request_stop();
        Ok(())
    }

    /// Leaves the rig. With a state unanswered, as a controller that crashed (the drives'
    /// watchdog faults them); otherwise cleanly. Raises if the run ended early.
    fn close(&mut self, py: Python<'_>) -> PyResult<()> {
        let Some(session) = self.session.take() else {
            return Ok(());
        };
        let session = Unclosed(session);
        py.detach(move || {
            let s = session;
            s.0.close()
        })
        .map_err(to_py)
    }

    fn __enter__(slf: PyRef<'_, Self>) -> PyRef<'_, Self> {
        slf
    }

    #[pyo3(signature = (*_exc))]
    fn __exit__(&mut self, py: Python<'_>, _exc: &Bound<'_, PyTuple>) -> PyResult<bool> {
        self.close(py)?;
        Ok(false)
    }
}

/// A session moved into `close`, which runs without the GIL (see [`Unshared`]).
struct Unclosed(Session);

// SAFETY: as for `Unshared`: `Python::detach` runs the closure on the calling thread.
unsafe impl Send for Unclosed {}

/// Runs `step(state) -> (f1, f2)` on every state of the run (`((f1, f2), [values])` when
/// `diagnostics` are declared) and returns the number of states answered. An exception in
/// `step`, or a value of the wrong shape (`TypeError`), leaves the state unanswered, as a
/// controller that crashed: the plant's watchdog faults the drives, and the exception goes on.
#[pyfunction]
#[pyo3(signature = (step, config, namespace = "default", diagnostics = Vec::new(), start_timeout = None, peer_timeout = None))]
fn run(
    py: Python<'_>,
    step: &Bound<'_, PyAny>,
    config: PathBuf,
    namespace: &str,
    diagnostics: Vec<String>,
    start_timeout: Option<f64>,
    peer_timeout: Option<f64>,
) -> PyResult<u64> {
    let with_diagnostics = !diagnostics.is_empty();
    let mut controller = Controller::new(
        py,
        config,
        namespace,
        diagnostics,
        start_timeout,
        peer_timeout,
    )?;
    let mut answered = 0u64;
    let result = (|| -> PyResult<()> {
        while let Some(state) = controller.next_state(py)? {
            let returned = step.call1((state,))?;
            if with_diagnostics {
                let (force, values): (Bound<'_, PyAny>, Bound<'_, PyAny>) =
                    returned.extract().map_err(|_| {
                        PyTypeError::new_err(format!(
                            "step must return ((f1, f2), diagnostics) when diagnostics are declared; got {}",
                            describe(&returned)
                        ))
                    })?;
                let force = force_of(&force, "the force step returned")?;
                let session = controller.session()?;
                let values = diagnostics_of(Some(&values), session.diagnostic_values())?;
                session.send(force, &values).map_err(to_py)?;
            } else {
                let force = force_of(&returned, "step's return value")?;
                controller.session()?.send(force, &[]).map_err(to_py)?;
            }
            answered += 1;
        }
        Ok(())
    })();
    // Closed either way: after an error in `step` with the state unanswered.
    let closed = controller.close(py);
    result?;
    closed?;
    Ok(answered)
}

#[pymodule]
fn _hilrig(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Controller>()?;
    m.add_class::<State>()?;
    m.add_class::<Model>()?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    let py = m.py();
    m.add("HilrigError", py.get_type::<HilrigError>())?;
    m.add("LostPeerError", py.get_type::<LostPeerError>())?;
    m.add("ConfigError", py.get_type::<ConfigError>())?;
    Ok(())
}
