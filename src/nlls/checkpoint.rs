//! A file checkpoint for the argmin entry point: [`FileCheckpoint`]
//! implements argmin's `Checkpoint<ArgminLm, LmState>` by writing the LM
//! run's resumable state as JSON, atomically (a temporary file in the same
//! directory, synced, then renamed over the checkpoint), so that a run
//! killed at any moment leaves the last complete checkpoint.
//!
//! The file holds, besides a format name and version:
//! - a fingerprint of the problem it was written for (parameter blocks, held
//!   coordinates and directions with the values they are held at,
//!   free, eliminated and constant, values, residual blocks, scalar
//!   residuals, and a 64-bit FNV-1a hash of every block's manifold, flags,
//!   rows, loss and parameter list): loading it into another problem is
//!   refused, naming what differs;
//! - the solver's options;
//! - the run: every block's values, the cost, max |gradient|, μ and ν, the
//!   summary so far (every iteration's row), the time spent, and whether it
//!   has stopped;
//! - argmin's state (iterate, previous and best iterates and costs, the
//!   iteration counter, `max_iters`, counts, termination status).
//!
//! The file is serde derives ([`Fingerprint`], the solver's `Options`,
//! `Summary` and run snapshot, [`FileState`] for argmin's state) with the
//! adaptors of `serde_num`: floats are JSON numbers written by serde_json's
//! shortest round-trip form and read back exactly (`float_roundtrip`); the
//! non-finite ones (argmin's initial best cost +∞, a rejected step's
//! ρ = −∞, a NaN gradient of a last step taken on the cost alone) as the
//! strings `"inf"`, `"-inf"`, `"NaN"`; durations as `[seconds,
//! nanoseconds]`. (The layout is that of the hand-written encoder before:
//! its files still read, tests/checkpoint_file.rs.)
//!
//! The linearisation is not stored: on resuming, the run is linearised
//! again at the saved values (one Jacobian evaluation), and its cost and
//! max |gradient| must equal the saved ones bit for bit, else the problem's
//! data differ from the checkpoint's and the run is refused. The resumed
//! run then repeats the uninterrupted run's iterations exactly: its values
//! and summary are bit-identical to `nlls::solve`'s (tests/nlls.rs,
//! `argmin_file_checkpoint_resumes_bit_for_bit`). As with any argmin
//! checkpoint, the loaded solver (its options) and state (its `max_iters`)
//! replace the ones the new `Executor` was given.

use super::argmin_lm::{ArgminLm, LmState};
use super::options::Options;
use super::problem::Problem;
use super::serde_num;
use super::solver::RunSnapshot;
use argmin::core::checkpointing::{Checkpoint, CheckpointingFrequency};
use argmin::core::{Error as ArgminError, IterState, State, TerminationReason, TerminationStatus};
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::collections::BTreeMap;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// The file format's name (its `format` field).
const FORMAT: &str = "axcal nlls LM checkpoint";
/// The file format's version: a file of another version is refused.
pub const CHECKPOINT_VERSION: u64 = 1;

/// What identifies a problem's structure to a checkpoint.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
struct Fingerprint {
    parameter_blocks: u64,
    free_blocks: u64,
    eliminated_blocks: u64,
    parameter_values: u64,
    residual_blocks: u64,
    scalar_residuals: u64,
    structure_hash: String,
}

/// FNV-1a, 64 bits: a stable hash (std's is not promised across releases).
use crate::io::hash::Fnv;

impl Fingerprint {
    fn of(problem: &Problem) -> Fingerprint {
        let mut h = Fnv::new();
        let (mut free, mut elim) = (0, 0);
        for (b, v) in problem.params.iter().zip(problem.values.iter()) {
            h.bytes(format!("{:?}", b.manifold).as_bytes());
            h.int(v.len() as u64);
            h.int(b.constant as u64 + 2 * b.eliminate as u64);
            free += !b.constant as u64;
            elim += (!b.constant && b.eliminate) as u64;
            // held coordinates and the values they are held at (a fix or a
            // gauge from another seed is another problem); nothing is hashed
            // for a block without them (checkpoints of such problems unchanged)
            if !b.held.is_empty() {
                h.bytes(b"held");
                b.held.iter().for_each(|&k| h.int(k as u64));
                v.iter().for_each(|x| h.int(x.to_bits()));
            }
        }
        for d in problem.held_directions() {
            h.bytes(b"held direction");
            for &(id, k, w) in d {
                h.int(id.0 as u64);
                h.int(k as u64);
                h.int(w.to_bits());
            }
            d.iter().for_each(|(id, _, _)| problem.values(*id).iter().for_each(|x| h.int(x.to_bits())));
        }
        let nres = problem.residual_count();
        for i in 0..nres {
            let (rows, loss) = problem.residual_shape(i);
            h.int(rows as u64);
            h.bytes(format!("{loss:?}").as_bytes());
            let params = problem.residual_params(i);
            h.int(params.len() as u64);
            params.iter().for_each(|q| h.int(q.0 as u64));
        }
        Fingerprint {
            parameter_blocks: problem.params.len() as u64,
            free_blocks: free,
            eliminated_blocks: elim,
            parameter_values: problem.values.flat().len() as u64,
            residual_blocks: nres as u64,
            scalar_residuals: problem.scalar_residual_count() as u64,
            structure_hash: format!("{:016x}", h.0),
        }
    }

