//! `[[prior]]`: Gaussian priors on the chain fit as residual rows
//! (`nlls::Prior` on a target's or a term coefficient's coordinate, and the
//! rows here on an axis' direction or position and on a DH entry of the
//! nominal), and prior against posterior for the result (docs/theory.md §5.4b).
//!
//! Without priors the fit is scale-free: the residuals' σ̂ only scales the
//! covariance. With priors it weighs the data against them, so it is
//! decided here: σ̂ is estimated from the measurement rows alone (their
//! residuals and degrees of freedom, `σ̂² = Σ‖r_w‖² / (3N − p)`), the
//! measurement rows are whitened by it, the prior rows keep their absolute
//! σ, and the covariance is formed unscaled (σ² = 1): the posterior
//! `(J_mᵀJ_m/σ̂² + Σ₀⁻¹)⁻¹`. σ̂ and the fit are refitted until σ̂ moves by
//! less than [`crate::tol::PRIOR_SIGMA_REL`].
//!
//! An axis prior is centred on the nominal registered to the tracker (as a
//! `[[fix]] from = "nominal"`): its direction's two components
//! `bₖ · n` (bₖ the nominal direction's tangent basis), its position's the
//! two components across the nominal line of the foot, on the fitted line,
//! of the nominal's point at the targets' centroid. A DH prior is a row
//! `(DH(axes) − value)/σ` on the axes it depends on, the DH entry that of
//! the chain in the registered base frame laid out like the nominal
//! (`kin::dh_in_base`, as `convert --frame base`), its Jacobian the DH σ's
//! (`uncertainty::dh_jacobian`).

use super::params::{axis_manifold, Context, Coord, Estimate, Family, Sigma, Table};
use super::uncertainty::{dh_flat, dh_jacobian, DhOf};
use super::{PriorReport, Robot};
use crate::error::{Error, Result};
use crate::geom::{tangent_basis, wrap_pi, AxisLine, Motion, Vec3};
use crate::kin::{dh_in_base, Chain, DhRow, Joint, JointKind};
use crate::nlls::{CostFunction, Covariance, Loss, Prior, Problem, Whitening};
use std::sync::Arc;

mod report;
mod rows;
#[cfg(test)]
mod tests;

pub(crate) use report::report;
pub(crate) use rows::add;

/// A DH entry's name in `[[prior]]` ("joint 2 dh a"), in [`dh_flat`]'s order.
pub const DH_ENTRIES: [&str; 5] = ["theta", "d", "a", "alpha", "beta"];

/// What a `[[prior]]` names.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PriorName {
    /// A target's or a term coefficient's coordinate, by its name as the
    /// result prints it (whether it exists is the fit's to say).
    Coordinate,
    /// Joint `joint`'s (from 0) axis: its direction, or (`position`) its
    /// position across the line.
    Axis { joint: usize, position: bool },
    /// Entry `entry` ([`DH_ENTRIES`]) of standard DH row `row` (from 0).
    Dh { row: usize, entry: usize },
}

/// Whether a `[[prior]]` names the family's coordinates one by one
/// ([`PriorName::Coordinate`]): every family says (the compiler lists this
/// match).
fn by_name(f: Family) -> bool {
    match f {
        Family::Target | Family::Terms => true,
        // a tilt's basis turns with the direction: "axis J direction" whole (PriorName::Axis)
        Family::Axis => false,
        // eliminated, one per pose
        Family::Value => false,
        // their second differences are their priors (`--drift-stiffness`, a curve's σ)
        Family::Drift | Family::Curve => false,
    }
}

