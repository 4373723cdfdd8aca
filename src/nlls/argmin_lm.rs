//! The LM solver as an argmin `Solver`: the second entry point of nlls,
//! beside [`super::solve`], for callers who drive the iterations with
//! argmin's `Executor`: its observers (progress, logging, recording each
//! iterate), iteration limits, timeouts, and checkpointing: [`LmCheckpoint`]
//! keeps the solver and its state in memory, so that a run stopped by an
//! observer or an error of the caller's code resumes where it was saved;
//! [`super::FileCheckpoint`] writes them to a JSON file, atomically, so that
//! a run whose process is killed resumes in a new process (the file carries
//! a fingerprint of the problem and a version, and is refused for another
//! problem; `nlls::checkpoint` describes it).
//!
//! Each argmin iteration is one [`LmRun::step`], the same stepper
//! `nlls::solve` runs in a plain loop: the values, costs and summary are
//! bit-identical to `nlls::solve` (tests/nlls.rs), and going through argmin
//! costs one copy of the parameters into argmin's state per iteration
//! (docs/benchmarks.md). The core does not depend on argmin.
//!
//! How to use it: build an [`super::Problem`], hand it to
//! `Executor::new(problem, ArgminLm::new(options))`, configure
//! (`max_iters`), add observers (`add_observer(obs, ObserverMode::Always)`;
//! each iteration's key-value store carries `mu` and `gradient_max`) and a
//! checkpoint (`checkpointing(LmCheckpoint::new(freq))`), run, then take the
//! problem back from `result.problem.problem` and call
//! [`ArgminLm::finish`] on `result.solver` to write the final values into it
//! and get the [`Summary`]. argmin's `state.get_param()` holds the iterate
//! flattened block after block (free blocks' ambient values).
//!
//! ```
//! use argmin::core::{Executor, State};
//! use axcal::nlls::{ArgminLm, CostFunction, Loss, Manifold, Options, Problem, Whitening};
//! struct Exp { x: f64, y: f64 } // y = a·exp(b x)
//! impl CostFunction for Exp {
//!     fn num_residuals(&self) -> usize { 1 }
//!     fn evaluate(&self, p: &[&[f64]], r: &mut [f64], j: Option<&mut [Vec<f64>]>) -> bool {
//!         let e = (p[0][1] * self.x).exp();
//!         r[0] = p[0][0] * e - self.y;
//!         if let Some(j) = j { j[0][0] = e; j[0][1] = p[0][0] * self.x * e; }
//!         true
//!     }
//! }
//! let mut pb = Problem::new();
//! let ab = pb.add_parameter_block(&[1.0, 0.0], Manifold::Euclidean(2));
//! for i in 0..10 {
//!     let x = i as f64 * 0.3;
//!     pb.add_residual_block(Box::new(Exp { x, y: 2.0 * (0.5 * x).exp() }), &[ab], Loss::Trivial, Whitening::None);
//! }
//! let res = Executor::new(pb, ArgminLm::new(Options::default())).configure(|s| s.max_iters(50)).run().unwrap();
//! let mut pb = res.problem.problem.unwrap();
//! let summary = res.solver.finish(&mut pb).unwrap();
//! assert!(summary.converged());
//! assert!((pb.values(ab)[0] - 2.0).abs() < 1e-10 && (pb.values(ab)[1] - 0.5).abs() < 1e-10);
//! ```

use super::options::{Options, Summary};
use super::problem::Problem;
use super::solver::{LmRun, RunSnapshot};
use argmin::core::checkpointing::{Checkpoint, CheckpointingFrequency};
use argmin::core::{Error as ArgminError, IterState, Problem as ArgminProblem, Solver, State, TerminationReason, TerminationStatus, KV};
use std::sync::{Arc, Mutex};

/// The argmin state this solver uses: parameters flattened block after
/// block, cost `½ Σ ρ`.
pub type LmState = IterState<Vec<f64>, (), (), (), (), f64>;

/// axcal's Levenberg–Marquardt as an argmin solver (cloned whole by a
/// checkpoint: options and the run's linearisation).
#[derive(Clone)]
pub struct ArgminLm {
    opts: Options,
    run: Option<LmRun>,
    /// Loaded from a file checkpoint: the run, restored on the problem at
    /// the first `next_iter` (or `finish`), where the problem is at hand.
    resume: Option<Box<(RunSnapshot, String)>>,
}

impl ArgminLm {
    pub fn new(opts: Options) -> ArgminLm {
        ArgminLm { opts, run: None, resume: None }
    }

    /// A solver resuming the run of `snap` (the content of the checkpoint
    /// `origin`, named in errors).
    pub(crate) fn resumed(opts: Options, snap: RunSnapshot, origin: String) -> ArgminLm {
        ArgminLm { opts, run: None, resume: Some(Box::new((snap, origin))) }
    }

    pub(crate) fn options(&self) -> &Options {
        &self.opts
    }

