//! The search over designs: seeded, deterministic (plan/mod.rs doc).

use super::{criterion_value, information, inverse, pose_rows, validation_moment, Criterion, Design, DesignPose, Mode, Setup};
use crate::error::{Error, Result};
use crate::kin::JointKind;
use crate::tol;
use argmin::core::{CostFunction, Executor};
use argmin::solver::neldermead::NelderMead;
use nalgebra::DMatrix;
use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};
use std::cell::RefCell;
use std::f64::consts::TAU;

/// What to plan.
#[derive(Clone, Debug)]
pub struct PlanOptions {
    pub mode: Mode,
    /// Poses in all.
    pub budget: usize,
    pub criterion: Criterion,
    pub seed: u64,
    /// Validation configurations (physical joint values).
    pub region: Vec<Vec<f64>>,
    /// Nelder–Mead iterations of the continuous refinement.
    pub iterations: usize,
    /// Random home candidates of the greedy start.
    pub candidates: usize,
}

/// A plan: the design, the baseline of the same budget, and the search's effort.
#[derive(Clone, Debug)]
pub struct Plan {
    pub design: Design,
    pub baseline: Design,
    pub evaluations: usize,
    pub criterion_value: f64,
    pub baseline_value: f64,
}

/// Poses per sweep: the budget split evenly (the first sweeps take the remainder).
pub fn split(budget: usize, sweeps: usize) -> Vec<usize> {
    (0..sweeps).map(|j| budget / sweeps + usize::from(j < budget % sweeps)).collect()
}

/// Largest span of a revolute sweep of `k` poses: evenly around the circle
/// without a repeated point (each step then under 180°, as the fit needs).
fn cap(setup: &Setup, j: usize, k: usize) -> f64 {
    match setup.robot.joints[j] {
        JointKind::Revolute => TAU * (k.max(3) - 1) as f64 / k.max(3) as f64,
        JointKind::Prismatic => f64::INFINITY,
    }
}

/// Grid step of the visibility scan along joint `j`.
fn step(setup: &Setup, j: usize) -> f64 {
    match setup.robot.joints[j] {
        JointKind::Revolute => 1f64.to_radians(),
        JointKind::Prismatic => (setup.limits[j].1 - setup.limits[j].0) / 360.0,
    }
}

