//! The ISO 9283 evaluation read back (iso.json of `axcal iso9283 evaluate
//! --out`, docs/formats.md; `report --iso`): the document as
//! [`Evaluation`], the structs the writer serialises, every number checked
//! against its range where the parser meets it ([`crate::iso9283::evaluate::bounds`]),
//! so a refusal names the number's line.
//!
//! The header (kind, length unit, poses, cycles, targets) is read first:
//! a length's range is in the file's unit, and a pose or target named
//! below must be one of the file's.

use crate::error::{Error, Result};
use crate::io::text::line_of_offset;
use crate::iso9283::evaluate::bounds::{self, Header};
pub use crate::iso9283::evaluate::Evaluation;
use serde::Deserialize;
use std::path::Path;

/// The head of the file, read before the rest.
#[derive(Deserialize)]
struct Head {
    #[serde(deserialize_with = "bounds::pose_count")]
    poses: usize,
    #[serde(deserialize_with = "bounds::cycles")]
    cycles: usize,
    targets: Vec<String>,
}

/// The line of the first `needle` in `text` at or after byte `from` (None: not there).
fn line_of(text: &str, needle: &str, from: usize) -> Option<usize> {
    text.get(from..)?.find(needle).map(|o| line_of_offset(text, from + o))
}

/// serde_json's message without its " at line L column C" (the line is the refusal's own).
fn message(e: &serde_json::Error) -> String {
    let s = e.to_string();
    match s.rfind(" at line ") {
        Some(i) if e.line() > 0 => s[..i].to_string(),
        _ => s,
    }
}

/// Reads an evaluation's text (`path` names it in errors). `unit`: the
/// length unit the file must be in (the result's, for `report`), if any.
pub fn parse_evaluation(text: &str, path: &Path, unit: Option<&str>) -> Result<Evaluation> {
    let v =
        serde_json::from_str::<serde_json::Value>(text).map_err(|e| Error::input(path, Some(e.line()), format!("ISO 9283 JSON: {e}")))?;
    if v["kind"].as_str() != Some("iso9283") {
        // at the "kind" key, or the object's first line where the key is missing (fuzz seed 20261225 #25486: "kint")
        let line = line_of(text, "\"kind\"", 0).unwrap_or(1);
        return Err(Error::input(path, Some(line), "not an ISO 9283 evaluation (write it with axcal iso9283 evaluate --out)"));
    }
    let unit_line = line_of(text, "\"length_unit\"", 0);
    let k = match v["length_unit"].as_str() {
        Some("mm") => 1.0,
        Some("m") => 1000.0,
        _ => {
            return Err(Error::input(
                path,
                Some(unit_line.unwrap_or(1)),
                format!("length_unit {}: must be \"mm\" or \"m\" (the robot file's)", crate::error::cut(&v["length_unit"].to_string(), 40)),
            ))
        }
    };
    if let Some(u) = unit.filter(|u| v["length_unit"].as_str() != Some(*u)) {
        return Err(Error::input(path, unit_line, format!("the ISO evaluation is in {}, the result in {u}", v["length_unit"])));
    }
    let located = |e: serde_json::Error| {
        let m = message(&e);
        // a key missing or of another type: not the file evaluate writes (a number out of range says its range)
        let hint = if m.starts_with("missing field") || m.starts_with("invalid type") || m.starts_with("invalid length") {
            " (write it with axcal iso9283 evaluate --out)"
        } else {
            ""
        };
        Error::input(path, Some(e.line().max(1)), format!("ISO 9283 evaluation: {m}{hint}"))
    };
    let head: Head = serde_json::from_str(text).map_err(located)?;
    let header = Header { max_length: crate::limits::MAX_LENGTH_MM / k, poses: head.poses, cycles: head.cycles, targets: head.targets };
    let doc: Evaluation = bounds::with_header(header, || serde_json::from_str(text)).map_err(located)?;
    check_models(&doc, text, path)?;
    Ok(doc)
}

/// Every model lists the same poses and targets in the same order (the
/// report's table puts them side by side), and there is one at least.
fn check_models(doc: &Evaluation, text: &str, path: &Path) -> Result<()> {
    let models_at = text.find("\"models\"").unwrap_or(0);
    let Some(first) = doc.models.first() else {
        let line = line_of(text, "\"models\"", 0).unwrap_or(1);
        return Err(Error::input(path, Some(line), "models is empty: an evaluation has the nominal or the calibrated model"));
    };
    let key = |m: &crate::iso9283::evaluate::ModelFigures| m.poses.iter().map(|p| (p.pose.clone(), p.target.clone())).collect::<Vec<_>>();
    let want = key(first);
    if want.is_empty() {
        let line = line_of(text, "\"poses\"", models_at).unwrap_or(1);
        return Err(Error::input(path, Some(line), format!("model '{}' has no poses", crate::error::cut(&first.model, 40))));
    }
    // the line of each model's "model" key, in order, from the models' list on
    let mut from = models_at;
    for (n, m) in doc.models.iter().enumerate() {
        let at = text.get(from..).and_then(|t| t.find("\"model\"")).map(|o| from + o);
        if let Some(a) = at {
            from = a + 1;
        }
        let line = at.map(|a| line_of_offset(text, a));
        if n > 0 && key(m) != want {
            return Err(Error::input(
                path,
                line,
                format!(
                    "model '{}' lists other poses than model '{}' ({} against {} pose and target pairs, or in another order)",
                    crate::error::cut(&m.model, 40),
                    crate::error::cut(&first.model, 40),
                    m.poses.len(),
                    want.len()
                ),
            ));
        }
        if doc.models[..n].iter().any(|o| o.model == m.model) {
            return Err(Error::input(path, line, format!("model '{}' is listed twice", crate::error::cut(&m.model, 40))));
        }
    }
    Ok(())
}

/// Reads the evaluation at `path` ([`parse_evaluation`]).
pub fn read_evaluation(path: &Path, unit: Option<&str>) -> Result<Evaluation> {
    parse_evaluation(&crate::io::read_text(path)?, path, unit)
}
