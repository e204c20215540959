//! Python bindings of railgreen (`railgreen._railgreen`; the package `railgreen` re-exports them).
//!
//! The long computations (receptance sweeps, table builds, kernel runs)
//! release the GIL; every failure is a Python exception whose message is the
//! Rust library's.

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

use num_complex::Complex64;
use numpy::ndarray::Array2;
use numpy::{AllowTypeChange, IntoPyArray, PyArray1, PyArray2, PyArrayLike1, PyArrayLike2};
use pyo3::create_exception;
use pyo3::exceptions::{PyAttributeError, PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList};
use railgreen_core::{Convolution, HeapState, Storage};
use railgreen_precompute::model::track::{ConfigError as TrackConfigError, PRESETS};
use railgreen_precompute::model::track_info::{TrackInfo, decay_rates};
use railgreen_precompute::receptance::{Method, solver, sweep};
use railgreen_precompute::table::build::build_table;
use railgreen_precompute::table::describe::table_json;
use railgreen_precompute::table::file::{FileError, TableBytes};
use railgreen_precompute::table::scenario::{Scenario, TailKind};

create_exception!(
    railgreen,
    RailgreenError,
    PyValueError,
    "Base of every railgreen error (a ValueError)."
);
create_exception!(
    railgreen,
    ConfigError,
    RailgreenError,
    "Bad track or scenario parameters (the field and what it must satisfy)."
);
create_exception!(
    railgreen,
    TableError,
    RailgreenError,
    "Bytes that are not a valid railgreen table (truncated, corrupt, wrong version)."
);
create_exception!(
    railgreen,
    KernelError,
    RailgreenError,
    "A kernel call refused (non-finite load, wrong number of loads); the state is unchanged."
);
create_exception!(
    railgreen,
    SolveError,
    RailgreenError,
    "The full solver failed at a frequency, or a table build failed."
);
create_exception!(
    railgreen,
    InternalError,
    RailgreenError,
    "A broken invariant of railgreen itself, not the input's fault (please report it)."
);

/// A solver failure as its exception: `InternalError` for the solver's own
/// fault, `SolveError` for the input's.
fn solve_error(e: railgreen_precompute::receptance::SolveError) -> PyErr {
    if e.is_internal() {
        InternalError::new_err(e.to_string())
    } else {
        SolveError::new_err(e.to_string())
    }
}

/// A table build failure as its exception: bad parameters are a
/// `ConfigError`, solver failures as [`solve_error`], a table over the
/// limits a `SolveError`, anything else (encoding, tail fit) an `InternalError`.
fn build_error(e: railgreen_precompute::table::build::BuildError) -> PyErr {
    use railgreen_precompute::table::build::BuildError;
    match e {
        BuildError::Config(e) => config_error(e),
        BuildError::Solve(e) => solve_error(e),
        BuildError::TooLarge(e) => SolveError::new_err(e.to_string()),
        e => InternalError::new_err(e.to_string()),
    }
}

/// A table file that could not be opened: `OSError` for the file system,
/// `TableError` for the bytes (or a file over the byte limit).
/// The reader's own message, after the path when the bytes came from a file.
fn file_error(e: FileError) -> PyErr {
    match e {
        FileError::Io { path, source } => {
            PyOSError::new_err(format!("{}: cannot read: {source}", path.display()))
        }
        FileError::Table { path, error } => TableError::new_err(named(&path, error)),
        FileError::Set { path, error } => TableError::new_err(named(&path, error)),
        e @ FileError::TooLarge { .. } => TableError::new_err(e.to_string()),
    }
}

/// `path: error`, or the error alone for bytes given in memory.
fn named(path: &std::path::Path, error: impl std::fmt::Display) -> String {
    if path.as_os_str() == railgreen_precompute::table::file::IN_MEMORY {
        error.to_string()
    } else {
        format!("{}: {error}", path.display())
    }
}

fn config_error(e: impl std::fmt::Display) -> PyErr {
    ConfigError::new_err(e.to_string())
}

/// A JSON value as Python objects (dict, list, float, int, str, bool, None).
fn to_py(py: Python<'_>, v: &serde_json::Value) -> PyResult<Py<PyAny>> {
    use serde_json::Value;
    Ok(match v {
        Value::Null => py.None(),
        Value::Bool(b) => b.into_pyobject(py)?.to_owned().into_any().unbind(),
        Value::Number(n) => match (n.as_i64(), n.as_f64()) {
            (Some(i), _) if !n.is_f64() => i.into_pyobject(py)?.into_any().unbind(),
            (_, Some(f)) => f.into_pyobject(py)?.into_any().unbind(),
            _ => py.None(),
        },
        Value::String(s) => s.into_pyobject(py)?.into_any().unbind(),
        Value::Array(a) => {
            let items: Vec<Py<PyAny>> = a.iter().map(|x| to_py(py, x)).collect::<PyResult<_>>()?;
            PyList::new(py, items)?.into_any().unbind()
        }
        Value::Object(o) => {
            let d = PyDict::new(py);
            for (k, x) in o {
                d.set_item(k, to_py(py, x)?)?;
            }
            d.into_any().unbind()
        }
    })
}