    /// The first difference between the problem a file was written for
    /// (`there`) and `self`, in words.
    fn differs(&self, there: &Fingerprint) -> Option<String> {
        let counts = [
            ("parameter blocks", there.parameter_blocks, self.parameter_blocks),
            ("free parameter blocks", there.free_blocks, self.free_blocks),
            ("eliminated parameter blocks", there.eliminated_blocks, self.eliminated_blocks),
            ("parameter values", there.parameter_values, self.parameter_values),
            ("residual blocks", there.residual_blocks, self.residual_blocks),
            ("scalar residuals", there.scalar_residuals, self.scalar_residuals),
        ];
        if let Some((what, there, here)) = counts.into_iter().find(|(_, a, b)| a != b) {
            return Some(format!("{there} {what} there, {here} here"));
        }
        (there.structure_hash != self.structure_hash).then(|| {
            format!(
                "the same sizes but another structure (manifolds, constant or eliminated blocks, residual rows, losses or parameter lists: hash {} there, {} here)",
                there.structure_hash, self.structure_hash
            )
        })
    }
}

/// An argmin checkpoint in a JSON file (see the module doc): `save` writes
/// the run every `frequency` iterations, `load` (at the start of
/// `Executor::run`) resumes from the file when it exists (a missing file
/// is a fresh start), refusing a file of another format version or of
/// another problem with an error, not a panic.
///
/// ```
/// use argmin::core::checkpointing::CheckpointingFrequency;
/// use argmin::core::{Executor, State};
/// use axcal::nlls::{ArgminLm, CostFunction, FileCheckpoint, Loss, Manifold, Options, Problem, Whitening};
/// struct Exp { x: f64, y: f64 } // y = a·exp(b x)
/// impl CostFunction for Exp {
///     fn num_residuals(&self) -> usize { 1 }
///     fn evaluate(&self, p: &[&[f64]], r: &mut [f64], j: Option<&mut [Vec<f64>]>) -> bool {
///         let e = (p[0][1] * self.x).exp();
///         r[0] = p[0][0] * e - self.y;
///         if let Some(j) = j { j[0][0] = e; j[0][1] = p[0][0] * self.x * e; }
///         true
///     }
/// }
/// let problem = || {
///     let mut pb = Problem::new();
///     let ab = pb.add_parameter_block(&[1.0, 0.0], Manifold::Euclidean(2));
///     for i in 0..10 {
///         let x = i as f64 * 0.3;
///         pb.add_residual_block(Box::new(Exp { x, y: 2.0 * (0.5 * x).exp() }), &[ab], Loss::Trivial, Whitening::None);
///     }
///     (pb, ab)
/// };
/// let path = std::env::temp_dir().join(format!("axcal-doc-ckpt-{}.json", std::process::id()));
/// let _ = std::fs::remove_file(&path);
/// // a run cut short after 2 iterations (a kill would leave the same file)
/// let (pb, _) = problem();
/// let ckpt = FileCheckpoint::new(&path, CheckpointingFrequency::Always, &pb);
/// let res = Executor::new(pb, ArgminLm::new(Options::default())).configure(|s| s.max_iters(2)).checkpointing(ckpt).run().unwrap();
/// assert_eq!(res.state.get_iter(), 2);
/// // a new process: the same problem, the same file; argmin's max_iters comes from the file
/// let (pb, ab) = problem();
/// let ckpt = FileCheckpoint::new(&path, CheckpointingFrequency::Always, &pb).with_max_iters(50);
/// let res = Executor::new(pb, ArgminLm::new(Options::default())).checkpointing(ckpt).run().unwrap();
/// let mut pb = res.problem.problem.unwrap();
/// let summary = res.solver.finish(&mut pb).unwrap();
/// assert!(summary.converged());
/// assert!((pb.values(ab)[0] - 2.0).abs() < 1e-10 && (pb.values(ab)[1] - 0.5).abs() < 1e-10);
/// std::fs::remove_file(&path).unwrap();
/// ```
#[derive(Clone, Debug)]
pub struct FileCheckpoint {
    path: PathBuf,
    frequency: CheckpointingFrequency,
    fingerprint: Fingerprint,
    max_iters: Option<u64>,
}

