//! The robot file's tables and keys, each checked and converted to mm and
//! radians by one function that [`super::parse_robot`] calls.

use super::{
    key_line, table_key_line, table_line, Ctx, RawCoupling, RawDh, RawFix, RawLimit, RawMass, RawNominalUrdf, RawTerms, RawTracker,
};
use crate::calib::terms::check_term;
use crate::calib::{Coupling, Fix, HoldFrom, JointLimit, LengthUnit, LinkMass, NominalUrdf, Robot, TermKind, TermSet, TrackerModel};
use crate::error::{Error, Result};
use crate::formats::urdf::Urdf;
use crate::formats::urdf_nominal::{nominal_from_urdf, UrdfRequest};
use crate::geom::Vec3;
use crate::kin::{DhRow, JointKind};
use crate::limits;
use crate::tol;
use std::path::Path;

/// `length_unit`: "mm" (the default) or "m", any case.
pub(super) fn length_unit(text: &str, path: &Path, v: Option<&str>) -> Result<LengthUnit> {
    match v.map(str::to_ascii_lowercase).as_deref() {
        None => Ok(LengthUnit::Mm),
        Some(w) => LengthUnit::parse(w)
            .ok_or_else(|| Error::input(path, key_line(text, "length_unit"), format!("length_unit must be \"mm\" or \"m\", not \"{w}\""))),
    }
}

/// `joints`: "R" or "P" each, base to tip, at least one.
pub(super) fn joint_kinds(text: &str, path: &Path, raw: &[String]) -> Result<Vec<JointKind>> {
    let bad = |msg: String| Error::input(path, key_line(text, "joints"), msg);
    if raw.is_empty() {
        return Err(bad("joints is empty: list the joints base to tip, e.g. [\"R\", \"R\", \"P\"]".into()));
    }
    raw.iter()
        .enumerate()
        .map(|(i, j)| match j.to_ascii_uppercase().as_str() {
            "R" => Ok(JointKind::Revolute),
            "P" => Ok(JointKind::Prismatic),
            _ => Err(bad(format!("joint {} is \"{j}\": use \"R\" (revolute) or \"P\" (prismatic)", i + 1))),
        })
        .collect()
}

/// `[[coupling]]` tables: distinct joints, a finite factor of bounded size.
pub(super) fn couplings(cx: &Ctx, raw: Vec<RawCoupling>) -> Result<Vec<Coupling>> {
    let n = cx.n();
    let mut out = Vec::new();
    for (i, c) in raw.into_iter().enumerate() {
        let at = |msg: String| cx.at_table("[[coupling]]", i, msg);
        if c.joint < 1 || c.joint > n || c.with < 1 || c.with > n || c.joint == c.with {
            return Err(at(format!("[[coupling]] joint = {}, with = {}: both must be distinct joints 1..{n}", c.joint, c.with)));
        }
        if !(c.factor.is_finite() && c.factor.abs() <= limits::MAX_COUPLING_FACTOR) {
            return Err(at(format!(
                "[[coupling]] factor = {}: must be finite with |factor| <= {} (couplings are gear ratios of order 1)",
                c.factor,
                limits::MAX_COUPLING_FACTOR
            )));
        }
        out.push(Coupling { joint: c.joint - 1, with: c.with - 1, factor: c.factor });
    }
    Ok(out)
}

/// `[[limits]]` tables: one per joint at most, finite, min < max, in range.
pub(super) fn joint_limits(cx: &Ctx, raw: Vec<RawLimit>) -> Result<Vec<Option<JointLimit>>> {
    let (n, s, joints) = (cx.n(), cx.s, cx.joints);
    let mut joint_limits = vec![None; n];
    for (i, l) in raw.into_iter().enumerate() {
        let bad = |msg: String| cx.at_table("[[limits]]", i, msg);
        if l.joint < 1 || l.joint > n {
            return Err(bad(format!("[[limits]] joint = {}: joints are 1..{n}", l.joint)));
        }
        if !(l.min.is_finite() && l.max.is_finite() && l.min < l.max) {
            return Err(bad(format!("[[limits]] joint = {}: min and max must be finite with min < max", l.joint)));
        }
        for (name, v) in [("min", l.min), ("max", l.max)] {
            limits::check_joint_value(joints[l.joint - 1], v, s, &format!("[[limits]] joint = {} {name}", l.joint)).map_err(bad)?;
        }
        if joint_limits[l.joint - 1].is_some() {
            return Err(cx.bad("[[limits]]", format!("[[limits]] joint = {} is given twice", l.joint)));
        }
        let k = joints[l.joint - 1];
        joint_limits[l.joint - 1] = Some(JointLimit { min: k.value_from_file(l.min, s), max: k.value_from_file(l.max, s) });
    }
    Ok(joint_limits)
}

