//! `import pipesnake`: the simulator from Python (pyo3, abi3). What the command line does —
//! scenes with overrides, one trial with its time series, the paper's experiment, sweeps —
//! and a stepping simulator whose servos a Python controller commands in place of ours.
//!
//! Errors are Python exceptions with the command line's one-line messages: `ValueError` for
//! bad input (an unknown field, a value out of range, NaN), `TypeError` for a value of the
//! wrong type, `OSError` for a file that cannot be read, `RuntimeError` for a failure while
//! running. Long runs release the GIL (other Python threads go on).

use numpy::{PyArray1, PyArray2};
use pipesnake_core::control::Mode;
use pipesnake_core::experiment::{self as exp, ExperimentSpec, sweep as sw, tune};
use pipesnake_core::gait::Direction;
use pipesnake_core::scene::{Scene, SceneError};
use pipesnake_core::servo::{Goal, OperatingMode, units};
use pipesnake_core::sim::trial::{self, TrialSpec};
use pipesnake_core::sim::{Physics, Servos, TrialState};
use pipesnake_core::state::Sample;
use pyo3::exceptions::{PyOSError, PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString};
use std::sync::atomic::AtomicBool;

fn scene_err(e: SceneError) -> PyErr {
    match e {
        SceneError::Io { .. } => PyOSError::new_err(e.to_string()),
        _ => PyValueError::new_err(e.to_string()),
    }
}

/// A Python value as `--set` text: str as it is, bool as true/false, numbers by repr.
fn value_text(v: &Bound<'_, PyAny>, field: &str) -> PyResult<String> {
    if v.is_instance_of::<PyBool>() {
        return Ok(if v.extract::<bool>()? {
            "true"
        } else {
            "false"
        }
        .into());
    }
    if v.is_instance_of::<PyString>() {
        return v.extract::<String>();
    }
    if v.is_instance_of::<PyInt>() {
        return Ok(v.extract::<i64>()?.to_string());
    }
    if v.is_instance_of::<PyFloat>() {
        let f: f64 = v.extract()?;
        if !f.is_finite() {
            return Err(PyValueError::new_err(format!(
                "{field}: {f} is not a finite number"
            )));
        }
        return Ok(format!("{f:?}"));
    }
    Err(PyTypeError::new_err(format!(
        "{field}: expected a str, bool, int or float, got {}",
        v.get_type().name()?
    )))
}

/// Applies `set` (a dict `{"rack.gap_m": 0.15}`) to `scene`, the scene checked once after
/// every field is set (fields that only hold together are accepted in any order).
fn apply_set(scene: &mut Scene, set: Option<&Bound<'_, PyDict>>) -> PyResult<()> {
    if let Some(d) = set {
        let mut fields = Vec::new();
        for (k, v) in d.iter() {
            let field: String = k.extract().map_err(|_| {
                PyTypeError::new_err("set: the keys are field paths, e.g. \"rack.gap_m\"")
            })?;
            let text = value_text(&v, &field)?;
            fields.push((field, text));
        }
        set_fields(scene, &fields, "set")?;
    }
    Ok(())
}

/// `Scene::set_fields` on owned (field, text) pairs.
fn set_fields(scene: &mut Scene, fields: &[(String, String)], file: &str) -> PyResult<()> {
    let fields: Vec<(&str, &str)> = fields
        .iter()
        .map(|(f, t)| (f.as_str(), t.as_str()))
        .collect();
    scene.set_fields(&fields, file).map_err(scene_err)
}

/// The scene a call names: None (the paper's), a path (str or os.PathLike) or a `Scene`.
fn scene_of(scene: Option<&Bound<'_, PyAny>>) -> PyResult<Scene> {
    let Some(s) = scene else {
        return Ok(Scene::paper());
    };
    if let Ok(s) = s.cast::<PyScene>() {
        return Ok(s.borrow().inner.clone());
    }
    let path: std::path::PathBuf = s
        .extract()
        .map_err(|_| PyTypeError::new_err("scene: expected None, a path or a pipesnake.Scene"))?;
    Scene::load(&path).map_err(scene_err)
}

fn mode_of(name: &str) -> PyResult<Mode> {
    <Mode as clap::ValueEnum>::from_str(name, true).map_err(|_| {
        PyValueError::new_err(format!(
            "controller {name:?}: expected position, admittance, impedance or hybrid"
        ))
    })
}