impl PriorName {
    /// Parses and checks a `[[prior]]` name against the robot (`joints`,
    /// the nominal's rows): "axis J direction", "axis J position", "joint
    /// J dh ENTRY" / "joint J mdh ENTRY" (ENTRY theta, d, a, alpha, beta;
    /// MDH α, a, β of joint J are DH row J − 1's), else a coordinate's name.
    /// The message says what is wrong (the robot file adds its line).
    pub fn parse(name: &str, joints: &[JointKind], nominal: Option<&[DhRow]>) -> std::result::Result<PriorName, String> {
        let what = PriorName::shape(name, joints)?;
        let need_nominal = || -> std::result::Result<&[DhRow], String> {
            nominal.ok_or_else(|| {
                format!("\"{name}\": a prior on an axis or a DH entry is one on the nominal model: the robot file needs [[nominal]] rows or [nominal_urdf]")
            })
        };
        let PriorName::Dh { row, entry } = what else {
            if what != PriorName::Coordinate {
                need_nominal()?;
            }
            return Ok(what);
        };
        let rows = need_nominal()?;
        let hayati = near_parallel(&rows[row]);
        if entry == 4 && !hayati {
            return Err(format!(
                "\"{name}\": DH row {} of the nominal has no beta (axes {} and {} are not within {}° of parallel: a standard row)",
                row + 1,
                row + 1,
                row + 2,
                crate::tol::PARALLEL_AXES_DEG
            ));
        }
        if entry == 1 && hayati {
            return Err(format!(
                "\"{name}\": axes {} and {} are within {}° of parallel in the nominal, so DH row {} is Hayati's (beta instead of d): it has no d",
                row + 1,
                row + 2,
                crate::tol::PARALLEL_AXES_DEG,
                row + 1
            ));
        }
        if (1..=2).contains(&entry) && joints[row] == JointKind::Prismatic {
            return Err(format!(
                "\"{name}\": joint {} is prismatic: its axis has no position, so its row's {} is the convention's",
                row + 1,
                DH_ENTRIES[entry]
            ));
        }
        Ok(what)
    }

    /// What `name` is, checked against the joints alone (no nominal model:
    /// a result file's priors are read this way): an axis' direction or
    /// position, a DH entry of a row the axes can identify, else a
    /// coordinate's name. The nominal's own checks (a row's beta or d) are
    /// [`PriorName::parse`]'s.
    pub fn shape(name: &str, joints: &[JointKind]) -> std::result::Result<PriorName, String> {
        let w: Vec<&str> = name.split_whitespace().collect();
        let n = joints.len();
        let joint = |s: &str| -> std::result::Result<usize, String> {
            match s.parse::<usize>() {
                Ok(j) if (1..=n).contains(&j) => Ok(j - 1),
                _ => Err(format!("\"{name}\": joint \"{s}\" is not one of 1..{n}")),
            }
        };
        if w.first() == Some(&"axis") {
            let (j, what) = match w.as_slice() {
                [_, j, what] => (joint(j)?, *what),
                _ => {
                    return Err(format!(
                        "\"{name}\": an axis prior is \"axis J direction\" or \"axis J position\" (both components: half a direction has no fixed meaning)"
                    ))
                }
            };
            let position = match what {
                "direction" => false,
                "position" => true,
                _ => return Err(format!("\"{name}\": an axis prior is \"axis J direction\" or \"axis J position\" (both components: half a direction has no fixed meaning)")),
            };
            if position && joints[j] == JointKind::Prismatic {
                return Err(format!("\"{name}\": joint {} is prismatic: its axis is a direction, with no position", j + 1));
            }
            return Ok(PriorName::Axis { joint: j, position });
        }
        let (j, mdh, entry) = match w.as_slice() {
            ["joint", j, kind @ ("dh" | "mdh"), e] => {
                let entry = DH_ENTRIES
                    .iter()
                    .position(|x| x == e)
                    .ok_or_else(|| format!("\"{name}\": \"{e}\" is no DH entry: use theta, d, a, alpha or beta"))?;
                (joint(j)?, *kind == "mdh", entry)
            }
            ["joint", _, "dh" | "mdh", ..] => {
                return Err(format!("\"{name}\": a DH prior is \"joint J dh ENTRY\" (or mdh), ENTRY theta, d, a, alpha or beta"))
            }
            _ => return Ok(PriorName::Coordinate),
        };
        // MDH row J = (α, a, β of DH row J − 1; θ, d of DH row J)
        let row = match (mdh, entry) {
            (true, 2..=4) if j == 0 => {
                return Err(format!(
                    "\"{name}\": joint 1's MDH {} is 0 by the convention (frame 0 is the base): no parameter",
                    DH_ENTRIES[entry]
                ))
            }
            (true, 2..=4) => j - 1,
            _ => j,
        };
        if row + 1 == n {
            return Err(format!(
                "\"{name}\": the last DH row (joint {n}) is the nominal's flange convention: target points do not identify it"
            ));
        }
        if row == 0 && entry <= 1 {
            return Err(format!(
                "\"{name}\": joint 1's DH theta and d are measured from the robot's base frame, which the tracker sees only through the nominal's registration: no property of the axes the fit can weigh"
            ));
        }
        Ok(PriorName::Dh { row, entry })
    }

