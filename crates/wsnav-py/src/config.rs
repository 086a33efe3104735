//! Configuration: Python dicts <-> TOML tables, read by `wsnav_io::config` (the parser the CLI
//! uses too, so a dict takes exactly the keys of the CLI's TOML file).

use std::path::{Path, PathBuf};

use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use wsnav_io::config::{self, RunConfig};
use wsnav_run::spec::ConfigSource;

use crate::error::{BindingError, Result};

fn value_from_py(value: &Bound<'_, PyAny>, key: &str) -> Result<toml::Value> {
    let bad = || BindingError::config(format!("{key} has an unsupported type {}", type_name(value)));
    if value.is_instance_of::<PyBool>() {
        return Ok(toml::Value::Boolean(value.extract().map_err(|_| bad())?));
    }
    if value.is_instance_of::<PyInt>() {
        return value
            .extract::<i64>()
            .map(toml::Value::Integer)
            .map_err(|_| BindingError::config(format!("{key} is out of range")));
    }
    if value.is_instance_of::<PyFloat>() {
        return Ok(toml::Value::Float(value.extract().map_err(|_| bad())?));
    }
    if let Ok(s) = value.cast::<PyString>() {
        return Ok(toml::Value::String(s.to_string()));
    }
    if let Ok(d) = value.cast::<PyDict>() {
        return Ok(toml::Value::Table(table_from_dict(d, key)?));
    }
    if value.is_instance_of::<PyList>() || value.is_instance_of::<PyTuple>() {
        let mut items = Vec::new();
        for (i, item) in value.try_iter().map_err(|_| bad())?.enumerate() {
            let item = item.map_err(|_| bad())?;
            items.push(value_from_py(&item, &format!("{key}[{i}]"))?);
        }
        return Ok(toml::Value::Array(items));
    }
    // numpy scalars and other numbers with __index__ / __float__.
    if let Ok(i) = value.extract::<i64>() {
        return Ok(toml::Value::Integer(i));
    }
    if let Ok(f) = value.extract::<f64>() {
        return Ok(toml::Value::Float(f));
    }
    Err(bad())
}

fn type_name(value: &Bound<'_, PyAny>) -> String {
    value.get_type().name().map_or_else(|_| "?".to_owned(), |n| n.to_string())
}

/// A TOML table from a Python dict with string keys; `prefix` is the dotted path for errors.
///
/// `None` means "not set" (as `wsnav.default_config()` gives the keys without a default), and a
/// table whose keys are all `None` is not set either, so the default configuration reads back.
pub fn table_from_dict(dict: &Bound<'_, PyDict>, prefix: &str) -> Result<toml::Table> {
    let mut table = toml::Table::new();
    for (k, v) in dict.iter() {
        let key: String = k.extract().map_err(|_| {
            BindingError::config(format!("config keys must be strings, not {}", type_name(&k)))
        })?;
        if v.is_none() {
            continue;
        }
        let path = if prefix.is_empty() { key.clone() } else { format!("{prefix}.{key}") };
        if let Ok(d) = v.cast::<PyDict>()
            && !d.is_empty()
            && d.values().iter().all(|x| x.is_none())
        {
            continue;
        }
        table.insert(key, value_from_py(&v, &path)?);
    }
    Ok(table)
}

fn py_from_value<'py>(py: Python<'py>, value: &toml::Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match value {
        toml::Value::String(s) => s.into_pyobject(py)?.into_any(),
        toml::Value::Integer(i) => i.into_pyobject(py)?.into_any(),
        toml::Value::Float(f) => f.into_pyobject(py)?.into_any(),
        toml::Value::Boolean(b) => PyBool::new(py, *b).to_owned().into_any(),
        toml::Value::Datetime(d) => d.to_string().into_pyobject(py)?.into_any(),
        toml::Value::Array(a) => {
            let list = PyList::empty(py);
            for item in a {
                list.append(py_from_value(py, item)?)?;
            }
            list.into_any()
        }
        toml::Value::Table(t) => dict_from_table(py, t)?.into_any(),
    })
}

