//! Reading a result file: serde, then every number the engine computes
//! with checked, errors at the field's line.

use super::{IdentifiabilityOut, ResultFile};
use crate::error::{Error, Result};
use crate::geom::Vec3;
use crate::io::text::{read_text_with, MAX_FILE_BYTES};
use std::path::Path;

/// Reads a result file; only `axes` is required. Every number the engine
/// computes with is checked against [`crate::limits`] and the parts must
/// agree on the joint count; errors name the file and the line of the field.
pub fn read_result(path: &Path) -> Result<ResultFile> {
    let text = read_text_with(path, MAX_FILE_BYTES, None)?;
    let r: ResultFile = serde_json::from_str(&text).map_err(|e| Error::input(path, Some(e.line()), format!("result JSON: {e}")))?;
    check_result(&r).map_err(|(needle, msg)| Error::input(path, Some(line_of(&text, &needle)), msg))?;
    check_names(&r).map_err(|(at, msg)| {
        let line = offset_of(&text, &at).map_or(1, |off| crate::io::text::line_of_offset(&text, off));
        Error::input(path, Some(line), msg)
    })?;
    Ok(r)
}

/// Line of the first occurrence of `needle` in `text` (1 if absent).
fn line_of(text: &str, needle: &str) -> usize {
    text.find(needle).map_or(1, |off| crate::io::text::line_of_offset(text, off))
}