/// How far joint `j` moves from `q` in sense `dir` (±1) up to `want` with
/// every grid configuration admissible.
/// Scanned in steps of four grid steps, the last one bisected to a
/// quarter step (a gap shorter than the coarse step is caught by the
/// explicit check of every pose in [`sweep_poses`]).
fn extent(setup: &Setup, q: &[f64], j: usize, dir: f64, want: f64) -> f64 {
    let h = 4.0 * step(setup, j);
    let mut x = q.to_vec();
    let mut ok = |v: f64| {
        x[j] = q[j] + dir * v;
        setup.admissible(&x)
    };
    let mut got = 0.0;
    while got < want {
        let next = (got + h).min(want);
        if !ok(next) {
            let (mut lo, mut hi) = (got, next);
            for _ in 0..4 {
                let mid = 0.5 * (lo + hi);
                if ok(mid) {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            return lo;
        }
        got = next;
    }
    got
}

/// `k` evenly spaced poses of joint `j` over `[lo, hi]` from `base`; shrinks
/// the span until every pose is admissible (None if it collapses).
#[allow(clippy::too_many_arguments)]
fn sweep_poses(setup: &Setup, base: &[f64], j: usize, lo: f64, hi: f64, k: usize, sweep: usize, keep_lo: bool) -> Option<Vec<DesignPose>> {
    let nt = setup.targets_zero.len();
    let h = step(setup, j);
    let (mut lo, mut hi) = (lo, hi);
    for _ in 0..50 {
        if hi - lo < 3.0 * h {
            return None;
        }
        let poses: Vec<DesignPose> = (0..k)
            .map(|i| {
                let mut q = base.to_vec();
                q[j] = lo + (hi - lo) * i as f64 / (k - 1) as f64;
                DesignPose { joint: j + 1, sweep: Some(sweep), q, visible: vec![true; nt] }
            })
            .collect();
        if poses.iter().all(|p| setup.admissible(&p.q)) {
            return Some(poses);
        }
        hi -= h;
        if !keep_lo {
            lo += h;
        }
    }
    None
}

/// The continuous design variables, each in [0, 1].
fn unit(x: &[f64]) -> Vec<f64> {
    x.iter().map(|v| v.clamp(0.0, 1.0)).collect()
}

/// A sweeps design from normalised variables: without readings
/// `[home (n), span (n)]` (each sweep from home, positive sense); with
/// readings `[home (n), centre (n), half-span (n)]`.
pub fn sweeps_from(setup: &Setup, mode: Mode, x: &[f64], counts: &[usize]) -> Option<Design> {
    let n = setup.joints();
    let u = unit(x);
    let lim = &setup.limits;
    let home: Vec<f64> = (0..n).map(|j| lim[j].0 + u[j] * (lim[j].1 - lim[j].0)).collect();
    let mut poses = Vec::new();
    match mode {
        Mode::Sweeps => {
            if !setup.admissible(&home) {
                return None;
            }
            for j in 0..n {
                let want = u[n + j] * (lim[j].1 - home[j]).min(cap(setup, j, counts[j]));
                let got = extent(setup, &home, j, 1.0, want);
                poses.extend(sweep_poses(setup, &home, j, home[j], home[j] + got, counts[j], j, true)?);
            }
            Some(Design { mode, poses, reference: home })
        }
        _ => {
            for j in 0..n {
                let mut c = home.clone();
                c[j] = lim[j].0 + u[n + j] * (lim[j].1 - lim[j].0);
                if !setup.admissible(&c) {
                    return None;
                }
                let half = u[2 * n + j] * 0.5 * (lim[j].1 - lim[j].0).min(cap(setup, j, counts[j]));
                let down = extent(setup, &c, j, -1.0, half);
                let up = extent(setup, &c, j, 1.0, half);
                poses.extend(sweep_poses(setup, &c, j, c[j] - down, c[j] + up, counts[j], j, false)?);
            }
            Some(Design { mode: Mode::SweepsReadings, poses, reference: vec![0.0; n] })
        }
    }
}

/// Evaluates designs, counting the evaluations; caches `M` per reference.
pub struct Evaluator<'a> {
    pub setup: &'a Setup,
    pub criterion: Criterion,
    pub region: &'a [Vec<f64>],
    cache: RefCell<Option<(Vec<f64>, DMatrix<f64>)>>,
    pub count: RefCell<usize>,
}

impl<'a> Evaluator<'a> {
    pub fn new(setup: &'a Setup, criterion: Criterion, region: &'a [Vec<f64>]) -> Self {
        Evaluator { setup, criterion, region, cache: RefCell::new(None), count: RefCell::new(0) }
    }

    pub fn moment(&self, reference: &[f64]) -> DMatrix<f64> {
        if let Some((r, m)) = self.cache.borrow().as_ref() {
            if r == reference {
                return m.clone();
            }
        }
        let (chain, targets) = self.setup.model_at(reference);
        let m = validation_moment(self.setup, &chain, &targets, &self.setup.layout(), reference, self.region);
        *self.cache.borrow_mut() = Some((reference.to_vec(), m.clone()));
        m
    }

    /// The criterion of a design (+∞ when it identifies not everything).
    pub fn value(&self, d: &Design) -> f64 {
        *self.count.borrow_mut() += 1;
        let f = information(self.setup, d);
        let m = if self.criterion == Criterion::I { self.moment(&d.reference) } else { DMatrix::zeros(0, 0) };
        criterion_value(&f, &m, self.criterion)
    }
}

/// Poses per sweep of the proxy design the continuous refinement works on.
pub const PROXY: usize = 10;

struct Continuous<'a, 'b> {
    ev: &'b Evaluator<'a>,
    mode: Mode,
    counts: Vec<usize>,
}

impl CostFunction for Continuous<'_, '_> {
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, x: &Vec<f64>) -> std::result::Result<f64, argmin::core::Error> {
        // Outside the unit box: the clamped design plus a pull back inside.
        let out: f64 = x.iter().map(|v| (v - v.clamp(0.0, 1.0)).powi(2)).sum();
        let v = sweeps_from(self.ev.setup, self.mode, x, &self.counts).map_or(tol::PLAN_BAD_VALUE, |d| self.ev.value(&d));
        Ok(if v.is_finite() { v * (1.0 + out) } else { tol::PLAN_BAD_VALUE })
    }
}

