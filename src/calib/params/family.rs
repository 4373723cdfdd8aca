//! The family table itself: one `match` arm per [`Family`] in each method
//! (instances, existence, manifold, elimination, the instances a residual
//! touches, values taken and put back, coordinate names, 1σ), and the
//! per-joint axis helpers the planner shares.

use super::{first_of_sweep, Context, Coord, Estimate, Family, Residual, Sigma};
use crate::calib::refine::Scope;
use crate::calib::uncertainty::axis_std;
use crate::calib::Robot;
use crate::geom::{AxisLine, Vec3};
use crate::kin::JointKind;
use crate::nlls::Manifold;
use nalgebra::DMatrix;
use std::ops::Range;
use std::sync::Arc;

impl Family {
    pub const COUNT: usize = Family::ALL.len();
    /// `ALL` lists the variants in their declaration order (a family's index
    /// is its place in every block list; checked when compiling).
    const ORDERED: () = {
        let mut i = 0;
        while i < Family::COUNT {
            assert!(Family::ALL[i] as usize == i, "Family::ALL must list the variants in declaration order");
            assert!(i == 0 || !Family::ALL[i - 1].own_table() || Family::ALL[i].own_table(), "the own_table families come last");
            i += 1;
        }
    };

    pub(super) fn index(self) -> usize {
        let () = Family::ORDERED;
        self as usize
    }

