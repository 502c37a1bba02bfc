//! # towfleet-py: the `towfleet` Python module
//!
//! Bindings of `towfleet-sim` built by maturin into an abi3 wheel (docs/python.md):
//! [`run`] a scenario (TOML text or a dict) into its summary (a dict, the `summary.json` of
//! `towfleet run`) and its trajectory (numpy arrays, one copy from the recording), [`check`]
//! one, step one from Python ([`PySimulation`]: `step`, `state`, `set_target` and
//! `set_obstacle` between steps) and run a [`sweep`] into its rows, on several threads, and
//! optionally into the sweep folder `towfleet sweep` writes (`towfleet_cli::sweep::run_into`).
//! The long Rust work (`run`, `Simulation.step`, `sweep`) runs with the GIL released.
//! Configuration errors become `towfleet.ConfigError` (a `ValueError`) carrying the message,
//! file, line and field; run-time errors become `towfleet.SimulationError`.

use numpy::{PyArray1, PyArray2, PyArray3, PyArrayMethods};
use pyo3::create_exception;
use pyo3::exceptions::{PyIndexError, PyOSError, PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyString};
use std::sync::atomic::Ordering;
use std::time::Duration;
use towfleet_sim::nalgebra::Vector2;

use towfleet_cli::sweep::{FolderRun, RESULTS_FILE, run_into};
use towfleet_sim::sweep::{
    Cell, Control, CsvTable, ERROR_COLUMN, STATUS_COLUMNS, SweepError, SweepSpec,
};
use towfleet_sim::{ConfigError, RunOutput, Scenario, SimError, config, scenarios};

create_exception!(
    towfleet,
    ConfigError_,
    PyValueError,
    "A scenario or sweep spec that does not load: `message`, `file`, `line`, `field`."
);
create_exception!(
    towfleet,
    SimulationError,
    PyRuntimeError,
    "A run that failed (a vehicle's state became non-finite, a bad value between steps)."
);

/// The origin errors name for a scenario given as a dict.
const DICT_ORIGIN: &str = "<dict>";

/// A `towfleet.ConfigError` with its attributes set.
fn config_error(
    py: Python<'_>,
    message: String,
    file: Option<String>,
    line: Option<usize>,
    field: Option<String>,
) -> PyErr {
    let err = ConfigError_::new_err(message.clone());
    let value = err.value(py);
    let set = || -> PyResult<()> {
        value.setattr("message", message)?;
        value.setattr("file", file)?;
        value.setattr("line", line)?;
        value.setattr("field", field)?;
        Ok(())
    };
    match set() {
        Ok(()) => err,
        Err(e) => e,
    }
}

fn from_config(py: Python<'_>, e: &ConfigError) -> PyErr {
    let file = match e {
        ConfigError::Io { file, .. }
        | ConfigError::NotAFile { file, .. }
        | ConfigError::TooLarge { file, .. }
        | ConfigError::Parse { file, .. }
        | ConfigError::Invalid { file, .. } => Some(file.clone()),
        _ => None,
    };
    config_error(
        py,
        e.to_string(),
        file,
        e.line(),
        e.field().map(str::to_owned),
    )
}

fn from_sweep(py: Python<'_>, e: &SweepError) -> PyErr {
    if let SweepError::Read(c) = e {
        return from_config(py, c);
    }
    let file = match e {
        SweepError::Parse { file, .. }
        | SweepError::Invalid { file, .. }
        | SweepError::Base { file, .. }
        | SweepError::Axis { file, .. } => Some(file.clone()),
        _ => None,
    };
    config_error(
        py,
        e.to_string(),
        file,
        e.line(),
        e.field().map(str::to_owned),
    )
}

fn from_sim(e: &SimError) -> PyErr {
    SimulationError::new_err(e.to_string())
}

