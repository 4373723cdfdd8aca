//! The robot description ([`Robot`]): joints, units, nominal model,
//! couplings, limits, the measuring cell, terms, masses, held coordinates,
//! tools and priors, in internal units (mm, radians).

use super::{Fix, PriorSpec, TrackerModel};
use crate::calib::terms::{LinkMass, TermSet};
use crate::geom::Vec3;
use crate::kin::{DhRow, JointKind};

crate::choice! {
    /// Length unit of a robot file (its `length_unit`, and a result's);
    /// internal computations are in mm.
    #[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
    pub enum LengthUnit ("length_unit", "\"mm\" or \"m\"") {
        #[default]
        Mm => ["mm"],
        M => ["m"],
    }
}

impl LengthUnit {
    /// Millimetres per unit.
    pub fn to_mm(self) -> f64 {
        match self {
            LengthUnit::Mm => 1.0,
            LengthUnit::M => 1000.0,
        }
    }
}

/// Controller coupling (0-based joints): physical q[joint] = reading q[joint] + factor · reading q[with].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Coupling {
    pub joint: usize,
    pub with: usize,
    pub factor: f64,
}

impl JointLimit {
    pub fn contains(&self, q: f64) -> bool {
        (self.min..=self.max).contains(&q)
    }
}

/// A target (SMR) as mounted on the flange, for planning: its nominal
/// position and the normal of its acceptance cone in the flange frame (the
/// last frame of the nominal DH model at zero reading), mm.
#[derive(Clone, Debug, PartialEq)]
pub struct TargetSpec {
    pub name: String,
    pub position: Vec3,
    /// Unit vector the SMR faces.
    pub normal: Vec3,
    /// Half-angle of the acceptance cone (rad).
    pub cone: f64,
}

/// Default SMR acceptance half-angle (deg): a standard 1.5" SMR accepts ±30°.
pub const DEFAULT_CONE_DEG: f64 = 30.0;

/// The measuring cell as planning sees it (INTERFACE.md `[tracker]`
/// `max_range`, `position_in_base` and `[[target]]`; docs/formats.md).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Cell {
    /// The tracker's origin in the robot's nominal base frame (DH frame 0), mm.
    pub tracker_in_base: Option<Vec3>,
    /// The tracker's maximum range, mm.
    pub max_range: Option<f64>,
    pub targets: Vec<TargetSpec>,
}

/// A robot description.
#[derive(Clone, Debug, Default)]
pub struct Robot {
    pub name: String,
    pub length_unit: LengthUnit,
    pub joints: Vec<JointKind>,
    /// 1-based line of `joints` in the robot file it was read from (None
    /// otherwise): where a message about the joint list points.
    pub joints_line: Option<usize>,
    /// Controller readings at home, physical (coupling applied), rad / mm.
    pub home_q: Vec<f64>,
    pub tracker: Option<TrackerModel>,
    pub couplings: Vec<Coupling>,
    /// Nominal standard DH (offsets at zero reading), rad / mm.
    pub nominal: Option<Vec<DhRow>>,
    /// The URDF `nominal` was read from (robot file `[nominal_urdf]`), for
    /// the result's input list; `None` for `[[nominal]]` rows.
    pub nominal_urdf: Option<std::path::PathBuf>,
    /// Where the nominal model's lengths were stated, for a message that
    /// blames the nominal reach: the robot file, the line of its longest
    /// `[[nominal]]` row (or of `[nominal_urdf]`'s `file`) and what is
    /// there ("[[nominal]] row 2"); None when not read from a file.
    pub nominal_at: Option<(std::path::PathBuf, Option<usize>, String)>,
    /// Joint limits (`[[limits]]`), physical values, rad / mm; indexed by
    /// 0-based joint (empty, or one entry per joint). See [`Robot::limit`].
    pub limits: Vec<Option<JointLimit>>,
    /// Tracker placement and targets for planning.
    pub cell: Cell,
    /// Joint-angle error terms named in the file (`[[terms]]`; empty: none).
    pub terms: TermSet,
    /// Link masses for the gravity term (`[[mass]]`).
    pub masses: Vec<LinkMass>,
    /// Unit direction of gravity in the nominal base frame (`gravity`; None: −z).
    pub gravity: Option<Vec3>,
    /// Coordinates of the chain fit held instead of fitted (`[[fix]]`,
    /// `identify --fix`), in order.
    pub fix: Vec<Fix>,
    /// Tool frames (`[[tool]]`) for `compensate` of poses, in file order.
    pub tools: Vec<crate::calib::compensate_pose::Tool>,
    /// Gaussian priors on coordinates of the chain fit (`[[prior]]`), in order.
    pub priors: Vec<PriorSpec>,
    /// How `[nominal_urdf]` chose the chain (when `nominal_urdf` is Some),
    /// so that the writer gives the table back.
    pub nominal_urdf_table: NominalUrdf,
    /// The report's title block (`[report]`; the report reads it, with
    /// `report --meta`'s keys over it).
    pub report: Option<ReportMeta>,
}

