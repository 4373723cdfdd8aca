//! Checking a model on poses the fit never saw (`axcal verify`): per point
//! the 3-D distance between measured and predicted, after calibration (the
//! identified model) and before (the nominal model registered on the
//! calibration data).

use super::register::Registration;
use super::Dataset;
use crate::error::{Error, Result};
use crate::geom::Vec3;
use crate::kin::Chain;

/// A model to predict with: axes and targets at the reference configuration,
/// and the joint-angle terms where fitted.
#[derive(Clone, Debug)]
pub struct Model {
    pub chain: Chain,
    pub reference_q: Vec<f64>,
    pub targets: Vec<(String, Vec3)>,
    pub terms: Option<ModelTerms>,
    /// The tracker's drift over the calibration run: predictions are made
    /// through it at the pose's time, or at the run's end.
    pub drift: Option<super::drift::FittedDrift>,
    /// Fitted `curve` tables (`calib::curve`): never extrapolated.
    pub curves: Option<super::curve::FittedCurves>,
    /// Latent joint angles' blends (0-based joint, w): with a command the
    /// angle is the precision-weighted mean `q + w (c − q)` of reading and
    /// command (`calib::latent`); without one, the reading. Empty: none.
    pub latent: Vec<(usize, f64)>,
}

/// Fitted joint-angle terms: `θ = q − ref + Σ c φ(q, last motion)`.
#[derive(Clone, Debug)]
pub struct ModelTerms {
    pub ctx: super::TermContext,
    pub set: super::TermSet,
    pub coefficients: Vec<f64>,
}

impl Model {
    /// The geometry of a calibration alone: its chain, reference and targets,
    /// without joint-angle terms, drift or curve tables.
    pub fn geometric(cal: &super::Calibration) -> Model {
        Model {
            chain: cal.chain.clone(),
            reference_q: cal.reference_q.clone(),
            targets: cal.targets.clone(),
            terms: None,
            drift: None,
            curves: None,
            latent: vec![],
        }
    }

    /// Where target `name` is at physical joint values `q` (a `direction`
    /// term taken as before any motion: sign 0; a drift at the run's end).
    pub fn predict(&self, q: &[f64], name: &str) -> Option<Vec3> {
        self.predict_with(q, &[], None, name).map(|y| self.drifted(None, y))
    }

    /// Chain point `y` through the drift at time `t` (None: the run's end;
    /// unchanged without a drift model).
    pub fn drifted(&self, t: Option<f64>, y: Vec3) -> Vec3 {
        match &self.drift {
            Some(d) => d.apply(t, &y),
            None => y,
        }
    }

    /// Where readings `q` leave a curve table's calibrated range: the message
    /// (joint, reading, range). Prediction there is refused (None).
    pub fn out_of_range(&self, q: &[f64]) -> Option<String> {
        let c = self.curves.as_ref()?;
        super::curve::out_of_range(&c.tables, q, |j| self.chain.joints.get(j).is_none_or(|x| x.kind == crate::kin::JointKind::Revolute))
    }

    /// [`Model::predict`] with each joint's last-motion sign `dir` (±1, 0)
    /// and, where the file gives them, the commanded values `cmd` (a
    /// `commanded` term's blend; without them it is not applied: θ = q);
    /// the chain's point, before any drift ([`Model::drifted`]). None for an
    /// unknown target or readings outside a curve's range ([`Model::out_of_range`] says which).
    pub fn predict_with(&self, q: &[f64], dir: &[f64], cmd: Option<&[f64]>, name: &str) -> Option<Vec3> {
        let t = self.targets.iter().find(|(n, _)| n == name)?.1;
        Some(self.chain.predict(&self.thetas(q, dir, cmd, false)?, &t))
    }

    /// [`Model::predict_with`] with a reading outside a curve table's range
    /// taking the table's value at the range's nearer end (never an
    /// extrapolation of the spline; the caller flags such a point). Equal to
    /// it inside every range. None for an unknown target only.
    pub fn predict_continued(&self, q: &[f64], dir: &[f64], cmd: Option<&[f64]>, name: &str) -> Option<Vec3> {
        let t = self.targets.iter().find(|(n, _)| n == name)?.1;
        Some(self.chain.predict(&self.thetas(q, dir, cmd, true)?, &t))
    }

    /// The chain's joint values θ (relative to the reference) at readings
    /// `q`: the terms (approach `dir`, commanded `cmd`) and the curve tables
    /// added. Outside a table's range: None, or with `continued` the table's
    /// value at the nearer end of its range (a continuous continuation for
    /// the inverse kinematics' search, which must be able to step outside;
    /// a solution there is flagged by the caller, never used as calibrated).
    pub fn thetas(&self, q: &[f64], dir: &[f64], cmd: Option<&[f64]>, continued: bool) -> Option<Vec<f64>> {
        let mut theta: Vec<f64> = q.iter().zip(&self.reference_q).map(|(a, b)| a - b).collect();
        if let Some(m) = &self.terms {
            for (th, c) in theta.iter_mut().zip(m.ctx.correction(&m.set, &m.coefficients, q, dir, cmd)) {
                *th += c;
            }
        }
        if let Some(c) = cmd {
            for &(j, w) in &self.latent {
                theta[j] += w * (c[j] - q[j]);
            }
        }
        if let Some(c) = &self.curves {
            if continued {
                c.apply_continued(q, &mut theta);
            } else {
                c.apply(q, &mut theta, |j| self.chain.joints.get(j).is_none_or(|x| x.kind == crate::kin::JointKind::Revolute)).ok()?;
            }
        }
        Some(theta)
    }