fn direction_of(name: &str) -> PyResult<Direction> {
    <Direction as clap::ValueEnum>::from_str(name, true)
        .map_err(|_| PyValueError::new_err(format!("direction {name:?}: expected up or down")))
}

/// A serde_json value as a Python object.
fn to_py<'py>(py: Python<'py>, v: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    use pyo3::IntoPyObjectExt;
    Ok(match v {
        serde_json::Value::Null => py.None().into_bound(py),
        serde_json::Value::Bool(b) => b.into_bound_py_any(py)?,
        serde_json::Value::Number(n) => match (n.as_i64(), n.as_f64()) {
            (Some(i), _) => i.into_bound_py_any(py)?,
            (None, Some(f)) => f.into_bound_py_any(py)?,
            _ => py.None().into_bound(py),
        },
        serde_json::Value::String(s) => s.into_bound_py_any(py)?,
        serde_json::Value::Array(a) => {
            let l = PyList::empty(py);
            for x in a {
                l.append(to_py(py, x)?)?;
            }
            l.into_any()
        }
        serde_json::Value::Object(m) => {
            let d = PyDict::new(py);
            for (k, x) in m {
                d.set_item(k, to_py(py, x)?)?;
            }
            d.into_any()
        }
    })
}

/// `types.SimpleNamespace(**d)`: attribute access to a result's fields.
fn namespace<'py>(py: Python<'py>, d: &Bound<'py, PyDict>) -> PyResult<Bound<'py, PyAny>> {
    py.import("types")?
        .getattr("SimpleNamespace")?
        .call((), Some(d))
}

/// A numpy array of strings (`numpy.array(list)`).
fn str_array<'py>(py: Python<'py>, v: Vec<String>) -> PyResult<Bound<'py, PyAny>> {
    py.import("numpy")?.getattr("array")?.call1((v,))
}

/// A scene: the paper's defaults, a file, and overrides (`pipesnake.load_scene`).
#[pyclass(name = "Scene", module = "pipesnake", from_py_object)]
#[derive(Clone)]
struct PyScene {
    inner: Scene,
}

#[pymethods]
impl PyScene {
    /// The scene as RON text (what `pipesnake scene show` resolves, a scene file).
    fn to_ron(&self) -> String {
        self.inner.to_ron()
    }

    /// Sets one field by its dotted path (`scene.set("rack.gap_m", 0.15)`), validated as
    /// `--set` is.
    fn set(&mut self, field: &str, value: &Bound<'_, PyAny>) -> PyResult<()> {
        let text = value_text(value, field)?;
        self.inner.set_field(field, &text, "set").map_err(scene_err)
    }

    /// The robot's joints (2n).
    #[getter]
    fn joints(&self) -> usize {
        self.inner.robot.joints()
    }

    fn __repr__(&self) -> String {
        format!(
            "pipesnake.Scene(n={}, pipes={}, gap_m={}, r={})",
            self.inner.robot.n,
            self.inner.rack.pipes,
            self.inner.rack.gap_m,
            self.inner.controller.ratio_r
        )
    }
}

/// load_scene(path=None, **overrides): the paper's scene, or the file at `path`, with
/// overrides by field path, dots written as double underscores:
/// `load_scene(rack__gap_m=0.15, controller__ratio_r=0.3)`.
#[pyfunction]
#[pyo3(signature = (path=None, **overrides))]
fn load_scene(
    path: Option<std::path::PathBuf>,
    overrides: Option<&Bound<'_, PyDict>>,
) -> PyResult<PyScene> {
    let mut scene = match path {
        Some(p) => Scene::load(&p).map_err(scene_err)?,
        None => Scene::paper(),
    };
    if let Some(d) = overrides {
        let mut fields = Vec::new();
        for (k, v) in d.iter() {
            let key: String = k.extract()?;
            let field = key.replace("__", ".");
            let text = value_text(&v, &field)?;
            fields.push((field, text));
        }
        set_fields(&mut scene, &fields, "load_scene")?;
    }
    Ok(PyScene { inner: scene })
}

