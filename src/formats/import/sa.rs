//! The SpatialAnalyzer ASCII point export (`--format sa`): its `//` unit
//! line, its 1-3 name fields, coordinate uncertainties, and the hint when
//! its names look misread.

use super::{number, FileLength, ImportOptions, Importer, Rec, SaPose};
use crate::calib::Robot;
use crate::error::{Error, Result};
use std::path::Path;

/// The SA export's importer.
pub(super) struct Sa;

impl Importer for Sa {
    fn records(&self, path: &Path, text: &str, o: &ImportOptions, _robot: &Robot) -> Result<Vec<Rec>> {
        read_sa(path, text, o)
    }

    fn stated_unit(&self, path: &Path, text: &str) -> Result<Option<(FileLength, usize)>> {
        sa_units(path, text)
    }

    fn hint(&self, recs: &[Rec], o: &ImportOptions) -> Option<String> {
        sa_name_hint(recs, o)
    }
}

/// The SA export's `// Units: Meters` line (SA writes the working units
/// there): the unit and its line, None without one.
fn sa_units(path: &Path, text: &str) -> Result<Option<(FileLength, usize)>> {
    for (i, l) in text.lines().enumerate() {
        let Some(c) = l.trim().strip_prefix("//") else { continue };
        let Some(u) = c.trim().strip_prefix("Units:").map(str::trim) else { continue };
        let unit = match u.to_ascii_lowercase().as_str() {
            "millimeters" | "millimetres" | "mm" => FileLength::Mm,
            "meters" | "metres" | "m" => FileLength::M,
            "inches" | "inch" | "in" => FileLength::In,
            _ => {
                return Err(Error::input(
                    path,
                    Some(i + 1),
                    format!(
                        "SA export in '{}': axcal reads millimeters, meters or inches (export in one of them, or give --length-unit)",
                        crate::error::cut(u, 40)
                    ),
                ))
            }
        };
        return Ok(Some((unit, i + 1)));
    }
    Ok(None)
}

/// What the SA names suggest when they look misread: one SMR and pose names
/// that all share a separator whose tail repeats across names
/// (`j1p000_S1`: `--sa-split _`), or fewer poses than targets (the SMR in
/// the group field: `--sa-pose target`). A robot's data have many poses and
/// a few SMRs, each SMR seen in many poses.
fn sa_name_hint(recs: &[Rec], o: &ImportOptions) -> Option<String> {
    use std::collections::HashSet;
    let poses: HashSet<&str> = recs.iter().map(|r| r.pose.as_str()).collect();
    let targets: HashSet<&str> = recs.iter().map(|r| r.target.as_str()).collect();
    if o.sa_split.is_none() && targets.len() == 1 {
        for c in ['_', '-', '.', ':', '/', '#'] {
            let tails: Option<HashSet<&str>> = poses.iter().map(|p| p.rsplit_once(c).map(|(_, t)| t)).collect();
            if tails.is_some_and(|t| !t.is_empty() && 2 * t.len() <= poses.len()) {
                return Some(format!("the point names look like pose{c}target: give --sa-split '{c}'"));
            }
        }
    }
    if poses.len() < targets.len() {
        let (now, other) = match o.sa_pose {
            SaPose::Group => ("group", "target"),
            SaPose::Target => ("target", "group"),
        };
        return Some(format!(
            "{} poses but {} targets: the poses look like the {other} names, not the {now} names: give --sa-pose {other}",
            poses.len(),
            targets.len()
        ));
    }
    None
}

