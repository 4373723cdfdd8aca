//! What `--terms` asks of the curves ([`CurveSpec`], [`split_curves`]):
//! per curved joint its knot spacing and penalty σ, parsed from the list.

/// What to fit: per curved joint (0-based) its spacing and σ_Δ, each None
/// when chosen by GCV.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CurveSpec {
    pub joints: Vec<(usize, Option<f64>, Option<f64>)>,
}

impl CurveSpec {
    pub fn is_empty(&self) -> bool {
        self.joints.is_empty()
    }

    /// Whether anything is left to choose.
    pub fn needs_choice(&self) -> bool {
        self.joints.iter().any(|(_, h, s)| h.is_none() || s.is_none())
    }

    /// Adds joint `j`'s curve from the text after `curve` (`""`, `:2deg`,
    /// `:2deg:5arcsec`, `:2:0.0001`; numbers without a unit are degrees;
    /// prismatic joints take `mm`).
    pub fn add(&mut self, j: usize, rest: &str, prismatic: bool) -> Result<(), String> {
        let mut parts = rest.split(':').map(str::trim);
        let _ = parts.next();
        let spacing = parts.next().map(|s| parse_angle(s, prismatic, "spacing")).transpose()?;
        let sigma = parts.next().map(|s| parse_angle(s, prismatic, "penalty σ")).transpose()?;
        if parts.next().is_some() {
            return Err(format!("'curve{rest}': at most curve:SPACING:SIGMA"));
        }
        if let Some(h) = spacing {
            let ok = if prismatic { h > 0.0 } else { (0.1f64.to_radians()..=180f64.to_radians()).contains(&h) };
            if !ok {
                return Err(format!("'curve{rest}': the knot spacing must lie in 0.1..180 deg (positive mm for a prismatic joint)"));
            }
        }
        if let Some(s) = sigma {
            if s <= 0.0 {
                return Err(format!("'curve{rest}': the penalty σ must be positive (inf for none)"));
            }
        }
        self.joints.retain(|x| x.0 != j);
        self.joints.push((j, spacing, sigma));
        self.joints.sort_by_key(|x| x.0);
        Ok(())
    }

    /// `2:curve:2deg:auto,3:curve:auto`.
    pub fn describe(&self) -> String {
        let f = |v: Option<f64>, u: &str| v.map_or_else(|| "auto".to_string(), |x| format!("{}{u}", fmt_g(x.to_degrees())));
        self.joints.iter().map(|(j, h, s)| format!("{}:curve:{}:{}", j + 1, f(*h, "deg"), f(*s, "deg"))).collect::<Vec<_>>().join(",")
    }
}

/// Takes the `curve` items out of a `--terms` list (module doc of
/// [`super::TermSet::parse`] for the rest): `curve[:SPACING[:SIGMA]]` on
/// every joint, `J:curve…` or `J:KIND+curve…` on joint J. Returns the list
/// without them and the curves.
///
/// ```
/// use axcal::calib::curve::split_curves;
/// use axcal::kin::JointKind;
/// let (rest, c) = split_curves("2:scale+curve:2deg,3:direction", &[JointKind::Revolute; 3]).unwrap();
/// assert_eq!(rest, "2:scale,3:direction");
/// assert_eq!(c.joints, vec![(1, Some(2f64.to_radians()), None)]);
/// ```
pub fn split_curves(list: &str, joints: &[crate::kin::JointKind]) -> Result<(String, CurveSpec), String> {
    let n = joints.len();
    let prismatic = |j: usize| joints[j] == crate::kin::JointKind::Prismatic;
    let mut spec = CurveSpec::default();
    let mut rest = Vec::new();
    for item in list.split(',').map(str::trim).filter(|x| !x.is_empty()) {
        let lower = item.to_ascii_lowercase();
        if let Some(r) = lower.strip_prefix("curve") {
            for j in 0..n {
                spec.add(j, r, prismatic(j))?;
            }
            continue;
        }
        let Some((j, kinds)) = lower.split_once(':') else {
            rest.push(item.to_string());
            continue;
        };
        let mut keep = Vec::new();
        for k in kinds.split('+') {
            match k.trim().strip_prefix("curve") {
                Some(r) => {
                    let jj: usize = match j.trim().parse() {
                        Ok(x) if (1..=n).contains(&x) => x,
                        _ => return Err(format!("'{item}': joint '{j}' is not in 1..{n}")),
                    };
                    spec.add(jj - 1, r, prismatic(jj - 1))?;
                }
                None => keep.push(k.trim().to_string()),
            }
        }
        if !keep.is_empty() {
            rest.push(format!("{}:{}", j.trim(), keep.join("+")));
        }
    }
    Ok((rest.join(","), spec))
}

fn fmt_g(x: f64) -> String {
    let s = format!("{x:.6}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// `2deg`, `2`, `30arcsec`, `0.5mm` (prismatic), `inf` → rad (or mm).
fn parse_angle(s: &str, prismatic: bool, what: &str) -> Result<f64, String> {
    let s = s.to_ascii_lowercase();
    if s == "inf" {
        return Ok(f64::INFINITY);
    }
    let (num, factor) = if let Some(x) = s.strip_suffix("arcsec") {
        (x, 1f64.to_radians() / 3600.0)
    } else if let Some(x) = s.strip_suffix("deg") {
        (x, 1f64.to_radians())
    } else if let Some(x) = s.strip_suffix("mm") {
        (x, 1.0)
    } else if prismatic {
        (s.as_str(), 1.0)
    } else {
        (s.as_str(), 1f64.to_radians())
    };
    match num.trim().parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v * factor),
        _ => Err(format!("curve {what} '{s}' is not a number (e.g. 2deg, 30arcsec)")),
    }
}
