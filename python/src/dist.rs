//! Studies that travel (#27): shard specs, `run_shard`, and the pickled
//! states of the module's objects. Every state is the bytes of a file
//! format the library already reads (the robot file, the measurement file,
//! the result file, the shard spec and partials files), so an object
//! unpickled on a worker is read back by the same checks as a file.

use super::{lib, options_err, Calibration, Covariance, Dataset, Robot, StudyPart, R};
use axcal::error::Error;
use axcal::formats::{self, ResultFile, ShardSpec};
use axcal::io;
use axcal::sim::study;
use pyo3::prelude::*;
use std::path::{Path, PathBuf};

/// One shard of a study, self-contained (`shard-I-of-N.json`, docs/formats.md).
#[pyclass(frozen, module = "axcal._axcal")]
pub struct StudySpec {
    inner: ShardSpec,
}

#[pymethods]
impl StudySpec {
    /// The spec file text, exactly as `axcal study plan` writes it.
    fn to_json(&self) -> R<String> {
        lib(formats::shard_spec_json(&self.inner))
    }

    /// Parses spec text (`source` names it in errors).
    #[staticmethod]
    #[pyo3(signature = (text, source="<shard spec>"))]
    fn from_json(text: &str, source: &str) -> R<StudySpec> {
        lib(formats::parse_shard_spec(text, Path::new(source))).map(|inner| StudySpec { inner })
    }

    /// (I, N).
    #[getter]
    fn shard(&self) -> (usize, usize) {
        self.inner.shard
    }

    /// Trials this shard runs (a round of an adaptive study: its blocks'; the
    /// study's one spec: 0, the count is decided as it runs).
    #[getter]
    fn trials(&self) -> usize {
        match &self.inner.blocks {
            Some(b) => b.len() * study::BLOCK,
            None => study::shard_trials(&self.inner.config, self.inner.shard),
        }
    }

    /// Whether the study's trial count is adaptive (`trials = "auto"`): it
    /// runs in rounds, each planned by `study_round` from the parts before.
    #[getter]
    fn adaptive(&self) -> bool {
        self.inner.config.trials == study::Trials::Auto
    }

    fn __reduce__(slf: &Bound<'_, Self>) -> R<(Py<PyAny>, (String,))> {
        let from = slf.get_type().getattr("from_json")?.unbind();
        Ok((from, (slf.get().to_json()?,)))
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> R<bool> {
        match other.cast::<StudySpec>() {
            Ok(o) => Ok(self.to_json()? == o.get().to_json()?),
            Err(_) => Ok(false),
        }
    }

    fn __repr__(&self) -> String {
        format!("StudySpec(shard={}/{}, trials={})", self.inner.shard.0, self.inner.shard.1, self.trials())
    }
}

/// The N shard specs of a study given as a study file path or as JSON of
/// its fields (`robot_file` relative to `base`).
#[pyfunction]
#[pyo3(signature = (path=None, json=None, base=".", shards=1))]
pub fn study_plan(py: Python<'_>, path: Option<PathBuf>, json: Option<String>, base: &str, shards: usize) -> R<Vec<StudySpec>> {
    let specs = py.detach(|| -> axcal::error::Result<Vec<ShardSpec>> {
        match (path, json) {
            (Some(p), None) => {
                let (cfg, _) = formats::read_study_config(&p)?;
                let dir = p.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
                formats::plan_shards(&cfg, dir, shards)
            }
            (None, Some(j)) => {
                let (cfg, _) = formats::parse_study_config_json(&j, Path::new("<study config>"), Path::new(base))?;
                formats::plan_shards(&cfg, Path::new(base), shards)
            }
            _ => Err(Error::Options("study_plan: give a study file path or a configuration, not both".into())),
        }
    });
    Ok(lib(specs)?.into_iter().map(|inner| StudySpec { inner }).collect())
}

/// Runs one shard spec: a pure function of the spec (every trial seeded
/// from the study seed, its grid point and its index), the GIL released.
/// `threads`: worker threads (default all cores); results do not depend on it.
#[pyfunction]
#[pyo3(signature = (spec, threads=None))]
pub fn run_shard(py: Python<'_>, spec: &StudySpec, threads: Option<usize>) -> R<StudyPart> {
    if let Some(t) = threads {
        lib(axcal::limits::check_count(t, (1, axcal::limits::MAX_THREADS), "threads").map_err(Error::Options))?;
    }
    let s = spec.inner.clone();
    let parts = py.detach(move || -> axcal::error::Result<study::Partials> {
        // A pool of its own (not rayon's global one): a worker process
        // forked from a parent that had started the global pool would find
        // the pool without its threads.
        let n = threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())).max(1);
        let pool = rayon::ThreadPoolBuilder::new().num_threads(n).build().map_err(|e| Error::Options(e.to_string()))?;
        pool.install(|| formats::run_spec(&s, Path::new("<shard spec>"), &|_| {}))
    });
    lib(parts).map(|inner| StudyPart { inner })
}