/// Nelder–Mead from `x0` (initial simplex 0.15 along each coordinate).
fn refine_continuous(ev: &Evaluator, mode: Mode, counts: &[usize], x0: &[f64], iters: usize) -> Vec<f64> {
    let mut simplex = vec![x0.to_vec()];
    for i in 0..x0.len() {
        let mut x = x0.to_vec();
        x[i] += if x[i] > 1.0 - tol::PLAN_SIMPLEX_STEP { -tol::PLAN_SIMPLEX_STEP } else { tol::PLAN_SIMPLEX_STEP };
        simplex.push(x);
    }
    let Ok(nm) = NelderMead::new(simplex).with_sd_tolerance(tol::PLAN_SIMPLEX_SD) else { return x0.to_vec() };
    let cost = Continuous { ev, mode, counts: counts.to_vec() };
    match Executor::new(cost, nm).configure(|s| s.max_iters(iters as u64)).run() {
        Ok(r) => r.state.best_param.clone().unwrap_or_else(|| x0.to_vec()),
        Err(_) => x0.to_vec(),
    }
}

/// Greedy exchange of poses between sweeps: moves a quarter of one sweep's
/// poses to another while that improves the criterion.
fn exchange_counts(ev: &Evaluator, mode: Mode, x: &[f64], counts: &mut [usize], best: &mut f64) {
    let n = counts.len();
    // two passes: each evaluation is at full size
    for _ in 0..2 {
        let mut improved = false;
        for a in 0..n {
            for b in 0..n {
                let m = counts[a] / 4;
                if a == b || m == 0 || counts[a] - m < 3 {
                    continue;
                }
                let mut c = counts.to_vec();
                c[a] -= m;
                c[b] += m;
                if let Some(d) = sweeps_from(ev.setup, mode, x, &c) {
                    let v = ev.value(&d);
                    if v < *best * (1.0 - tol::PLAN_MIN_GAIN) {
                        *best = v;
                        counts.copy_from_slice(&c);
                        improved = true;
                    }
                }
            }
        }
        if !improved {
            break;
        }
    }
}

/// The best sweeps design: greedy choice among seeded random candidates
/// (full spans), Nelder–Mead over the continuous variables, pose exchange
/// between sweeps, Nelder–Mead again.
fn plan_sweeps(ev: &Evaluator, mode: Mode, opts: &PlanOptions) -> Result<(Design, f64)> {
    let setup = ev.setup;
    let n = setup.joints();
    let dims = if mode == Mode::Sweeps { 2 * n } else { 3 * n };
    let mut counts = split(opts.budget, n);
    // The geometry (home, spans) is chosen and refined on a proxy of at most
    // PROXY poses per sweep: evenly spaced poses' information grows about
    // linearly with their number, so the best geometry hardly depends on it,
    // and an evaluation's cost stays bounded whatever the budget. The counts
    // are then exchanged, and the criterion compared, at full size.
    let proxy: Vec<usize> = counts.iter().map(|&k| k.min(PROXY)).collect();
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
    let home_u: Vec<f64> = (0..n)
        .map(|j| {
            let (a, b) = setup.limits[j];
            ((setup.robot.home_q[j] - a) / (b - a)).clamp(0.0, 1.0)
        })
        .collect();
    let full = |h: &[f64], c: Option<&[f64]>| -> Vec<f64> {
        let mut x = h.to_vec();
        if mode == Mode::Sweeps {
            x.extend(std::iter::repeat_n(1.0, n));
        } else {
            x.extend(c.unwrap_or(h));
            x.extend(std::iter::repeat_n(1.0, n));
        }
        x
    };
    let mut best: Option<(Vec<f64>, f64)> = None;
    let mut consider = |x: Vec<f64>| {
        if let Some(d) = sweeps_from(setup, mode, &x, &proxy) {
            let v = ev.value(&d);
            if v.is_finite() && best.as_ref().is_none_or(|b| v < b.1) {
                best = Some((x, v));
            }
        }
    };
    consider(full(&home_u, None));
    let mut tries = 0;
    let mut admissible = 0;
    while admissible < opts.candidates && tries < 200 * opts.candidates.max(1) {
        tries += 1;
        let h: Vec<f64> = (0..n).map(|_| rng.random_range(0.0..1.0)).collect();
        // with readings each sweep starts centred on the home's value
        let x = full(&h, None);
        let q: Vec<f64> = (0..n).map(|j| setup.limits[j].0 + h[j] * (setup.limits[j].1 - setup.limits[j].0)).collect();
        if !setup.admissible(&q) {
            continue;
        }
        admissible += 1;
        consider(x);
    }
    let (mut x, _) = best.ok_or_else(|| {
        Error::Unidentifiable(format!(
            "no admissible {} design found among {tries} random configurations: the tracker sees every target at too few poses within the limits (check position_in_base, the targets' normals and cone_deg, max_range)",
            mode.name()
        ))
    })?;
    debug_assert_eq!(x.len(), dims);
    let mut v = sweeps_from(setup, mode, &x, &counts).map_or(f64::INFINITY, |d| ev.value(&d));
    let y = refine_continuous(ev, mode, &proxy, &x, opts.iterations);
    if let Some(d) = sweeps_from(setup, mode, &y, &counts) {
        let vy = ev.value(&d);
        if vy < v {
            x = y;
            v = vy;
        }
    }
    exchange_counts(ev, mode, &x, &mut counts, &mut v);
    let d = sweeps_from(setup, mode, &x, &counts)
        .ok_or_else(|| Error::Unidentifiable(format!("the best {} geometry has no admissible design at the full budget", mode.name())))?;
    Ok((d, v))
}