/// The TOML text and its origin of a `config` argument: `None` (the embedded Case 3), a
/// `str` (TOML text) or a dict (written as TOML, errors naming `<dict>`).
fn config_text(config: Option<&Bound<'_, PyAny>>) -> PyResult<(String, String)> {
    let Some(config) = config else {
        return Ok((
            scenarios::PAPER_CASE3.to_owned(),
            scenarios::PAPER_CASE3_ORIGIN.to_owned(),
        ));
    };
    if let Ok(s) = config.downcast::<PyString>() {
        return Ok((s.to_cow()?.into_owned(), "<string>".to_owned()));
    }
    if config.downcast::<PyDict>().is_ok() {
        let value: toml::Value = pythonize::depythonize(config)
            .map_err(|e| PyTypeError::new_err(format!("config: not a TOML document: {e}")))?;
        let text = toml::to_string(&value)
            .map_err(|e| PyTypeError::new_err(format!("config: not a TOML document: {e}")))?;
        return Ok((text, DICT_ORIGIN.to_owned()));
    }
    Err(PyTypeError::new_err(
        "config: expected TOML text (str) or a dict",
    ))
}

fn load(py: Python<'_>, config: Option<&Bound<'_, PyAny>>) -> PyResult<Scenario> {
    let (text, origin) = config_text(config)?;
    config::load_str(&text, &origin).map_err(|e| from_config(py, &e))
}

/// The summary as `towfleet run` writes it (through JSON: a non-finite number is `None`).
fn summary_dict<'py>(py: Python<'py>, out: &RunOutput) -> PyResult<Bound<'py, PyAny>> {
    let json = serde_json::to_value(&out.summary)
        .map_err(|e| SimulationError::new_err(format!("summary: {e}")))?;
    pythonize::pythonize(py, &json).map_err(|e| SimulationError::new_err(format!("summary: {e}")))
}

/// A run's result as a dict: `summary`, `times` (T,), `states` (T, N, 6), `names` (N).
fn result_dict<'py>(py: Python<'py>, out: &RunOutput) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("summary", summary_dict(py, out)?)?;
    let rec = &out.recording;
    let t = rec.times.len();
    let n = rec.vehicles;
    let mut flat = Vec::with_capacity(rec.samples.len() * 6);
    for s in &rec.samples {
        flat.extend_from_slice(&[s.x, s.y, s.psi, s.u, s.v, s.r]);
    }
    let states: Bound<'py, PyArray3<f64>> = PyArray1::from_vec(py, flat).reshape([t, n, 6])?;
    d.set_item("times", PyArray1::from_slice(py, &rec.times))?;
    d.set_item("states", states)?;
    let names: Vec<&str> = out.scene.vehicles.iter().map(|v| v.name.as_str()).collect();
    d.set_item("names", names)?;
    Ok(d)
}

/// Runs a scenario (TOML text, a dict, or `None` for the embedded Case 3) to its end.
#[pyfunction]
#[pyo3(signature = (config=None))]
fn run<'py>(py: Python<'py>, config: Option<&Bound<'py, PyAny>>) -> PyResult<Bound<'py, PyDict>> {
    let scenario = load(py, config)?;
    let out = py
        .allow_threads(|| towfleet_sim::run(&scenario, &mut |_, _, _| {}))
        .map_err(|e| from_sim(&e))?;
    result_dict(py, &out)
}

/// Validates a scenario without running it; returns its name.
#[pyfunction]
#[pyo3(signature = (config=None))]
fn check(py: Python<'_>, config: Option<&Bound<'_, PyAny>>) -> PyResult<String> {
    let scenario = load(py, config)?;
    scenario.validate().map_err(|e| from_sim(&e))?;
    Ok(scenario.name)
}

/// A simulation stepped from Python.
#[pyclass(name = "Simulation", module = "towfleet")]
struct PySimulation {
    sim: Option<towfleet_sim::Simulation>,
}

impl PySimulation {
    fn get(&self) -> PyResult<&towfleet_sim::Simulation> {
        self.sim
            .as_ref()
            .ok_or_else(|| SimulationError::new_err("the simulation was finished"))
    }
    fn get_mut(&mut self) -> PyResult<&mut towfleet_sim::Simulation> {
        self.sim
            .as_mut()
            .ok_or_else(|| SimulationError::new_err("the simulation was finished"))
    }
}