    /// Whether its value and σ are angles (degrees in the robot file).
    pub fn is_angle(self) -> bool {
        match self {
            PriorName::Coordinate => false,
            PriorName::Axis { position, .. } => !position,
            PriorName::Dh { entry, .. } => !(entry == 1 || entry == 2),
        }
    }

    /// Whether its mean is the nominal (no `value` in the robot file).
    pub fn centred_on_nominal(self) -> bool {
        matches!(self, PriorName::Axis { .. })
    }
}

/// Whether a nominal row is Hayati's: β given, or its axes within
/// [`crate::tol::PARALLEL_AXES_DEG`] of parallel (`kin::dh_in_base` then
/// gives the fitted row a β: a standard row with α = 0 in a data sheet).
fn near_parallel(r: &DhRow) -> bool {
    r.beta.is_some() || r.alpha.sin().abs() <= crate::tol::PARALLEL_AXES_DEG.to_radians().sin()
}

/// The registered nominal's frame and conventions for the DH priors: the
/// chain in the tracker frame → base frame → DH laid out like the nominal.
#[derive(Debug)]
pub(crate) struct DhFrame {
    base_from_tracker: Motion,
    nominal: Vec<DhRow>,
    kinds: Vec<JointKind>,
    /// Each axis' stored point at placing (a prismatic axis' fixed one).
    points: Vec<Vec3>,
}

impl DhFrame {
    /// The base-frame DH table of a tracker-frame chain ([`dh_flat`]); None
    /// when it cannot be formed or row `row` is parameterised unlike the
    /// nominal's (Hayati β or not: [`near_parallel`]).
    fn table(&self, chain: &Chain, row: usize) -> Option<Vec<f64>> {
        let base = Chain {
            joints: chain.joints.iter().map(|j| Joint { kind: j.kind, line: j.line.transformed(&self.base_from_tracker) }).collect(),
        };
        let (_, t) = dh_in_base(&base, &self.nominal, crate::tol::PARALLEL_AXES_DEG).ok()?;
        (t.rows[row].beta.is_some() == near_parallel(&self.nominal[row])).then(|| dh_flat(&t.rows))
    }

    /// The Jacobian of [`DhFrame::table`] over the tangent coordinates of
    /// the axes `joints` ([`dh_jacobian`], in closed form).
    fn jacobian(&self, chain: &Chain, joints: &[usize]) -> nalgebra::DMatrix<f64> {
        let of = DhOf::InBase { base_from_tracker: &self.base_from_tracker, nominal: &self.nominal };
        dh_jacobian(chain, joints, crate::tol::PARALLEL_AXES_DEG, &of)
    }

    /// The chain of the lines `lines` (a prismatic axis at its stored point).
    fn chain(&self, lines: &[AxisLine]) -> Chain {
        Chain {
            joints: lines
                .iter()
                .zip(&self.kinds)
                .zip(&self.points)
                .map(|((l, &kind), p)| Joint {
                    kind,
                    line: if kind == JointKind::Prismatic { AxisLine { point: *p, dir: l.dir } } else { *l },
                })
                .collect(),
        }
    }
}

/// A DH prior's posterior at the fit: entry `entry` of row `row` of
/// `chain` and its σ from the covariance `cov` of the tangent coordinates
/// `at` (one per tangent coordinate of [`dh_joints`]' axes, None where the
/// axis is not in the covariance: held). None when the fitted axes do not
/// form the row as the nominal's ([`DhFrame::table`]): then there is
/// neither a value nor a σ (never a σ of 0, which would read as "perfectly
/// determined").
fn dh_posterior(
    frame: &DhFrame,
    chain: &Chain,
    row: usize,
    entry: usize,
    at: &[Option<usize>],
    cov: &nalgebra::DMatrix<f64>,
) -> Option<(f64, f64)> {
    let k = 5 * row + entry;
    let v = frame.table(chain, row)?[k];
    let g = frame.jacobian(chain, &dh_joints(row, frame.kinds.len()));
    let mut var = 0.0;
    for (a, ia) in at.iter().enumerate() {
        for (b, ib) in at.iter().enumerate() {
            if let (Some(ia), Some(ib)) = (ia, ib) {
                var += g[(k, a)] * cov[(*ia, *ib)] * g[(k, b)];
            }
        }
    }
    Some((v, var.max(0.0).sqrt()))
}