/// Finite values or a `ConfigError` naming `what`.
fn finite(what: &str, v: &[f64]) -> PyResult<()> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(config_error(format!(
            "{what}: value {i} is {} (must be finite)",
            v[i]
        ))),
        None => Ok(()),
    }
}

/// Track parameters: a Timoshenko rail on discrete supports every sleeper bay.
///
/// Parameters read as attributes in the file schema's names
/// (`track.rail.E`, `track.support.d`); `replace({"rail.E": 2.0e11})` gives
/// a changed, validated copy.
#[pyclass(module = "railgreen", frozen, eq)]
#[derive(Clone, PartialEq)]
struct Track {
    inner: railgreen_precompute::Track,
}

impl Track {
    fn json(&self) -> serde_json::Value {
        serde_json::to_value(&self.inner).unwrap_or_default()
    }
}

#[pymethods]
impl Track {
    /// A built-in track: "paper", "pad-sleeper-ballast" or "one-layer".
    #[staticmethod]
    fn preset(name: &str) -> PyResult<Self> {
        railgreen_precompute::Track::preset(name)
            .map(|inner| Track { inner })
            .ok_or_else(|| {
                config_error(format!(
                    "unknown track preset `{name}` (presets: {})",
                    PRESETS.join(", ")
                ))
            })
    }

    /// A track from a TOML file (a path) or from TOML text (the schema of
    /// `railgreen track-info --toml`), validated.
    #[staticmethod]
    fn from_toml(path_or_str: &Bound<'_, PyAny>) -> PyResult<Self> {
        let text_or_path: String = match path_or_str.extract::<String>() {
            Ok(s) => s,
            Err(_) => path_or_str
                .extract::<PathBuf>()?
                .to_string_lossy()
                .into_owned(),
        };
        let is_file = !text_or_path.contains('\n') && std::path::Path::new(&text_or_path).is_file();
        let inner = if is_file {
            railgreen_precompute::Track::load(&text_or_path)
        } else if text_or_path.contains('=') {
            railgreen_precompute::Track::from_toml_str(&text_or_path)
        } else {
            Err(TrackConfigError {
                field: String::new(),
                message: format!("`{text_or_path}` is neither a readable file nor TOML text"),
            })
        }
        .map_err(config_error)?;
        Ok(Track { inner })
    }

    /// The parameters as TOML text (the file schema).
    fn to_toml(&self) -> String {
        self.inner.to_toml()
    }

    /// The parameters as a nested dict (the file schema's names).
    fn to_dict(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        to_py(py, &self.json())
    }

    /// A copy with the parameters at dotted keys changed, validated
    /// (e.g. `{"rail.E": 2.0e11, "support.d": 0.65}`).
    fn replace(&self, changes: HashMap<String, f64>) -> PyResult<Self> {
        let mut v = self.json();
        for (key, value) in &changes {
            let mut at = &mut v;
            for part in key.split('.') {
                at = at
                    .get_mut(part)
                    .ok_or_else(|| config_error(format!("{key}: no such track parameter")))?;
            }
            if !at.is_number() {
                return Err(config_error(format!("{key}: not a numeric parameter")));
            }
            *at = serde_json::json!(value);
        }
        let inner: railgreen_precompute::Track = serde_json::from_value(v).map_err(config_error)?;
        inner.validate().map_err(config_error)?;
        Ok(Track { inner })
    }

    /// Sleeper spacing d, m.
    #[getter]
    fn sleeper_bay_m(&self) -> f64 {
        self.inner.support.d
    }

    fn __getattr__(&self, py: Python<'_>, name: &str) -> PyResult<Py<PyAny>> {
        attribute(py, &self.json(), "Track", name)
    }

    fn __dir__(&self) -> Vec<String> {
        let mut names: Vec<String> = match self.json() {
            serde_json::Value::Object(o) => o.keys().cloned().collect(),
            _ => Vec::new(),
        };
        names.extend(
            [
                "preset",
                "from_toml",
                "to_toml",
                "to_dict",
                "replace",
                "sleeper_bay_m",
            ]
            .map(String::from),
        );
        names
    }

    fn __repr__(&self) -> String {
        format!(
            "Track(name={:?}, sleeper_bay_m={})",
            self.inner.name, self.inner.support.d
        )
    }
}

/// A group of track parameters (`track.rail`, `track.support.pad`), read-only.
#[pyclass(module = "railgreen", frozen)]
struct Params {
    path: String,
    value: serde_json::Value,
}

#[pymethods]
impl Params {
    fn __getattr__(&self, py: Python<'_>, name: &str) -> PyResult<Py<PyAny>> {
        attribute(py, &self.value, &self.path, name)
    }

    fn __dir__(&self) -> Vec<String> {
        match &self.value {
            serde_json::Value::Object(o) => o.keys().cloned().collect(),
            _ => Vec::new(),
        }
    }

    /// The group as a dict.
    fn to_dict(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        to_py(py, &self.value)
    }

    fn __repr__(&self) -> String {
        format!("{}({})", self.path, self.value)
    }
}

