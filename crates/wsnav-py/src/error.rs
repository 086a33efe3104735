//! The Python exception hierarchy and the one place Rust errors become Python exceptions.
//!
//! `WsnavError(Exception)` is the base; beside it one class per kind of problem, each also the
//! builtin it is a case of:
//!
//! | class | also | what |
//! |---|---|---|
//! | `InputError` | `ValueError` | a bad array, value or option (the message names it) |
//! | `ConfigError` | `ValueError` | a bad configuration (the message names the key; `.key` holds it) |
//! | `McapError` | `OSError` | an MCAP log that is not MCAP, corrupt, or whose channels cannot be mapped |
//! | `DbcError` | `ValueError` | a DBC file the `[can]` table cannot use |
//! | `TextLogError` | `ValueError` | a candump or NMEA file without its format, or a pair that cannot be put on one clock |
//! | `CalibrationError` | `ValueError` | a calibration file that is not a wsnav calibration |
//! | `TruthError` | `ValueError` | a ground-truth file that cannot be read (what is missing) |
//! | `OutputError` | `ValueError` | outputs that clash with an input or with each other: nothing written |
//! | `NumericalError` | `ArithmeticError` | a numerical failure inside the filter |
//!
//! A file the operating system refuses (missing, no permission, a directory) is Python's own
//! `OSError` subclass for its errno (`FileNotFoundError`, `PermissionError`, ...), its
//! `filename` set, the message naming the file and what was being done. Beside them,
//! `WsnavWarning(UserWarning)`: what `wsnav.run` warns with when a run went on but is not what
//! it seems (the text of the CLI's `warning:` lines). The classes are made at module import with
//! `type(...)` (pyo3's `create_exception!` takes a single base) and carry `__module__ = "wsnav"`.

use pyo3::exceptions::{PyArithmeticError, PyException, PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyTuple, PyType};

/// Which Python exception an error becomes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// `wsnav.InputError`.
    Input,
    /// `wsnav.ConfigError`.
    Config,
    /// `wsnav.McapError`.
    Mcap,
    /// `wsnav.DbcError`.
    Dbc,
    /// `wsnav.TextLogError`.
    TextLog,
    /// `wsnav.CalibrationError`.
    Calibration,
    /// `wsnav.TruthError`.
    Truth,
    /// `wsnav.OutputError`.
    Output,
    /// `wsnav.NumericalError`.
    Numerical,
    /// Python's `OSError` for this errno (0: none known), and the file.
    Os {
        /// The OS error number.
        errno: i32,
    },
}

/// (kind, class name, builtin base, doc).
const CLASSES: [(Kind, &str, &str); 9] = [
    (
        Kind::Input,
        "InputError",
        "A bad array or value: wrong shape or dtype, NaN, unsorted stamps, an option out of range. The message names the argument.",
    ),
    (
        Kind::Config,
        "ConfigError",
        "A bad configuration: unknown key, wrong type or out-of-range value. The message names the key; `key` holds it.",
    ),
    (
        Kind::Mcap,
        "McapError",
        "An MCAP log that cannot be read: not MCAP, corrupt, ambiguous or unknown channels.",
    ),
    (
        Kind::Dbc,
        "DbcError",
        "A DBC file the [can] table cannot use: it does not parse, a signal or unit is not in it.",
    ),
    (
        Kind::TextLog,
        "TextLogError",
        "A candump or NMEA file that holds nothing of its format, or a pair that cannot be put on one clock.",
    ),
    (
        Kind::Calibration,
        "CalibrationError",
        "A calibration file that is not a wsnav calibration (or holds invalid values).",
    ),
    (
        Kind::Truth,
        "TruthError",
        "A ground-truth file that cannot be read: no time or position column, a row that does not parse.",
    ),
    (
        Kind::Output,
        "OutputError",
        "Outputs that clash with an input or with each other (nothing is written), or that cannot be written.",
    ),
    (
        Kind::Numerical,
        "NumericalError",
        "A numerical failure inside the filter (the state is left as it was).",
    ),
];

static WSNAV_ERROR: PyOnceLock<Py<PyType>> = PyOnceLock::new();
static WSNAV_WARNING: PyOnceLock<Py<PyType>> = PyOnceLock::new();
static TYPES: [PyOnceLock<Py<PyType>>; 9] = [const { PyOnceLock::new() }; 9];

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

fn builtin_of(kind: Kind, py: Python<'_>) -> Bound<'_, PyType> {
    match kind {
        Kind::Mcap => py.get_type::<PyOSError>(),
        Kind::Numerical => py.get_type::<PyArithmeticError>(),
        _ => py.get_type::<PyValueError>(),
    }
}

/// Create the exception classes and add them to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    let base = WSNAV_ERROR.get_or_try_init(py, || {
        make_type(py, "WsnavError", &[py.get_type::<PyException>()], "Base class of every wsnav error.")
    })?;
    let base = base.bind(py).clone();
    m.add("WsnavError", base.clone())?;
    for (i, (kind, name, doc)) in CLASSES.iter().enumerate() {
        let ty = TYPES[i]
            .get_or_try_init(py, || make_type(py, name, &[base.clone(), builtin_of(*kind, py)], doc))?;
        m.add(*name, ty.bind(py).clone())?;
    }
    let warning = WSNAV_WARNING.get_or_try_init(py, || {
        make_type(
            py,
            "WsnavWarning",
            &[py.get_type::<pyo3::exceptions::PyUserWarning>()],
            "A run that went on but is not what it seems: measurements refused, wheel angles unwrapped, a wheel \
             stuck, a calibration reopened, no estimates for part of the drive. The text is the CLI's warning \
             line; it names what happened, how often and when first.",
        )
    })?;
    m.add("WsnavWarning", warning.bind(py).clone())?;
    Ok(())
}