/// The time series as numpy arrays: `t` (N,), `head` (N, 3) and per joint (N, 2n) the
/// nominal, goal and actual angle (rad) and the nominal, goal and input torque (N·m) — the
/// columns of `timeseries.csv`.
fn series<'py>(py: Python<'py>, d: &Bound<'py, PyDict>, samples: &[Sample]) -> PyResult<()> {
    let t: Vec<f64> = samples.iter().map(|s| s.t).collect();
    d.set_item("t", PyArray1::from_vec(py, t))?;
    let head: Vec<Vec<f64>> = samples.iter().map(|s| s.head.to_vec()).collect();
    let joints = samples.first().map_or(0, |s| s.joints.len());
    let two_d = |rows: Vec<Vec<f64>>, cols: usize| -> PyResult<Bound<'py, PyAny>> {
        if rows.is_empty() {
            return Ok(PyArray2::<f64>::zeros(py, [0, cols], false).into_any());
        }
        PyArray2::from_vec2(py, &rows)
            .map(|a| a.into_any())
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))
    };
    d.set_item("head", two_d(head, 3)?)?;
    type Pick = fn(&pipesnake_core::control::JointTrace) -> f64;
    let columns: [(&str, Pick); 6] = [
        ("nominal_angle", |j| j.nominal_angle),
        ("goal_angle", |j| j.goal_angle),
        ("actual_angle", |j| j.actual_angle),
        ("nominal_torque", |j| j.nominal_torque),
        ("goal_torque", |j| j.goal_torque),
        ("input_torque", |j| j.input_torque),
    ];
    for (name, pick) in columns {
        let rows: Vec<Vec<f64>> = samples
            .iter()
            .map(|s| s.joints.iter().map(pick).collect())
            .collect();
        d.set_item(name, two_d(rows, joints)?)?;
    }
    Ok(())
}

/// run(scene=None, controller="hybrid", direction="up", seed=0, seconds=None, r=None,
/// set=None): one headless trial, as `pipesnake run --json --out`. Returns an object with
/// the result's fields (`reached_end`, `end_reason`, `travel_m`, `mean_velocity_mps`, …)
/// and the time series at the control rate as numpy arrays (`t`, `head`, `nominal_angle`,
/// `goal_angle`, `actual_angle`, `nominal_torque`, `goal_torque`, `input_torque`).
#[pyfunction]
#[pyo3(signature = (scene=None, controller="hybrid", direction="up", seed=0, seconds=None, r=None, set=None))]
#[allow(clippy::too_many_arguments)]
fn run<'py>(
    py: Python<'py>,
    scene: Option<&Bound<'py, PyAny>>,
    controller: &str,
    direction: &str,
    seed: u64,
    seconds: Option<f64>,
    r: Option<f64>,
    set: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyAny>> {
    let mut scene = scene_of(scene)?;
    apply_set(&mut scene, set)?;
    let mode = mode_of(controller)?;
    let direction = direction_of(direction)?;
    if let Some(s) = seconds
        && !(s.is_finite() && s > 0.0)
    {
        return Err(PyValueError::new_err(format!(
            "seconds {s}: must be a positive number"
        )));
    }
    if let Some(r) = r
        && (!(0.0..=1.0).contains(&r) || mode != Mode::Hybrid)
    {
        return Err(PyValueError::new_err(format!(
            "r {r}: must be in [0, 1], with controller=\"hybrid\""
        )));
    }
    let mut spec = TrialSpec::new(scene, mode, direction, seed);
    spec.r = r;
    spec.seconds = seconds;
    spec.record = true;
    let (result, samples) = py.detach(|| trial::run(&spec));
    let json = serde_json::to_value(&result).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    let d = to_py(py, &json)?.cast_into::<PyDict>()?;
    series(py, &d, &samples)?;
    namespace(py, &d)
}

fn jobs_of(jobs: Option<usize>) -> PyResult<usize> {
    match jobs {
        Some(0) => Err(PyValueError::new_err("jobs must be at least 1")),
        Some(n) => Ok(n),
        None => Ok(std::thread::available_parallelism().map_or(1, |n| n.get())),
    }
}