fn attribute(py: Python<'_>, v: &serde_json::Value, path: &str, name: &str) -> PyResult<Py<PyAny>> {
    match v.get(name) {
        Some(x @ serde_json::Value::Object(_)) => Ok(Py::new(
            py,
            Params {
                path: format!("{path}.{name}"),
                value: x.clone(),
            },
        )?
        .into_any()),
        Some(x) => to_py(py, x),
        None => Err(PyAttributeError::new_err(format!(
            "{path} has no parameter `{name}`"
        ))),
    }
}

/// Cross receptances `G(x, ξ, f)` (m/N) of the rail for a unit force at
/// `source_m` (from a sleeper) at `source_m + distances_m`: complex array
/// `[distance, frequency]`. `method`: "periodic" (exact infinite periodic
/// track) or "direct" (free rail plus `bays` bays of supports).
#[pyfunction]
#[pyo3(signature = (track, source_m, distances_m, frequencies_hz, method = "periodic", bays = 50))]
fn receptance<'py>(
    py: Python<'py>,
    track: &Track,
    source_m: f64,
    distances_m: Vec<f64>,
    frequencies_hz: Vec<f64>,
    method: &str,
    bays: usize,
) -> PyResult<Bound<'py, PyArray2<Complex64>>> {
    finite("source_m", &[source_m])?;
    finite("distances_m", &distances_m)?;
    finite("frequencies_hz", &frequencies_hz)?;
    if let Some(f) = frequencies_hz.iter().find(|f| **f < 0.0) {
        return Err(config_error(format!("frequencies_hz: {f} is negative")));
    }
    let method = match method {
        "periodic" => Method::Periodic,
        "direct" if bays >= 2 => Method::Direct { bays },
        "direct" => return Err(config_error("bays: must be >= 2")),
        m => {
            return Err(config_error(format!(
                "method: `{m}` is not periodic or direct"
            )));
        }
    };
    let xs: Vec<f64> = distances_m.iter().map(|r| source_m + r).collect();
    let track = track.inner.clone();
    let g = py
        .detach(|| {
            sweep(
                solver(&track, method).as_ref(),
                &frequencies_hz,
                source_m,
                &xs,
            )
        })
        .map_err(solve_error)?;
    let (nd, nf) = (xs.len(), frequencies_hz.len());
    let mut out = Array2::<Complex64>::zeros((nd, nf));
    for (f, row) in g.iter().enumerate() {
        for (j, r) in row.iter().enumerate() {
            out[(j, f)] = r[0];
        }
    }
    Ok(out.into_pyarray(py))
}

/// Derived quantities of a track (static stiffness, pinned-pinned and
/// cut-off frequencies, resonances, critical speed): what `railgreen
/// track-info` prints, as a dict.
#[pyfunction]
fn track_info(py: Python<'_>, track: &Track) -> PyResult<Py<PyAny>> {
    let t = track.inner.clone();
    let info = py.detach(|| TrackInfo::compute(&t)).map_err(solve_error)?;
    to_py(py, &serde_json::to_value(&info).unwrap_or_default())
}

/// Two 1-D float arrays.
type ArrayPair<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);

/// Track decay rate per one-third-octave band (EN 15461 definition):
/// `(centre_hz, decay_rate_db_per_m)` as two arrays.
#[pyfunction]
#[pyo3(signature = (track, lines_per_band = 16))]
fn decay_rate<'py>(
    py: Python<'py>,
    track: &Track,
    lines_per_band: usize,
) -> PyResult<ArrayPair<'py>> {
    if lines_per_band == 0 {
        return Err(config_error("lines_per_band: must be > 0"));
    }
    let t = track.inner.clone();
    let bands = py
        .detach(|| decay_rates(&t, lines_per_band))
        .map_err(solve_error)?;
    let centre: Vec<f64> = bands.iter().map(|b| b.centre_hz).collect();
    let rate: Vec<f64> = bands.iter().map(|b| b.decay_rate_db_per_m).collect();
    Ok((centre.into_pyarray(py), rate.into_pyarray(py)))
}

/// A Green's-matrix table: the bytes `railgreen precompute` writes, checked.
#[pyclass(module = "railgreen", frozen)]
struct Table {
    /// The validated, aligned bytes; what needs the weights views them
    /// again (no copy, no second full check).
    bytes: Arc<Checked>,
    /// The header's facts, read from the one view made when the bytes were
    /// checked: core's only view of a table checks the CRC and every weight
    /// again, which the getters need not pay for.
    facts: Facts,
    /// The same bytes as a Python object, made on first use (`to_bytes`,
    /// the zero-copy `weights` view).
    py_bytes: std::sync::OnceLock<Py<PyBytes>>,
    report: Option<serde_json::Value>,
}

impl Table {
    fn from_vec(bytes: &[u8], report: Option<serde_json::Value>) -> PyResult<Self> {
        Table::of(TableBytes::from_bytes(bytes).map_err(file_error)?, report)
    }

    /// A Table on validated bytes: one table, not a table set.
    fn of(bytes: TableBytes, report: Option<serde_json::Value>) -> PyResult<Self> {
        if bytes.is_set() {
            return Err(TableError::new_err(
                "a table set, not one table (railgreen.Table holds a single table)",
            ));
        }
        let checked = Checked::of(bytes)?;
        let facts = Facts::of(&view(&checked)?, checked.bytes.bytes().len());
        Ok(Table {
            bytes: Arc::new(checked),
            facts,
            py_bytes: std::sync::OnceLock::new(),
            report,
        })
    }