fn check_result(r: &ResultFile) -> std::result::Result<(), (String, String)> {
    use crate::limits::{check_length, check_range, MAX_ANGLE_DEG};
    let at = |needle: &str, m: String| (needle.to_string(), m);
    let s = match r.length_unit.as_str() {
        "mm" => 1.0,
        "m" => 1000.0,
        other => return Err(at("\"length_unit\"", format!("length_unit {}: must be \"mm\" or \"m\"", crate::error::quote(other)))),
    };
    if r.axes.is_empty() {
        return Err(at("\"axes\"", "result has no axes".into()));
    }
    let n = r.axes.len();
    for (i, a) in r.axes.iter().enumerate() {
        let needle = format!("\"joint\": {}", a.joint);
        if a.joint != i + 1 {
            return Err(at(&needle, format!("axes[{i}] has joint {}: axes are listed base to tip as joints 1..{n}", a.joint)));
        }
        let d = Vec3::from(a.direction);
        if !(d.norm() > crate::tol::UNIT_READ_NORM.0 && d.norm() < crate::tol::UNIT_READ_NORM.1) {
            return Err(at(&needle, format!("axis {}: direction must be a unit vector", a.joint)));
        }
        for v in a.point {
            check_length(v * s, v, &format!("axis {} point", a.joint)).map_err(|m| at(&needle, m))?;
        }
        // the axis' σs, bounded as identifiability's (a direction σ of −1e308 was printed as `± inf` by convert)
        let max = crate::limits::MAX_PARAMETER_STD;
        for (what, v, limit, u) in
            [("direction_std_urad", a.direction_std_urad, max * 1e6, " µrad"), ("point_std", a.point_std, max / s, "")]
        {
            if let Some(v) = v.filter(|v| !(v.is_finite() && (0.0..=limit).contains(v))) {
                return Err(at(
                    &needle,
                    format!(
                        "axis {} {what} is {}: a σ is finite, not negative and at most {}{u}",
                        a.joint,
                        crate::limits::show(v),
                        crate::limits::show(limit)
                    ),
                ));
            }
        }
    }
    if !r.reference_q.is_empty() {
        if r.reference_q.len() != n {
            return Err(at("\"reference_q\"", format!("reference_q has {} values for {n} axes", r.reference_q.len())));
        }
        for (k, (v, a)) in r.reference_q.iter().zip(&r.axes).enumerate() {
            crate::limits::check_joint_value(a.kind, *v, s, &format!("reference_q[{}]", k + 1)).map_err(|m| at("\"reference_q\"", m))?;
        }
    }
    let triple = |v: &serde_json::Value, what: &str| -> std::result::Result<(), String> {
        let a = v.as_array().filter(|a| a.len() == 3).ok_or_else(|| format!("{what} must be [x, y, z]"))?;
        for x in a {
            let x = x.as_f64().ok_or_else(|| format!("{what} must hold numbers"))?;
            check_length(x * s, x, what)?;
        }
        Ok(())
    };
    for (name, v) in &r.targets {
        let what = format!("target {}", crate::error::quote(name));
        triple(v, &what).map_err(|m| at(&format!("\"{name}\""), m))?;
    }
    for (id, v) in r.joint_values.iter() {
        let bad =
            || at(&format!("\"{id}\""), format!("joint_values of pose {}: {n} numbers within ±{MAX_ANGLE_DEG}", crate::error::quote(id)));
        if v.len() != n {
            return Err(bad());
        }
        for x in v {
            check_range(*x, (-MAX_ANGLE_DEG, MAX_ANGLE_DEG), "joint value").map_err(|_| bad())?;
        }
    }
    // the sweeps' joints index the axes (`joint: 0` panicked in report's plots)
    for sw in &r.sweeps {
        let needle = format!("\"sweep\": {}", serde_json::Value::from(sw.sweep.as_str()));
        if !(1..=n).contains(&sw.joint) {
            return Err(at(&needle, format!("sweep {} has joint {}: the joints are 1..{n}", crate::error::quote(&sw.sweep), sw.joint)));
        }
        for (what, v) in [("range", sw.range), ("rms", sw.rms)] {
            if !v.is_finite() || v.abs() > crate::limits::MAX_LENGTH_MM {
                return Err(at(
                    &needle,
                    format!("sweep {} {what} is {}: must be finite, within ±1e6", crate::error::quote(&sw.sweep), crate::limits::show(v)),
                ));
            }
        }
    }
    if let Some(id) = &r.identifiability {
        check_identifiability(id, s, &r.length_unit).map_err(|(k, m)| at(k, m))?;
    }
    // the model's sections against the axes, here so a bad one is refused at
    // its line (verify and compensate read them again when they build the model)
    let kinds: Vec<crate::kin::JointKind> = r.axes.iter().map(|a| a.kind).collect();
    if let Some(t) = &r.terms {
        crate::formats::result_terms::terms_in(t, &kinds, s).map_err(|m| at("\"terms\"", m))?;
        // what the label names beside the terms is in its own section
        let (_, curves, drift) = crate::formats::result_terms::model_parts(&t.model).map_err(|m| at("\"terms\"", m))?;
        let tables: Vec<usize> = r.joint_tables.as_ref().map_or(vec![], |x| x.tables.iter().map(|t| t.joint).collect());
        if let Some((j, _)) = curves.iter().find(|(j, _)| !tables.contains(j)) {
            return Err(at(
                "\"terms\"",
                format!("terms.model '{}' names a table on joint {j}, and joint_tables has none", crate::error::cut(&t.model, 80)),
            ));
        }
        if drift.is_some() && r.drift.is_none() {
            return Err(at(
                "\"terms\"",
                format!("terms.model '{}' names a drift, and the result has no drift section", crate::error::cut(&t.model, 80)),
            ));
        }
    }
    if let Some(d) = &r.drift {
        crate::formats::result_drift::drift_in(d, s).map_err(|m| at("\"drift\"", m))?;
    }
    r.curves().map_err(|m| at("\"joint_tables\"", m))?;
    r.latent_blends().map_err(|m| at("\"joint_angles\"", m))?;
    // the variance components at read, each at its own line (verify used to
    // find a std/at_boundary disagreement only after reading its poses, with no line: review)
    if let Some(v) = &r.variance_components {
        for c in &v.components {
            let needle = format!("\"component\": {}", serde_json::Value::from(c.component.as_str()));
            crate::formats::result_variance::component_in(c, s, &r.length_unit).map_err(|m| at(&needle, m))?;
        }
    }
    if let Some(reg) = &r.nominal_registration {
        let q = reg.rotation_wxyz;
        let qn = q.iter().map(|v| v * v).sum::<f64>().sqrt();
        if !(qn > crate::tol::UNIT_READ_NORM.0 && qn < crate::tol::UNIT_READ_NORM.1) {
            return Err(at("\"rotation_wxyz\"", "nominal_registration.rotation_wxyz must be a unit quaternion".into()));
        }
        for v in reg.translation {
            check_length(v * s, v, "nominal_registration.translation").map_err(|m| at("\"translation\"", m))?;
        }
        for (name, v) in &reg.targets_flange {
            triple(v, &format!("flange target {}", crate::error::quote(name))).map_err(|m| at("\"targets_flange\"", m))?;
        }
    }
    Ok(())
}