/// experiment(scene=None, trials=10, seed=0, controllers=None, jobs=None, set=None): the
/// paper's experiment (§4.3) — `trials` upward and downward trials of each controller, trial
/// i with seed + i — run in parallel on `jobs` threads without the GIL. Returns the rows of
/// `results.csv` as a dict of numpy arrays, one per column.
#[pyfunction]
#[pyo3(signature = (scene=None, trials=10, seed=0, controllers=None, jobs=None, set=None))]
fn experiment<'py>(
    py: Python<'py>,
    scene: Option<&Bound<'py, PyAny>>,
    trials: usize,
    seed: u64,
    controllers: Option<Vec<String>>,
    jobs: Option<usize>,
    set: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let mut scene = scene_of(scene)?;
    apply_set(&mut scene, set)?;
    if trials == 0 {
        return Err(PyValueError::new_err("trials must be at least 1"));
    }
    let modes = match controllers {
        None => Mode::ALL.to_vec(),
        Some(names) => names.iter().map(|n| mode_of(n)).collect::<PyResult<_>>()?,
    };
    let spec = ExperimentSpec {
        scene,
        trials,
        seed,
        jobs: jobs_of(jobs)?,
        out: std::path::PathBuf::new(),
        modes,
        mcap: None,
        rosbag: false,
    };
    let mut specs = exp::trial_specs(&spec);
    for s in &mut specs {
        s.record = false;
    }
    let stop = AtomicBool::new(false);
    let done = |_: usize, _: &trial::TrialResult| {};
    let rows = py
        .detach(|| exp::run_parallel(&specs, spec.jobs, &stop, &done))
        .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    let results: Vec<trial::TrialResult> = rows.into_iter().map(|(_, r, _)| r).collect();
    results_table(py, &results)
}

/// The trial results as columns (those of `results.csv`).
fn results_table<'py>(
    py: Python<'py>,
    results: &[trial::TrialResult],
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let strs = |f: fn(&trial::TrialResult) -> String| results.iter().map(f).collect::<Vec<_>>();
    d.set_item("controller", str_array(py, strs(|r| r.controller.clone()))?)?;
    d.set_item("direction", str_array(py, strs(|r| r.direction.clone()))?)?;
    d.set_item("end_reason", str_array(py, strs(|r| r.end_reason.clone()))?)?;
    d.set_item(
        "seed",
        PyArray1::from_vec(py, results.iter().map(|r| r.seed).collect()),
    )?;
    d.set_item(
        "reached_end",
        PyArray1::from_vec(py, results.iter().map(|r| r.reached_end).collect()),
    )?;
    d.set_item(
        "overloads",
        PyArray1::from_vec(py, results.iter().map(|r| r.overloads).collect()),
    )?;
    type Pick = fn(&trial::TrialResult) -> f64;
    let floats: [(&str, Pick); 10] = [
        ("travel_m", |r| r.travel_m),
        ("mean_velocity_mps", |r| {
            r.mean_velocity_mps.unwrap_or(f64::NAN)
        }),
        ("mean_load_nm", |r| r.mean_load_nm),
        ("load_std_nm", |r| r.load_std_nm),
        ("noslip_velocity_mps", |r| r.noslip_velocity_mps),
        ("sim_seconds", |r| r.sim_seconds),
        ("wall_seconds", |r| r.wall_seconds),
        ("chatter_sign_changes_per_s", |r| {
            r.chatter_sign_changes_per_s
        }),
        ("chatter_rms_nm", |r| r.chatter_rms_nm),
        ("velocity_jitter_radps", |r| r.velocity_jitter_radps),
    ];
    for (name, pick) in floats {
        d.set_item(
            name,
            PyArray1::from_vec(py, results.iter().map(pick).collect()),
        )?;
    }
    Ok(d)
}

