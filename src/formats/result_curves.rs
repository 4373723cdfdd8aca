//! The `joint_tables` section of the result file (docs/formats.md "Curve
//! tables"): per curved joint its calibrated range, knots, the spline's
//! coefficients in the fit's gauge, and the table at the knots with its 1σ
//! band; and the GCV grid that chose the knots and penalty.

use crate::calib::curve::{Curve, CurveCovariance, FittedCurve, FittedCurves, GcvRow};
use crate::calib::params::Coord;
use crate::kin::JointKind;
use serde::{Deserialize, Serialize};

/// One row of a table, file units (degrees for R, length_unit for P).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct TableRowOut {
    /// The reading at the knot.
    pub q: f64,
    /// The correction the model adds to the joint value at q (the fit's gauge:
    /// with this result's geometry).
    pub correction: f64,
    /// The correction with its constant (and, with `scale` on the joint,
    /// linear) part over the knots removed: the shape the data determine.
    pub shape: f64,
    /// 1σ of `shape`.
    pub std: Option<f64>,
}

/// One joint's table.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct JointTableOut {
    /// 1-based joint.
    pub joint: usize,
    /// "deg" (revolute) or "length_unit" (prismatic): the unit of every reading and correction here.
    pub unit: String,
    /// The calibrated range of the reading: predictions outside it are refused.
    pub range: [f64; 2],
    pub periodic: bool,
    /// Knot spacing, and the number of spans over the range (a full turn when periodic).
    pub spacing: f64,
    pub spans: usize,
    /// Prior σ of a second difference of the coefficients (None: no penalty).
    pub penalty_std: Option<f64>,
    /// Whether the linear part is carried by a `scale` term (held at zero here).
    pub linear_held: bool,
    /// The cubic B-spline's coefficients (the first, and with `linear_held`
    /// the last, held at zero: the geometry carries them).
    pub coefficients: Vec<f64>,
    /// The table at the knots.
    pub table: Vec<TableRowOut>,
}

/// One candidate of the GCV search (file units).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct GcvRowOut {
    pub spacing: f64,
    pub penalty_std: Option<f64>,
    pub gcv: f64,
    pub effective_parameters: f64,
    pub chosen: bool,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct JointTablesOut {
    pub tables: Vec<JointTableOut>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub gcv: Vec<GcvRowOut>,
    /// The free coefficients' covariance with each other and with the
    /// identifiability's coordinates (docs/formats.md "Curve tables").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub covariance: Option<CurveCovarianceOut>,
}

/// [`CurveCovariance`] in file units (each σ in its joint's table unit).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CurveCovarianceOut {
    /// Written as their names; read through `Coord::parse` (an unknown name
    /// is refused at its line).
    pub names: Vec<Coord>,
    pub std: Vec<f64>,
    /// Row i: the correlation of `names[i]` with each of
    /// `identifiability.parameter_names`, then with each of `names`.
    pub correlation: Vec<Vec<f64>>,
}

/// The factor from internal units (rad, mm) to file units of joint kind `k`.
fn factor(k: JointKind, mm_per_unit: f64) -> (f64, &'static str) {
    match k {
        JointKind::Revolute => (1f64.to_degrees(), "deg"),
        JointKind::Prismatic => (1.0 / mm_per_unit, "length_unit"),
    }
}

fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