    /// The parsed table (checked when the Table was made; viewed again here).
    fn table(&self) -> PyResult<railgreen_core::Table<'_>> {
        view(&self.bytes)
    }

    fn py_bytes<'py>(&self, py: Python<'py>) -> &Bound<'py, PyBytes> {
        self.py_bytes
            .get_or_init(|| PyBytes::new(py, self.bytes.bytes.bytes()).unbind())
            .bind(py)
    }
}

/// A table's header as the getters give it.
struct Facts {
    n_loads: usize,
    n_phases: usize,
    n_lags: usize,
    n_modes: usize,
    dt_s: f64,
    speed_m_per_s: f64,
    estimated_error: f64,
    storage: &'static str,
    /// Every header field and the tail's modes (`railgreen inspect`'s JSON).
    header: serde_json::Value,
}

impl Facts {
    /// The facts of `t`, a table of `len` bytes.
    fn of(t: &railgreen_core::Table<'_>, len: usize) -> Self {
        Facts {
            n_loads: t.n_loads(),
            n_phases: t.n_phases(),
            n_lags: t.n_lags(),
            n_modes: t.n_modes(),
            dt_s: t.dt_s(),
            speed_m_per_s: t.speed_m_per_s(),
            estimated_error: t.header().estimated_error,
            storage: match t.storage() {
                Storage::F32 => "f32",
                Storage::I16 => "i16",
            },
            header: table_json(t, len),
        }
    }
}

/// The checked bytes of one table, shared by a Table and its Kernels, and
/// the record of their one full check: every later view reopens them
/// without the passes over the whole table (the bytes never change).
struct Checked {
    bytes: TableBytes,
    check: railgreen_core::table::Checked,
}

impl Checked {
    fn of(bytes: TableBytes) -> PyResult<Self> {
        let check = railgreen_core::table::Checked::of(bytes.bytes())
            .map_err(|e| TableError::new_err(e.to_string()))?;
        Ok(Checked { bytes, check })
    }
}

/// The table in `checked` (validated when it was made, so this only fails
/// if that invariant is broken).
fn view(checked: &Checked) -> PyResult<railgreen_core::Table<'_>> {
    railgreen_core::Table::reopen(checked.bytes.bytes(), checked.check)
        .map_err(|e| InternalError::new_err(format!("a checked table no longer reads: {e}")))
}

#[pymethods]
impl Table {
    /// Reads and checks a table file (magic, version, sizes, CRC-32, the
    /// tail's mode order), as the command line does: a file longer than
    /// `max_bytes` (default: no limit) is refused unread, the header is
    /// checked before the rest is read.
    #[staticmethod]
    #[pyo3(signature = (path, max_bytes=None))]
    fn open(py: Python<'_>, path: PathBuf, max_bytes: Option<u64>) -> PyResult<Self> {
        let max = max_bytes.unwrap_or(u64::MAX);
        let bytes = py
            .detach(|| railgreen_precompute::table::file::open(&path, max))
            .map_err(file_error)?;
        Table::of(bytes, None)
            .map_err(|e| TableError::new_err(format!("{}: {}", path.display(), e.value(py))))
    }

    /// Checks table bytes (e.g. read elsewhere) and wraps them.
    #[staticmethod]
    fn from_bytes(data: &[u8]) -> PyResult<Self> {
        Table::from_vec(data, None)
    }

    /// Writes the table to `path` atomically (a temporary file in the same
    /// folder, written, synced and renamed onto `path`); a folder, a device
    /// or a FIFO is refused.
    fn save(&self, path: PathBuf) -> PyResult<()> {
        railgreen_precompute::io::write_atomic(&path, self.bytes.bytes.bytes(), &[])
            .map_err(|e| PyOSError::new_err(e.to_string()))
    }

    /// The table file's bytes.
    fn to_bytes(&self, py: Python<'_>) -> Py<PyBytes> {
        self.py_bytes(py).clone().unbind()
    }

    /// Every header field and the tail's modes (what `railgreen inspect` prints), as a dict.
    #[getter]
    fn header(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        to_py(py, &self.facts.header)
    }

    /// The build's report (memory, modes, each error term, build time) when
    /// built by `precompute` in this process; None for an opened file.
    #[getter]
    fn report(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        match &self.report {
            Some(r) => to_py(py, r),
            None => Ok(py.None()),
        }
    }

    /// The estimated relative RMS error stored in the table.
    #[getter]
    fn estimated_error(&self) -> f64 {
        self.facts.estimated_error
    }

    /// Number of loads N.
    #[getter]
    fn n_loads(&self) -> usize {
        self.facts.n_loads
    }

    /// Full-rate lags H (the head).
    #[getter]
    fn n_lags(&self) -> usize {
        self.facts.n_lags
    }

    /// Stored phases P per sleeper bay.
    #[getter]
    fn n_phases(&self) -> usize {
        self.facts.n_phases
    }

