//! A result file back in the engine's types (internal units): chain,
//! targets, model, registration, and the check that a robot file is the
//! result's robot.

use super::{dh_out, mdh_out, ResultFile};
use crate::calib::{LengthUnit, Model, Registration, Robot};
use crate::error::{Error, Result};
use crate::geom::{AxisLine, Motion, Vec3};
use crate::kin::{dh_from_chain, mdh_from_dh, Chain, Joint, JointKind};
use nalgebra::{Quaternion, Translation3, UnitQuaternion};
use std::path::Path;

/// Why a result gives no base frame for a robot ([`ResultFile::registration_for`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NoBaseFrame {
    /// The robot has no nominal model (`[[nominal]]` rows or `[nominal_urdf]`).
    NoNominalModel,
    /// The result holds no nominal registration (for this robot).
    NoRegistration,
}

impl NoBaseFrame {
    /// The refusal, a whole-file one (docs/formats.md's table): the robot
    /// file for a robot without a nominal model (both of its forms named),
    /// else the result (`result_path`; None, a result given in memory: as
    /// the option `result`). `why` ends the message (what needs the base frame).
    ///
    /// ```
    /// use axcal::formats::result::NoBaseFrame;
    /// let e = NoBaseFrame::NoNominalModel.refusal("r.toml".as_ref(), Some("x.json".as_ref()), "compensate needs the base frame");
    /// assert_eq!(e.to_string(), "r.toml: has no [[nominal]] model (nor a [nominal_urdf] table): compensate needs the base frame");
    /// ```
    pub fn refusal(self, robot_path: &Path, result_path: Option<&Path>, why: &str) -> Error {
        match self {
            NoBaseFrame::NoNominalModel => {
                Error::input(robot_path, None, format!("has no [[nominal]] model (nor a [nominal_urdf] table): {why}"))
            }
            NoBaseFrame::NoRegistration => {
                let msg = format!("the result holds no nominal registration (identify with a robot file that has a nominal model): {why}");
                match result_path {
                    Some(p) => Error::input(p, None, msg),
                    None => Error::Options(format!("result: {msg}")),
                }
            }
        }
    }
}

impl ResultFile {
    /// The variance components the fit estimated (None: none in the file).
    pub fn variance_components(&self) -> Option<Result<crate::calib::variance::VarianceComponents>> {
        let v = self.variance_components.as_ref()?;
        Some(crate::formats::result_variance::variance_in(v, self.unit().to_mm(), &self.length_unit))
    }

    /// The 1σ of the fitted coordinates (`identifiability.parameter_std`)
    /// in internal units (mm, rad), the file's lengths read in the file's own
    /// length unit; None without a covariance.
    pub fn parameter_std_internal(&self) -> Option<Vec<f64>> {
        let i = self.identifiability.as_ref()?;
        let k = self.unit().to_mm();
        Some(i.parameter_names.iter().zip(&i.parameter_std).map(|(c, v)| if c.is_length() { v * k } else { *v }).collect())
    }

    pub fn unit(&self) -> LengthUnit {
        // (read_result has refused any other word)
        LengthUnit::parse(&self.length_unit).unwrap_or_default()
    }

    /// The chain the file's axes describe (internal units).
    pub fn chain(&self) -> Chain {
        let s = self.unit().to_mm();
        Chain {
            joints: self
                .axes
                .iter()
                .map(|a| Joint { kind: a.kind, line: AxisLine::new(Vec3::from(a.point) * s, Vec3::from(a.direction)) })
                .collect(),
        }
    }

    /// Target positions (internal units), in file order.
    pub fn target_list(&self) -> Vec<(String, Vec3)> {
        let s = self.unit().to_mm();
        self.targets
            .iter()
            .filter_map(|(k, v)| {
                let a = v.as_array()?;
                let f = |i: usize| a.get(i).and_then(|x| x.as_f64());
                Some((k.clone(), Vec3::new(f(0)?, f(1)?, f(2)?) * s))
            })
            .collect()
    }

    /// The model the file describes (internal units).
    pub fn model(&self) -> Model {
        let kinds: Vec<JointKind> = self.axes.iter().map(|a| a.kind).collect();
        let s = self.unit().to_mm();
        let reference_q = if self.reference_q.len() == kinds.len() {
            self.reference_q.iter().zip(&kinds).map(|(v, k)| k.value_from_file(*v, s)).collect()
        } else {
            vec![0.0; kinds.len()]
        };
        // (a malformed table is refused where the file is read: ResultFile::curves)
        let curves = self.curves().ok().flatten();
        let latent = self.latent_blends().ok().unwrap_or_default();
        Model { chain: self.chain(), reference_q, targets: self.target_list(), terms: None, drift: None, curves, latent }
    }

    /// The latent joint angles' blends toward the command (0-based joint,
    /// w; empty without a `joint_angles` section or commands at the fit).
    pub fn latent_blends(&self) -> std::result::Result<Vec<(usize, f64)>, String> {
        self.joint_angles.as_ref().map_or(Ok(Vec::new()), |j| crate::formats::result_latent::blends_in(j, self.axes.len()))
    }

    /// The latent joint angles' σs (internal units; empty without a
    /// `joint_angles` section): what verify's error/σ ratio adds per pose.
    pub fn latent_sigmas(&self) -> std::result::Result<Vec<crate::calib::latent::AngleSigma>, String> {
        let kinds: Vec<JointKind> = self.axes.iter().map(|a| a.kind).collect();
        self.joint_angles
            .as_ref()
            .map_or(Ok(Vec::new()), |j| crate::formats::result_latent::angle_sigmas_in(j, &kinds, self.unit().to_mm()))
    }