/// The section for a calibration's curves.
pub fn tables_out(c: &FittedCurves, kinds: &[JointKind], mm_per_unit: f64) -> JointTablesOut {
    let tables = c
        .tables
        .iter()
        .map(|t| {
            let cv = &t.curve;
            let (f, unit) = factor(kinds[cv.joint], mm_per_unit);
            JointTableOut {
                joint: cv.joint + 1,
                unit: unit.into(),
                range: [cv.lo * f, cv.hi * f],
                periodic: cv.periodic,
                spacing: cv.h() * f,
                spans: cv.spans,
                penalty_std: finite(cv.sigma_d2 * f),
                linear_held: cv.hold_linear,
                coefficients: t.coefficients.iter().map(|x| x * f).collect(),
                table: t
                    .table()
                    .iter()
                    .map(|r| TableRowOut { q: r.q * f, correction: r.correction * f, shape: r.shape * f, std: r.sigma.map(|s| s * f) })
                    .collect(),
            }
        })
        .collect();
    // (the grid's units: those of the first curved joint, as the grid is shared)
    let f0 = c.tables.first().map_or(1.0, |t| factor(kinds[t.curve.joint], mm_per_unit).0);
    let gcv = c
        .choice
        .iter()
        .map(|g: &GcvRow| GcvRowOut {
            spacing: g.spacing * f0,
            penalty_std: finite(g.sigma_d2 * f0),
            gcv: g.gcv,
            effective_parameters: g.edf,
            chosen: g.chosen,
        })
        .collect();
    let covariance = c.covariance.as_ref().map(|cc| {
        let names = CurveCovariance::names_of(&c.tables);
        CurveCovarianceOut {
            names: cc.names.clone(),
            std: cc
                .std
                .iter()
                .zip(&cc.names)
                .map(|(s, n)| {
                    // (the coefficient's joint from its name: the tables' own list)
                    let t = names.iter().find(|x| x.2 == *n).map_or(0, |x| x.0);
                    s * factor(kinds[c.tables[t].curve.joint], mm_per_unit).0
                })
                .collect(),
            correlation: cc.correlation.clone(),
        }
    });
    JointTablesOut { tables, gcv, covariance }
}

/// The covariance section back (internal units), checked against the
/// tables: the names are their free coefficients in order, one row each of
/// `leading + names` correlations in [−1, 1], every σ finite and not negative.
fn covariance_in(
    t: &JointTablesOut,
    tables: &[FittedCurve],
    leading: usize,
    kinds: &[JointKind],
    mm_per_unit: f64,
) -> Result<Option<CurveCovariance>, String> {
    let Some(c) = &t.covariance else { return Ok(None) };
    let want = CurveCovariance::names_of(tables);
    if c.names.len() != want.len() || c.names.iter().zip(&want).any(|(a, b)| *a != b.2) {
        return Err(format!(
            "joint_tables.covariance: its names are not the tables' {} free coefficients in order (first expected: {})",
            want.len(),
            want.first().map_or("none".into(), |x| x.2.to_string())
        ));
    }
    let n = want.len();
    if c.std.len() != n || c.correlation.len() != n {
        return Err(format!("joint_tables.covariance: {} σ and {} correlation rows for {n} names", c.std.len(), c.correlation.len()));
    }
    if let Some((i, r)) = c.correlation.iter().enumerate().find(|(_, r)| r.len() != leading + n) {
        return Err(format!(
            "joint_tables.covariance: correlation row {} has {} entries for {leading} parameter_names and {n} coefficients",
            i + 1,
            r.len()
        ));
    }
    if let Some(v) = c.correlation.iter().flatten().find(|v| !(v.is_finite() && v.abs() <= crate::limits::MAX_CORRELATION_ABS)) {
        return Err(format!("joint_tables.covariance: correlation holds {}: a correlation lies in [-1, 1]", crate::limits::show(*v)));
    }
    if let Some(v) = c.std.iter().find(|v| !(v.is_finite() && **v >= 0.0)) {
        return Err(format!("joint_tables.covariance: std holds {}: a σ is finite and not negative", crate::limits::show(*v)));
    }
    let std: Vec<f64> = c.std.iter().zip(&want).map(|(s, w)| s / factor(kinds[tables[w.0].curve.joint], mm_per_unit).0).collect();
    // the bound identifiability's σs have (verify squares them into Σ_p)
    if let Some((i, _)) = std.iter().enumerate().find(|(_, v)| **v > crate::limits::MAX_PARAMETER_STD) {
        return Err(format!(
            "joint_tables.covariance: std of {} is {}: a table coefficient's σ this wide says the data do not determine it at all (at most {} internal units)",
            crate::error::quote(&c.names[i].to_string()),
            crate::limits::show(c.std[i]),
            crate::limits::show(crate::limits::MAX_PARAMETER_STD)
        ));
    }
    Ok(Some(CurveCovariance { names: c.names.clone(), std, leading, correlation: c.correlation.clone() }))
}