/// sweep(set, controller="hybrid", trials=3, seed=0, scene=None, jobs=None): any grid of
/// scene fields, as `pipesnake sweep` — `set` a list of "FIELD=START:STOP:COUNT" or
/// "FIELD=V1,V2,..." — in parallel without the GIL. Returns the rows of `sweep.csv` as a
/// dict of numpy arrays: `point`, each field's values (as given), `trials`, `successes`,
/// `success_rate`, `mean_velocity_mps` (NaN where no trial succeeded), `mean_load_nm`,
/// `mean_travel_m`.
#[pyfunction]
#[pyo3(signature = (set, controller="hybrid", trials=sw::DEFAULT_TRIALS, seed=0, scene=None, jobs=None))]
fn sweep<'py>(
    py: Python<'py>,
    set: Vec<String>,
    controller: &str,
    trials: usize,
    seed: u64,
    scene: Option<&Bound<'py, PyAny>>,
    jobs: Option<usize>,
) -> PyResult<Bound<'py, PyDict>> {
    let base = scene_of(scene)?;
    let axes = set
        .iter()
        .map(|a| sw::parse_axis(a))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    let spec = sw::SweepSpec {
        axes: axes.clone(),
        controller: mode_of(controller)?,
        trials,
        seed,
        shard: (0, 1),
    };
    let jobs = jobs_of(jobs)?;
    // sweep::run writes its files (CSV, JSON, heat maps): into a folder of its own, removed.
    static N: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let out = std::env::temp_dir().join(format!(
        "pipesnake-py-sweep-{}-{}",
        std::process::id(),
        N.fetch_add(1, std::sync::atomic::Ordering::SeqCst)
    ));
    let stop = AtomicBool::new(false);
    let points = py.detach(|| sw::run(&base, &spec, &out, jobs, &stop, false));
    let _ = std::fs::remove_dir_all(&out);
    let points = points.map_err(|e| match e {
        exp::ExperimentError::BadInput(m) => PyValueError::new_err(m),
        other => PyRuntimeError::new_err(other.to_string()),
    })?;
    let d = PyDict::new(py);
    d.set_item(
        "point",
        PyArray1::from_vec(py, points.iter().map(|p| p.point as u64).collect()),
    )?;
    for (k, a) in axes.iter().enumerate() {
        let v: Vec<String> = points.iter().map(|p| p.values[k].clone()).collect();
        d.set_item(&a.field, str_array(py, v)?)?;
    }
    let ints = |f: fn(&sw::PointResult) -> usize| points.iter().map(|p| f(p) as u64).collect();
    d.set_item("trials", PyArray1::from_vec(py, ints(|p| p.trials)))?;
    d.set_item("successes", PyArray1::from_vec(py, ints(|p| p.successes)))?;
    let floats = |f: fn(&sw::PointResult) -> f64| points.iter().map(f).collect::<Vec<_>>();
    d.set_item(
        "success_rate",
        PyArray1::from_vec(py, floats(|p| p.successes as f64 / p.trials.max(1) as f64)),
    )?;
    d.set_item(
        "mean_velocity_mps",
        PyArray1::from_vec(py, floats(|p| p.velocity_mps.unwrap_or(f64::NAN))),
    )?;
    d.set_item(
        "mean_load_nm",
        PyArray1::from_vec(py, floats(|p| p.load_nm)),
    )?;
    d.set_item(
        "mean_travel_m",
        PyArray1::from_vec(py, floats(|p| p.travel_m)),
    )?;
    Ok(d)
}

