//! `nlls::FileCheckpoint`'s file, written and read by serde derives with a
//! small adaptor for floats (a JSON number, or the strings "inf", "-inf",
//! "NaN") and durations (`[seconds, nanoseconds]`):
//! - a checkpoint written by the hand-written encoder this replaced (the
//!   text below, written by commit 9a90adb's `FileCheckpoint` for the
//!   problem here, stopped after 2 iterations) still reads, and the run
//!   it resumes ends where an uninterrupted run does, bit for bit;
//! - non-finite floats, −0, the smallest subnormal and the largest double
//!   in the argmin state come back bit for bit through save and load.
//!
//! (tests/nlls.rs checks the resumed run of a fresh checkpoint and the
//! refusals.)

#[path = "common/tempdir.rs"]
mod tempdir;
use argmin::core::checkpointing::{Checkpoint, CheckpointingFrequency};
use argmin::core::{Executor, State};
use argmin::core::{TerminationReason, TerminationStatus};
use axcal::nlls::{ArgminLm, CostFunction, FileCheckpoint, Loss, Manifold, Options, ParamId, Problem, Whitening};

/// y = a·exp(b x).
struct Exp {
    x: f64,
    y: f64,
}

impl CostFunction for Exp {
    fn num_residuals(&self) -> usize {
        1
    }
    fn evaluate(&self, p: &[&[f64]], r: &mut [f64], j: Option<&mut [Vec<f64>]>) -> bool {
        let e = (p[0][1] * self.x).exp();
        r[0] = p[0][0] * e - self.y;
        if let Some(j) = j {
            j[0][0] = e;
            j[0][1] = p[0][0] * self.x * e;
        }
        true
    }
}

fn problem() -> (Problem, ParamId) {
    let mut pb = Problem::new();
    let ab = pb.add_parameter_block(&[1.0, 0.0], Manifold::Euclidean(2));
    for i in 0..10 {
        let x = i as f64 * 0.3;
        let y = 2.0 * (0.5 * x).exp() + 0.01 * (i as f64 - 4.5);
        pb.add_residual_block(Box::new(Exp { x, y }), &[ab], Loss::Cauchy(1.0), Whitening::None);
    }
    (pb, ab)
}

/// A file `name` in a folder of its own, removed with the guard.
fn tmp(name: &str) -> (tempdir::TempDir, std::path::PathBuf) {
    let d = tempdir::TempDir::new(&format!("axcal-ckpt-file-{}-{name}", std::process::id()));
    let p = d.join(name);
    (d, p)
}

/// The run from the start, or from `ckpt`, to argmin's 50 iterations: the values' bits.
fn run(ckpt: Option<FileCheckpoint>, max_iters: u64) -> (Vec<u64>, u64) {
    let (pb, ab) = problem();
    let ex = Executor::new(pb, ArgminLm::new(Options::default())).configure(|s| s.max_iters(max_iters));
    let res = match ckpt {
        Some(c) => ex.checkpointing(c).run(),
        None => ex.run(),
    }
    .unwrap();
    let iters = res.state.get_iter();
    let mut pb = res.problem.problem.unwrap();
    res.solver.finish(&mut pb).unwrap();
    (pb.values(ab).iter().map(|v| v.to_bits()).collect(), iters)
}

/// Prints the checkpoint this axcal writes after 2 iterations (how OLD was
/// made). A tool, not a test (it checks nothing), so ignored: `cargo test
/// --release --test checkpoint_file capture -- --ignored --nocapture`.
#[test]
#[ignore = "prints a checkpoint (how OLD was made); checks nothing"]
fn capture() {
    let (_dir, path) = tmp("capture.json");
    let _ = std::fs::remove_file(&path);
    let (pb, _) = problem();
    let c = FileCheckpoint::new(&path, CheckpointingFrequency::Always, &pb);
    run(Some(c), 2);
    println!("{}", std::fs::read_to_string(&path).unwrap());
}