/// The curves back from the file (internal units; no per-table covariance:
/// the band is the file's; the joint covariance where the file has it,
/// `leading` = the identifiability's number of parameter_names).
pub fn tables_in(t: &JointTablesOut, kinds: &[JointKind], mm_per_unit: f64, leading: usize) -> Result<FittedCurves, String> {
    let mut tables = Vec::new();
    for jt in &t.tables {
        let j = jt
            .joint
            .checked_sub(1)
            .filter(|j| *j < kinds.len())
            .ok_or_else(|| format!("joint_tables: joint {} is not in 1..{}", jt.joint, kinds.len()))?;
        let (f, _) = factor(kinds[j], mm_per_unit);
        let curve = Curve {
            joint: j,
            lo: jt.range[0] / f,
            hi: jt.range[1] / f,
            periodic: jt.periodic,
            spans: jt.spans,
            sigma_d2: jt.penalty_std.map_or(f64::INFINITY, |s| s / f),
            hold_linear: jt.linear_held,
        };
        // the range within the limits of any joint reading (a range of ±1e308 made the rows'
        // bound below and report's axis infinite: review of e574029)
        let limit = match kinds[j] {
            JointKind::Revolute => crate::limits::MAX_ANGLE_DEG.to_radians(),
            JointKind::Prismatic => crate::limits::MAX_LENGTH_MM,
        };
        if !(curve.lo.abs() <= limit && curve.hi.abs() <= limit) {
            return Err(format!(
                "joint_tables: joint {}'s range [{}, {}] is beyond ±{} {}, the limit of any joint reading",
                jt.joint,
                crate::limits::show(jt.range[0]),
                crate::limits::show(jt.range[1]),
                crate::limits::show(limit * f),
                if kinds[j] == JointKind::Revolute { "deg" } else { "(length unit)" }
            ));
        }
        let ok = curve.lo.is_finite() && curve.hi > curve.lo && curve.spans >= 1 && (!curve.periodic || curve.spans >= 4);
        if !ok || jt.coefficients.len() != curve.count() || jt.coefficients.iter().any(|x| !x.is_finite()) {
            return Err(format!(
                "joint_tables: joint {}'s table is inconsistent (range, spans {} and {} coefficients; a non-periodic table has spans + 3)",
                jt.joint,
                jt.spans,
                jt.coefficients.len()
            ));
        }
        // the table's rows, drawn by report: each knot's reading within the
        // range (one width either side), the values finite and bounded (a
        // reading of -1e308 drew `inf` in report's joint_table_N.svg)
        let (lo, hi) = (jt.range[0], jt.range[1]);
        let max = crate::limits::MAX_LENGTH_MM;
        let bad = jt.table.iter().find(|r| {
            !(r.q >= lo - (hi - lo) && r.q <= hi + (hi - lo))
                || [r.correction, r.shape, r.std.unwrap_or(0.0)].iter().any(|v| v.is_nan() || v.abs() > max)
                || r.std.is_some_and(|v| v < 0.0)
        });
        if let Some(r) = bad {
            return Err(format!(
                "joint_tables: joint {}'s table row at q = {} is out of range (q within the range [{}, {}], values finite within ±{}, std ≥ 0)",
                jt.joint,
                crate::limits::show(r.q),
                crate::limits::show(lo),
                crate::limits::show(hi),
                crate::limits::show(max)
            ));
        }
        tables.push(FittedCurve { curve, coefficients: jt.coefficients.iter().map(|x| x / f).collect(), covariance: None });
    }
    let covariance = covariance_in(t, &tables, leading, kinds, mm_per_unit)?;
    Ok(FittedCurves { tables, choice: vec![], covariance })
}
