//! Product of exponentials at the reference configuration (INTERFACE.md
//! "model"; seed paper eqs. 11-15 with the ERRATA's nested form):
//! a target at θ is `E1(θ1)·E2(θ2)···En(θn)·t_ref`.

use crate::geom::{rotation_about_line, translation_along, AxisLine, Motion, Vec3};
use nalgebra::Point3;
use serde::{Deserialize, Serialize};

/// Revolute (`R`) or prismatic (`P`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum JointKind {
    #[serde(rename = "R")]
    Revolute,
    #[serde(rename = "P")]
    Prismatic,
}

impl JointKind {
    /// A joint value from file units (degrees for R, length unit for P, with
    /// `mm_per_unit` mm per length unit) to internal (rad / mm).
    pub fn value_from_file(self, v: f64, mm_per_unit: f64) -> f64 {
        match self {
            JointKind::Revolute => v.to_radians(),
            JointKind::Prismatic => v * mm_per_unit,
        }
    }

    /// The inverse of [`JointKind::value_from_file`].
    pub fn value_to_file(self, v: f64, mm_per_unit: f64) -> f64 {
        match self {
            JointKind::Revolute => v.to_degrees(),
            JointKind::Prismatic => v / mm_per_unit,
        }
    }

    pub fn letter(self) -> &'static str {
        match self {
            JointKind::Revolute => "R",
            JointKind::Prismatic => "P",
        }
    }
}

/// One joint: its kind and its axis line at the reference configuration. The
/// direction is the joint's positive sense.
#[derive(Clone, Copy, Debug)]
pub struct Joint {
    pub kind: JointKind,
    pub line: AxisLine,
}

/// A serial chain, base to tip.
#[derive(Clone, Debug)]
pub struct Chain {
    pub joints: Vec<Joint>,
}

impl Chain {
    pub fn len(&self) -> usize {
        self.joints.len()
    }

    pub fn is_empty(&self) -> bool {
        self.joints.is_empty()
    }

    /// `E_j(θ)`: rotation about (R) or translation along (P) axis `j` (0-based).
    pub fn joint_motion(&self, j: usize, theta: f64) -> Motion {
        let jt = &self.joints[j];
        match jt.kind {
            JointKind::Revolute => rotation_about_line(&jt.line.point, &jt.line.dir, theta),
            JointKind::Prismatic => translation_along(&jt.line.dir, theta),
        }
    }

    /// `E1(θ1)···Ek(θk)`: the motion of the first `k` joints.
    pub fn forward_upto(&self, theta: &[f64], k: usize) -> Motion {
        (0..k).fold(Motion::identity(), |m, j| m * self.joint_motion(j, theta[j]))
    }

    /// `E1(θ1)···En(θn)`.
    ///
    /// ```
    /// use axcal::kin::{Chain, Joint, JointKind};
    /// use axcal::geom::{AxisLine, Vec3};
    /// let c = Chain { joints: vec![Joint { kind: JointKind::Revolute, line: AxisLine::new(Vec3::zeros(), Vec3::z()) }] };
    /// let p = c.predict(&[std::f64::consts::FRAC_PI_2], &Vec3::new(100.0, 0.0, 5.0));
    /// assert!((p - Vec3::new(0.0, 100.0, 5.0)).norm() < 1e-12);
    /// ```
    pub fn forward(&self, theta: &[f64]) -> Motion {
        self.forward_upto(theta, self.len())
    }

    /// Where a target at `t_ref` (reference configuration) is at joint values `theta`.
    pub fn predict(&self, theta: &[f64], t_ref: &Vec3) -> Vec3 {
        (self.forward(theta) * Point3::from(*t_ref)).coords
    }

    /// The axis lines as they lie at joint values `theta`: axis j is moved by
    /// the joints before it.
    pub fn axes_at(&self, theta: &[f64]) -> Vec<AxisLine> {
        let mut m = Motion::identity();
        let mut out = Vec::with_capacity(self.len());
        for j in 0..self.len() {
            out.push(self.joints[j].line.transformed(&m));
            m *= self.joint_motion(j, theta[j]);
        }
        out
    }
}