    /// The family's name as a `[[fix]]` / `--fix` entry holds all of it.
    pub fn plural(self) -> &'static str {
        match self {
            Family::Axis => "axes",
            Family::Target => "targets",
            Family::Value => "values",
            Family::Terms => "terms",
            Family::Drift => "drift",
            Family::Curve => "curves",
        }
    }

    /// The range of its instance indices (existing or not).
    pub fn instances(self, cx: &Context) -> Range<usize> {
        0..match self {
            Family::Axis => cx.robot.joints.len(),
            Family::Target => cx.ds.targets.len(),
            Family::Value => cx.ds.poses.len(),
            Family::Terms => 1,
            Family::Drift => cx.drift,
            Family::Curve => cx.curve.as_ref().map_or(0, |c| c.count()),
        }
    }

    /// Whether instance `i` is fitted in this scope (a block of the problem).
    pub fn exists(self, cx: &Context, i: usize) -> bool {
        match self {
            Family::Axis => match cx.scope {
                Scope::Sweep(si) => i + 1 == cx.ds.sweeps[si].joint,
                Scope::Chain => true,
            },
            // else it would be a null direction
            Family::Target => cx.seen[i],
            Family::Value => cx.residual == Residual::Sweep && cx.in_scope[i] && !first_of_sweep(cx.ds, i),
            Family::Terms => cx.coefficients > 0,
            Family::Drift => i > 0 && i < cx.drift,
            Family::Curve => cx.curve.as_ref().is_some_and(|c| !c.held(i)),
        }
    }

    /// Instance `i`'s manifold (its block's ambient and tangent sizes).
    pub fn manifold(self, cx: &Context, i: usize) -> Manifold {
        match self {
            Family::Axis => axis_manifold(cx.robot.joints[i]),
            Family::Target => Manifold::Euclidean(3),
            Family::Value => Manifold::Euclidean(1),
            Family::Terms => Manifold::Euclidean(cx.coefficients),
            Family::Drift => Manifold::Euclidean(6),
            Family::Curve => Manifold::Euclidean(1),
        }
    }

    /// Whether the result reports the family's covariance in a table of its
    /// own (the curve tables' `joint_tables.covariance`: hundreds of
    /// neighbours correlate by design) instead of identifiability's
    /// correlation matrix. These come last in `ALL` (checked when
    /// compiling), so identifiability's coordinates lead the covariance.
    pub const fn own_table(self) -> bool {
        match self {
            Family::Curve => true,
            Family::Axis | Family::Target | Family::Value | Family::Terms | Family::Drift => false,
        }
    }

    /// Whether the Schur complement eliminates its blocks (a nuisance per
    /// pose, each residual touching at most one; not in the covariance).
    pub fn eliminated(self) -> bool {
        match self {
            Family::Value => true,
            Family::Axis | Family::Target | Family::Terms | Family::Drift | Family::Curve => false,
        }
    }

    /// The instances the residual of point (`pose`, `target`) depends on
    /// (those that exist enter its block list).
    pub fn touched(self, cx: &Context, pose: usize, target: usize) -> Touched {
        match (self, cx.residual) {
            (Family::Axis, Residual::Chain) => Touched::Range(0..cx.robot.joints.len()),
            (Family::Axis, Residual::Sweep) => {
                let j = cx.joint_of(pose);
                Touched::Range(j..j + 1)
            }
            (Family::Target, _) => Touched::Range(target..target + 1),
            (Family::Value, _) => Touched::Range(pose..pose + 1),
            (Family::Terms, _) => Touched::Range(0..1),
            (Family::Drift, Residual::Chain) => Touched::Range(match cx.drift_first.get(pose) {
                Some(&k) => k..k + 4,
                None => 0..0,
            }),
            (Family::Drift, Residual::Sweep) => Touched::Range(0..0),
            (Family::Curve, Residual::Chain) => match &cx.curve {
                Some(c) => Touched::List(c.rows[pose].clone(), 0),
                None => Touched::Range(0..0),
            },
            (Family::Curve, Residual::Sweep) => Touched::Range(0..0),
        }
    }

    /// Instance `i`'s ambient values in `est`, appended to `out`.
    pub fn take(self, cx: &Context, est: &Estimate, i: usize, out: &mut Vec<f64>) {
        match self {
            Family::Axis => {
                let l = &est.lines[i];
                match cx.robot.joints[i] {
                    JointKind::Revolute => out.extend_from_slice(&[l.point.x, l.point.y, l.point.z, l.dir.x, l.dir.y, l.dir.z]),
                    JointKind::Prismatic => out.extend_from_slice(l.dir.as_slice()),
                }
            }
            Family::Target => out.extend_from_slice(est.targets[i].as_slice()),
            Family::Value => out.push(est.thetas[i][cx.joint_of(i)]),
            Family::Terms => out.extend_from_slice(&est.coefficients),
            Family::Drift => out.extend_from_slice(&est.drift_coefficients[i]),
            Family::Curve => out.push(est.curve_coefficients[i]),
        }
    }

    /// Writes instance `i`'s fitted values `v` back into `est`.
    pub fn put(self, cx: &Context, est: &mut Estimate, i: usize, v: &[f64]) {
        match self {
            Family::Axis => {
                let d = Vec3::new(v[v.len() - 3], v[v.len() - 2], v[v.len() - 1]);
                // a held direction is kept bit for bit (normalising it again could move its last bit)
                let dir_held = cx.held(Family::Axis, i).iter().filter(|h| h.0 < 2).count() == 2;
                let dir = if dir_held { d } else { d.normalize() };
                est.lines[i] = match cx.robot.joints[i] {
                    JointKind::Revolute => AxisLine { point: Vec3::new(v[0], v[1], v[2]), dir },
                    JointKind::Prismatic => AxisLine { point: est.lines[i].point, dir },
                }
            }
            Family::Target => est.targets[i] = Vec3::new(v[0], v[1], v[2]),
            Family::Value => {
                let j = cx.joint_of(i);
                est.thetas[i][j] = v[0];
            }
            Family::Terms => {
                est.coefficients = v.to_vec();
                // every pose's effective values follow the coefficients
                est.refresh_thetas();
            }
            Family::Drift => est.drift_coefficients[i].copy_from_slice(v),
            // (every pose's values follow at the end of Table::read_back)
            Family::Curve => est.curve_coefficients[i] = v[0],
        }
    }

    /// The names of instance `i`'s tangent coordinates, in order (for the
    /// families in the covariance: not the eliminated ones).
    pub fn coordinates(self, cx: &Context, est: &Estimate, i: usize, out: &mut Vec<Coord>) {
        match self {
            Family::Axis => axis_coordinates(i, cx.robot.joints[i], out),
            Family::Target => target_coordinates(&cx.ds.targets[i], out),
            Family::Value => out.push(Coord::Value { pose: cx.ds.poses[i].id.clone() }),
            Family::Terms => {
                if let Some(fit) = &est.terms {
                    for (j, kind, k) in crate::calib::terms::layout(&fit.set) {
                        out.push(Coord::Term { joint: j, kind, part: (kind.width() == 2).then_some(k) });
                    }
                }
            }
            Family::Drift => out.extend((0..6).map(|c| Coord::Drift { function: i, c })),
            Family::Curve => {
                if let Some(c) = &cx.curve {
                    let (ci, k) = c.locate(i);
                    out.push(Coord::Curve { joint: c.curves[ci].joint, k });
                }
            }
        }
    }

    /// Instance `i`'s 1σ from its block's tangent covariance `c` at the
    /// fitted `est` (an axis' position quoted at the point of its line
    /// nearest `at`). None for a family the result does not report.
    pub fn sigma(self, robot: &Robot, est: &Estimate, i: usize, mut c: DMatrix<f64>, at: &Vec3) -> Option<Sigma> {
        match self {
            Family::Axis => {
                let l = &est.lines[i];
                Some(Sigma::Axis(axis_std(robot.joints[i], &c, l.dir.dot(&(at - l.point)))))
            }
            Family::Target => Some(Sigma::Rss(c.trace().max(0.0).sqrt())),
            Family::Value => None,
            Family::Terms => {
                // back from the fit's normalised units (TermFit::normalised)
                let scale = est.terms.as_ref().map_or_else(Vec::new, |f| f.scale.clone());
                for a in 0..c.nrows() {
                    for b in 0..c.ncols() {
                        c[(a, b)] /= scale[a] * scale[b];
                    }
                }
                Some(Sigma::Covariance(c))
            }
            Family::Drift => Some(Sigma::Covariance(c)),
            Family::Curve => Some(Sigma::Rss(c.trace().max(0.0).sqrt())),
        }
    }
}