/// The checkpoint of 9a90adb's hand-written encoder (`capture` then).
const OLD: &str = r#"{"format":"axcal nlls LM checkpoint","version":1,"problem":{"parameter_blocks":1,"free_blocks":1,"eliminated_blocks":0,"parameter_values":2,"residual_blocks":10,"scalar_residuals":10,"structure_hash":"bfde3ce056d5a290"},"options":{"max_iterations":100,"max_time":null,"function_tolerance":1e-8,"gradient_tolerance":1e-12,"parameter_tolerance":1e-12,"initial_trust_radius":10000.0,"min_diagonal":1e-6,"max_diagonal":1e+32,"min_relative_decrease":0.001,"linear_solver":"Schur","linearise_at_solution":false},"run":{"x":[1.0,0.0],"cost":11.244437081426106,"mu":0.0008,"nu":8.0,"gradient_max":3.231814036510664,"elapsed":[0,19586089],"normal_stale":false,"done":false,"summary":{"initial_cost":11.244437081426106,"final_cost":11.244437081426106,"iterations":[{"iteration":0,"cost":11.244437081426106,"cost_change":0.0,"gradient_max_norm":3.231814036510664,"step_norm":0.0,"mu":0.0001,"relative_decrease":0.0,"accepted":true,"time":[0,42724]},{"iteration":1,"cost":11.244437081426106,"cost_change":0.0,"gradient_max_norm":3.231814036510664,"step_norm":2.012746372949333,"mu":0.0002,"relative_decrease":-1.9035178890002238,"accepted":false,"time":[0,52779]},{"iteration":2,"cost":11.244437081426106,"cost_change":0.0,"gradient_max_norm":3.231814036510664,"step_norm":2.012585061541336,"mu":0.0008,"relative_decrease":-1.9035416763109256,"accepted":false,"time":[0,19579499]}],"termination":"MaxIterations","residual_evaluations":2,"jacobian_evaluations":3,"linear_solver_requested":"Schur","linear_solver_used":"Schur","rank_deficient_solves":0,"num_residuals":10,"num_parameters":2,"num_eliminated_parameters":0,"total_time":[0,0]}},"argmin":{"param":[1.0,0.0],"prev_param":[1.0,0.0],"best_param":[1.0,0.0],"prev_best_param":null,"cost":11.244437081426106,"prev_cost":11.244437081426106,"best_cost":11.244437081426106,"prev_best_cost":"inf","target_cost":"-inf","iter":2,"last_best_iter":0,"max_iters":2,"counts":{},"counting_enabled":false,"time":[0,0],"termination_status":null}}"#;

#[test]
fn a_file_of_the_hand_written_encoder_resumes_bit_for_bit() {
    let (_dir, path) = tmp("old.json");
    std::fs::write(&path, OLD).unwrap();
    let (pb, _) = problem();
    let c = FileCheckpoint::new(&path, CheckpointingFrequency::Always, &pb).with_max_iters(50);
    let (resumed, iters) = run(Some(c), 50);
    let (direct, direct_iters) = run(None, 50);
    assert_eq!(resumed, direct, "the resumed run ends where the uninterrupted one does");
    assert_eq!(iters, direct_iters);
    assert!(iters > 4, "a run of several iterations after the saved two: {iters}");
}

#[test]
fn non_finite_floats_come_back_bit_for_bit() {
    let (_dir, path) = tmp("nonfinite.json");
    std::fs::write(&path, OLD).unwrap();
    let (pb, _) = problem();
    let c = FileCheckpoint::new(&path, CheckpointingFrequency::Always, &pb);
    let (solver, mut state) = c.load().unwrap().expect("the file");
    assert_eq!((state.prev_best_cost, state.target_cost), (f64::INFINITY, f64::NEG_INFINITY), "read from \"inf\", \"-inf\"");
    let odd = [f64::INFINITY, f64::NEG_INFINITY, f64::NAN, -0.0, 5e-324, f64::MAX, -1.0 / 3.0];
    state.best_param = Some(odd.to_vec());
    state.cost = f64::NAN;
    state.prev_cost = -0.0;
    state.best_cost = f64::NEG_INFINITY;
    state.termination_status = TerminationStatus::Terminated(TerminationReason::SolverExit("a \"quoted\" reason".into()));
    c.save(&solver, &state).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    let (_, back) = c.load().unwrap().unwrap();
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(back.best_param.as_deref().unwrap()), bits(&odd), "{text}");
    assert_eq!(bits(&[back.cost, back.prev_cost, back.best_cost]), bits(&[f64::NAN, -0.0, f64::NEG_INFINITY]), "{text}");
    assert_eq!(back.termination_status, state.termination_status);
    assert!(text.contains(r#""best_param":["inf","-inf","NaN",-0.0,5e-324,1.7976931348623157e+308,-0.3333333333333333]"#), "{text}");
    // The solver's part (options, run, summary) is written again as read.
    c.save(&solver, &back).unwrap();
    assert_eq!(std::fs::read_to_string(&path).unwrap(), text, "save, load, save: the same file");
}
