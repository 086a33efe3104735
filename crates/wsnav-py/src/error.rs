//! The Python exception hierarchy and the one place Rust errors become Python exceptions.
//!
//! `WsnavError(Exception)` is the base; `InputError` and `ConfigError` are also `ValueError`s,
//! `McapError` is also an `OSError`, `NumericalError` also an `ArithmeticError`. Beside them,
//! `WsnavWarning(UserWarning)`: what `wsnav.run` warns with when a run went on but is not what it
//! seems. The classes are
//! made at module import with `type(...)` (pyo3's `create_exception!` takes a single base) and
//! carry `__module__ = "wsnav"`.

use pyo3::exceptions::{PyArithmeticError, PyException, PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyTuple, PyType};

static WSNAV_ERROR: PyOnceLock<Py<PyType>> = PyOnceLock::new();
static INPUT_ERROR: PyOnceLock<Py<PyType>> = PyOnceLock::new();
static CONFIG_ERROR: PyOnceLock<Py<PyType>> = PyOnceLock::new();
static MCAP_ERROR: PyOnceLock<Py<PyType>> = PyOnceLock::new();
static NUMERICAL_ERROR: PyOnceLock<Py<PyType>> = PyOnceLock::new();
static WSNAV_WARNING: PyOnceLock<Py<PyType>> = PyOnceLock::new();

fn make_type<'py>(
    py: Python<'py>,
    name: &str,
    bases: &[Bound<'py, PyType>],
    doc: &str,
) -> PyResult<Py<PyType>> {
    let namespace = PyDict::new(py);
    namespace.set_item("__module__", "wsnav")?;
    namespace.set_item("__doc__", doc)?;
    let bases = PyTuple::new(py, bases)?;
    let ty = py.import("builtins")?.getattr("type")?.call1((name, bases, namespace))?;
    Ok(ty.cast_into::<PyType>()?.unbind())
}

/// Create the exception classes and add them to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    let base = WSNAV_ERROR.get_or_try_init(py, || {
        make_type(py, "WsnavError", &[py.get_type::<PyException>()], "Base class of every wsnav error.")
    })?;
    let base = base.bind(py).clone();
    let sub = |cell: &'static PyOnceLock<Py<PyType>>, name: &str, other: Bound<'_, PyType>, doc: &str| {
        cell.get_or_try_init(py, || make_type(py, name, &[base.clone(), other], doc))
            .map(|t| t.bind(py).clone())
    };
    let input = sub(
        &INPUT_ERROR,
        "InputError",
        py.get_type::<PyValueError>(),
        "A bad array or value: wrong shape or dtype, NaN, unsorted stamps, time going backwards. The message names the argument.",
    )?;
    let config = sub(
        &CONFIG_ERROR,
        "ConfigError",
        py.get_type::<PyValueError>(),
        "A bad configuration: unknown key, wrong type or out-of-range value. The message names the key.",
    )?;
    let mcap = sub(
        &MCAP_ERROR,
        "McapError",
        py.get_type::<PyOSError>(),
        "An MCAP log that cannot be opened or read: missing, not MCAP, corrupt, ambiguous channels.",
    )?;
    let numerical = sub(
        &NUMERICAL_ERROR,
        "NumericalError",
        py.get_type::<PyArithmeticError>(),
        "A numerical failure inside the filter (the state is left as it was).",
    )?;
    let warning = WSNAV_WARNING.get_or_try_init(py, || {
        make_type(
            py,
            "WsnavWarning",
            &[py.get_type::<pyo3::exceptions::PyUserWarning>()],
            "A run that went on but is not what it seems: measurements refused, wheel angles unwrapped, a wheel \
             stuck, a calibration reopened, fewer estimates than asked. The message names what happened, how \
             often and when first.",
        )
    })?;
    m.add("WsnavWarning", warning.bind(py).clone())?;
    m.add("WsnavError", base)?;
    m.add("InputError", input)?;
    m.add("ConfigError", config)?;
    m.add("McapError", mcap)?;
    m.add("NumericalError", numerical)?;
    Ok(())
}

/// Which Python exception an error becomes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// `wsnav.InputError`.
    Input,
    /// `wsnav.ConfigError`.
    Config,
    /// `wsnav.McapError`.
    Mcap,
    /// `wsnav.NumericalError`.
    Numerical,
}

/// Every error of the binding: a kind and a message. Converted to a Python exception by
/// `From<BindingError> for PyErr`; core and CLI errors come in through `From` impls.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BindingError {
    /// The exception class.
    pub kind: Kind,
    /// The message (names the argument, key or file).
    pub message: String,
}

impl BindingError {
    /// An [`Kind::Input`] error.
    pub fn input(message: impl Into<String>) -> Self {
        Self { kind: Kind::Input, message: message.into() }
    }

    /// A [`Kind::Config`] error.
    pub fn config(message: impl Into<String>) -> Self {
        Self { kind: Kind::Config, message: message.into() }
    }

    /// Prefix the message with the argument or context it concerns.
    pub fn context(mut self, what: &str) -> Self {
        self.message = format!("{what}: {}", self.message);
        self
    }
}

impl From<wsnav_core::Error> for BindingError {
    fn from(e: wsnav_core::Error) -> Self {
        use wsnav_core::Error as E;
        let kind = match e {
            E::InvalidConfig { .. } => Kind::Config,
            E::Numerical { .. } => Kind::Numerical,
            _ => Kind::Input,
        };
        Self { kind, message: e.to_string() }
    }
}

impl From<wsnav_io::Error> for BindingError {
    fn from(e: wsnav_io::Error) -> Self {
        Self { kind: Kind::Mcap, message: e.to_string() }
    }
}

impl From<wsnav_io::config::ConfigError> for BindingError {
    fn from(e: wsnav_io::config::ConfigError) -> Self {
        Self { kind: Kind::Config, message: e.to_string() }
    }
}

impl From<BindingError> for PyErr {
    fn from(e: BindingError) -> Self {
        let cell = match e.kind {
            Kind::Input => &INPUT_ERROR,
            Kind::Config => &CONFIG_ERROR,
            Kind::Mcap => &MCAP_ERROR,
            Kind::Numerical => &NUMERICAL_ERROR,
        };
        Python::attach(|py| match cell.get(py) {
            Some(ty) => PyErr::from_type(ty.bind(py).clone(), e.message),
            // Only before module initialisation, which cannot raise these.
            None => PyValueError::new_err(e.message),
        })
    }
}

/// `Result` with [`BindingError`].
pub type Result<T, E = BindingError> = core::result::Result<T, E>;
