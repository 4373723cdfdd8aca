//! The calibrated model's own uncertainty in AP (docs/iso9283.md §5): the
//! result's covariance of the fitted coordinates propagated, linearised
//! through the chain's Jacobian, into the commanded position x_c(q).

use crate::calib::chain_jac::ChainFrames;
use crate::calib::params::{axis_coordinates, target_coordinates, Coord};
use crate::calib::Model;
use crate::geom::Mat3;
use nalgebra::DMatrix;

/// The covariance of a calibrated model's geometric coordinates (the axes'
/// tilts and moves across, the targets' x, y, z: mm and rad), in the order
/// of the chain's Jacobian columns ([`ChainFrames::axis_columns`], then each
/// target's three), and what of the result's covariance it leaves out.
#[derive(Clone, Debug)]
pub struct ModelCovariance {
    /// Column index in the covariance of each axis tangent column (None: not fitted, held exactly).
    axis: Vec<Option<usize>>,
    /// Per target name, the covariance index of its x, y, z (None: not fitted).
    targets: Vec<(String, [Option<usize>; 3])>,
    cov: DMatrix<f64>,
    /// Coordinates of the covariance that are not the geometry (joint-angle
    /// terms, curve tables, drift): marginalised out, their share not propagated.
    pub left_out: Vec<String>,
}

impl ModelCovariance {
    /// From the result's coordinates (`parameter_names`), their 1σ (mm for positions, rad
    /// for directions) and correlation matrix, for the chain and targets of
    /// `model`. None when the sizes disagree or a number is not finite.
    pub fn from_parts(model: &Model, names: &[Coord], std: &[f64], corr: &[Vec<f64>]) -> Option<ModelCovariance> {
        let p = names.len();
        if std.len() != p || corr.len() != p || corr.iter().any(|r| r.len() != p) {
            return None;
        }
        if std.iter().chain(corr.iter().flatten()).any(|v| !v.is_finite()) {
            return None;
        }
        let at = |c: &Coord| names.iter().position(|n| n == c);
        let mut axis = Vec::new();
        let mut used = vec![false; p];
        for (j, joint) in model.chain.joints.iter().enumerate() {
            let mut cs = Vec::new();
            axis_coordinates(j, joint.kind, &mut cs);
            for c in &cs {
                let k = at(c);
                if let Some(k) = k {
                    used[k] = true;
                }
                axis.push(k);
            }
        }
        let mut targets = Vec::new();
        for (name, _) in &model.targets {
            let mut cs = Vec::new();
            target_coordinates(name, &mut cs);
            let ks = [0, 1, 2].map(|c| at(&cs[c]));
            for k in ks.iter().flatten() {
                used[*k] = true;
            }
            targets.push((name.clone(), ks));
        }
        let cov = DMatrix::from_fn(p, p, |r, c| std[r] * std[c] * if r == c { 1.0 } else { corr[r][c] });
        let left_out = names.iter().zip(&used).filter(|(_, u)| !**u).map(|(n, _)| n.to_string()).collect();
        Some(ModelCovariance { axis, targets, cov, left_out })
    }