/// Free poses: from the best sweeps-with-readings design, Fedorov-style
/// exchange against a seeded pool of admissible configurations.
fn plan_free(ev: &Evaluator, opts: &PlanOptions) -> Result<(Design, f64)> {
    let setup = ev.setup;
    let n = setup.joints();
    let (start, _) = plan_sweeps(ev, Mode::SweepsReadings, opts)?;
    let nt = setup.targets_zero.len();
    let mut design = Design {
        mode: Mode::Free,
        poses: start.poses.iter().map(|p| DesignPose { joint: 0, sweep: None, q: p.q.clone(), visible: p.visible.clone() }).collect(),
        reference: vec![0.0; n],
    };
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed ^ 0xF2EE);
    let want = (4 * opts.budget).max(400);
    let mut pool: Vec<Vec<f64>> = Vec::new();
    let mut tries = 0;
    while pool.len() < want && tries < 100 * want {
        tries += 1;
        let q: Vec<f64> = setup.limits.iter().map(|&(a, b)| rng.random_range(a..b)).collect();
        if setup.admissible(&q) {
            pool.push(q);
        }
    }
    let (chain, targets) = setup.model_at(&design.reference);
    let lay = setup.layout();
    let rows_of = |q: &Vec<f64>| {
        let d = Design {
            mode: Mode::Free,
            poses: vec![DesignPose { joint: 0, sweep: None, q: q.clone(), visible: vec![true; nt] }],
            reference: vec![0.0; n],
        };
        pose_rows(setup, &chain, &targets, &lay, &d, 0)
    };
    let mut pool_rows: Vec<DMatrix<f64>> = pool.iter().map(rows_of).collect();
    let mut cur_rows: Vec<DMatrix<f64>> = design.poses.iter().map(|p| rows_of(&p.q)).collect();
    let m = ev.moment(&design.reference);
    let mut f = information(setup, &design);
    let mut value = criterion_value(&f, &m, ev.criterion);
    let sample = 64.min(pool.len());
    let mut failures = 0;
    for _ in 0..opts.budget.min(200) {
        if pool.is_empty() || failures >= 8 {
            break;
        }
        let Some(sig) = inverse(&f) else { break };
        let g = if ev.criterion == Criterion::I { &sig * &m * &sig } else { DMatrix::zeros(0, 0) };
        // Δ of adding rows A: I: −tr((I + AΣAᵀ)⁻¹ A G Aᵀ); D: −log det(I + AΣAᵀ). Removing: signs flipped.
        let delta = |a: &DMatrix<f64>, sign: f64| -> f64 {
            let s = a * &sig;
            let k = DMatrix::identity(a.nrows(), a.nrows()) + (&s * a.transpose()) * sign;
            match ev.criterion {
                Criterion::I => match k.clone().cholesky() {
                    Some(ch) => -sign * (ch.inverse() * (a * &g * a.transpose())).trace(),
                    None => f64::INFINITY,
                },
                Criterion::D => match k.cholesky() {
                    Some(ch) => -sign * 2.0 * ch.l().diagonal().iter().map(|v| v.ln()).sum::<f64>(),
                    None => f64::INFINITY,
                },
            }
        };
        // removal and addition each judged on a random sample of 64
        let out = (0..sample.min(design.poses.len()))
            .map(|_| rng.random_range(0..design.poses.len()))
            .map(|i| (i, delta(&cur_rows[i], -1.0)))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .expect("poses");
        let cand = (0..sample)
            .map(|_| rng.random_range(0..pool.len()))
            .map(|c| (c, delta(&pool_rows[c], 1.0)))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .expect("pool");
        let mut f2 = f.clone();
        f2.gemm_tr(-1.0, &cur_rows[out.0], &cur_rows[out.0], 1.0);
        f2.gemm_tr(1.0, &pool_rows[cand.0], &pool_rows[cand.0], 1.0);
        *ev.count.borrow_mut() += 1;
        let v2 = criterion_value(&f2, &m, ev.criterion);
        if v2 < value * (1.0 - tol::PLAN_MIN_GAIN) {
            let q = pool.swap_remove(cand.0);
            cur_rows[out.0] = pool_rows.swap_remove(cand.0);
            design.poses[out.0] = DesignPose { joint: 0, sweep: None, q, visible: vec![true; nt] };
            f = f2;
            value = v2;
            failures = 0;
        } else {
            failures += 1;
        }
    }
    Ok((design, value))
}