#[pymethods]
impl PySimulation {
    #[new]
    #[pyo3(signature = (config=None))]
    fn new(py: Python<'_>, config: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        let scenario = load(py, config)?;
        let sim = towfleet_sim::Simulation::new(&scenario).map_err(|e| from_sim(&e))?;
        Ok(Self { sim: Some(sim) })
    }

    /// Advances up to `n` steps (fewer if the run finishes); returns the steps taken.
    #[pyo3(signature = (n=1))]
    fn step(&mut self, py: Python<'_>, n: u64) -> PyResult<u64> {
        let sim = self.get_mut()?;
        let before = sim.steps();
        py.allow_threads(|| sim.step_n(n))
            .map_err(|e| from_sim(&e))?;
        Ok(sim.steps() - before)
    }

    /// Simulation time (s).
    #[getter]
    fn time(&self) -> PyResult<f64> {
        Ok(self.get()?.time())
    }

    /// Steps taken.
    #[getter]
    fn steps(&self) -> PyResult<u64> {
        Ok(self.get()?.steps())
    }

    /// True when the run is over (duration, or every target reached with `stop_at_target`).
    #[getter]
    fn finished(&self) -> PyResult<bool> {
        Ok(self.get()?.finished())
    }

    /// The vehicles' names, in scenario order.
    #[getter]
    fn names(&self) -> PyResult<Vec<String>> {
        Ok(self
            .get()?
            .scenario()
            .vehicles
            .iter()
            .map(|v| v.name.clone())
            .collect())
    }

    /// Every vehicle's state now, shape (N, 6): x, y, psi, u, v, r.
    fn state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let sim = self.get()?;
        let mut flat = Vec::with_capacity(sim.vehicles().len() * 6);
        for v in sim.vehicles() {
            let s = &v.state;
            flat.extend_from_slice(&[s.eta.x, s.eta.y, s.eta.z, s.nu.x, s.nu.y, s.nu.z]);
        }
        PyArray1::from_vec(py, flat).reshape([sim.vehicles().len(), 6])
    }

    /// Sets a vehicle's target (m), by name or index, for the next steps.
    fn set_target(&mut self, vehicle: &Bound<'_, PyAny>, target: [f64; 2]) -> PyResult<()> {
        let sim = self.get_mut()?;
        let index = if let Ok(i) = vehicle.extract::<usize>() {
            i
        } else if let Ok(name) = vehicle.extract::<String>() {
            sim.scenario()
                .vehicles
                .iter()
                .position(|v| v.name == name)
                .ok_or_else(|| PyIndexError::new_err(format!("no vehicle is named {name:?}")))?
        } else {
            return Err(PyTypeError::new_err(
                "vehicle: expected a name (str) or an index (int)",
            ));
        };
        if index >= sim.vehicles().len() {
            return Err(PyIndexError::new_err(format!(
                "vehicle {index}: the scenario has {} vehicles",
                sim.vehicles().len()
            )));
        }
        sim.set_target(index, Vector2::new(target[0], target[1]))
            .map_err(|e| from_sim(&e))
    }

    /// Whether the following steps update the summary's per-vehicle tracks (path lengths,
    /// stall clocks, the follower–leader range); on by default
    /// (`towfleet_sim::Simulation::set_track_metrics`). Off, nothing else changes, and the
    /// summary says `tracks_skipped` and reports those fields as not measured.
    fn set_track_metrics(&mut self, on: bool) -> PyResult<()> {
        self.get_mut()?.set_track_metrics(on);
        Ok(())
    }

    /// Moves disc obstacle `index` to `centre` (m), with a new `radius` (m) if given (its
    /// safety distance keeps its margin over the radius), for the next steps
    /// (`towfleet_sim::Simulation::set_obstacle`).
    #[pyo3(signature = (index, centre, radius=None))]
    fn set_obstacle(
        &mut self,
        index: usize,
        centre: [f64; 2],
        radius: Option<f64>,
    ) -> PyResult<()> {
        let sim = self.get_mut()?;
        let count = sim.scenario().obstacles.len();
        if index >= count {
            return Err(PyIndexError::new_err(format!(
                "obstacle {index}: the scenario has {count} disc obstacles"
            )));
        }
        sim.set_obstacle(index, Vector2::new(centre[0], centre[1]), radius)
            .map_err(|e| from_sim(&e))
    }

    /// Every disc obstacle's centre now (m), shape (M, 2).
    fn obstacle_centres<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let sim = self.get()?;
        let c = sim.obstacle_centres();
        let flat: Vec<f64> = c.iter().flat_map(|p| [p.x, p.y]).collect();
        PyArray1::from_vec(py, flat).reshape([c.len(), 2])
    }

    /// Ends the run: its result as `run` returns it (the simulation cannot step after).
    fn finish<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let sim = self
            .sim
            .take()
            .ok_or_else(|| SimulationError::new_err("the simulation was finished"))?;
        result_dict(py, &sim.finish(0.0))
    }
}