/// `home_q`: one reading per joint, in the file's units; returned in mm and
/// radians, the couplings not yet applied.
pub(super) fn home_q(cx: &Ctx, h: &[f64]) -> Result<Vec<f64>> {
    let n = cx.n();
    if h.len() != n {
        return Err(cx.bad("home_q", format!("home_q has {} values for {n} joints", h.len())));
    }
    for (k, (&v, &kind)) in h.iter().zip(cx.joints).enumerate() {
        limits::check_joint_value(kind, v, cx.s, &format!("home_q[{}]", k + 1)).map_err(|m| cx.bad("home_q", m))?;
    }
    Ok(h.iter().zip(cx.joints).map(|(v, k)| k.value_from_file(*v, cx.s)).collect())
}

/// `[tracker]`: the noise model and position (`robot.tracker`), the range
/// and the tracker's place in the base frame (`robot.cell`).
pub(super) fn tracker(cx: &Ctx, t: RawTracker, robot: &mut Robot) -> Result<()> {
    let s = cx.s;
    let bad = |key: &str, m: String| cx.bad(key, m);
    limits::check_sigma(t.sigma_range * s, t.sigma_range, "[tracker] sigma_range").map_err(|m| bad("sigma_range", m))?;
    let (lo, hi) = (limits::MIN_SIGMA_ANGLE_RAD * 1e6, limits::MAX_SIGMA_ANGLE_RAD * 1e6);
    limits::check_range(t.sigma_angle_urad, (lo, hi), "[tracker] sigma_angle_urad").map_err(|m| bad("sigma_angle_urad", m))?;
    let position = match t.position {
        None => Vec3::zeros(),
        Some(p) if p.len() == 3 && p.iter().all(|v| v.is_finite()) => Vec3::new(p[0], p[1], p[2]) * s,
        Some(_) => return Err(bad("position", "[tracker] position must be three finite numbers [x, y, z] (length_unit)".into())),
    };
    for v in position.iter() {
        limits::check_length(*v, *v / s, "[tracker] position").map_err(|m| bad("position", m))?;
    }
    robot.tracker = Some(TrackerModel { sigma_range: t.sigma_range * s, sigma_angle: t.sigma_angle_urad * 1e-6, position });
    if let Some(r) = t.max_range {
        if !(r.is_finite() && r > 0.0) {
            return Err(bad("max_range", format!("[tracker] max_range = {} must be a positive number", crate::limits::show(r))));
        }
        limits::check_length(r * s, r, "[tracker] max_range").map_err(|m| bad("max_range", m))?;
        robot.cell.max_range = Some(r * s);
    }
    if let Some(p) = t.position_in_base {
        if p.len() != 3 || !p.iter().all(|v| v.is_finite()) {
            return Err(bad("position_in_base", "[tracker] position_in_base must be three finite numbers [x, y, z]".into()));
        }
        for v in &p {
            limits::check_length(v * s, *v, "[tracker] position_in_base").map_err(|m| bad("position_in_base", m))?;
        }
        robot.cell.tracker_in_base = Some(Vec3::new(p[0], p[1], p[2]) * s);
    }
    Ok(())
}