/// ensemble(spec, method="morris", samples=10, levels=4, only=None, trials=None, jobs=None):
/// `pipesnake ensemble SPEC` — the paper's experiment over the parameter sets of an ensemble
/// spec file (RON, scenes/ensembles/paper.ron) — in parallel without the GIL. Returns a dict:
/// `samples` (`samples.csv` as a dict of numpy arrays: `set`, each varied field's values as
/// strings, each outcome as floats), `indices` (a list of dicts: `outcome`, `factor` and
/// Sobol' `s1`, `s1_ci`, `st`, `st_ci` or Morris' `mu`, `mu_star`, `mu_star_ci`, `sigma`) and
/// `claims` (claim → dict of `holds`, `sets`, `ci95`).
#[pyfunction]
#[pyo3(signature = (spec, method="morris", samples=10, levels=4, only=None, trials=None, jobs=None))]
#[allow(clippy::too_many_arguments)]
fn ensemble<'py>(
    py: Python<'py>,
    spec: std::path::PathBuf,
    method: &str,
    samples: usize,
    levels: usize,
    only: Option<Vec<String>>,
    trials: Option<usize>,
    jobs: Option<usize>,
) -> PyResult<Bound<'py, PyDict>> {
    use exp::ensemble as ens;
    let bad = |e: exp::ExperimentError| match e {
        exp::ExperimentError::BadInput(m) => PyValueError::new_err(m),
        other => PyRuntimeError::new_err(other.to_string()),
    };
    let (mut s, base) = ens::EnsembleSpec::load(&spec).map_err(bad)?;
    if let Some(t) = trials {
        s.trials = t;
    }
    let varied = match &only {
        None => (0..s.factors.len()).collect(),
        Some(fields) => fields
            .iter()
            .map(|f| {
                s.factors.iter().position(|g| &g.field == f).ok_or_else(|| {
                    PyValueError::new_err(format!("only: {f} is not a factor of the spec"))
                })
            })
            .collect::<PyResult<Vec<usize>>>()?,
    };
    let method = match method {
        "morris" => ens::Method::Morris { n: samples, levels },
        "sobol" => ens::Method::Sobol { n: samples },
        other => {
            return Err(PyValueError::new_err(format!(
                "method {other:?}: \"morris\" or \"sobol\""
            )));
        }
    };
    let run = ens::EnsembleRun {
        spec: s,
        base,
        method,
        varied,
        shard: (0, 1),
    };
    run.check(&spec.display().to_string()).map_err(bad)?;
    let jobs = jobs_of(jobs)?;
    static N: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let out = std::env::temp_dir().join(format!(
        "pipesnake-py-ensemble-{}-{}",
        std::process::id(),
        N.fetch_add(1, std::sync::atomic::Ordering::SeqCst)
    ));
    let stop = AtomicBool::new(false);
    let done = py.detach(|| ens::run(&run, &out, jobs, &stop, &|_, _| {}));
    let _ = std::fs::remove_dir_all(&out);
    let (rows, analysis) = done.map_err(bad)?;
    let analysis =
        analysis.ok_or_else(|| PyRuntimeError::new_err("no analysis of a whole design"))?;
    let table = PyDict::new(py);
    table.set_item(
        "set",
        PyArray1::from_vec(py, rows.iter().map(|r| r.set as u64).collect()),
    )?;
    for (k, f) in run.factor_names().iter().enumerate() {
        table.set_item(
            f,
            str_array(py, rows.iter().map(|r| r.values[k].clone()).collect())?,
        )?;
    }
    for (k, o) in ens::outcomes::names(&run.spec.controllers)
        .iter()
        .enumerate()
    {
        table.set_item(
            o,
            PyArray1::from_vec(py, rows.iter().map(|r| r.outcomes[k]).collect()),
        )?;
    }
    let d = PyDict::new(py);
    d.set_item("samples", table)?;
    let indices = PyList::empty(py);
    for r in &analysis.indices {
        let e = PyDict::new(py);
        e.set_item("outcome", &r.outcome)?;
        e.set_item("factor", &r.factor)?;
        if let Some(s) = r.sobol {
            e.set_item("s1", s.s1)?;
            e.set_item("s1_ci", s.s1_ci)?;
            e.set_item("st", s.st)?;
            e.set_item("st_ci", s.st_ci)?;
        }
        if let Some(m) = r.morris {
            e.set_item("mu", m.mu)?;
            e.set_item("mu_star", m.mu_star)?;
            e.set_item("mu_star_ci", m.mu_star_ci)?;
            e.set_item("sigma", m.sigma)?;
        }
        indices.append(e)?;
    }
    d.set_item("indices", indices)?;
    let claims = PyDict::new(py);
    for c in &analysis.claims {
        let e = PyDict::new(py);
        e.set_item("holds", c.holds)?;
        e.set_item("sets", c.sets)?;
        e.set_item("ci95", c.ci95)?;
        claims.set_item(&c.claim, e)?;
    }
    d.set_item("claims", claims)?;
    Ok(d)
}

/// Sim(scene=None, seed=0, direction="up", mode="current-based"): the simulated robot whose
/// servos a Python controller commands, one control period per `step` — what a real motor
/// takes and reports, in SI: `step(goal_position, goal_torque=None)` with the 2n goal angles
/// (rad) and, in current-based position mode (5), the torque limits (N·m, the Goal Current;
/// default τ_max); position mode (3) ignores them. Returns the servos' present values
/// (`position` rad, `velocity` rad/s, `torque` N·m from the present current, quantized and
/// noisy as the servos report them) with `t`, `head` (the head link's centre, m) and, once
/// the trial has ended (fell out, overload, invalid physics), `ended` and `end_reason`. The
/// body is held in its start pose until the first step switches torque on. Single-threaded:
/// it starts no thread.
#[pyclass(unsendable, module = "pipesnake")]
struct Sim {
    app: bevy::app::App,
    joints: usize,
    kt: f64,
    tau_max: f64,
    mode: OperatingMode,
    started: bool,
}

