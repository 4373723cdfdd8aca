//! The whitening of every point of a refinement, computed once: a point's
//! row σ, else the tracker model, else none ([`whitening`], [`Weights`],
//! with estimated variance components [`Weights::with_model`]).

use super::{Dataset, Robot, Scope};
use crate::calib::params::poses_in;
use crate::calib::Point;
use crate::nlls::Whitening;

/// The whitening of one point: its row's σ, else the tracker model, else none.
pub fn whitening(robot: &Robot, p: &Point) -> Whitening {
    if let Some(s) = p.sigma {
        return Whitening::Sigma(s);
    }
    match &robot.tracker {
        Some(t) => Whitening::SqrtInformation3(t.sqrt_information(&p.pos)),
        None => Whitening::None,
    }
}

/// Every point's whitening, computed once per refinement: `(pose, target)`
/// at `pose · targets + target`. Compact (16 bytes a point, a 3 × 3 matrix
/// only where the tracker model gives one): an `Option<Whitening>` is 80
/// bytes, a fifth of identify's peak per point (issue #25 item 12).
pub(super) struct Weights {
    targets: usize,
    w: Vec<Weight>,
    mats: Vec<[f64; 9]>,
}

#[derive(Clone, Copy)]
enum Weight {
    /// No point there.
    Absent,
    None,
    Sigma(f64),
    /// `Whitening::SqrtInformation3(mats[i])`.
    Mat(u32),
}

impl Weights {
    /// Of the points of the poses in `scope`.
    pub(super) fn new(ds: &Dataset, robot: &Robot, scope: Scope) -> Weights {
        let nt = ds.targets.len();
        let mut w = vec![Weight::Absent; ds.poses.len() * nt];
        let mut mats = Vec::new();
        for p in poses_in(ds, scope) {
            for (t, pt) in ds.poses[p].points.iter().enumerate() {
                let Some(pt) = pt else { continue };
                w[p * nt + t] = match whitening(robot, pt) {
                    Whitening::None => Weight::None,
                    Whitening::Sigma(s) => Weight::Sigma(s),
                    Whitening::SqrtInformation3(m) => {
                        mats.push(m);
                        Weight::Mat(u32::try_from(mats.len() - 1).expect("under 2^32 points"))
                    }
                    Whitening::SqrtInformation(_) => unreachable!("a point's whitening is 3 x 3"),
                };
            }
        }
        Weights { targets: nt, w, mats }
    }

    /// Of the points of the poses in `scope` under estimated components:
    /// a point with a row σ keeps it; the others the tracker model with
    /// `range`/`angle` σ, else the isotropic σ, else (neither estimated)
    /// the robot file's model.
    pub(super) fn with_model(ds: &Dataset, robot: &Robot, scope: Scope, range_angle: Option<(f64, f64)>, iso: Option<f64>) -> Weights {
        let mut r = robot.clone();
        if let (Some((a, b)), Some(t)) = (range_angle, r.tracker.as_mut()) {
            t.sigma_range = a;
            t.sigma_angle = b;
        }
        if iso.is_some() {
            r.tracker = None;
        }
        let mut w = Weights::new(ds, &r, scope);
        if let Some(s) = iso {
            w.w.iter_mut().filter(|x| matches!(x, Weight::None)).for_each(|x| *x = Weight::Sigma(s));
        }
        w
    }

    pub(super) fn at(&self, pose: usize, target: usize) -> Whitening {
        match self.w[pose * self.targets + target] {
            Weight::Absent => panic!("a point"),
            Weight::None => Whitening::None,
            Weight::Sigma(s) => Whitening::Sigma(s),
            Weight::Mat(i) => Whitening::SqrtInformation3(self.mats[i as usize]),
        }
    }
}