/// `[nominal_urdf]`: the nominal rows (and, when the file gives none, the
/// joint limits) from a URDF named relative to the robot file.
pub(super) fn nominal_urdf(cx: &Ctx, u: &RawNominalUrdf, robot: &mut Robot) -> Result<()> {
    let at = |key: &str, m: String| cx.at_key("[nominal_urdf]", 0, key, m);
    if u.file.trim().is_empty() {
        return Err(at("file", "[nominal_urdf] file is empty: name the URDF (relative to this robot file)".into()));
    }
    let req = UrdfRequest {
        file: Urdf::resolve(cx.path, u.file.trim()),
        base_link: u.base_link.as_deref(),
        tip_link: u.tip_link.as_deref(),
        kinds: cx.joints,
    };
    let nom = nominal_from_urdf(&req, &at)?;
    if let Some((i, m)) = reach_refusal(&nom.rows, 1.0) {
        return Err(at("file", format!("the URDF's joint {} (as a DH row, mm): {m}", i + 1)));
    }
    let limits_from_urdf = robot.limits.iter().all(Option::is_none);
    if limits_from_urdf {
        robot.limits = nom.limits;
    }
    robot.nominal_urdf_table = NominalUrdf { base_link: u.base_link.clone(), tip_link: u.tip_link.clone(), limits_from_urdf };
    robot.nominal_at = longest_row(&nom.rows).map(|i| {
        (
            cx.path.to_path_buf(),
            table_key_line(cx.text, "[nominal_urdf]", 0, "file"),
            format!("[nominal_urdf] file (the URDF's joint {} as a DH row)", i + 1),
        )
    });
    robot.nominal = Some(nom.rows);
    robot.nominal_urdf = Some(nom.file);
    Ok(())
}

/// `[[nominal]]` rows: one per joint, degrees and lengths in range.
pub(super) fn nominal_rows(cx: &Ctx, rows: Vec<RawDh>) -> Result<Vec<DhRow>> {
    let (n, s, text) = (cx.n(), cx.s, cx.text);
    if rows.len() != n {
        return Err(Error::input(
            cx.path,
            key_line(text, "[[nominal]]").or_else(|| key_line(text, "nominal")).or(Some(1)),
            format!("{} [[nominal]] rows for {n} joints", rows.len()),
        ));
    }
    let mut out = Vec::new();
    for (i, r) in rows.into_iter().enumerate() {
        let at = |m: String| cx.at_table("[[nominal]]", i, format!("[[nominal]] row {}: {m}", i + 1));
        for (name, v) in [("theta", r.theta), ("alpha", r.alpha), ("beta", r.beta.unwrap_or(0.0))] {
            limits::check_angle_deg(v, name).map_err(at)?;
        }
        for (name, v) in [("d", r.d), ("a", r.a)] {
            limits::check_length(v * s, v, name).map_err(at)?;
        }
        out.push(DhRow {
            theta: r.theta.to_radians(),
            d: r.d * s,
            a: r.a * s,
            alpha: r.alpha.to_radians(),
            beta: r.beta.map(f64::to_radians),
        });
    }
    if let Some((i, m)) = reach_refusal(&out, s) {
        return Err(cx.at_table("[[nominal]]", i, format!("[[nominal]] row {}: {m}", i + 1)));
    }
    Ok(out)
}

/// The index of the row of most length sqrt(a² + d²) (None: no rows).
pub(super) fn longest_row(rows: &[DhRow]) -> Option<usize> {
    rows.iter().enumerate().max_by(|x, y| x.1.a.hypot(x.1.d).total_cmp(&y.1.a.hypot(y.1.d))).map(|(i, _)| i)
}

/// A nominal model longer than any tracker reaches ([`limits::MAX_REACH_MM`]):
/// the longest row (whose length makes it so) and the sentence. Checked
/// where the rows enter, so the robot file is named, not the measurements
/// whose extent the reach is later compared with (campaign seed 15: a
/// `d = 1e6` was blamed on the measurement file as a unit mistake).
pub(super) fn reach_refusal(rows: &[DhRow], mm_per_unit: f64) -> Option<(usize, String)> {
    let reach: f64 = rows.iter().map(|r| r.a.hypot(r.d)).sum();
    if reach <= limits::MAX_REACH_MM {
        return None;
    }
    let i = longest_row(rows)?;
    let r = &rows[i];
    Some((
        i,
        format!(
            "d = {}, a = {} make the nominal reach {} mm, beyond {} mm (limits::MAX_REACH_MM, the longest tracker's range): a unit or typing mistake?",
            limits::show(r.d / mm_per_unit),
            limits::show(r.a / mm_per_unit),
            limits::show(reach),
            limits::show(limits::MAX_REACH_MM)
        ),
    ))
}