    /// The file's `curve` tables (internal units; None: none).
    pub fn curves(&self) -> std::result::Result<Option<crate::calib::curve::FittedCurves>, String> {
        let kinds: Vec<JointKind> = self.axes.iter().map(|a| a.kind).collect();
        let leading = self.identifiability.as_ref().map_or(0, |i| i.parameter_names.len());
        self.joint_tables.as_ref().map(|t| crate::formats::result_curves::tables_in(t, &kinds, self.unit().to_mm(), leading)).transpose()
    }

    /// [`ResultFile::model`] with the file's joint-angle terms, whose φ need
    /// the robot file (nominal model and masses for gravity).
    pub fn model_for(&self, robot: &Robot) -> Result<Model> {
        self.curves().map_err(Error::Options)?;
        self.latent_blends().map_err(Error::Options)?;
        let mut m = self.model();
        if let Some(t) = &self.terms {
            let kinds: Vec<JointKind> = self.axes.iter().map(|a| a.kind).collect();
            let (set, coefficients) =
                crate::formats::result_terms::terms_in(t, &kinds, self.unit().to_mm()).map_err(crate::error::Error::Options)?;
            if set.per_joint.iter().flatten().any(|k| k.needs_masses()) && (robot.masses.is_empty() || robot.nominal.is_none()) {
                return Err(crate::error::Error::Options(
                    "the result's gravity term needs the robot file's [[mass]] table and [[nominal]] model".into(),
                ));
            }
            if !set.is_empty() {
                m.terms = Some(crate::calib::ModelTerms { ctx: crate::calib::TermContext::of(robot), set, coefficients });
            }
        }
        if let Some(d) = &self.drift {
            m.drift = Some(crate::formats::result_drift::drift_in(d, self.unit().to_mm()).map_err(crate::error::Error::Options)?);
        }
        Ok(m)
    }

    /// The stored nominal registration for `robot` (the base frame), or
    /// why there is none: the one place where a result's registration is
    /// looked up against a robot for a command that needs the base frame
    /// (`convert --frame base`, `--update`, the base-frame tables,
    /// `compensate`, `iso9283 plan --result`). The registration is to the
    /// robot's nominal model, so a robot without one is the robot file's
    /// fault, whatever the result holds (campaign seed 17: the result was
    /// blamed).
    pub fn registration_for(&self, robot: &Robot) -> std::result::Result<Registration, NoBaseFrame> {
        if robot.nominal.is_none() {
            return Err(NoBaseFrame::NoNominalModel);
        }
        self.registration(robot).ok_or(NoBaseFrame::NoRegistration)
    }

    /// [`ResultFile::registration_for`], refused as the file at fault
    /// ([`NoBaseFrame::refusal`]; `why` ends the message).
    pub fn base_registration(&self, robot: &Robot, robot_path: &Path, result_path: Option<&Path>, why: &str) -> Result<Registration> {
        self.registration_for(robot).map_err(|e| e.refusal(robot_path, result_path, why))
    }

    /// The stored nominal registration, rebuilt for `robot` (None if absent).
    pub fn registration(&self, robot: &Robot) -> Option<Registration> {
        let r = self.nominal_registration.as_ref()?;
        let s = self.unit().to_mm();
        let [w, x, y, z] = r.rotation_wxyz;
        let m = Motion::from_parts(
            Translation3::new(r.translation[0] * s, r.translation[1] * s, r.translation[2] * s),
            UnitQuaternion::new_normalize(Quaternion::new(w, x, y, z)),
        );
        let names: Vec<String> = r.targets_flange.keys().cloned().collect();
        let pts = r
            .targets_flange
            .values()
            .map(|v| {
                let a = v.as_array()?;
                Some(Vec3::new(a.first()?.as_f64()?, a.get(1)?.as_f64()?, a.get(2)?.as_f64()?) * s)
            })
            .collect();
        Registration::from_parts(robot, m, names, pts, r.rms * s).ok()
    }

    /// Fills `dh` and `mdh` from the axes (with Hayati β where near-parallel).
    pub fn fill_derived(&mut self, parallel_deg: f64) -> Result<()> {
        let s = self.unit().to_mm();
        let chain = self.chain();
        let table = dh_from_chain(&chain, parallel_deg)?;
        self.dh = table
            .rows
            .iter()
            .enumerate()
            // σ kept when the axes are unchanged (a result read back keeps its uncertainties)
            .map(|(i, r)| dh_out(i, r, s, self.dh.get(i).and_then(|d| d.std.clone())))
            .collect();
        self.mdh = mdh_from_dh(&table.rows)
            .iter()
            .enumerate()
            .map(|(i, r)| mdh_out(i, r, s, self.mdh.get(i).and_then(|m| m.std.clone())))
            .collect();
        Ok(())
    }
}

impl ResultFile {
    /// Refuses a robot file whose joints are not the result's (count and
    /// kinds): every command that uses both calls this first.
    pub fn check_robot(&self, robot: &Robot, result_path: &Path, robot_path: &Path) -> Result<()> {
        let kinds: Vec<JointKind> = self.axes.iter().map(|a| a.kind).collect();
        if kinds.len() != robot.joints.len() {
            return Err(Error::input(
                robot_path,
                robot.joints_line,
                format!(
                    "the robot has {} joints but the result {} has {} axes: not the same robot",
                    robot.joints.len(),
                    result_path.display(),
                    kinds.len()
                ),
            ));
        }
        if let Some(k) = (0..kinds.len()).find(|&k| kinds[k] != robot.joints[k]) {
            return Err(Error::input(
                robot_path,
                robot.joints_line,
                format!(
                    "joint {} is {} here but {} in the result {}: not the same robot",
                    k + 1,
                    robot.joints[k].letter(),
                    kinds[k].letter(),
                    result_path.display()
                ),
            ));
        }
        Ok(())
    }
}