/// What a `[nominal_urdf]` table said besides its file: which links bound the
/// chain and where the joint limits came from (the chain itself, read from the
/// URDF, is `formats::UrdfChain`).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct NominalUrdf {
    /// `base_link` as given (None: the URDF's root).
    pub base_link: Option<String>,
    /// `tip_link` as given (None: the leaf with the most movable joints).
    pub tip_link: Option<String>,
    /// The joint limits are the URDF's `<limit>`s (the file gave no `[[limits]]`).
    pub limits_from_urdf: bool,
}

/// The report's title block (docs/formats.md "Report title block"): who the
/// calibration is for and what it was measured with. Every field optional;
/// a missing one is shown as not given. Read and checked by
/// `formats::report_meta`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ReportMeta {
    pub customer: Option<String>,
    pub robot_model: Option<String>,
    pub robot_serial: Option<String>,
    pub controller: Option<String>,
    pub tracker_model: Option<String>,
    pub tracker_serial: Option<String>,
    pub operator: Option<String>,
    /// The date of the measurement, `YYYY-MM-DD`.
    pub date: Option<String>,
    /// Ambient temperature during the measurement, °C.
    pub temperature_c: Option<f64>,
}

/// A joint's range of physical values (rad / mm), `min < max`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointLimit {
    pub min: f64,
    pub max: f64,
}

impl Robot {
    /// The limit of 0-based joint `j`, if the robot file gives one.
    pub fn limit(&self, j: usize) -> Option<JointLimit> {
        self.limits.get(j).copied().flatten()
    }

    /// Physical joint values from controller readings in internal units.
    pub fn apply_coupling(&self, reading: &[f64]) -> Vec<f64> {
        let mut q = reading.to_vec();
        for c in &self.couplings {
            q[c.joint] = reading[c.joint] + c.factor * reading[c.with];
        }
        q
    }

    /// Controller readings from physical joint values (internal units): the
    /// inverse of [`Robot::apply_coupling`] (a later `[[coupling]]` of the
    /// same joint replaces an earlier one there, so here). None when the
    /// couplings' matrix is singular (e.g. 3 ↔ 2 with factors whose product is 1).
    pub fn readings_from_physical(&self, q: &[f64]) -> Option<Vec<f64>> {
        let n = q.len();
        if self.couplings.is_empty() {
            return Some(q.to_vec());
        }
        let mut a = nalgebra::DMatrix::<f64>::identity(n, n);
        for c in self.couplings.iter().filter(|c| c.joint < n && c.with < n) {
            a.row_mut(c.joint).fill(0.0);
            a[(c.joint, c.joint)] = 1.0;
            a[(c.joint, c.with)] += c.factor;
        }
        let r = a.lu().solve(&nalgebra::DVector::from_column_slice(q))?;
        r.iter().all(|v| v.is_finite()).then(|| r.iter().copied().collect())
    }

    /// The direction of gravity in the nominal base frame (unit).
    pub fn gravity_dir(&self) -> Vec3 {
        self.gravity.unwrap_or(-Vec3::z())
    }
}
