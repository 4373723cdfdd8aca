//! The `drift` section of the result file (docs/formats.md "Drift of the
//! tracker"): the basis (segments, knot intervals, centre), each basis
//! function's coefficients with 1σ, the size of the drift over the run, and
//! `--drift auto`'s cross-validation record.

use crate::calib::drift::{DriftBasis, FittedDrift, Segment};
use crate::geom::Vec3;
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SegmentOut {
    /// First and last time of the segment (the file's `time`/`order` units, or pose index).
    pub start: f64,
    pub end: f64,
    pub intervals: usize,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CvOut {
    pub intervals: usize,
    /// The spline's stiffness K (length_unit; the effective prior σ of a
    /// second difference is K·σ̂, σ̂ the result's sigma_hat; absent: unpenalised).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stiffness: Option<f64>,
    pub cv_mean: f64,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct MagnitudeOut {
    /// Largest translation over the run and at its end (length_unit).
    pub max_translation: f64,
    pub end_translation: f64,
    /// Largest rotation over the run and at its end (µrad).
    pub max_rotation_urad: f64,
    pub end_rotation_urad: f64,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct DriftOut {
    /// "given" or "cross-validated".
    pub source: String,
    /// Centre of the rotation (the tracker's origin), length_unit.
    pub centre: [f64; 3],
    pub segments: Vec<SegmentOut>,
    /// Per basis function: translation x, y, z (length_unit), rotation about
    /// x, y, z (rad, R = Rz Ry Rx); the first is held at zero.
    pub coefficients: Vec<[f64; 6]>,
    pub std: Vec<[f64; 6]>,
    pub magnitude: MagnitudeOut,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub cv: Vec<CvOut>,
    /// The stiffness K the spline was fitted with (length_unit; a rotation
    /// as its arc at 1000 mm): the effective prior σ of a second difference
    /// of its coefficients is K·σ̂, σ̂ the result's sigma_hat; absent: unpenalised.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stiffness: Option<f64>,
    /// `--drift-breaks auto`: the steps found (each a segment's start).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub detected: Vec<DetectedOut>,
}

/// One step found in the data (docs/formats.md "Drift").
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct DetectedOut {
    /// The first pose's time after the step.
    pub time: f64,
    /// The likelihood-ratio statistic and the threshold it passed.
    pub statistic: f64,
    pub threshold: f64,
    /// The step's translation at the centre (length_unit) and rotation (µrad).
    pub translation: f64,
    pub rotation_urad: f64,
}

/// The section of a fitted drift, lengths divided by `mm_per_unit`.
pub fn drift_out(d: &FittedDrift, mm_per_unit: f64) -> DriftOut {
    let unit = |b: &[f64; 6]| [b[0] / mm_per_unit, b[1] / mm_per_unit, b[2] / mm_per_unit, b[3], b[4], b[5]];
    let m = d.magnitude();
    let c = d.basis.centre / mm_per_unit;
    DriftOut {
        source: d.source.clone(),
        centre: [c.x, c.y, c.z],
        segments: d.basis.segments.iter().map(|s| SegmentOut { start: s.start, end: s.end, intervals: s.intervals }).collect(),
        coefficients: d.coefficients.iter().map(unit).collect(),
        std: d.std.iter().map(unit).collect(),
        magnitude: MagnitudeOut {
            max_translation: m.max_translation / mm_per_unit,
            end_translation: m.end_translation / mm_per_unit,
            max_rotation_urad: m.max_rotation * 1e6,
            end_rotation_urad: m.end_rotation * 1e6,
        },
        cv: d.cv.iter().map(|(l, k, e)| CvOut { intervals: *l, stiffness: k.map(|k| k / mm_per_unit), cv_mean: e / mm_per_unit }).collect(),
        stiffness: d.stiffness.map(|k| k / mm_per_unit),
        detected: d
            .detected
            .iter()
            .map(|b| DetectedOut {
                time: b.time,
                statistic: b.statistic,
                threshold: b.threshold,
                translation: b.translation / mm_per_unit,
                rotation_urad: b.rotation * 1e6,
            })
            .collect(),
    }
}

/// The fitted drift of a result file's section, checked (mm internally).
pub fn drift_in(o: &DriftOut, mm_per_unit: f64) -> Result<FittedDrift, String> {
    let mut segments = Vec::new();
    let mut first = 0;
    for (k, s) in o.segments.iter().enumerate() {
        let ok = s.start.is_finite() && s.end.is_finite() && s.end >= s.start && (1..=10_000).contains(&s.intervals);
        let ordered = segments.last().is_none_or(|p: &Segment| s.start >= p.end);
        if !ok || !ordered {
            return Err(format!(
                "drift: segment {} (start {}, end {}, {} intervals) is not a valid segment after the one before",
                k + 1,
                s.start,
                s.end,
                s.intervals
            ));
        }
        segments.push(Segment { start: s.start, end: s.end, intervals: s.intervals, first });
        first += s.intervals + 3;
    }
    if segments.is_empty() || o.coefficients.len() != first || o.std.len() != first {
        return Err(format!(
            "drift: {} segments need {first} coefficient rows and as many std rows, the file has {} and {}",
            o.segments.len(),
            o.coefficients.len(),
            o.std.len()
        ));
    }
    if o.centre.iter().chain(o.coefficients.iter().flatten()).any(|v| !v.is_finite()) {
        return Err("drift: a centre or coefficient value is not a finite number".into());
    }
    let mm = |b: &[f64; 6]| [b[0] * mm_per_unit, b[1] * mm_per_unit, b[2] * mm_per_unit, b[3], b[4], b[5]];
    Ok(FittedDrift {
        basis: DriftBasis { segments, centre: Vec3::new(o.centre[0], o.centre[1], o.centre[2]) * mm_per_unit },
        coefficients: o.coefficients.iter().map(mm).collect(),
        std: o.std.iter().map(mm).collect(),
        source: o.source.clone(),
        cv: o.cv.iter().map(|c| (c.intervals, c.stiffness.map(|k| k * mm_per_unit), c.cv_mean * mm_per_unit)).collect(),
        stiffness: o.stiffness.map(|k| k * mm_per_unit),
        detected: o
            .detected
            .iter()
            .map(|b| crate::calib::drift::DetectedBreak {
                time: b.time,
                statistic: b.statistic,
                threshold: b.threshold,
                translation: b.translation * mm_per_unit,
                rotation: b.rotation_urad * 1e-6,
            })
            .collect(),
    })
}