/// A warning for each prior [`report`] could not evaluate at the fit (its
/// posterior null in the result).
pub(crate) fn unformed_warnings(reports: &[PriorReport]) -> Vec<String> {
    reports
        .iter()
        .filter(|r| r.posterior_value.is_none())
        .map(|r| {
            format!(
                "prior \"{}\" ({}): the fitted axes do not form its DH row as the nominal's (Hayati beta where within {}° of parallel, standard otherwise) at the fit's end: its posterior value and σ are null",
                r.parameter,
                r.source,
                crate::tol::PARALLEL_AXES_DEG
            )
        })
        .collect()
}

/// The axes DH row `row`'s entries may depend on: 1 through the row's next
/// (frames build from the base; a Hayati row's origin from the one before).
fn dh_joints(row: usize, n: usize) -> Vec<usize> {
    (0..=(row + 1).min(n - 1)).collect()
}

/// Where a prior sits.
#[derive(Clone, Debug)]
enum On {
    /// Tangent coordinate `k` of a block (a target's, the terms').
    Coordinate { family: Family, instance: usize, k: usize },
    /// An axis' direction (`n0` the nominal's, `b` its tangent basis) or
    /// position (across the nominal line at `p0`).
    Axis { joint: usize, position: bool, n0: Vec3, b: (Vec3, Vec3), p0: Vec3 },
    /// DH entry `5 row + entry` ([`dh_flat`]).
    Dh { row: usize, entry: usize, frame: Arc<DhFrame> },
}

/// A prior placed on the fit: where, mean and σ in the fit's units (mm,
/// rad; a term coefficient normalised), the factor from those to the
/// result's, and its `robot.priors` index.
#[derive(Clone, Debug)]
pub(crate) struct Placed {
    on: On,
    mean: f64,
    sigma: f64,
    to_file: f64,
    unit: String,
    spec: usize,
}