fn cell(py: Python<'_>, c: &Cell) -> PyResult<PyObject> {
    Ok(match c {
        Cell::Empty => py.None(),
        Cell::Bool(b) => b.into_pyobject(py)?.to_owned().into_any().unbind(),
        Cell::Int(i) => i.into_pyobject(py)?.into_any().unbind(),
        Cell::UInt(u) => u.into_pyobject(py)?.into_any().unbind(),
        Cell::Float(x) => x.into_pyobject(py)?.into_any().unbind(),
        Cell::Text(s) => s.into_pyobject(py)?.into_any().unbind(),
        _ => py.None(),
    })
}

/// A cell of `results.csv` read back: the `status` and `error` columns as text, any other
/// empty → `None`, `true`/`false` → bool, an integer → int, a number → float, else str.
fn csv_cell(py: Python<'_>, column: &str, text: &str) -> PyResult<PyObject> {
    let c = if column == ERROR_COLUMN || column == STATUS_COLUMNS[0] {
        Cell::Text(text.to_owned())
    } else if text.is_empty() {
        Cell::Empty
    } else if let Ok(b) = text.parse::<bool>() {
        Cell::Bool(b)
    } else if let Ok(i) = text.parse::<i64>() {
        Cell::Int(i)
    } else if let Ok(u) = text.parse::<u64>() {
        Cell::UInt(u)
    } else if let Ok(x) = text.parse::<f64>() {
        Cell::Float(x)
    } else {
        Cell::Text(text.to_owned())
    };
    cell(py, &c)
}

/// Runs `work` with the GIL released on a thread of its own, checking for Python signals
/// (Ctrl-C) every 50 ms: on one, `control.stop` is set (the runs under way finish) and the
/// signal's exception is returned once `work` has ended. Signals are checked once more when
/// `work` has ended, so that a Ctrl-C in its last 50 ms is raised by this call too.
fn interruptible<T: Send>(
    py: Python<'_>,
    control: &Control,
    work: impl FnOnce() -> T + Send,
) -> PyResult<T> {
    let mut signal: Option<PyErr> = None;
    let out = py.allow_threads(|| {
        std::thread::scope(|s| {
            let worker = s.spawn(work);
            while !worker.is_finished() {
                std::thread::sleep(Duration::from_millis(50));
                if signal.is_none()
                    && let Err(e) = Python::with_gil(|py| py.check_signals())
                {
                    control.stop.store(true, Ordering::Relaxed);
                    signal = Some(e);
                }
            }
            worker.join()
        })
    });
    if let Some(e) = signal {
        return Err(e);
    }
    py.check_signals()?;
    out.map_err(|_| SimulationError::new_err("a sweep worker panicked"))
}