/// The next round of an adaptive study as at most `shards` specs, given the
/// parts completed so far (any order); empty when the study has stopped.
/// `spec`: the study's one spec (`study_plan(config, shards=1)[0]`).
#[pyfunction]
pub fn study_round(py: Python<'_>, spec: &StudySpec, parts: Vec<Py<StudyPart>>, shards: usize) -> R<Vec<StudySpec>> {
    let done: Vec<study::Partials> = parts.iter().map(|p| p.get().inner.clone()).collect();
    let s = spec.inner.clone();
    let specs = lib(py.detach(move || formats::plan_round(&s, &done, shards)))?;
    Ok(specs.into_iter().map(|inner| StudySpec { inner }).collect())
}

/// A robot's source label (its file, or what made it), for its pickled state.
#[pyfunction]
pub fn _robot_source(robot: &Robot) -> String {
    robot.source.display().to_string()
}

/// A dataset's pickled state: (measurement-file text with every number in
/// shortest round-trip form, rows in file order; the header's line; each
/// row's line in the file it was read from).
#[pyfunction]
pub fn _dataset_state(data: &Dataset) -> (String, usize, Vec<usize>) {
    let (text, lines) = formats::write_measurements_exact(&data.inner, &data.robot);
    (text, data.inner.header_line, lines)
}

/// A dataset from its pickled state ([`_dataset_state`]): read by the
/// measurement-file reader, then every line number set back to the line of
/// the file it was first read from (errors keep naming that file's lines).
#[pyfunction]
pub fn _dataset_restore(py: Python<'_>, text: &str, source: &str, header_line: usize, lines: Vec<usize>, robot: &Robot) -> R<Dataset> {
    let r = robot.inner.clone();
    let mut ds = lib(py.detach(|| formats::parse_measurements(text, Path::new(source), &r)))?;
    let map = |l: usize| -> R<usize> {
        l.checked_sub(2)
            .and_then(|i| lines.get(i).copied())
            .ok_or_else(|| options_err(format!("{source}: pickled dataset: row on line {l} has no original line")))
    };
    if ds.point_count() != lines.len() {
        return Err(options_err(format!("{source}: pickled dataset: {} rows for {} lines", ds.point_count(), lines.len())));
    }
    ds.header_line = header_line;
    for p in ds.poses.iter_mut() {
        p.line = map(p.line)?;
        for pt in p.points.iter_mut().flatten() {
            pt.line = map(pt.line)?;
        }
    }
    for w in ds.sweeps.iter_mut() {
        w.line = map(w.line)?;
    }
    Ok(Dataset { inner: ds, robot: r })
}

/// The covariance part of a calibration's pickled state (full precision).
type CovState = Option<(Vec<String>, Vec<f64>, Vec<Vec<f64>>)>;

/// A calibration's pickled state: (the result file text, the covariance at full precision).
#[pyfunction]
pub fn _calibration_state(cal: &Calibration) -> R<(String, CovState)> {
    let json = io::json::to_string(&cal.file).map_err(|e| options_err(format!("result: {e}")))?;
    Ok((json, cal.cov.as_ref().map(|c| (c.names.iter().map(ToString::to_string).collect(), c.std.clone(), c.correlation.clone()))))
}

/// A calibration from its pickled state ([`_calibration_state`]) for `robot`.
#[pyfunction]
pub fn _calibration_restore(json: &str, cov: CovState, robot: &Robot) -> R<Calibration> {
    let file: ResultFile = serde_json::from_str(json).map_err(|e| options_err(format!("pickled calibration: result JSON: {e}")))?;
    // each name through the one parser of coordinate names, and against the result's axes and targets
    let kinds: Vec<axcal::kin::JointKind> = file.axes.iter().map(|a| a.kind).collect();
    let cov = cov
        .map(|(names, std, correlation)| -> R<Covariance> {
            let names = names
                .iter()
                .enumerate()
                .map(|(i, n)| {
                    axcal::calib::params::Coord::parse(n)
                        .and_then(|c| c.check_in(&kinds, |t| file.targets.contains_key(t)).map(|()| c))
                        .map_err(|m| options_err(format!("pickled calibration: covariance name {} of {}: {m}", i + 1, names.len())))
                })
                .collect::<R<Vec<_>>>()?;
            Ok(Covariance { names, std, correlation })
        })
        .transpose()?;
    Ok(Calibration { file, robot: robot.inner.clone(), cov })
}

/// Registers this file's classes and functions.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(study_round, m)?)?;
    m.add_class::<StudySpec>()?;
    m.add_function(wrap_pyfunction!(study_plan, m)?)?;
    m.add_function(wrap_pyfunction!(run_shard, m)?)?;
    m.add_function(wrap_pyfunction!(_robot_source, m)?)?;
    m.add_function(wrap_pyfunction!(_dataset_state, m)?)?;
    m.add_function(wrap_pyfunction!(_dataset_restore, m)?)?;
    m.add_function(wrap_pyfunction!(_calibration_state, m)?)?;
    m.add_function(wrap_pyfunction!(_calibration_restore, m)?)?;
    Ok(())
}