/// Every `robot.priors` entry placed on the chain fit from `est`: a name
/// that is no coordinate of the fit, a prior on a held coordinate, and an
/// axis or DH prior without the nominal registered on readings are errors.
pub(crate) fn place(cx: &Context, est: &Estimate) -> Result<Vec<Placed>> {
    let robot = cx.robot;
    let n = robot.joints.len();
    let (deg, len) = (180.0 / std::f64::consts::PI, 1.0 / robot.length_unit.to_mm());
    let mut out = Vec::new();
    let mut names = Vec::new();
    // registered once, for the first axis or DH prior
    let mut frame: Option<(super::Registration, Arc<DhFrame>)> = None;
    for (x, p) in robot.priors.iter().enumerate() {
        let what = PriorName::parse(&p.parameter, &robot.joints, robot.nominal.as_deref())
            .map_err(|m| Error::Options(format!("prior {m} ({})", p.source)))?;
        if what != PriorName::Coordinate && frame.is_none() {
            let (Some(nominal), true) = (robot.nominal.as_ref(), cx.ds.has_readings) else {
                return Err(Error::Options(format!(
                    "prior \"{}\" ({}) is on the nominal model registered to the tracker: that needs the nominal ([[nominal]] or [nominal_urdf]) and joint readings",
                    p.parameter, p.source
                )));
            };
            let reg = super::register::register_nominal(robot, cx.ds)?;
            let f = DhFrame {
                base_from_tracker: reg.tracker_from_base.inverse(),
                nominal: nominal.clone(),
                kinds: robot.joints.clone(),
                points: est.lines.iter().map(|l| l.point).collect(),
            };
            frame = Some((reg, Arc::new(f)));
        }
        let held_err =
            |what: &str| Error::Options(format!("prior \"{}\" ({}) is on {what}: hold it or give it a prior", p.parameter, p.source));
        match what {
            PriorName::Coordinate => {
                let mut found = None;
                for f in Family::ALL.into_iter().filter(|&f| by_name(f)) {
                    for i in f.instances(cx).filter(|&i| f.exists(cx, i)) {
                        names.clear();
                        f.coordinates(cx, est, i, &mut names);
                        if let Some(k) = names.iter().position(|c| c.to_string() == p.parameter) {
                            found = Some((f, i, k, names[k].clone()));
                        }
                    }
                }
                let Some((family, instance, k, coord)) = found else {
                    return Err(Error::Options(format!(
                        "prior \"{}\" ({}) names no coordinate of this fit: give a target's or a term coefficient's name as the result prints it (\"target {} x\", \"joint 2 scale\"), \"axis J direction\", \"axis J position\" or a DH entry (\"joint 2 dh a\")",
                        p.parameter,
                        p.source,
                        cx.ds.targets.first().map_or("NAME", String::as_str)
                    )));
                };
                if cx.held(family, instance).iter().any(|h| h.0 == k) {
                    return Err(held_err("a held coordinate"));
                }
                // result units → the block's: a target in length_unit → mm; a
                // coefficient in its file unit → physical → the fit's normalised unit
                let (to_file, unit) = match &coord {
                    Coord::Term { joint, kind, .. } => {
                        let (f, unit) = kind.coefficient_unit(*joint, &robot.joints, robot.length_unit.to_mm());
                        let scale = est.terms.as_ref().map_or(1.0, |t| t.scale[k]);
                        (f / scale, unit)
                    }
                    _ => (len, robot.length_unit.name().to_string()),
                };
                let on = On::Coordinate { family, instance, k };
                out.push(Placed { on, mean: p.value / to_file, sigma: p.sigma / to_file, to_file, unit, spec: x });
            }
            PriorName::Axis { joint, position } => {
                let (reg, _) = frame.as_ref().expect("registered above");
                let nom = reg.chain_base.joints[joint].line.transformed(&reg.tracker_from_base);
                let fit = est.lines[joint];
                // the same sense as the fit's (a line's sense is the joint's)
                let n0 = if nom.dir.dot(&fit.dir) < 0.0 { -nom.dir } else { nom.dir };
                let seen: Vec<Vec3> = (0..est.targets.len()).filter(|&t| Family::Target.exists(cx, t)).map(|t| est.targets[t]).collect();
                let centre = if seen.is_empty() { fit.point } else { seen.iter().sum::<Vec3>() / seen.len() as f64 };
                let p0 = nom.foot(&centre);
                if cx.held(Family::Axis, joint).iter().any(|h| (h.0 >= 2) == position) {
                    return Err(held_err(if position { "a held axis position" } else { "a held axis direction" }));
                }
                let (to_file, unit) = if position { (len, robot.length_unit.name().to_string()) } else { (deg, "deg".to_string()) };
                let on = On::Axis { joint, position, n0, b: tangent_basis(&n0), p0 };
                out.push(Placed { on, mean: 0.0, sigma: p.sigma / to_file, to_file, unit, spec: x });
            }
            PriorName::Dh { row, entry } => {
                let (_, f) = frame.as_ref().expect("registered above");
                if f.table(&f.chain(&est.lines), row).is_none() {
                    return Err(Error::Options(format!(
                        "prior \"{}\" ({}): the fit's axes {} and {} do not form DH row {} as the nominal's (Hayati beta where within {}° of parallel, standard otherwise)",
                        p.parameter,
                        p.source,
                        row + 1,
                        row + 2,
                        row + 1,
                        crate::tol::PARALLEL_AXES_DEG
                    )));
                }
                if dh_joints(row, n).into_iter().all(|j| cx.held(Family::Axis, j).len() == axis_manifold(robot.joints[j]).tangent_size()) {
                    return Err(held_err("DH entries of held axes only"));
                }
                let (to_file, unit) = if what.is_angle() { (deg, "deg".to_string()) } else { (len, robot.length_unit.name().to_string()) };
                let on = On::Dh { row, entry, frame: f.clone() };
                out.push(Placed { on, mean: p.value / to_file, sigma: p.sigma / to_file, to_file, unit, spec: x });
            }
        }
    }
    Ok(out)
}

/// A measurement row's whitening with the rows' σ̂ `s` taken out.
pub(crate) fn scaled(w: Whitening, s: f64) -> Whitening {
    match w {
        Whitening::None => Whitening::Sigma(s),
        Whitening::Sigma(a) => Whitening::Sigma(a * s),
        Whitening::SqrtInformation3(m) => Whitening::SqrtInformation3(m.map(|v| v / s)),
        Whitening::SqrtInformation(m) => Whitening::SqrtInformation(m.into_iter().map(|v| v / s).collect()),
    }
}