impl Sim {
    fn present<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let w = self.app.world();
        let servos = w.resource::<Servos>();
        let state = w.resource::<TrialState>();
        let d = PyDict::new(py);
        let pos: Vec<f64> = servos
            .present
            .iter()
            .map(|p| units::pulses_to_rad(p.position))
            .collect();
        let vel: Vec<f64> = servos
            .present
            .iter()
            .map(|p| units::units_to_radps(p.velocity))
            .collect();
        let tau: Vec<f64> = servos
            .present
            .iter()
            .map(|p| units::current_units_to_torque(p.current, self.kt))
            .collect();
        d.set_item("position", PyArray1::from_vec(py, pos))?;
        d.set_item("velocity", PyArray1::from_vec(py, vel))?;
        d.set_item("torque", PyArray1::from_vec(py, tau))?;
        d.set_item("t", state.sim_time)?;
        d.set_item(
            "head",
            PyArray1::from_vec(py, w.resource::<Physics>().0.head().to_vec()),
        )?;
        d.set_item("ended", state.end.is_some())?;
        d.set_item("end_reason", state.end.as_ref().map(|e| e.name()))?;
        Ok(d)
    }
}

fn goals(v: &Bound<'_, PyAny>, n: usize, what: &str) -> PyResult<Vec<f64>> {
    let v: Vec<f64> = v.extract().map_err(|_| {
        PyTypeError::new_err(format!(
            "{what}: expected {n} numbers (a sequence or array)"
        ))
    })?;
    if v.len() != n {
        return Err(PyValueError::new_err(format!(
            "{what}: {} values for {n} joints",
            v.len()
        )));
    }
    if let Some((j, x)) = v.iter().enumerate().find(|(_, x)| !x.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "{what}[{j}]: {x} is not a finite number"
        )));
    }
    Ok(v)
}

#[pymethods]
impl Sim {
    #[new]
    #[pyo3(signature = (scene=None, seed=0, direction="up", mode="current-based"))]
    fn new(
        scene: Option<&Bound<'_, PyAny>>,
        seed: u64,
        direction: &str,
        mode: &str,
    ) -> PyResult<Self> {
        let scene = scene_of(scene)?;
        let direction = direction_of(direction)?;
        let op = match mode {
            "current-based" | "current_based" | "5" => OperatingMode::CurrentBasedPosition,
            "position" | "3" => OperatingMode::Position,
            other => {
                return Err(PyValueError::new_err(format!(
                    "mode {other:?}: expected \"current-based\" (5) or \"position\" (3)"
                )));
            }
        };
        let mut spec = TrialSpec::new(scene.clone(), Mode::Hybrid, direction, seed);
        spec.external = true;
        spec.seconds = Some(f64::INFINITY);
        let steps = (scene.sim.physics_hz / scene.controller.rate_hz)
            .round()
            .max(1.0) as u32;
        let mut app = trial::headless_app(&spec, steps);
        // Bevy's first update has no elapsed time; the second runs one control period's
        // fixed steps with the body held (torque off): the servos have reported the start
        // pose, and no physics step has run (t = 0).
        app.update();
        app.update();
        Ok(Sim {
            app,
            joints: scene.robot.joints(),
            kt: scene.xh430_params().kt,
            tau_max: scene.robot.tau_max_nm,
            mode: op,
            started: false,
        })
    }

    /// The robot's joints (2n).
    #[getter]
    fn joints(&self) -> usize {
        self.joints
    }

    /// Simulated time, s.
    #[getter]
    fn t(&self) -> f64 {
        self.app.world().resource::<TrialState>().sim_time
    }