/// The number of runs of a sweep spec file.
#[pyfunction]
fn sweep_runs(py: Python<'_>, spec: std::path::PathBuf) -> PyResult<u64> {
    let spec = SweepSpec::load_file(&spec).map_err(|e| from_sweep(py, &e))?;
    Ok(spec.runs())
}

/// Runs a sweep spec file (its base scenario beside it, as `towfleet sweep` reads it), every
/// run or the ones of `runs`, on `threads` threads (`None`: the machine's parallelism, as the
/// command line's `--jobs 0`), with the GIL released; returns one dict per run in the order of
/// `runs`, keyed by `results.csv`'s header (`status` included). With `out`, writes the sweep
/// folder `towfleet sweep SPEC --out OUT` writes (chunks, `results.csv`, `aggregate.csv`,
/// the figures unless `plots=False`; the chunks already there are kept, so an interrupted
/// sweep goes on) and returns the rows of its `results.csv`; `runs` must then be `None`.
#[pyfunction]
#[pyo3(signature = (spec, runs=None, threads=None, out=None, plots=true))]
fn sweep<'py>(
    py: Python<'py>,
    spec: std::path::PathBuf,
    runs: Option<Vec<u64>>,
    threads: Option<usize>,
    out: Option<std::path::PathBuf>,
    plots: bool,
) -> PyResult<Bound<'py, PyList>> {
    let threads = match threads {
        None => 0,
        Some(0) => {
            return Err(PyValueError::new_err(
                "threads: at least 1 (None: the machine's parallelism)",
            ));
        }
        Some(t) => t,
    };
    let spec = SweepSpec::load_file(&spec).map_err(|e| from_sweep(py, &e))?;
    let control = Control::default();
    let list = PyList::empty(py);
    if let Some(dir) = out {
        if runs.is_some() {
            return Err(PyValueError::new_err(
                "runs: a sweep into a folder (out) runs every run; give one or the other",
            ));
        }
        let options = FolderRun {
            threads,
            shard: None,
            plots,
        };
        let result = interruptible(py, &control, || {
            run_into(&spec, &dir, &options, &control, &mut |_, _, _| {})
                .map(|_| ())
                .map_err(|f| (f.exit_code(), f.error().to_string()))
        })?;
        result.map_err(|(code, message)| match code {
            2 => PyValueError::new_err(message),
            3 => PyOSError::new_err(message),
            _ => SimulationError::new_err(message),
        })?;
        let path = dir.join(RESULTS_FILE);
        let text = std::fs::read_to_string(&path)
            .map_err(|e| PyOSError::new_err(format!("{}: {e}", path.display())))?;
        let table = CsvTable::parse(&text)
            .map_err(|e| SimulationError::new_err(format!("{}: {e}", path.display())))?;
        for row in &table.rows {
            let d = PyDict::new(py);
            for (name, text) in table.header.iter().zip(row) {
                d.set_item(name, csv_cell(py, name, text)?)?;
            }
            list.append(d)?;
        }
        return Ok(list);
    }
    let runs = runs.unwrap_or_else(|| (0..spec.runs()).collect());
    let rows = interruptible(py, &control, || spec.run_list(&runs, threads, &control))?
        .map_err(|e| from_sweep(py, &e))?;
    for row in rows {
        let d = PyDict::new(py);
        for (name, c) in spec.header().iter().zip(&row.cells) {
            d.set_item(name, cell(py, c)?)?;
        }
        d.set_item("status", row.status.name())?;
        list.append(d)?;
    }
    Ok(list)
}

/// The `towfleet` module.
#[pymodule]
fn towfleet(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("ConfigError", py.get_type::<ConfigError_>())?;
    m.add("SimulationError", py.get_type::<SimulationError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(check, m)?)?;
    m.add_function(wrap_pyfunction!(sweep, m)?)?;
    m.add_function(wrap_pyfunction!(sweep_runs, m)?)?;
    m.add_class::<PySimulation>()?;
    Ok(())
}