    /// The run's resumable state (None before `init`).
    pub(crate) fn snapshot(&self) -> Option<RunSnapshot> {
        match (&self.run, &self.resume) {
            (Some(r), _) => Some(r.snapshot()),
            (None, Some(s)) => Some(s.0.clone()),
            (None, None) => None,
        }
    }

    /// The restored run of a file checkpoint, on `problem`.
    fn restore(&mut self, problem: &Problem) -> Result<(), ArgminError> {
        if let Some(resume) = self.resume.take() {
            let (snap, origin) = *resume;
            let run = LmRun::restore(problem, &self.opts, snap)
                .map_err(|m| ArgminError::msg(format!("cannot resume from the checkpoint {origin}: {m}")))?;
            self.run = Some(run);
        }
        Ok(())
    }

    /// Writes the final values into the problem (take it back from argmin's
    /// result: `result.problem.problem`) and returns the summary (None when
    /// the solver never started, or its checkpoint does not fit `problem`).
    pub fn finish(mut self, problem: &mut Problem) -> Option<Summary> {
        self.restore(problem).ok()?;
        self.run.map(|r| r.finish(problem))
    }
}

fn no_problem() -> ArgminError {
    argmin::core::ArgminError::NotInitialized { text: "the argmin Problem holds no nlls::Problem".into() }.into()
}

impl Solver<Problem, LmState> for ArgminLm {
    fn name(&self) -> &str {
        "axcal Levenberg-Marquardt (Schur)"
    }

    fn init(&mut self, problem: &mut ArgminProblem<Problem>, state: LmState) -> Result<(LmState, Option<KV>), ArgminError> {
        let p = problem.problem.as_ref().ok_or_else(no_problem)?;
        let run = LmRun::start(p, &self.opts).map_err(|e| ArgminError::msg(e.to_string()))?;
        let state = state.param(run.flat_values()).cost(run.cost);
        self.run = Some(run);
        Ok((state, None))
    }

    fn next_iter(&mut self, problem: &mut ArgminProblem<Problem>, state: LmState) -> Result<(LmState, Option<KV>), ArgminError> {
        let p = problem.problem.as_ref().ok_or_else(no_problem)?;
        self.restore(p)?;
        let run = self.run.as_mut().ok_or_else(no_problem)?;
        let iter = state.get_iter() as usize + 1;
        run.step(p, &self.opts, iter);
        let kv = argmin::kv!("mu" => run.mu(); "gradient_max" => run.gmax;);
        Ok((state.param(run.flat_values()).cost(run.cost), Some(kv)))
    }

    fn terminate(&mut self, _state: &LmState) -> TerminationStatus {
        let (done, summary) = match (&self.run, &self.resume) {
            (Some(r), _) => (r.done, &r.summary),
            (None, Some(s)) => (s.0.done, &s.0.summary),
            (None, None) => return TerminationStatus::NotTerminated,
        };
        match done {
            true if summary.converged() => TerminationStatus::Terminated(TerminationReason::SolverConverged),
            true => TerminationStatus::Terminated(TerminationReason::SolverExit(format!("{:?}", summary.termination))),
            false => TerminationStatus::NotTerminated,
        }
    }
}

/// An argmin checkpoint held in memory: `save` stores a copy of the solver
/// (its LM run: iterate, linearisation, damping, summary so far) and of
/// argmin's state; an `Executor` given a clone of this checkpoint loads it
/// and continues from the saved iteration (argmin skips `init` then). The
/// problem handed to that `Executor` must be the same problem (its structure
/// and constant values; the free values come from the checkpoint).
/// Clones share the saved slot. For a checkpoint that outlives the
/// process, [`super::FileCheckpoint`].
#[derive(Clone)]
pub struct LmCheckpoint {
    frequency: CheckpointingFrequency,
    slot: Arc<Mutex<Option<(ArgminLm, LmState)>>>,
}

impl LmCheckpoint {
    pub fn new(frequency: CheckpointingFrequency) -> LmCheckpoint {
        LmCheckpoint { frequency, slot: Arc::new(Mutex::new(None)) }
    }

    /// The iteration of the last save, if any.
    pub fn saved_iteration(&self) -> Option<u64> {
        self.slot.lock().ok()?.as_ref().map(|(_, s)| s.get_iter())
    }
}

impl Checkpoint<ArgminLm, LmState> for LmCheckpoint {
    fn save(&self, solver: &ArgminLm, state: &LmState) -> Result<(), ArgminError> {
        let mut slot = self.slot.lock().map_err(|_| ArgminError::msg("checkpoint lock poisoned"))?;
        *slot = Some((solver.clone(), state.clone()));
        Ok(())
    }

    fn load(&self) -> Result<Option<(ArgminLm, LmState)>, ArgminError> {
        let slot = self.slot.lock().map_err(|_| ArgminError::msg("checkpoint lock poisoned"))?;
        Ok(slot.clone())
    }

    fn frequency(&self) -> CheckpointingFrequency {
        self.frequency
    }
}