/// Passes of the free tour's 2-opt.
const TOUR_2OPT_PASSES: usize = 8;

/// Most 2-opt move evaluations of the free tour (passes × poses × window):
/// 4e7 (about 3 s) keeps the full 2-opt on tours of up to 2,236 poses, the
/// same tour as without a bound; beyond that each pose tries the reversals
/// of the next `window` poses only (at `plan --budget 20000` the full 2-opt
/// took more than 2 minutes, measured: it was the whole run's time).
const TOUR_2OPT_WORK: usize = 40_000_000;

/// The shortest window of the bounded 2-opt.
const TOUR_2OPT_MIN_WINDOW: usize = 16;

/// Joint-space distance for ordering: the largest joint move (revolute in
/// radians, prismatic per 100 mm: about a radian's time on a typical arm).
fn travel(setup: &Setup, a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .zip(&setup.robot.joints)
        .map(|((x, y), k)| if *k == JointKind::Revolute { (x - y).abs() } else { (x - y).abs() / tol::TRAVEL_MM_PER_RAD })
        .fold(0.0, f64::max)
}

/// Orders a design's poses to keep travel short, from `start`: without
/// readings the sweeps stay as they are (each starts at home and moves in
/// the positive sense); with readings sweeps are taken nearest-first, each
/// run from its nearer end; free poses by a nearest-neighbour tour
/// improved by 2-opt.
pub fn order(setup: &Setup, d: &mut Design, start: &[f64]) {
    match d.mode {
        Mode::Sweeps => {}
        Mode::SweepsReadings => {
            let mut sweeps: Vec<Vec<DesignPose>> = Vec::new();
            for p in d.poses.drain(..) {
                match sweeps.last_mut() {
                    Some(s) if s[0].sweep == p.sweep => s.push(p),
                    _ => sweeps.push(vec![p]),
                }
            }
            let mut at = start.to_vec();
            let mut out = Vec::new();
            while !sweeps.is_empty() {
                let (i, rev) = (0..sweeps.len())
                    .flat_map(|i| [(i, false), (i, true)])
                    .min_by(|a, b| {
                        let end =
                            |(i, r): (usize, bool)| if r { sweeps[i].last().expect("pose").q.clone() } else { sweeps[i][0].q.clone() };
                        travel(setup, &at, &end(*a)).total_cmp(&travel(setup, &at, &end(*b)))
                    })
                    .expect("a sweep");
                let mut s = sweeps.remove(i);
                if rev {
                    s.reverse();
                }
                at = s.last().expect("pose").q.clone();
                out.extend(s);
            }
            d.poses = out;
        }
        Mode::Free => {
            let mut left = std::mem::take(&mut d.poses);
            let mut at = start.to_vec();
            let mut tour = Vec::new();
            while !left.is_empty() {
                let i = (0..left.len())
                    .min_by(|a, b| travel(setup, &at, &left[*a].q).total_cmp(&travel(setup, &at, &left[*b].q)))
                    .expect("pose");
                let p = left.swap_remove(i);
                at = p.q.clone();
                tour.push(p);
            }
            // 2-opt on the open path from `start`: every reversal of
            // `tour[i..=k]` up to `window` poses long (all of them on a tour
            // short enough for TOUR_2OPT_WORK; on a longer one its work
            // stays bounded, where the full 2-opt grows with the square of the
            // budget or faster).
            let dist = |a: &[f64], b: &[f64]| travel(setup, a, b);
            let window = (TOUR_2OPT_WORK / (TOUR_2OPT_PASSES * tour.len().max(1))).max(TOUR_2OPT_MIN_WINDOW);
            for _ in 0..TOUR_2OPT_PASSES {
                let mut better = false;
                for i in 0..tour.len().saturating_sub(1) {
                    for k in i + 1..tour.len().min(i + 1 + window) {
                        let prev = if i == 0 { start } else { &tour[i - 1].q[..] };
                        let before = dist(prev, &tour[i].q) + if k + 1 < tour.len() { dist(&tour[k].q, &tour[k + 1].q) } else { 0.0 };
                        let after = dist(prev, &tour[k].q) + if k + 1 < tour.len() { dist(&tour[i].q, &tour[k + 1].q) } else { 0.0 };
                        if after < before - tol::TOUR_MIN_GAIN {
                            tour[i..=k].reverse();
                            better = true;
                        }
                    }
                }
                if !better {
                    break;
                }
            }
            d.poses = tour;
        }
    }
}