    /// Tail modes M (0: full rate only).
    #[getter]
    fn n_modes(&self) -> usize {
        self.facts.n_modes
    }

    /// Time step, s.
    #[getter]
    fn dt_s(&self) -> f64 {
        self.facts.dt_s
    }

    /// Train speed, m/s.
    #[getter]
    fn speed_m_per_s(&self) -> f64 {
        self.facts.speed_m_per_s
    }

    /// The head weights W[p, k, i, l] (m/N): phase p, receiver load k,
    /// source load i, lag l; shape (P, N, N, H). For an f32 table a read-only
    /// view of the table's bytes (no copy); for an i16 table the dequantised
    /// weights (a copy).
    fn weights<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let t = self.table()?;
        let shape = (t.n_phases(), t.n_loads(), t.n_loads(), t.n_lags());
        match t.payload() {
            railgreen_core::Payload::F32(w) => {
                let offset = w.as_ptr() as usize - self.bytes.bytes.bytes().as_ptr() as usize;
                let np = py.import("numpy")?;
                let kwargs = PyDict::new(py);
                kwargs.set_item("dtype", "<f4")?;
                kwargs.set_item("count", w.len())?;
                kwargs.set_item("offset", offset)?;
                np.call_method("frombuffer", (self.py_bytes(py),), Some(&kwargs))?
                    .call_method1("reshape", (shape,))
            }
            railgreen_core::Payload::I16 { scales, values } => {
                let l = t.n_lags().max(1);
                let w: Vec<f32> = values
                    .iter()
                    .enumerate()
                    .map(|(j, &c)| scales.get(j / l).copied().unwrap_or(0.0) * f32::from(c))
                    .collect();
                let a = numpy::ndarray::Array::from_shape_vec(shape, w)
                    .map_err(|e| TableError::new_err(e.to_string()))?;
                Ok(a.into_pyarray(py).into_any())
            }
        }
    }

    fn __len__(&self) -> usize {
        self.bytes.bytes.bytes().len()
    }

    fn __repr__(&self) -> String {
        let f = &self.facts;
        format!(
            "Table(n_loads={}, n_phases={}, n_lags={}, n_modes={}, dt_s={:e}, speed_m_per_s={}, storage={}, bytes={}, estimated_error={:.3e})",
            f.n_loads,
            f.n_phases,
            f.n_lags,
            f.n_modes,
            f.dt_s,
            f.speed_m_per_s,
            f.storage,
            self.bytes.bytes.bytes().len(),
            f.estimated_error
        )
    }
}

/// Builds the table of a moving-load scenario (what `railgreen precompute`
/// does). `progress(stage, done, total)` is called as the build goes
/// (from worker threads, with the GIL); an exception it raises is raised
/// after the build.
#[pyfunction]
#[pyo3(signature = (
    track, speed_m_per_s, positions_m, *, dt_s = None, frequency_hz = None,
    samples_per_period = None, accuracy = 1e-3, phases = None, memory_s = None,
    storage = "f32", tail = "modal", points_per_bay = None, progress = None
))]
#[allow(clippy::too_many_arguments)]
fn precompute(
    py: Python<'_>,
    track: &Track,
    speed_m_per_s: f64,
    positions_m: Vec<f64>,
    dt_s: Option<f64>,
    frequency_hz: Option<f64>,
    samples_per_period: Option<f64>,
    accuracy: f64,
    phases: Option<usize>,
    memory_s: Option<f64>,
    storage: &str,
    tail: &str,
    points_per_bay: Option<usize>,
    progress: Option<Py<PyAny>>,
) -> PyResult<Table> {
    if dt_s.is_some() && samples_per_period.is_some() {
        return Err(config_error(
            "dt_s conflicts with samples_per_period: both set the time step; give one of them",
        ));
    }
    let mut s = Scenario::paper(speed_m_per_s);
    s.load_positions_m = positions_m;
    if dt_s.is_some() {
        s.samples_per_period = None;
        s.dt_s = dt_s;
    }
    if let Some(f) = frequency_hz {
        s.frequency_hz = Some(f);
    }
    if samples_per_period.is_some() {
        s.samples_per_period = samples_per_period;
    }
    s.accuracy = accuracy;
    s.phases = phases;
    s.memory_s = memory_s;
    s.storage = match storage {
        "f32" => Storage::F32,
        "i16" => Storage::I16,
        other => {
            return Err(config_error(format!(
                "storage: `{other}` is not f32 or i16"
            )));
        }
    };
    s.tail = match tail {
        "modal" => TailKind::Modal,
        "none" => TailKind::None,
        other => {
            return Err(config_error(format!(
                "tail: `{other}` is not modal or none"
            )));
        }
    };
    if let Some(p) = points_per_bay {
        s.points_per_bay = p;
    }
    s.validate_for(&track.inner).map_err(config_error)?;
    let t = track.inner.clone();
    let callback_error: Mutex<Option<PyErr>> = Mutex::new(None);
    let report_progress = |stage: &str, done: usize, total: usize| {
        if let Some(cb) = &progress {
            Python::attach(|py| {
                if let Err(e) = cb.call1(py, (stage, done, total)) {
                    let mut slot = callback_error.lock().unwrap_or_else(|p| p.into_inner());
                    slot.get_or_insert(e);
                }
            });
        }
    };
    let built = py.detach(|| build_table(&t, &s, &report_progress));
    if let Some(e) = callback_error
        .into_inner()
        .unwrap_or_else(|p| p.into_inner())
    {
        return Err(e);
    }
    let (bytes, report) = built.map_err(build_error)?;
    let report = serde_json::to_value(&report).ok();
    Table::from_vec(&bytes, report)
}

