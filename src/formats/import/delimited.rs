//! A delimited file with a header (`--format delimited`, columns mapped by
//! `--columns`), and the native CSV read the same way when its units,
//! delimiter or decimal comma differ from the robot's (`--format axcal`).

use super::{number, ImportOptions, Importer, Rec};
use crate::calib::Robot;
use crate::error::{Error, Result};
use std::collections::HashMap;
use std::path::Path;

/// The delimited importer; `native`: the native CSV's columns and its ',' delimiter.
pub(super) struct Delimited {
    pub native: bool,
}

impl Importer for Delimited {
    fn records(&self, path: &Path, text: &str, o: &ImportOptions, robot: &Robot) -> Result<Vec<Rec>> {
        read_delimited(path, text, o, robot, self.native)
    }
}

pub(super) fn sniff_delimiter(header: &str) -> u8 {
    for d in [b'\t', b';', b','] {
        if header.as_bytes().contains(&d) {
            return d;
        }
    }
    b','
}

/// A delimited file with a header: columns found by the map (`--columns`),
/// else by the native names; fields pose, joint, sweep, target, x, y, z,
/// sigma, q1..qN (joint may come from the joint log instead).
fn read_delimited(path: &Path, text: &str, o: &ImportOptions, robot: &Robot, native: bool) -> Result<Vec<Rec>> {
    let n = robot.joints.len();
    let header_line = text
        .lines()
        .position(|l| !l.trim().is_empty() && !l.trim_start().starts_with('#'))
        .ok_or_else(|| Error::input(path, Some(1), "empty file: expected a header row"))?
        + 1;
    let header_text = text.lines().nth(header_line - 1).unwrap_or("");
    let delim = o.delimiter.unwrap_or_else(|| if native { b',' } else { sniff_delimiter(header_text) });
    if o.decimal_comma && delim == b',' {
        if o.delimiter.is_none() {
            // sniffed from the header: the file's header is what to check
            return Err(Error::input(
                path,
                Some(header_line),
                "the header is separated by ',' but --decimal-comma needs another delimiter (give --delimiter ';' or tab)",
            ));
        }
        return Err(Error::Options("--decimal-comma needs a delimiter other than ',' (--delimiter ';' or tab)".into()));
    }
    let mut rdr =
        csv::ReaderBuilder::new().has_headers(false).delimiter(delim).comment(Some(b'#')).flexible(true).from_reader(text.as_bytes());
    let mut lines = crate::io::CsvLines::new(text);
    let mut header = csv::StringRecord::new();
    loop {
        match rdr.read_record(&mut header) {
            Ok(false) => return Err(Error::input(path, Some(1), "empty file: expected a header row")),
            Err(e) => return Err(Error::input(path, e.position().map(|p| lines.line(p)), format!("CSV: {e}"))),
            Ok(true) if header.iter().all(|f| f.trim().is_empty()) => continue,
            Ok(true) => break,
        }
    }
    let hline = header.position().map_or(1, |p| lines.line(p));
    let names: Vec<String> = header.iter().map(|h| h.trim().to_string()).collect();
    let mut fields: Vec<String> = ["pose", "joint", "sweep", "target", "x", "y", "z", "sigma"].iter().map(|s| s.to_string()).collect();
    fields.extend((1..=n).map(|k| format!("q{k}")));
    for (k, _) in &o.columns {
        if !fields.contains(k) {
            return Err(Error::Options(format!("--columns: unknown field '{k}' (use {})", fields.join(", "))));
        }
    }
    let find = |field: &str| -> Result<Option<usize>> {
        let want = o.columns.iter().find(|(k, _)| k == field).map(|(_, v)| v.as_str());
        match want {
            Some(col) => names.iter().position(|h| h.eq_ignore_ascii_case(col)).map(Some).ok_or_else(|| {
                Error::input(path, Some(hline), format!("--columns {field}={col}: no column '{col}' in the header ({})", names.join(", ")))
            }),
            None => Ok(names.iter().position(|h| h.eq_ignore_ascii_case(field))),
        }
    };
    let mut c = HashMap::new();
    for f in &fields {
        if let Some(i) = find(f)? {
            c.insert(f.clone(), i);
        }
    }
    for req in ["pose", "target", "x", "y", "z"] {
        if !c.contains_key(req) {
            return Err(Error::input(
                path,
                Some(hline),
                format!("missing column for '{req}' (map it with --columns {req}=NAME; header: {})", names.join(", ")),
            ));
        }
    }
    if !c.contains_key("joint") && o.poses.is_none() {
        return Err(Error::input(
            path,
            Some(hline),
            "missing column for 'joint' (map it with --columns joint=NAME, or join a joint log with --poses)",
        ));
    }
    let qc: Vec<Option<usize>> = (1..=n).map(|k| c.get(&format!("q{k}")).copied()).collect();
    if qc.iter().any(|x| x.is_some()) && qc.iter().any(|x| x.is_none()) {
        return Err(Error::input(path, Some(hline), format!("joint readings are all of q1..q{n} or none")));
    }
    let mut out = Vec::new();
    let mut rec = csv::StringRecord::new();
    while rdr.read_record(&mut rec).map_err(|e| Error::input(path, e.position().map(|p| lines.line(p)), format!("CSV: {e}")))? {
        let line = rec.position().map_or(0, |p| lines.line(p));
        if rec.iter().all(|f| f.trim().is_empty()) {
            continue;
        }
        if rec.len() != names.len() {
            return Err(Error::input(path, Some(line), format!("{} fields, but the header has {}", rec.len(), names.len())));
        }
        let get = |f: &str| c.get(f).map(|&i| rec.get(i).unwrap_or("").trim().to_string());
        let num = |f: &str| -> Result<f64> {
            let col = &names[c[f]];
            number(path, line, &format!("column '{col}'"), &get(f).unwrap_or_default(), o.decimal_comma)
        };
        let sigma = match get("sigma") {
            Some(s) if !s.is_empty() => Some(num("sigma")?),
            _ => None,
        };
        let q = if qc[0].is_some() { Some((1..=n).map(|k| num(&format!("q{k}"))).collect::<Result<Vec<_>>>()?) } else { None };
        out.push(Rec {
            pose: get("pose").unwrap_or_default(),
            joint: get("joint"),
            sweep: get("sweep").filter(|s| !s.is_empty()),
            target: get("target").unwrap_or_default(),
            xyz: [num("x")?, num("y")?, num("z")?],
            sigma,
            q,
            line,
            log_line: None,
        });
    }
    Ok(out)
}