impl FileCheckpoint {
    /// A checkpoint at `path` for `problem` (the problem the `Executor`
    /// runs; its fingerprint is taken now).
    pub fn new(path: impl Into<PathBuf>, frequency: CheckpointingFrequency, problem: &Problem) -> FileCheckpoint {
        FileCheckpoint { path: path.into(), frequency, fingerprint: Fingerprint::of(problem), max_iters: None }
    }

    /// On loading, replace the saved argmin `max_iters` by `n` (to continue
    /// a run that stopped at its iteration limit; a killed run resumes with
    /// its own).
    pub fn with_max_iters(mut self, n: u64) -> FileCheckpoint {
        self.max_iters = Some(n);
        self
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The temporary file `save` writes before renaming it over `path`
    /// (same directory, so the rename is atomic).
    fn temporary(&self) -> PathBuf {
        let mut name = self.path.file_name().map(|n| n.to_os_string()).unwrap_or_else(|| "checkpoint".into());
        name.push(".tmp");
        self.path.with_file_name(name)
    }

    fn error(&self, msg: impl std::fmt::Display) -> ArgminError {
        ArgminError::msg(format!("checkpoint {}: {msg}", self.path.display()))
    }

    fn encode(&self, solver: &ArgminLm, state: &LmState) -> Result<String, String> {
        let run = solver.snapshot().ok_or("the solver has not started: nothing to save")?;
        let doc = File {
            format: FORMAT.into(),
            version: CHECKPOINT_VERSION,
            problem: self.fingerprint.clone(),
            options: solver.options().clone(),
            run,
            argmin: FileState::of(state),
        };
        serde_json::to_string(&doc).map_err(|e| e.to_string())
    }

    fn decode(&self, text: &str) -> Result<(ArgminLm, LmState), String> {
        let doc: Value = serde_json::from_str(text).map_err(|e| format!("not a checkpoint file ({e})"))?;
        if doc.get("format").and_then(Value::as_str) != Some(FORMAT) {
            return Err(format!("not a checkpoint file (its format field is not '{FORMAT}')"));
        }
        let version = doc.get("version").and_then(Value::as_u64).ok_or("'version' is not a non-negative integer")?;
        if version != CHECKPOINT_VERSION {
            return Err(format!("format version {version}; this axcal reads version {CHECKPOINT_VERSION}"));
        }
        let there: Fingerprint =
            Fingerprint::deserialize(doc.get("problem").ok_or("missing field 'problem'")?).map_err(|e| format!("'problem': {e}"))?;
        if let Some(d) = self.fingerprint.differs(&there) {
            return Err(format!("written for a different problem ({d})"));
        }
        // section by section, so a bad value names the section it is in
        let section = |key: &str| doc.get(key).ok_or_else(|| format!("missing field '{key}'"));
        let file = File {
            format: FORMAT.to_string(),
            version,
            problem: there,
            options: Options::deserialize(section("options")?).map_err(|e| format!("'options': {e}"))?,
            run: RunSnapshot::deserialize(section("run")?).map_err(|e| format!("'run': {e}"))?,
            argmin: FileState::deserialize(section("argmin")?).map_err(|e| format!("'argmin': {e}"))?,
        };
        file.options.validate().map_err(|e| e.to_string())?;
        if file.run.x.len() as u64 != self.fingerprint.parameter_values {
            return Err(format!("it holds {} parameter values, the problem has {}", file.run.x.len(), self.fingerprint.parameter_values));
        }
        let mut state = file.argmin.state();
        if let Some(n) = self.max_iters {
            state.max_iters = n;
        }
        Ok((ArgminLm::resumed(file.options, file.run, self.path.display().to_string()), state))
    }
}

/// The checkpoint file.
#[derive(Serialize, Deserialize)]
struct File {
    format: String,
    version: u64,
    problem: Fingerprint,
    options: Options,
    run: RunSnapshot,
    argmin: FileState,
}

/// argmin's `IterState` as the file holds it (argmin's own `serde1`
/// derive would write its infinite initial costs as `null`).
#[derive(Serialize, Deserialize)]
struct FileState {
    #[serde(with = "serde_num::opt_floats")]
    param: Option<Vec<f64>>,
    #[serde(with = "serde_num::opt_floats")]
    prev_param: Option<Vec<f64>>,
    #[serde(with = "serde_num::opt_floats")]
    best_param: Option<Vec<f64>>,
    #[serde(with = "serde_num::opt_floats")]
    prev_best_param: Option<Vec<f64>>,
    #[serde(with = "serde_num::float")]
    cost: f64,
    #[serde(with = "serde_num::float")]
    prev_cost: f64,
    #[serde(with = "serde_num::float")]
    best_cost: f64,
    #[serde(with = "serde_num::float")]
    prev_best_cost: f64,
    #[serde(with = "serde_num::float")]
    target_cost: f64,
    iter: u64,
    last_best_iter: u64,
    max_iters: u64,
    counts: BTreeMap<String, u64>,
    counting_enabled: bool,
    #[serde(with = "serde_num::opt_duration")]
    time: Option<Duration>,
    /// None: not terminated.
    termination_status: Option<Reason>,
}

/// argmin's `TerminationReason`.
#[derive(Serialize, Deserialize)]
enum Reason {
    MaxItersReached,
    TargetCostReached,
    Interrupt,
    SolverConverged,
    Timeout,
    SolverExit(String),
}

impl FileState {
    fn of(s: &LmState) -> FileState {
        FileState {
            param: s.param.clone(),
            prev_param: s.prev_param.clone(),
            best_param: s.best_param.clone(),
            prev_best_param: s.prev_best_param.clone(),
            cost: s.cost,
            prev_cost: s.prev_cost,
            best_cost: s.best_cost,
            prev_best_cost: s.prev_best_cost,
            target_cost: s.target_cost,
            iter: s.iter,
            last_best_iter: s.last_best_iter,
            max_iters: s.max_iters,
            counts: s.counts.iter().map(|(k, v)| (k.clone(), *v)).collect(),
            counting_enabled: s.counting_enabled,
            time: s.time,
            termination_status: match &s.termination_status {
                TerminationStatus::NotTerminated => None,
                TerminationStatus::Terminated(r) => Some(match r {
                    TerminationReason::MaxItersReached => Reason::MaxItersReached,
                    TerminationReason::TargetCostReached => Reason::TargetCostReached,
                    TerminationReason::Interrupt => Reason::Interrupt,
                    TerminationReason::SolverConverged => Reason::SolverConverged,
                    TerminationReason::Timeout => Reason::Timeout,
                    TerminationReason::SolverExit(m) => Reason::SolverExit(m.clone()),
                }),
            },
        }
    }