/// A Python dict from a TOML table.
pub fn dict_from_table<'py>(py: Python<'py>, table: &toml::Table) -> PyResult<Bound<'py, PyDict>> {
    let dict = PyDict::new(py);
    for (k, v) in table {
        dict.set_item(k, py_from_value(py, v)?)?;
    }
    Ok(dict)
}

/// The run configuration of an optional dict (`None`: the CLI's defaults).
pub fn run_config(dict: Option<&Bound<'_, PyDict>>, origin: &str) -> Result<RunConfig> {
    match dict {
        None => Ok(RunConfig::default()),
        Some(d) => Ok(config::from_table(table_from_dict(d, "")?, origin)?),
    }
}

/// The explicit configuration of a run, if any: a file (`config_path`, which wins) or a dict
/// named `origin` in messages. `None` lets the engine's one precedence rule look beside the log.
pub fn explicit_config(
    dict: Option<&Bound<'_, PyDict>>,
    origin: &str,
    path: Option<PathBuf>,
) -> Result<Option<ConfigSource>> {
    Ok(match (dict, path) {
        (_, Some(p)) => Some(ConfigSource::File(p)),
        (Some(d), None) => {
            Some(ConfigSource::Given { config: Box::new(run_config(Some(d), origin)?), name: origin.into() })
        }
        (None, None) => None,
    })
}

/// Read the CLI's TOML configuration file as a dict (checked with the CLI's parser first, so
/// errors carry the file name and line).
#[pyfunction]
pub fn _load_config(py: Python<'_>, path: std::path::PathBuf) -> PyResult<Bound<'_, PyDict>> {
    config::load(Path::new(&path)).map_err(BindingError::from)?;
    let text = std::fs::read_to_string(&path)
        .map_err(|e| BindingError::config(format!("{}: cannot read: {e}", path.display())))?;
    let table: toml::Table = toml::from_str(&text)
        .map_err(|e| BindingError::config(format!("{}: {}", path.display(), e.message())))?;
    dict_from_table(py, &table)
}

/// Check a configuration dict; raises `ConfigError` naming the key.
#[pyfunction]
#[pyo3(signature = (config, origin = "config"))]
pub fn _check_config(config: &Bound<'_, PyDict>, origin: &str) -> PyResult<()> {
    run_config(Some(config), origin)?;
    Ok(())
}

/// Every key with its default (`None` where there is none), as nested dicts; see
/// `wsnav.default_config`.
#[pyfunction]
#[pyo3(signature = (preset = "default"))]
pub fn _default_config<'py>(py: Python<'py>, preset: &str) -> PyResult<Bound<'py, PyDict>> {
    let defaults = config::defaults(preset).map_err(BindingError::config)?;
    let out = PyDict::new(py);
    for (table, _) in config::TABLES {
        let t = PyDict::new(py);
        for k in config::all_keys().iter().filter(|k| k.table == *table) {
            match defaults.get(*table).and_then(|v| v.get(k.name)) {
                Some(v) => t.set_item(k.name, py_from_value(py, v)?)?,
                None => t.set_item(k.name, py.None())?,
            }
        }
        out.set_item(*table, t)?;
    }
    Ok(out)
}

/// A key as `(table, key, type, unit, description)`.
type KeyRow = (&'static str, &'static str, &'static str, &'static str, &'static str);

/// Every key as a [`KeyRow`], in file order, and the tables with their descriptions.
#[pyfunction]
pub fn _config_keys() -> (Vec<KeyRow>, Vec<(&'static str, &'static str)>) {
    let keys = config::all_keys().into_iter().map(|k| (k.table, k.name, k.kind, k.unit, k.doc)).collect();
    (keys, config::TABLES.to_vec())
}

/// `docs/config.md` as the parser's source generates it.
#[pyfunction]
pub fn _config_markdown() -> String {
    config::markdown()
}