/// `gravity`: a non-zero direction, normalised.
pub(super) fn gravity(cx: &Ctx, g: &[f64]) -> Result<Vec3> {
    let norm = (g.iter().map(|v| v * v).sum::<f64>()).sqrt();
    if g.len() != 3 || !g.iter().all(|v| v.is_finite()) || norm < tol::ZERO_DIRECTION {
        return Err(cx.bad("gravity", "gravity must be a non-zero direction [x, y, z] in the nominal base frame".into()));
    }
    // A direction already unit to rounding is kept as written (so that
    // write → read is exact); others are normalised.
    let g = Vec3::new(g[0], g[1], g[2]);
    Ok(if (norm - 1.0).abs() <= 4.0 * f64::EPSILON { g } else { g / norm })
}

/// The `k`-th `[[mass]]` table, against the ones read before it.
pub(super) fn link_mass(cx: &Ctx, k: usize, m: RawMass, before: &[LinkMass]) -> Result<LinkMass> {
    let (n, s) = (cx.n(), cx.s);
    let at = |key: &str, msg: String| cx.at_key("[[mass]]", k, key, msg);
    if m.link < 1 || m.link > n {
        return Err(at("link", format!("[[mass]] link = {}: links are 1..{n} (link i is moved by joint i)", m.link)));
    }
    if before.iter().any(|x| x.link == m.link - 1) {
        return Err(at("link", format!("[[mass]] link {} appears twice", m.link)));
    }
    if !(m.kg.is_finite() && m.kg > 0.0) {
        return Err(at("kg", format!("[[mass]] link {}: kg = {} must be a positive number", m.link, m.kg)));
    }
    if m.com.len() != 3 || !m.com.iter().all(|v| v.is_finite()) {
        return Err(at(
            "com",
            format!("[[mass]] link {}: com must be three finite numbers [x, y, z] (length_unit, DH frame of the link)", m.link),
        ));
    }
    if m.kg > tol::MAX_LINK_KG {
        return Err(at(
            "kg",
            format!("[[mass]] link {}: kg = {} beyond {} kg: a unit mistake?", m.link, limits::show(m.kg), tol::MAX_LINK_KG),
        ));
    }
    for v in &m.com {
        limits::check_length(v * s, *v, &format!("[[mass]] link {} com", m.link)).map_err(|e| at("com", e))?;
    }
    Ok(LinkMass { link: m.link - 1, kg: m.kg, com: Vec3::new(m.com[0], m.com[1], m.com[2]) * s })
}

/// `[[terms]]` tables: each joint once, each term valid for its joint (the
/// gravity term needs the masses and the nominal read before).
pub(super) fn terms(cx: &Ctx, raw: Vec<RawTerms>, robot: &Robot) -> Result<TermSet> {
    let n = cx.n();
    let mut terms = TermSet::none(n);
    for (k, t) in raw.into_iter().enumerate() {
        let at = |key: &str, msg: String| cx.at_key("[[terms]]", k, key, msg);
        if t.joint < 1 || t.joint > n {
            return Err(at("joint", format!("[[terms]] joint = {}: joints are 1..{n}", t.joint)));
        }
        if !terms.of(t.joint - 1).is_empty() {
            return Err(at("joint", format!("[[terms]] joint {} appears twice: list all its terms in one `use`", t.joint)));
        }
        if t.use_.is_empty() {
            return Err(at("use", format!("[[terms]] joint {}: `use` is empty (leave the joint out for no terms)", t.joint)));
        }
        for name in &t.use_ {
            let kind = TermKind::parse(name, n).map_err(|e| at("use", format!("[[terms]] joint {}: {e}", t.joint)))?;
            check_term(t.joint - 1, kind, cx.joints).map_err(|e| at("use", e))?;
            if kind.needs_masses() && (robot.masses.is_empty() || robot.nominal.is_none()) {
                return Err(at(
                    "use",
                    format!(
                        "[[terms]] joint {}: the gravity term needs a [[mass]] table and a [[nominal]] model (the torques come from them)",
                        t.joint
                    ),
                ));
            }
            terms.insert(t.joint - 1, kind);
        }
    }
    Ok(terms)
}