    /// The drift's transform at time `t` (None: the run's end) as a motion
    /// of the tracker frame, `x ↦ c₀ + R (x − c₀) + p` (identity without a
    /// drift model): what [`Model::drifted`] applies to a point, for frames.
    pub fn drift_motion(&self, t: Option<f64>) -> crate::geom::Motion {
        let Some(d) = &self.drift else { return crate::geom::Motion::identity() };
        let v = d.at(t.unwrap_or(d.span().1));
        let (r, _) = super::drift::rotation(&v[3..]);
        let c = d.basis.centre;
        let shift = c - r * c + Vec3::new(v[0], v[1], v[2]);
        let rot = nalgebra::UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(r));
        crate::geom::Motion::from_parts(nalgebra::Translation3::from(shift), rot)
    }
}

/// Mean, RMS, 95th percentile and max of a set of distances.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ErrorStats {
    pub count: usize,
    pub mean: f64,
    pub rms: f64,
    pub p95: f64,
    pub max: f64,
}

impl ErrorStats {
    /// ```
    /// let s = axcal::calib::ErrorStats::of(&[1.0, 2.0, 3.0, 4.0]);
    /// assert_eq!((s.mean, s.max), (2.5, 4.0));
    /// ```
    pub fn of(e: &[f64]) -> ErrorStats {
        if e.is_empty() {
            return ErrorStats::default();
        }
        let mut v = e.to_vec();
        v.sort_by(f64::total_cmp);
        let n = v.len();
        // 95th percentile by linear interpolation between order statistics.
        let pos = 0.95 * (n - 1) as f64;
        let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
        let p95 = v[lo] + (v[hi] - v[lo]) * (pos - lo as f64);
        ErrorStats {
            count: n,
            mean: v.iter().sum::<f64>() / n as f64,
            rms: (v.iter().map(|x| x * x).sum::<f64>() / n as f64).sqrt(),
            p95,
            max: v[n - 1],
        }
    }
}

/// One checked point.
#[derive(Clone, Debug)]
pub struct PointCheck {
    pub pose: String,
    pub target: String,
    pub after: f64,
    pub before: Option<f64>,
    /// The error as a vector, measured − predicted (tracker frame, mm): after, before.
    pub after_xyz: [f64; 3],
    pub before_xyz: Option<[f64; 3]>,
    /// A reading of the pose lies outside a curve table's calibrated range:
    /// predicted with the table held at the range's nearer end (flagged, not
    /// a calibrated prediction there).
    pub outside_range: bool,
}

/// The verification of a model on a dataset.
#[derive(Clone, Debug)]
pub struct Verification {
    pub points: Vec<PointCheck>,
    pub after: ErrorStats,
    pub before: Option<ErrorStats>,
    /// (target, after, before)
    pub per_target: Vec<(String, ErrorStats, Option<ErrorStats>)>,
    /// Poses with a reading outside a curve table's calibrated range: their
    /// count and the first one's message (pose, joint, reading, range).
    pub outside_range: Option<(usize, String)>,
}

/// Predicts every point of `ds` (poses with readings) by `model` and, where
/// given, by the registered nominal model.
pub fn verify(model: &Model, nominal: Option<&Registration>, ds: &Dataset) -> Result<Verification> {
    if !ds.has_readings {
        // at the header, which lacks the q columns
        return Err(Error::input(&ds.source, Some(ds.header_line.max(1)), "verification poses need joint readings q1..qN"));
    }
    let mut points = Vec::new();
    let mut outside_range: Option<(usize, String)> = None;
    let dirs = super::last_motion_signs(ds);
    for (pi, (p, dir)) in ds.poses.iter().zip(&dirs).enumerate() {
        let q = p.q.as_ref().expect("readings");
        let cmd = ds.commanded_of(pi);
        let outside = model.out_of_range(q);
        if let Some(m) = &outside {
            let line = p.points.iter().flatten().next().map_or(p.line, |pt| pt.line);
            let first = || format!("{}:{line}: pose '{}': {m}", ds.source.display(), p.id);
            outside_range = Some(outside_range.map_or_else(|| (1, first()), |(n, f)| (n + 1, f)));
        }
        for (t, pt) in p.points.iter().enumerate() {
            let Some(pt) = pt else { continue };
            let name = &ds.targets[t];
            let pred = model.predict_continued(q, dir, cmd, name).map(|y| model.drifted(p.time, y)).ok_or_else(|| {
                Error::input(
                    &ds.source,
                    Some(pt.line),
                    format!(
                        "target '{name}' is not in the result (it has {})",
                        model.targets.iter().map(|t| t.0.as_str()).collect::<Vec<_>>().join(", ")
                    ),
                )
            })?;
            let before_xyz = nominal.and_then(|r| r.predict_named(q, name)).map(|x| pt.pos - x);
            let e = pt.pos - pred;
            points.push(PointCheck {
                pose: p.id.clone(),
                target: name.clone(),
                after: e.norm(),
                before: before_xyz.map(|b| b.norm()),
                after_xyz: [e.x, e.y, e.z],
                before_xyz: before_xyz.map(|b| [b.x, b.y, b.z]),
                outside_range: outside.is_some(),
            });
        }
    }
    let stats = |sel: &dyn Fn(&PointCheck) -> bool| -> (ErrorStats, Option<ErrorStats>) {
        let a: Vec<f64> = points.iter().filter(|p| sel(p)).map(|p| p.after).collect();
        let b: Option<Vec<f64>> = points.iter().filter(|p| sel(p)).map(|p| p.before).collect();
        (ErrorStats::of(&a), b.map(|b| ErrorStats::of(&b)))
    };
    let (after, before) = stats(&|_| true);
    let per_target = ds
        .targets
        .iter()
        .map(|n| {
            let (a, b) = stats(&|p: &PointCheck| &p.target == n);
            (n.clone(), a, b)
        })
        .collect();
    Ok(Verification { points, after, before, per_target, outside_range })
}