/// SpatialAnalyzer ASCII export (its "Export ASCII" options): `//`
/// comment lines, then per point 1-3 name fields (Collection Group Target,
/// Group Target, or Target), x y z, and whatever extra columns the export
/// was asked for (tolerance, coordinate uncertainties, time stamp,
/// offsets, comments, measurement details); space or comma separated.
///
/// Names: the tokens before x, their count fixed by a `//` column comment
/// naming `X Y Z` (SA's axis comment) or else by the first point. With
/// three names the collection is dropped; with two, `sa_pose` says which is
/// the pose; a single name is the pose with one SMR named `sa_target`, or,
/// with `sa_split`, is cut at the last such character into group and
/// target. Extras: with a column comment, `Ux Uy Uz` (any case; also `dX`,
/// `Unc X`-style single tokens starting with U) are the coordinate
/// uncertainties and every other column is read past; without one, exactly
/// three numbers after z are the uncertainties and any other extras are
/// read past. Every point must have the first point's number of fields.
/// Uncertainties give the point's isotropic σ (RMS of the three).
fn read_sa(path: &Path, text: &str, o: &ImportOptions) -> Result<Vec<Rec>> {
    let split = |l: &str| -> Vec<String> {
        if l.contains(',') {
            l.split(',').map(|t| t.trim().to_string()).filter(|t| !t.is_empty()).collect()
        } else {
            l.split_whitespace().map(str::to_string).collect()
        }
    };
    // SA's column comment, e.g. "// Collection Group Target X Y Z Ux Uy Uz Time".
    let header: Option<(usize, Vec<String>)> = text.lines().find_map(|l| {
        let c = l.trim().strip_prefix("//")?;
        let toks: Vec<String> = split(c).into_iter().map(|t| t.to_ascii_lowercase()).collect();
        let x = toks.windows(3).position(|w| w[0] == "x" && w[1] == "y" && w[2] == "z")?;
        Some((x, toks[x..].to_vec()))
    });
    let unc_cols: Option<[usize; 3]> = header.as_ref().and_then(|(_, cols)| {
        let u: Vec<usize> =
            cols.iter().enumerate().skip(3).filter(|(_, c)| c.starts_with('u') || c.starts_with("unc")).map(|(k, _)| k).collect();
        (u.len() == 3).then(|| [u[0], u[1], u[2]])
    });
    let mut out = Vec::new();
    let mut names_n = header.as_ref().map(|(x, _)| *x);
    let mut ntok = None;
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        let l = raw.trim();
        if l.is_empty() || l.starts_with("//") || l.starts_with('#') {
            continue;
        }
        let toks = split(l);
        // Every point has the first's field count: a name (or comment) with a
        // space in a space-separated export would otherwise shift the columns.
        let want = *ntok.get_or_insert(toks.len());
        if toks.len() != want {
            return Err(Error::input(
                path,
                Some(line),
                format!(
                    "SA export: {} fields where the first point has {want} (names or comments with spaces need a comma-separated export)",
                    toks.len()
                ),
            ));
        }
        let first_num = toks.iter().position(|t| t.parse::<f64>().is_ok()).unwrap_or(toks.len());
        let nn = *names_n.get_or_insert(first_num);
        let numeric = |k: usize| toks.get(k).is_some_and(|t| t.parse::<f64>().is_ok());
        if toks.len() < nn + 3 || !(nn..nn + 3).all(numeric) || (nn > 0 && numeric(nn - 1) && nn != first_num) {
            return Err(Error::input(
                path,
                Some(line),
                format!(
                    "SA export: expected {nn} name field(s) then x y z (then any extra columns), found '{}' (names with spaces need a comma-separated export)",
                    crate::error::cut(l, 80)
                ),
            ));
        }
        if nn == 0 || nn > 3 {
            return Err(Error::input(path, Some(line), format!("SA export: {nn} name fields: export the point names as Collection Group Target, Group Target or Target (the names say which pose and which SMR)")));
        }
        let (group, target) = if nn >= 2 {
            (toks[nn - 2].clone(), toks[nn - 1].clone())
        } else {
            let name = &toks[0];
            match o.sa_split {
                Some(c) => match name.rsplit_once(c) {
                    Some((g, t)) if !g.is_empty() && !t.is_empty() => (g.to_string(), t.to_string()),
                    _ => {
                        return Err(Error::input(
                            path,
                            Some(line),
                            format!(
                                "SA export: point name '{}' has no '{c}' to split into pose and target (--sa-split)",
                                crate::error::cut(name, 80)
                            ),
                        ))
                    }
                },
                None => (name.clone(), o.sa_target.clone().unwrap_or_else(|| DEFAULT_SA_TARGET.to_string())),
            }
        };
        let (pose, smr) = match (nn, o.sa_pose) {
            (1, _) if o.sa_split.is_none() => (group, target),
            (_, SaPose::Group) => (group, target),
            (_, SaPose::Target) => (target, group),
        };
        let v = |k: usize, what: &str| number(path, line, what, &toks[nn + k], false);
        let xyz = [v(0, "x")?, v(1, "y")?, v(2, "z")?];
        let extras = toks.len() - nn - 3;
        let unc = match unc_cols {
            Some(c) => Some(c),
            None if header.is_none() && extras == 3 && (3..6).all(|k| numeric(nn + k)) => Some([3, 4, 5]),
            None => None,
        };
        let sigma = match unc {
            Some(c) => {
                let mut u = [0.0; 3];
                for (k, &col) in c.iter().enumerate() {
                    let f = toks.get(nn + col).ok_or_else(|| {
                        Error::input(path, Some(line), format!("SA export: the uncertainty column {} is missing", col + 1))
                    })?;
                    u[k] = number(path, line, "coordinate uncertainty", f, false)?;
                }
                if u.iter().any(|x| *x <= 0.0) {
                    return Err(Error::input(path, Some(line), "SA export: coordinate uncertainties must be positive"));
                }
                Some(((u[0] * u[0] + u[1] * u[1] + u[2] * u[2]) / 3.0).sqrt())
            }
            None => None,
        };
        out.push(Rec { pose, joint: None, sweep: None, target: smr, xyz, sigma, q: None, line, log_line: None });
    }
    if out.is_empty() {
        return Err(Error::input(path, Some(1), "SA export: no points"));
    }
    Ok(out)
}

/// The SMR's name in a one-name SA export without `--sa-split`.
pub const DEFAULT_SA_TARGET: &str = "S1";