/// The instances a residual touches of one family: a range, or a curve
/// fit's row of a pose (global coefficient indices, in order).
pub enum Touched {
    Range(Range<usize>),
    List(Arc<[(usize, usize, f64)]>, usize),
}

impl Iterator for Touched {
    type Item = usize;
    fn next(&mut self) -> Option<usize> {
        match self {
            Touched::Range(r) => r.next(),
            Touched::List(l, at) => {
                let v = l.get(*at).map(|x| x.0);
                *at += 1;
                v
            }
        }
    }
}

/// An axis block's manifold by its joint's kind: revolute the line `[c, n]`,
/// prismatic the direction `n`.
pub fn axis_manifold(kind: JointKind) -> Manifold {
    match kind {
        JointKind::Revolute => Manifold::Line,
        JointKind::Prismatic => Manifold::UnitVector3,
    }
}

/// `joint`'s axis moved by `delta` along coordinate `k` of its
/// [`axis_manifold`]'s tangent (the manifold's own `plus`, as the fit steps).
pub fn nudge_axis(joint: &mut crate::kin::Joint, k: usize, delta: f64) {
    let man = axis_manifold(joint.kind);
    let mut d = vec![0.0; man.tangent_size()];
    d[k] = delta;
    let l = &mut joint.line;
    let x: Vec<f64> = match joint.kind {
        JointKind::Revolute => vec![l.point.x, l.point.y, l.point.z, l.dir.x, l.dir.y, l.dir.z],
        JointKind::Prismatic => vec![l.dir.x, l.dir.y, l.dir.z],
    };
    let mut out = vec![0.0; x.len()];
    man.plus(&x, &d, &mut out);
    if out.len() == 6 {
        l.point = Vec3::new(out[0], out[1], out[2]);
        l.dir = Vec3::new(out[3], out[4], out[5]);
    } else {
        l.dir = Vec3::new(out[0], out[1], out[2]);
    }
}

/// The names of joint `joint`'s axis coordinates (the `Line` tangent:
/// direction, two tilts, then for a revolute joint the point across), appended to `out`.
pub fn axis_coordinates(joint: usize, kind: JointKind, out: &mut Vec<Coord>) {
    out.extend((0..2).map(|k| Coord::AxisTilt { joint, k }));
    if kind == JointKind::Revolute {
        out.extend((0..2).map(|k| Coord::AxisAcross { joint, k }));
    }
}

/// The names of target `name`'s coordinates x, y, z, appended to `out`.
pub fn target_coordinates(name: &str, out: &mut Vec<Coord>) {
    out.extend((0..3).map(|c| Coord::Target { name: name.to_string(), c }));
}