/// A step of a path into the result's JSON: an object's key, an array's element.
enum Step {
    Key(&'static str),
    At(usize),
}

/// The coordinates the identifiability section names, against the result's
/// robot (its axes and targets, [`Coord::check_in`]), each refused at its
/// own entry (its place in its array, not the first text like it: review):
/// every `parameter_names` entry; every `held` entry but the gauge's (a
/// description of a direction, `combination: …` or a block, docs/formats.md),
/// which must be a coordinate's name; every `priors` entry, a coordinate's
/// name or an axis' or a DH entry's (`calib::priors::PriorName::shape`).
fn check_names(r: &ResultFile) -> std::result::Result<(), (Vec<Step>, String)> {
    use crate::calib::params::Coord;
    use crate::calib::priors::PriorName;
    let Some(id) = &r.identifiability else { return Ok(()) };
    let kinds: Vec<crate::kin::JointKind> = r.axes.iter().map(|a| a.kind).collect();
    let has_target = |t: &str| r.targets.contains_key(t);
    let at = |key, k, m: String| (vec![Step::Key("identifiability"), Step::Key(key), Step::At(k)], format!("identifiability.{key}: {m}"));
    for (k, c) in id.parameter_names.iter().enumerate() {
        c.check_in(&kinds, has_target).map_err(|m| at("parameter_names", k, m))?;
    }
    for (k, h) in id.held.iter().enumerate().filter(|(_, h)| h.by != crate::calib::uncertainty::GAUGE_BY) {
        Coord::parse(&h.parameter).and_then(|c| c.check_in(&kinds, has_target)).map_err(|m| at("held", k, m))?;
    }
    for (k, p) in id.priors.iter().enumerate() {
        match PriorName::shape(&p.parameter, &kinds).map_err(|m| at("priors", k, m))? {
            PriorName::Coordinate => {
                Coord::parse(&p.parameter).and_then(|c| c.check_in(&kinds, has_target)).map_err(|m| at("priors", k, m))?
            }
            PriorName::Axis { .. } | PriorName::Dh { .. } => {}
        }
    }
    Ok(())
}

/// The byte offset of the value at `path` in `text` (JSON that serde has
/// read: well formed), None where the path is not there. Keys are matched
/// as written (the result's own keys hold no escapes).
fn offset_of(text: &str, path: &[Step]) -> Option<usize> {
    let b = text.as_bytes();
    let mut i = skip_space(b, 0);
    for step in path {
        match (step, *b.get(i)?) {
            (Step::Key(key), b'{') => loop {
                i = skip_space(b, i + 1);
                // (a '}': the key is not there)
                let end = (*b.get(i)? == b'"').then(|| string_end(b, i))??;
                let name = &text[i + 1..end - 1];
                i = skip_space(b, end);
                (*b.get(i)? == b':').then_some(())?;
                i = skip_space(b, i + 1);
                if name == *key {
                    break;
                }
                i = skip_space(b, value_end(b, i)?);
                (*b.get(i)? == b',').then_some(())?;
            },
            (Step::At(k), b'[') => {
                i = skip_space(b, i + 1);
                for _ in 0..*k {
                    i = skip_space(b, value_end(b, i)?);
                    (*b.get(i)? == b',').then_some(())?;
                    i = skip_space(b, i + 1);
                }
                (*b.get(i)? != b']').then_some(())?;
            }
            _ => return None,
        }
    }
    Some(i)
}

fn skip_space(b: &[u8], mut i: usize) -> usize {
    while b.get(i).is_some_and(u8::is_ascii_whitespace) {
        i += 1;
    }
    i
}

/// One past the closing quote of the string that opens at `i`.
fn string_end(b: &[u8], i: usize) -> Option<usize> {
    let mut k = i + 1;
    loop {
        match *b.get(k)? {
            b'\\' => k += 2,
            b'"' => return Some(k + 1),
            _ => k += 1,
        }
    }
}

/// One past the end of the value that starts at `i`.
fn value_end(b: &[u8], i: usize) -> Option<usize> {
    match *b.get(i)? {
        b'"' => string_end(b, i),
        b'{' | b'[' => {
            let (mut depth, mut k) = (0usize, i);
            loop {
                match *b.get(k)? {
                    b'"' => {
                        k = string_end(b, k)?;
                        continue;
                    }
                    b'{' | b'[' => depth += 1,
                    b'}' | b']' => {
                        depth -= 1;
                        if depth == 0 {
                            return Some(k + 1);
                        }
                    }
                    _ => {}
                }
                k += 1;
            }
        }
        _ => {
            let mut k = i;
            while b.get(k).is_some_and(|c| !(matches!(c, b',' | b']' | b'}') || c.is_ascii_whitespace())) {
                k += 1;
            }
            Some(k)
        }
    }
}

/// The identifiability section agrees with itself: one σ per named
/// coordinate, a square correlation matrix over them with entries in
/// [−1, 1], every figure finite (a report draws them all), each σ at most
/// [`crate::limits::MAX_PARAMETER_STD`] (`s` mm per `unit`, the file's
/// length unit, for the σs of lengths).
fn check_identifiability(id: &IdentifiabilityOut, s: f64, unit: &str) -> std::result::Result<(), (&'static str, String)> {
    let n = id.parameter_names.len();
    if !id.parameter_std.is_empty() && id.parameter_std.len() != n {
        return Err(("\"parameter_std\"", format!("parameter_std has {} values for {n} parameter_names", id.parameter_std.len())));
    }
    if !id.correlation.is_empty() {
        if id.correlation.len() != n {
            return Err(("\"correlation\"", format!("correlation has {} rows for {n} parameter_names", id.correlation.len())));
        }
        if let Some((i, row)) = id.correlation.iter().enumerate().find(|(_, row)| row.len() != n) {
            return Err(("\"correlation\"", format!("correlation row {} has {} entries for {n} parameter_names", i + 1, row.len())));
        }
        if let Some(v) = id.correlation.iter().flatten().find(|v| !(v.is_finite() && v.abs() <= crate::limits::MAX_CORRELATION_ABS)) {
            return Err(("\"correlation\"", format!("correlation holds {}: a correlation lies in [-1, 1]", crate::limits::show(*v))));
        }
    }
    if let Some(v) = id.parameter_std.iter().find(|v| !(v.is_finite() && **v >= 0.0)) {
        return Err(("\"parameter_std\"", format!("parameter_std holds {}: a σ is finite and not negative", crate::limits::show(*v))));
    }
    let max = crate::limits::MAX_PARAMETER_STD;
    for (c, v) in id.parameter_names.iter().zip(&id.parameter_std) {
        let length = c.is_length();
        let (internal, limit, u) = if length { (v * s, max / s, format!(" {unit}")) } else { (*v, max, String::new()) };
        if internal > max {
            let why = if length {
                "no fit's σ is wider than the range of any length, 1 km"
            } else {
                "an angle's or a coefficient's σ this wide says the data do not determine it at all"
            };
            return Err((
                "\"parameter_std\"",
                format!(
                    "parameter_std of {} is {}{u}: a σ is at most {}{u} ({why})",
                    crate::error::quote(&c.to_string()),
                    crate::limits::show(*v),
                    crate::limits::show(limit)
                ),
            ));
        }
    }
    if let Some(v) = id.singular_values.iter().find(|v| !(v.is_finite() && **v >= 0.0)) {
        return Err(("\"singular_values\"", format!("singular_values holds {}: must be finite and not negative", crate::limits::show(*v))));
    }
    if let Some(v) = id.observability.iter().find(|v| !v.is_finite()) {
        return Err(("\"observability\"", format!("observability holds {}: must be finite", crate::limits::show(*v))));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::{offset_of, Step};

    /// The path finds its own value, not an earlier one with the same text,
    /// through nested values, strings holding brackets and escapes.
    #[test]
    fn offset_of_finds_the_entry_itself() {
        let text = r#"{"a": {"x": ["k"]}, "s": "]}\"[", "id": {"held": [{"p": "k"}], "names": ["j", "k"]}}"#;
        let path = [Step::Key("id"), Step::Key("names"), Step::At(1)];
        let off = offset_of(text, &path).unwrap();
        assert_eq!(&text[off..off + 3], r#""k""#);
        assert_eq!(off, text.rfind(r#""k""#).unwrap());
        assert_eq!(offset_of(text, &[Step::Key("id"), Step::Key("names"), Step::At(2)]), None);
        assert_eq!(offset_of(text, &[Step::Key("nope")]), None);
        assert_eq!(offset_of(text, &[Step::Key("a"), Step::At(0)]), None);
    }
}