/// The table kernel: one state (ring buffer, tail) on a table; several
/// kernels may share a table. `step` is one loop tick; `run` many, in Rust,
/// without the GIL.
#[pyclass(module = "railgreen")]
struct Kernel {
    table: Py<Table>,
    /// The Table's bytes (shared); each call that steps reopens them (the
    /// header checks only) and makes its kernel on that view: a view kept
    /// between calls would borrow from this struct's own Arc, which safe
    /// Rust cannot express.
    bytes: Arc<Checked>,
    n_loads: usize,
    n_lags: usize,
    n_modes: usize,
    state: HeapState,
}

fn kernel_error(e: railgreen_core::KernelError) -> PyErr {
    KernelError::new_err(e.to_string())
}

impl Kernel {
    fn loads_f32(&self, loads: &[f64]) -> PyResult<Vec<f32>> {
        let n = self.n_loads;
        if loads.len() != n {
            return Err(KernelError::new_err(format!(
                "{} loads given, the table has {n}",
                loads.len()
            )));
        }
        Ok(loads.iter().map(|&x| x as f32).collect())
    }
}

#[pymethods]
impl Kernel {
    /// A kernel state on `table`: the unloaded track at phase 0, step 0.
    #[new]
    fn new(py: Python<'_>, table: Py<Table>) -> PyResult<Self> {
        let (bytes, n_lags, n_modes) = {
            let t = table.bind(py).get();
            (Arc::clone(&t.bytes), t.facts.n_lags, t.facts.n_modes)
        };
        let t = view(&bytes)?;
        let config = railgreen_core::Kernel::new(&t);
        let (n_loads, state) = (config.n_loads(), HeapState::new(&config));
        Ok(Kernel {
            table,
            bytes,
            n_loads,
            n_lags,
            n_modes,
            state,
        })
    }

    /// One step: the rail displacement under each load (m) for this step's
    /// loads (N, one per table load), then the loads enter the history.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        loads_n: PyArrayLike1<'py, f64, AllowTypeChange>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let p = self.loads_f32(loads_n.as_slice()?)?;
        let mut w = vec![0f32; p.len()];
        let t = view(&self.bytes)?;
        let mut state = self.state.view();
        railgreen_core::Kernel::new(&t)
            .step(&mut state, &p, &mut w)
            .map_err(kernel_error)?;
        Ok(w.iter()
            .map(|&x| f64::from(x))
            .collect::<Vec<_>>()
            .into_pyarray(py))
    }

    /// Many steps: `loads_n[step, load]` (N) in, displacements `[step, load]`
    /// (m) out. The loop runs in Rust without the GIL; a non-finite load
    /// stops it with a KernelError naming the step (the steps before it are
    /// kept in the state).
    fn run<'py>(
        &mut self,
        py: Python<'py>,
        loads_n: PyArrayLike2<'py, f64, AllowTypeChange>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let a = loads_n.as_array();
        let (steps, n) = a.dim();
        if n != self.n_loads {
            return Err(KernelError::new_err(format!(
                "loads have {n} columns, the table has {} loads",
                self.n_loads
            )));
        }
        let p: Vec<f32> = a.iter().map(|&x| x as f32).collect();
        let t = view(&self.bytes)?;
        let config = &railgreen_core::Kernel::new(&t);
        let state = &mut self.state;
        let result = py.detach(|| {
            let mut out = vec![0f32; steps * n];
            let mut view = state.view();
            for (k, (pk, wk)) in p
                .chunks_exact(n.max(1))
                .zip(out.chunks_exact_mut(n.max(1)))
                .enumerate()
            {
                config
                    .step(&mut view, pk, wk)
                    .map_err(|e| format!("step {k}: {e}"))?;
            }
            Ok::<_, String>(out)
        });
        let out = result.map_err(KernelError::new_err)?;
        let out: Vec<f64> = out.iter().map(|&x| f64::from(x)).collect();
        let a = Array2::from_shape_vec((steps, n), out)
            .map_err(|e| KernelError::new_err(e.to_string()))?;
        Ok(a.into_pyarray(py))
    }

    /// Pushes the loads (N) without computing the displacement.
    fn push(&mut self, loads_n: PyArrayLike1<'_, f64, AllowTypeChange>) -> PyResult<()> {
        let p = self.loads_f32(loads_n.as_slice()?)?;
        let t = view(&self.bytes)?;
        let mut state = self.state.view();
        railgreen_core::Kernel::new(&t)
            .advance(&mut state, &p, ())
            .map_err(kernel_error)
    }

    /// Fills the history with constant loads (N), as if acting forever (the
    /// static wheel loads); phase and step count are kept.
    fn prefill(&mut self, loads_n: PyArrayLike1<'_, f64, AllowTypeChange>) -> PyResult<()> {
        let p = self.loads_f32(loads_n.as_slice()?)?;
        let t = view(&self.bytes)?;
        let mut state = self.state.view();
        railgreen_core::Kernel::new(&t)
            .prefill(&mut state, &p)
            .map_err(kernel_error)
    }

    /// Back to the unloaded track at phase 0 and step 0.
    fn reset(&mut self) {
        self.state.view().reset();
    }

    /// Steps pushed since construction or reset.
    #[getter]
    fn steps(&mut self) -> u64 {
        self.state.view().cursor().steps()
    }

    /// The table this kernel reads.
    #[getter]
    fn table(&self, py: Python<'_>) -> Py<Table> {
        self.table.clone_ref(py)
    }

    fn __repr__(&mut self) -> String {
        format!(
            "Kernel(n_loads={}, n_lags={}, n_modes={}, steps={}, table_bytes={})",
            self.n_loads,
            self.n_lags,
            self.n_modes,
            self.state.view().cursor().steps(),
            self.bytes.bytes.bytes().len()
        )
    }
}