/// Total joint-space travel of a design from `start`.
pub fn total_travel(setup: &Setup, d: &Design, start: &[f64]) -> f64 {
    let mut at = start;
    let mut sum = 0.0;
    for p in &d.poses {
        sum += travel(setup, at, &p.q);
        at = &p.q;
    }
    sum
}

/// The baseline of the same budget: evenly spaced sweeps over each joint's
/// full limits about the robot's home (clamped into the limits); without
/// readings each sweep runs from home to the upper limit (a sweep starts
/// at home and moves in the positive sense). Targets the tracker cannot
/// see are left out of a pose (what measuring it would give), poses that
/// see none dropped; with readings the poses are free poses (module doc).
pub fn baseline(setup: &Setup, mode: Mode, budget: usize) -> Design {
    let n = setup.joints();
    let home: Vec<f64> = (0..n).map(|j| setup.robot.home_q[j].clamp(setup.limits[j].0, setup.limits[j].1)).collect();
    let counts = split(budget, n);
    let mut poses = Vec::new();
    for j in 0..n {
        let (lo, hi) = if mode == Mode::Sweeps { (home[j], setup.limits[j].1) } else { setup.limits[j] };
        let k = counts[j];
        for i in 0..k {
            let mut q = home.clone();
            q[j] = lo + (hi - lo) * i as f64 / (k.max(2) - 1) as f64;
            let visible = setup.visible(&q);
            if mode == Mode::Sweeps && i == 0 && !visible.iter().any(|v| *v) {
                break; // without readings a sweep is nothing without its home
            }
            if visible.iter().any(|v| *v) {
                // With readings the fit takes the same information from free
                // poses, and the engine needs no sweep structure (which the
                // unseen poses break) to seed them from the nominal model.
                let (joint, sweep) = if mode == Mode::Sweeps { (j + 1, Some(j)) } else { (0, None) };
                poses.push(DesignPose { joint, sweep, q, visible });
            }
        }
    }
    let mode = if mode == Mode::Sweeps { Mode::Sweeps } else { Mode::Free };
    Design { mode, poses, reference: if mode == Mode::Sweeps { home } else { vec![0.0; n] } }
}

/// Plans a design (module doc) and its baseline.
pub fn plan(setup: &Setup, opts: &PlanOptions) -> Result<Plan> {
    let n = setup.joints();
    if opts.budget < 3 * n {
        return Err(Error::Options(format!("--budget {}: a plan needs at least 3 poses per joint ({})", opts.budget, 3 * n)));
    }
    let ev = Evaluator::new(setup, opts.criterion, &opts.region);
    let (mut design, value) = match opts.mode {
        Mode::Free => plan_free(&ev, opts)?,
        m => plan_sweeps(&ev, m, opts)?,
    };
    let start: Vec<f64> = (0..n).map(|j| setup.robot.home_q[j].clamp(setup.limits[j].0, setup.limits[j].1)).collect();
    order(setup, &mut design, &start);
    let base = baseline(setup, opts.mode, opts.budget);
    let baseline_value = ev.value(&base);
    let evaluations = *ev.count.borrow();
    Ok(Plan { design, baseline: base, evaluations, criterion_value: value, baseline_value })
}