    /// The covariance (mm²) of `model`'s prediction of target `name` at
    /// physical joint values `q`, J Σ Jᵀ with J the geometric columns
    /// (docs/iso9283.md §5); None for an unknown target. The joint values
    /// are those `model.predict` uses ([`Model::thetas`]: its joint-angle
    /// terms and curve tables applied, not their uncertainty), the columns
    /// turned by the drift's rotation at the run's end as the prediction is.
    pub fn prediction(&self, model: &Model, q: &[f64], name: &str) -> Option<Mat3> {
        let (_, idx) = self.targets.iter().find(|(n, _)| n == name)?;
        let t = model.targets.iter().find(|(n, _)| n == name)?.1;
        let theta = model.thetas(q, &[], None, false)?;
        let f = ChainFrames::of_chain(&model.chain, &theta, true);
        let mut s = Vec::new();
        f.point(&t, &mut s);
        // J as the covariance's columns (3 × p), only the fitted coordinates
        let p = self.cov.nrows();
        let mut j = DMatrix::<f64>::zeros(3, p);
        f.axis_columns(&s, |col, v| {
            if let Some(Some(k)) = self.axis.get(col) {
                for r in 0..3 {
                    j[(r, *k)] += v[r];
                }
            }
        });
        let rt = f.target_columns();
        for (c, k) in idx.iter().enumerate() {
            if let Some(k) = k {
                for r in 0..3 {
                    j[(r, *k)] += rt[(r, c)];
                }
            }
        }
        // through the drift's rotation at the run's end, as Model::predict places the point
        let d = model.drift_motion(None).rotation.to_rotation_matrix().into_inner();
        let dj = DMatrix::from_fn(3, 3, |r, c| d[(r, c)]) * j;
        let m = &dj * &self.cov * dj.transpose();
        Some(Mat3::from_fn(|r, c| 0.5 * (m[(r, c)] + m[(c, r)])))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::Vec3;

    /// The geometric columns against central differences of `Model::predict`
    /// under each coordinate moved along the fit's tangent (Manifold::plus).
    #[test]
    fn columns_match_central_differences() {
        let robot = crate::formats::read_robot(std::path::Path::new("fixtures/example/robot.toml")).unwrap();
        let sim = crate::sim::simulate(&robot, &crate::sim::SimOptions { seed: 4, ..Default::default() });
        let model = Model {
            chain: sim.truth.chain.clone(),
            reference_q: sim.truth.reference_q.clone(),
            targets: sim.truth.targets.iter().enumerate().map(|(i, t)| (format!("T{i}"), *t)).collect(),
            terms: None,
            drift: None,
            curves: None,
            latent: vec![],
        };
        let mut names = Vec::new();
        for (j, joint) in model.chain.joints.iter().enumerate() {
            axis_coordinates(j, joint.kind, &mut names);
        }
        for (n, _) in &model.targets {
            target_coordinates(n, &mut names);
        }
        let p = names.len();
        // unit σ, no correlation: J Σ Jᵀ = J Jᵀ, and each column alone with one σ
        let q: Vec<f64> = model.reference_q.iter().enumerate().map(|(k, v)| v + 0.3 * (k as f64 + 1.0).sin()).collect();
        let name = model.targets[1].0.clone();
        for k in 0..p {
            let std: Vec<f64> = (0..p).map(|i| if i == k { 1.0 } else { 0.0 }).collect();
            let corr: Vec<Vec<f64>> = (0..p).map(|r| (0..p).map(|c| if r == c { 1.0 } else { 0.0 }).collect()).collect();
            let mc = ModelCovariance::from_parts(&model, &names, &std, &corr).unwrap();
            let c = mc.prediction(&model, &q, &name).unwrap();
            // the column by central differences along coordinate k
            let h = 1e-6;
            let moved = |sign: f64| -> Vec3 {
                let mut m = model.clone();
                let mut at = 0;
                let mut done = false;
                for joint in m.chain.joints.iter_mut() {
                    let man = crate::calib::params::axis_manifold(joint.kind);
                    let ts = man.tangent_size();
                    if k < at + ts {
                        crate::calib::params::nudge_axis(joint, k - at, sign * h);
                        done = true;
                        break;
                    }
                    at += ts;
                }
                if !done {
                    let t = (k - at) / 3;
                    m.targets[t].1[(k - at) % 3] += sign * h;
                }
                m.predict(&q, &name).unwrap()
            };
            let col = (moved(1.0) - moved(-1.0)) / (2.0 * h);
            let want = col * col.transpose();
            let scale = col.norm_squared().max(1.0);
            assert!((c - want).norm() <= 1e-5 * scale, "{}: {c} vs {want}", names[k]);
        }
    }
}