/// The `k`-th `[[fix]]` table: a coordinate name and where its value comes
/// from (`nominal` needs the nominal model read before).
pub(super) fn fix(cx: &Ctx, k: usize, f: RawFix, robot: &Robot) -> Result<Fix> {
    let at = |key: &str, msg: String| cx.at_key("[[fix]]", k, key, msg);
    let from = match f.from.as_deref() {
        None => HoldFrom::Seed,
        Some(v) => HoldFrom::parse(v).ok_or_else(|| at("from", format!("[[fix]] from = \"{v}\": use \"seed\" or \"nominal\"")))?,
    };
    let name = crate::calib::fix_name(&f.name).map_err(|m| at("name", format!("[[fix]] {m}")))?;
    if from == HoldFrom::Nominal && robot.nominal.is_none() {
        return Err(at("from", format!("[[fix]] \"{name}\" from = \"nominal\" needs the nominal model ([[nominal]] or [nominal_urdf])")));
    }
    let source = match table_line(cx.text, "[[fix]]", k) {
        Some(l) => format!("robot file line {l}"),
        None => "robot file".into(),
    };
    Ok(Fix { name, from, source })
}

/// The `k`-th `[[prior]]` table: a coordinate's name as the result prints
/// it (a target's, a term coefficient's: whether it exists is checked by
/// the fit, which knows its coordinates), an axis' direction or position
/// (centred on the nominal: no value) or a DH entry of the nominal
/// (`calib::priors::PriorName`, checked here against the joints and the
/// nominal's rows), a finite value and a σ > 0 in the robot file's units
/// (degrees for an angle).
pub(super) fn prior(cx: &Ctx, k: usize, p: super::RawPrior, robot: &Robot) -> Result<crate::calib::PriorSpec> {
    use crate::calib::priors::PriorName;
    let at = |key: &str, msg: String| cx.at_key("[[prior]]", k, key, msg);
    let name =
        crate::calib::fix_name(&p.parameter).map_err(|m| at("parameter", format!("[[prior]] {}", m.replacen("name", "parameter", 1))))?;
    let what =
        PriorName::parse(&name, cx.joints, robot.nominal.as_deref()).map_err(|m| at("parameter", format!("[[prior]] parameter = {m}")))?;
    let value = match (p.value, what.centred_on_nominal()) {
        (Some(_), true) => {
            return Err(at(
                "value",
                format!(
                "[[prior]] \"{name}\": an axis prior is centred on the nominal registered to the tracker: give its sigma only, no value"
            ),
            ))
        }
        (None, false) => return Err(at("parameter", format!("[[prior]] \"{name}\": give its value (the prior's mean) and sigma"))),
        (v, _) => v.unwrap_or(0.0),
    };
    let (limit, unit) = if what.is_angle() { (crate::limits::POSE_ANGLE_DEG_RANGE.1, "deg") } else { (crate::limits::MAX_LENGTH_MM, "") };
    if !value.is_finite() || value.abs() > limit {
        return Err(at(
            "value",
            format!(
                "[[prior]] \"{name}\": value = {} must be finite and within ±{}{unit}",
                crate::limits::show(value),
                crate::limits::show(limit)
            ),
        ));
    }
    let max_sigma = if what.is_angle() { 180.0 } else { crate::limits::MAX_LENGTH_MM };
    if !(p.sigma.is_finite() && p.sigma > 0.0 && p.sigma <= max_sigma) {
        return Err(at(
            "sigma",
            format!(
                "[[prior]] \"{name}\": sigma = {} must be > 0, finite and at most {}{unit}",
                crate::limits::show(p.sigma),
                crate::limits::show(max_sigma)
            ),
        ));
    }
    let source = match table_line(cx.text, "[[prior]]", k) {
        Some(l) => format!("robot file line {l}"),
        None => "robot file".into(),
    };
    Ok(crate::calib::PriorSpec { parameter: name, value, sigma: p.sigma, source })
}