/// The wheels of a run: one default wheel per load, or a list of dicts
/// `{"unsprung_mass_kg", "static_load_n", "hertz_n_per_m1_5"}`.
fn wheels_of(
    wheels: Option<Vec<HashMap<String, f64>>>,
    n: usize,
) -> PyResult<Vec<railgreen_core::Wheel>> {
    let Some(list) = wheels else {
        return Ok(vec![railgreen_precompute::model::wheel::default_wheel(); n]);
    };
    list.iter()
        .enumerate()
        .map(|(k, w)| {
            let get = |key: &str| {
                w.get(key)
                    .copied()
                    .ok_or_else(|| config_error(format!("wheels[{k}]: `{key}` missing")))
            };
            let wheel = railgreen_core::Wheel {
                unsprung_mass_kg: get("unsprung_mass_kg")? as f32,
                static_load_n: get("static_load_n")? as f32,
                hertz_n_per_m1_5: get("hertz_n_per_m1_5")? as f32,
            };
            let ok = [
                wheel.unsprung_mass_kg,
                wheel.static_load_n,
                wheel.hertz_n_per_m1_5,
            ]
            .iter()
            .all(|x| x.is_finite() && *x > 0.0);
            if ok {
                Ok(wheel)
            } else {
                Err(config_error(format!(
                    "wheels[{k}]: every value must be finite and > 0"
                )))
            }
        })
        .collect()
}

/// `rows[step][wheel]` as an array `[step, wheel]`.
fn rows_array<'py, T: numpy::Element + Copy>(
    py: Python<'py>,
    rows: &[Vec<T>],
    n: usize,
) -> PyResult<Bound<'py, PyArray2<T>>> {
    let flat: Vec<T> = rows.iter().flat_map(|r| r.iter().copied()).collect();
    Array2::from_shape_vec((rows.len(), n), flat)
        .map(|a| a.into_pyarray(py))
        .map_err(|e| KernelError::new_err(e.to_string()))
}

/// The coupled wheel–rail run of `railgreen interact`: one wheel on a Hertz
/// spring per table load riding the kernel over `roughness` (the CLI's
/// `--roughness` spec, e.g. "sine:wavelength=0.05,amplitude=20e-6" or
/// "random:..."), from static equilibrium, for `steps` steps. Returns a dict
/// of arrays `[step, wheel]`: time_s (per step), position_m, roughness_m,
/// contact_force_n, wheel_displacement_m, wheel_acceleration_m_per_s2,
/// rail_displacement_m, in_contact (bool); plus `notes`.
#[pyfunction]
#[pyo3(signature = (table, roughness, steps, wheels = None))]
fn interact(
    py: Python<'_>,
    table: &Table,
    roughness: &str,
    steps: usize,
    wheels: Option<Vec<HashMap<String, f64>>>,
) -> PyResult<Py<PyAny>> {
    use railgreen_precompute::run::interact::{prepare_roughness, run_coupled};
    let t = table.table()?;
    let n = t.n_loads();
    if steps < 2 {
        return Err(config_error("steps: must be >= 2"));
    }
    let wheels = wheels_of(wheels, n)?;
    let mut profile = railgreen_precompute::model::roughness::Roughness::parse(roughness)
        .map_err(|e| config_error(format!("roughness: {e}")))?;
    let notes = prepare_roughness(&mut profile, &t, steps)
        .map_err(|e| config_error(format!("roughness: {e}")))?;
    let run = py
        .detach(|| run_coupled(&t, &wheels, &|x| profile.at_m(x), steps - 1))
        .map_err(|e| KernelError::new_err(format!("coupled run: {e}")))?;
    let pick = |f: &dyn Fn(&railgreen_precompute::run::interact::WheelSample) -> f64| {
        run.samples
            .iter()
            .map(|row| row.iter().map(f).collect::<Vec<f64>>())
            .collect::<Vec<_>>()
    };
    let d = PyDict::new(py);
    let time: Vec<f64> = (0..run.samples.len())
        .map(|k| k as f64 * run.dt_s)
        .collect();
    d.set_item("time_s", time.into_pyarray(py))?;
    d.set_item("position_m", rows_array(py, &pick(&|s| s.position_m), n)?)?;
    d.set_item("roughness_m", rows_array(py, &pick(&|s| s.roughness_m), n)?)?;
    d.set_item(
        "contact_force_n",
        rows_array(py, &pick(&|s| s.contact_force_n), n)?,
    )?;
    d.set_item(
        "wheel_displacement_m",
        rows_array(py, &pick(&|s| s.wheel_displacement_m), n)?,
    )?;
    d.set_item(
        "wheel_acceleration_m_per_s2",
        rows_array(py, &pick(&|s| s.wheel_acceleration_m_per_s2), n)?,
    )?;
    d.set_item(
        "rail_displacement_m",
        rows_array(py, &pick(&|s| s.rail_displacement_m), n)?,
    )?;
    let contact: Vec<Vec<bool>> = run
        .samples
        .iter()
        .map(|row| row.iter().map(|s| s.in_contact).collect())
        .collect();
    d.set_item("in_contact", rows_array(py, &contact, n)?)?;
    d.set_item("notes", notes)?;
    Ok(d.into_any().unbind())
}