/// Every error of the binding: a kind and a message. Converted to a Python exception by
/// `From<BindingError> for PyErr`; core, io and engine errors come in through `From` impls.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BindingError {
    /// The exception class.
    pub kind: Kind,
    /// The message (names the argument, key or file).
    pub message: String,
    /// The file, for OS errors; the key, for configuration errors.
    pub about: Option<String>,
}

impl BindingError {
    /// An error of `kind`.
    pub fn new(kind: Kind, message: impl Into<String>) -> Self {
        Self { kind, message: message.into(), about: None }
    }

    /// An [`Kind::Input`] error.
    pub fn input(message: impl Into<String>) -> Self {
        Self::new(Kind::Input, message)
    }

    /// A [`Kind::Config`] error.
    pub fn config(message: impl Into<String>) -> Self {
        Self::new(Kind::Config, message)
    }

    /// Prefix the message with the argument or context it concerns.
    #[must_use]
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
        Self::new(kind, e.to_string())
    }
}

/// An OS error as Python's: `cannot <action>: <the OS's words>`, the file in `filename` (which
/// Python's `str()` adds), said once each.
fn os(file: &std::path::Path, action: &str, source: &std::io::Error) -> BindingError {
    let words = source.to_string();
    let words = words.split(" (os error").next().unwrap_or(&words).to_owned();
    BindingError {
        kind: Kind::Os { errno: source.raw_os_error().unwrap_or(0) },
        message: format!("cannot {action}: {words}"),
        about: Some(file.display().to_string()),
    }
}

impl From<wsnav_io::Error> for BindingError {
    fn from(e: wsnav_io::Error) -> Self {
        use wsnav_io::Error as E;
        let kind = match &e {
            E::Io { file, source, action } => return os(file, action, source),
            E::Dbc { .. } => Kind::Dbc,
            E::Format { .. } | E::Unaligned { .. } => Kind::TextLog,
            E::Calibration { .. } => Kind::Calibration,
            E::Truth { .. } => Kind::Truth,
            E::Write { .. } => Kind::Output,
            _ => Kind::Mcap,
        };
        Self::new(kind, e.to_string())
    }
}

impl From<wsnav_io::config::ConfigError> for BindingError {
    fn from(e: wsnav_io::config::ConfigError) -> Self {
        Self { kind: Kind::Config, about: e.key.clone(), message: e.to_string() }
    }
}

impl From<wsnav_run::output::OutputError> for BindingError {
    fn from(e: wsnav_run::output::OutputError) -> Self {
        match &e {
            wsnav_run::output::OutputError::Io { file, source, action } => os(file, action, source),
            _ => Self::new(Kind::Output, e.to_string()),
        }
    }
}

impl From<wsnav_run::RunError> for BindingError {
    fn from(e: wsnav_run::RunError) -> Self {
        use wsnav_run::RunError as R;
        match e {
            R::Config(c) => c.into(),
            R::Source(io) | R::Sink(io) => io.into(),
            R::Truth(io) => {
                let inner: Self = io.into();
                Self { message: format!("truth: {}", inner.message), ..inner }
            }
            R::Calibration { error, .. } => {
                let inner: Self = (*error).into();
                Self { message: format!("calibration: {}", inner.message), ..inner }
            }
            R::Output(o) => o.into(),
            R::Filter { error, .. } => {
                let kind = Self::from(error).kind;
                Self::new(kind, e.to_string())
            }
            R::WarmStart(_) => Self::new(Kind::Config, e.to_string()),
            R::Misconfigured(ref m) => {
                let key = m.key.clone();
                Self { about: Some(key), ..Self::new(Kind::Config, e.to_string()) }
            }
            // In Python's words: the keyword, a tuple.
            R::Outage { start_s, end_s, why } => {
                Self::input(format!("gnss_outage_s ({start_s}, {end_s}): {why}"))
            }
            other => Self::new(Kind::Input, other.to_string()),
        }
    }
}

impl From<BindingError> for PyErr {
    fn from(e: BindingError) -> Self {
        Python::attach(|py| {
            if let Kind::Os { errno } = e.kind {
                let err = if errno > 0 {
                    PyOSError::new_err((errno, e.message.clone()))
                } else {
                    PyOSError::new_err(e.message.clone())
                };
                if let Some(file) = &e.about {
                    let _ = err.value(py).setattr("filename", file);
                }
                return err;
            }
            let i = CLASSES.iter().position(|(k, ..)| *k == e.kind).unwrap_or(0);
            match TYPES[i].get(py) {
                Some(ty) => {
                    let err = PyErr::from_type(ty.bind(py).clone(), e.message);
                    if e.kind == Kind::Config {
                        let _ = err.value(py).setattr("key", e.about.as_deref());
                    }
                    err
                }
                // Only before module initialisation, which cannot raise these.
                None => PyValueError::new_err(e.message),
            }
        })
    }
}

/// `Result` with [`BindingError`].
pub type Result<T, E = BindingError> = core::result::Result<T, E>;