    fn state(self) -> LmState {
        let mut s: LmState = IterState::new();
        s.param = self.param;
        s.prev_param = self.prev_param;
        s.best_param = self.best_param;
        s.prev_best_param = self.prev_best_param;
        s.cost = self.cost;
        s.prev_cost = self.prev_cost;
        s.best_cost = self.best_cost;
        s.prev_best_cost = self.prev_best_cost;
        s.target_cost = self.target_cost;
        s.iter = self.iter;
        s.last_best_iter = self.last_best_iter;
        s.max_iters = self.max_iters;
        s.counts = self.counts.into_iter().collect();
        s.counting_enabled = self.counting_enabled;
        s.time = self.time;
        s.termination_status = match self.termination_status {
            None => TerminationStatus::NotTerminated,
            Some(r) => TerminationStatus::Terminated(match r {
                Reason::MaxItersReached => TerminationReason::MaxItersReached,
                Reason::TargetCostReached => TerminationReason::TargetCostReached,
                Reason::Interrupt => TerminationReason::Interrupt,
                Reason::SolverConverged => TerminationReason::SolverConverged,
                Reason::Timeout => TerminationReason::Timeout,
                Reason::SolverExit(m) => TerminationReason::SolverExit(m),
            }),
        };
        s
    }
}

impl Checkpoint<ArgminLm, LmState> for FileCheckpoint {
    fn save(&self, solver: &ArgminLm, state: &LmState) -> Result<(), ArgminError> {
        let text = self.encode(solver, state).map_err(|m| self.error(m))?;
        let tmp = self.temporary();
        let write = || -> std::io::Result<()> {
            let mut f = std::fs::File::create(&tmp)?;
            f.write_all(text.as_bytes())?;
            f.sync_all()?;
            std::fs::rename(&tmp, &self.path)
        };
        write().map_err(|e| self.error(format!("cannot write it ({e})")))
    }

    fn load(&self) -> Result<Option<(ArgminLm, LmState)>, ArgminError> {
        let text = match std::fs::read_to_string(&self.path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(self.error(format!("cannot read it ({e})"))),
        };
        self.decode(&text).map(Some).map_err(|m| self.error(m))
    }

    fn frequency(&self) -> CheckpointingFrequency {
        self.frequency
    }
}