/// The onboard estimator of `railgreen estimate` over recorded axle-box
/// accelerations `accel_m_per_s2[step, wheel]` (one row per table step, the
/// first at the table's load positions), optionally with the suspension
/// forces `suspension_force_n[step, wheel]` (N). Returns a dict of arrays
/// `[step, wheel]`: contact_force_n, rail_displacement_m, roughness_m,
/// in_contact; `settled[step]`, true from the step where the start-up is
/// over and the estimates are valid; and `settled_from_step`, that step's
/// index (it may be beyond the run).
#[pyfunction]
#[pyo3(signature = (table, accel_m_per_s2, wheels = None, highpass_wavelength_m = 1.0, suspension_force_n = None))]
fn estimate<'py>(
    py: Python<'py>,
    table: &Table,
    accel_m_per_s2: PyArrayLike2<'py, f64, AllowTypeChange>,
    wheels: Option<Vec<HashMap<String, f64>>>,
    highpass_wavelength_m: f64,
    suspension_force_n: Option<PyArrayLike2<'py, f64, AllowTypeChange>>,
) -> PyResult<Py<PyAny>> {
    use railgreen_precompute::run::estimate::run_estimator;
    let t = table.table()?;
    let n = t.n_loads();
    let wheels = wheels_of(wheels, n)?;
    if !(highpass_wavelength_m.is_finite() && highpass_wavelength_m > 0.0) {
        return Err(config_error(
            "highpass_wavelength_m: must be finite and > 0",
        ));
    }
    let rows = |a: &PyArrayLike2<'py, f64, AllowTypeChange>| -> Vec<Vec<f64>> {
        a.as_array()
            .rows()
            .into_iter()
            .map(|r| r.to_vec())
            .collect()
    };
    let accel = rows(&accel_m_per_s2);
    let force = suspension_force_n.as_ref().map(rows);
    let config = railgreen_core::EstimatorConfig::for_speed(
        t.speed_m_per_s() as f32,
        highpass_wavelength_m as f32,
    );
    let run = py
        .detach(|| run_estimator(&t, &wheels, config, &accel, force.as_deref()))
        .map_err(|e| KernelError::new_err(format!("estimate: {e}")))?;
    let d = PyDict::new(py);
    d.set_item("contact_force_n", rows_array(py, &run.contact_force_n, n)?)?;
    d.set_item("rail_displacement_m", rows_array(py, &run.rail_m, n)?)?;
    d.set_item("roughness_m", rows_array(py, &run.roughness_m, n)?)?;
    d.set_item("in_contact", rows_array(py, &run.in_contact, n)?)?;
    let settled: Vec<bool> = (0..run.contact_force_n.len())
        .map(|step| step >= run.settled_from_row)
        .collect();
    d.set_item("settled", PyArray1::from_vec(py, settled))?;
    d.set_item("settled_from_step", run.settled_from_row)?;
    Ok(d.into_any().unbind())
}

/// The extension module.
#[pymodule]
fn _railgreen(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add_class::<Track>()?;
    m.add_class::<Params>()?;
    m.add_class::<Table>()?;
    m.add_class::<Kernel>()?;
    m.add_function(wrap_pyfunction!(receptance, m)?)?;
    m.add_function(wrap_pyfunction!(track_info, m)?)?;
    m.add_function(wrap_pyfunction!(decay_rate, m)?)?;
    m.add_function(wrap_pyfunction!(precompute, m)?)?;
    m.add_function(wrap_pyfunction!(interact, m)?)?;
    m.add_function(wrap_pyfunction!(estimate, m)?)?;
    m.add("RailgreenError", py.get_type::<RailgreenError>())?;
    m.add("ConfigError", py.get_type::<ConfigError>())?;
    m.add("TableError", py.get_type::<TableError>())?;
    m.add("KernelError", py.get_type::<KernelError>())?;
    m.add("SolveError", py.get_type::<SolveError>())?;
    m.add("InternalError", py.get_type::<InternalError>())?;
    m.add("PRESETS", PRESETS.to_vec())?;
    Ok(())
}