    /// What the servos report now, without stepping.
    fn read<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.present(py)
    }

    /// Commands the goals and advances one control period; returns what the servos report.
    #[pyo3(signature = (goal_position, goal_torque=None))]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        goal_position: &Bound<'py, PyAny>,
        goal_torque: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let n = self.joints;
        let q = goals(goal_position, n, "goal_position")?;
        let tau = match goal_torque {
            Some(t) => goals(t, n, "goal_torque")?,
            None => vec![self.tau_max; n],
        };
        if let Some((j, t)) = tau.iter().enumerate().find(|(_, t)| **t < 0.0) {
            return Err(PyValueError::new_err(format!(
                "goal_torque[{j}]: {t} is negative (a limit, N·m)"
            )));
        }
        {
            let mut servos = self.app.world_mut().resource_mut::<Servos>();
            for (j, u) in servos.units.iter_mut().enumerate() {
                if !self.started {
                    // Set-up as on the robot: the mode with torque off, then torque on.
                    u.set_torque_enabled(false);
                    let _ = u.set_mode(self.mode);
                }
                u.set_goal(Goal {
                    position: units::rad_to_pulses(q[j]),
                    current: units::torque_to_current_units(tau[j], self.kt),
                });
                if !self.started {
                    u.set_torque_enabled(true);
                }
            }
        }
        self.started = true;
        self.app.update();
        self.present(py)
    }
}

/// evaluate(params, seeds=3, controller="hybrid", scene=None, set=None, jobs=None): one
/// evaluation as `pipesnake tune` makes it, for an optimiser of your own (Optuna): the scene
/// (`scene`, then `set`) with `params` set (a dict `{"controller.ratio_r": 0.8}`), one trial up
/// and one down on each seed (`seeds`: a count from 0, or a list of seeds), run in parallel
/// without the GIL. Returns a dict: `trials`, `successes`, `success_rate`, `success_ci95`
/// (the 95 % Wilson interval), `mean_load_nm`, `mean_velocity_mps` (a failure counting 0) and
/// `objective`, the three objectives of `tune` (`success`, `load`, `speed`).
#[pyfunction]
#[pyo3(signature = (params, seeds=None, controller="hybrid", scene=None, set=None, jobs=None))]
fn evaluate<'py>(
    py: Python<'py>,
    params: &Bound<'py, PyDict>,
    seeds: Option<&Bound<'py, PyAny>>,
    controller: &str,
    scene: Option<&Bound<'py, PyAny>>,
    set: Option<&Bound<'py, PyDict>>,
    jobs: Option<usize>,
) -> PyResult<Bound<'py, PyDict>> {
    let mut base = scene_of(scene)?;
    apply_set(&mut base, set)?;
    let mode = mode_of(controller)?;
    let seeds: Vec<u64> = match seeds {
        None => (0..3).collect(),
        Some(s) => {
            if let Ok(n) = s.extract::<u64>() {
                (0..n).collect()
            } else {
                s.extract::<Vec<u64>>().map_err(|_| {
                    PyTypeError::new_err("seeds: expected a count or a list of seeds (ints >= 0)")
                })?
            }
        }
    };
    let mut values = Vec::new();
    for (k, v) in params.iter() {
        let field: String = k.extract().map_err(|_| {
            PyTypeError::new_err("params: the keys are field paths, e.g. \"controller.ratio_r\"")
        })?;
        let text = value_text(&v, &field)?;
        values.push((field, text));
    }
    let jobs = jobs_of(jobs)?;
    let stop = AtomicBool::new(false);
    let m = py
        .detach(|| tune::evaluate(&base, &values, mode, &seeds, jobs, &stop))
        .map_err(|e| match e {
            exp::ExperimentError::BadInput(m) => PyValueError::new_err(m),
            other => PyRuntimeError::new_err(other.to_string()),
        })?;
    let d = PyDict::new(py);
    d.set_item("trials", m.trials)?;
    d.set_item("successes", m.successes)?;
    d.set_item("success_rate", m.successes as f64 / m.trials.max(1) as f64)?;
    d.set_item("success_ci95", m.success_ci95)?;
    d.set_item("mean_load_nm", m.load_nm)?;
    d.set_item("mean_velocity_mps", m.velocity_mps)?;
    let o = PyDict::new(py);
    for (name, objective) in [
        ("success", tune::Objective::Success),
        ("load", tune::Objective::Load),
        ("speed", tune::Objective::Speed),
    ] {
        o.set_item(name, objective.value(&m))?;
    }
    d.set_item("objective", o)?;
    Ok(d)
}

/// The module.
#[pymodule]
fn pipesnake(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(load_scene, m)?)?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(experiment, m)?)?;
    m.add_function(wrap_pyfunction!(sweep, m)?)?;
    m.add_function(wrap_pyfunction!(ensemble, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate, m)?)?;
    m.add_class::<PyScene>()?;
    m.add_class::<Sim>()?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
