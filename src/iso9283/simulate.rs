//! `axcal simulate --iso test.csv --repeatability σ`: measures an ISO 9283
//! run on a simulated robot with a known per-pose bias and a known
//! repeatability (docs/iso9283.md §6). At cycle j of pose i every target t
//! is at `x_true(q_i, t) + b_i + δ_ij` (δ_ij ~ N(0, σ² I) a rigid
//! translation of the flange, the same for every target of the cycle),
//! measured with the tracker's noise. Joint readings are the commanded values.

use super::evaluate::{parse_pose_id, pose_id};
use crate::calib::{Dataset, Point, Pose};
use crate::error::{Error, Result};
use crate::geom::Vec3;
use crate::sim::{add_noise, Noise};
use rand::rngs::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// What the run is made of.
pub struct IsoSim<'a> {
    /// True position of target t (index into `targets`) at physical joint values q (tracker frame, mm).
    pub truth: &'a dyn Fn(&[f64], usize) -> Vec3,
    pub targets: Vec<String>,
    /// Commanded joint values per pose number (physical).
    pub commanded: Vec<Vec<f64>>,
    pub cycles: usize,
    /// Per pose: the bias added to the attained mean (mm).
    pub bias: Vec<Vec3>,
    /// Repeatability, 1σ per coordinate of the flange's translation (mm).
    pub repeatability: f64,
    pub noise: Noise,
    /// Per pose: a rotation bias of the flange (axis-angle vector, rad,
    /// tracker frame) about the commanded position of `pivot` (empty: none).
    pub rotation_bias: Vec<Vec3>,
    /// 1σ (rad) per axis of the flange's random rotation per cycle, about the same point.
    pub rotation_repeatability: f64,
    /// The target the rotations turn about (index into `targets`).
    pub pivot: usize,
}

/// The measured run (poses P<i>-c<jj> in the order P1..P5 per cycle; `time` = order).
pub fn measure(s: &IsoSim, rng: &mut ChaCha8Rng) -> Dataset {
    let mut poses = Vec::new();
    let mut order = 0;
    for j in 1..=s.cycles {
        for (i, q) in s.commanded.iter().enumerate() {
            let d = Vec3::new(StandardNormal.sample(rng), StandardNormal.sample(rng), StandardNormal.sample(rng)) * s.repeatability;
            // the flange's rotation: the pose's bias, then this cycle's random turn (drawn only when asked: runs without keep their numbers)
            let mut rot = nalgebra::Rotation3::from_scaled_axis(s.rotation_bias.get(i).copied().unwrap_or_else(Vec3::zeros));
            if s.rotation_repeatability > 0.0 {
                let w = Vec3::new(StandardNormal.sample(rng), StandardNormal.sample(rng), StandardNormal.sample(rng))
                    * s.rotation_repeatability;
                rot = nalgebra::Rotation3::from_scaled_axis(w) * rot;
            }
            let pivot = (s.truth)(q, s.pivot);
            let points = (0..s.targets.len())
                .map(|t| {
                    let p = pivot + rot * ((s.truth)(q, t) - pivot) + s.bias[i] + d;
                    Some(Point { pos: add_noise(rng, &s.noise, &p), sigma: None, line: 0 })
                })
                .collect();
            poses.push(Pose {
                id: pose_id(i + 1, j),
                joint: 0,
                sweep: None,
                q: Some(q.clone()),
                points,
                line: 0,
                time: Some(order as f64),
            });
            order += 1;
        }
    }
    Dataset { targets: s.targets.clone(), poses, has_readings: true, ..Default::default() }
}

/// The commanded joint values per pose number of a planned test file, and its cycle count.
pub fn planned(ds: &Dataset) -> Result<(Vec<Vec<f64>>, usize)> {
    let q = super::evaluate::commanded_from_plan(ds)?;
    let cycles = ds.poses.iter().filter_map(|p| parse_pose_id(&p.id)).map(|(_, j)| j).max().unwrap_or(0);
    if cycles < 2 {
        // at the header: the file's rows as a whole (docs/formats.md: every refusal FILE:LINE; campaign seed 18)
        return Err(Error::input(
            &ds.source,
            Some(ds.header_line.max(1)),
            format!("the test file has {cycles} cycle(s) of P1..P5: an ISO 9283 test needs at least two (iso9283 plan --cycles)"),
        ));
    }
    Ok((q, cycles))
}
