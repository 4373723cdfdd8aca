//! The report's title block (docs/formats.md "Report title block"): who the
//! calibration is for and what it was measured with. An optional `[report]`
//! table in the robot file, or `report --meta FILE` (a TOML file holding the
//! same `[report]` table; its keys replace the robot file's one by one).
//! Every key is checked where it enters; an unknown key is refused at its
//! line.

use crate::error::{Error, Result};
use crate::io::text::line_of_offset;
use serde::Deserialize;
use std::path::Path;
use toml::Spanned;

/// The longest text a title-block field takes (a name or a serial, not a letter).
const MAX_FIELD_CHARS: usize = 200;

/// The ambient temperature a calibration is run at, °C: a factory floor
/// or a climate chamber, not a typo (trackers are specified for 0-40 °C).
const TEMPERATURE_RANGE_C: (f64, f64) = (-40.0, 80.0);

pub use crate::calib::ReportMeta;

/// `[report]` as written (robot.rs embeds it in the robot file's schema).
#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawReport {
    customer: Option<Spanned<toml::Value>>,
    robot_model: Option<Spanned<toml::Value>>,
    robot_serial: Option<Spanned<toml::Value>>,
    controller: Option<Spanned<toml::Value>>,
    tracker_model: Option<Spanned<toml::Value>>,
    tracker_serial: Option<Spanned<toml::Value>>,
    operator: Option<Spanned<toml::Value>>,
    date: Option<Spanned<toml::Value>>,
    temperature_c: Option<Spanned<toml::Value>>,
}

/// A file of `report --meta`: the `[report]` table and nothing else.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct MetaFile {
    report: RawReport,
}

/// The robot file seen only for its `[report]` table (the rest is robot.rs's).
#[derive(Deserialize)]
struct RobotReport {
    report: Option<RawReport>,
}

fn days_in_month(y: i64, m: i64) -> i64 {
    match m {
        1 | 3 | 5 | 7 | 8 | 10 | 12 => 31,
        4 | 6 | 9 | 11 => 30,
        _ if (y % 4 == 0 && y % 100 != 0) || y % 400 == 0 => 29,
        _ => 28,
    }
}

/// `s` as a calendar date `YYYY-MM-DD` (year 1900-2999), or why not.
fn check_date(s: &str) -> std::result::Result<String, String> {
    let p: Vec<&str> = s.split('-').collect();
    let num = |t: &str, n: usize| (t.len() == n && t.bytes().all(|b| b.is_ascii_digit())).then(|| t.parse::<i64>().ok()).flatten();
    let ok = match p.as_slice() {
        [y, m, d] => match (num(y, 4), num(m, 2), num(d, 2)) {
            (Some(y), Some(m), Some(d)) => (1900..3000).contains(&y) && (1..=12).contains(&m) && d >= 1 && d <= days_in_month(y, m),
            _ => false,
        },
        _ => false,
    };
    if ok {
        Ok(s.to_string())
    } else {
        Err(format!("[report] date = \"{s}\": must be a calendar date YYYY-MM-DD (e.g. 2026-12-24)"))
    }
}

fn check_text(key: &str, v: &toml::Value) -> std::result::Result<String, String> {
    let Some(s) = v.as_str() else {
        return Err(format!("[report] {key} must be text in quotes (e.g. {key} = \"...\"), not {}", v.type_str()));
    };
    let t = s.trim();
    if t.is_empty() {
        return Err(format!("[report] {key} is empty: give the text or leave the key out"));
    }
    if t.chars().any(char::is_control) {
        return Err(format!("[report] {key} holds a control character (a line break or tab): one line of text"));
    }
    if t.chars().count() > MAX_FIELD_CHARS {
        return Err(format!("[report] {key} is {} characters long: at most {MAX_FIELD_CHARS}", t.chars().count()));
    }
    Ok(t.to_string())
}

impl RawReport {
    /// The checked title block; errors at the offending key's line of `text`.
    pub(crate) fn check(&self, text: &str, path: &Path) -> Result<ReportMeta> {
        let at = |v: &Spanned<toml::Value>, msg: String| Error::input(path, Some(line_of_offset(text, v.span().start)), msg);
        let txt = |key: &str, v: &Option<Spanned<toml::Value>>| -> Result<Option<String>> {
            v.as_ref().map(|v| check_text(key, v.get_ref()).map_err(|m| at(v, m))).transpose()
        };
        let date = match &self.date {
            None => None,
            Some(v) => Some(match v.get_ref() {
                toml::Value::String(s) => check_date(s.trim()).map_err(|m| at(v, m))?,
                toml::Value::Datetime(d) if d.time.is_none() && d.offset.is_none() && d.date.is_some() => {
                    check_date(&d.to_string()).map_err(|m| at(v, m))?
                }
                other => return Err(at(v, format!("[report] date must be a date YYYY-MM-DD, not {}", other.type_str()))),
            }),
        };
        let temperature_c = match &self.temperature_c {
            None => None,
            Some(v) => {
                let t = match v.get_ref() {
                    toml::Value::Float(f) => *f,
                    toml::Value::Integer(i) => *i as f64,
                    other => return Err(at(v, format!("[report] temperature_c must be a number (°C), not {}", other.type_str()))),
                };
                let (lo, hi) = TEMPERATURE_RANGE_C;
                if !(t.is_finite() && (lo..=hi).contains(&t)) {
                    return Err(at(v, format!("[report] temperature_c = {t}: must be an ambient temperature in °C, {lo} to {hi}")));
                }
                Some(t)
            }
        };
        Ok(ReportMeta {
            customer: txt("customer", &self.customer)?,
            robot_model: txt("robot_model", &self.robot_model)?,
            robot_serial: txt("robot_serial", &self.robot_serial)?,
            controller: txt("controller", &self.controller)?,
            tracker_model: txt("tracker_model", &self.tracker_model)?,
            tracker_serial: txt("tracker_serial", &self.tracker_serial)?,
            operator: txt("operator", &self.operator)?,
            date,
            temperature_c,
        })
    }
}

fn toml_error(text: &str, path: &Path, e: toml::de::Error) -> Error {
    let line = e.span().map(|s| line_of_offset(text, s.start));
    Error::input(path, line, e.message().trim().to_string())
}

/// A `report --meta` file: a `[report]` table (the keys of the robot file's).
pub fn parse_meta(text: &str, path: &Path) -> Result<ReportMeta> {
    let f: MetaFile = toml::from_str(text).map_err(|e| toml_error(text, path, e))?;
    f.report.check(text, path)
}

/// The robot file's `[report]` table, None without one.
pub fn robot_report_meta(text: &str, path: &Path) -> Result<Option<ReportMeta>> {
    let f: RobotReport = toml::from_str(text).map_err(|e| toml_error(text, path, e))?;
    f.report.map(|r| r.check(text, path)).transpose()
}

impl ReportMeta {
    /// `self` with every key `over` gives replaced by `over`'s.
    pub fn overridden_by(self, over: ReportMeta) -> ReportMeta {
        ReportMeta {
            customer: over.customer.or(self.customer),
            robot_model: over.robot_model.or(self.robot_model),
            robot_serial: over.robot_serial.or(self.robot_serial),
            controller: over.controller.or(self.controller),
            tracker_model: over.tracker_model.or(self.tracker_model),
            tracker_serial: over.tracker_serial.or(self.tracker_serial),
            operator: over.operator.or(self.operator),
            date: over.date.or(self.date),
            temperature_c: over.temperature_c.or(self.temperature_c),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn meta(text: &str) -> Result<ReportMeta> {
        parse_meta(text, Path::new("m.toml"))
    }

    fn err(text: &str) -> String {
        meta(text).unwrap_err().to_string()
    }

    #[test]
    fn every_key_read_and_checked() {
        let m = meta("[report]\ncustomer = \"ACME Robotics\"\nrobot_model = \"IRB 6700\"\nrobot_serial = \"67-0042\"\ncontroller = \"IRC5\"\ntracker_model = \"AT960\"\ntracker_serial = \"T-1\"\noperator = \"J. Doe\"\ndate = 2026-12-24\ntemperature_c = 21\n").unwrap();
        assert_eq!(m.customer.as_deref(), Some("ACME Robotics"));
        assert_eq!(m.date.as_deref(), Some("2026-12-24"));
        assert_eq!(m.temperature_c, Some(21.0));
        assert_eq!(meta("[report]\ndate = \"2024-02-29\"\n").unwrap().date.as_deref(), Some("2024-02-29"));
        assert!(
            err("[report]\ncustomer = \"A\"\ncustomr = \"B\"\n").starts_with("m.toml:3: unknown field `customr`"),
            "{}",
            err("[report]\ncustomer = \"A\"\ncustomr = \"B\"\n")
        );
        assert!(err("[report]\n\ndate = \"2025-02-29\"\n").starts_with("m.toml:3: [report] date"));
        assert!(err("[report]\ndate = 2025-02-03T10:00:00\n").starts_with("m.toml:2: [report] date must be a date"));
        assert!(err("[report]\ntemperature_c = 210\n").starts_with("m.toml:2: [report] temperature_c = 210"));
        assert!(err("[report]\ntemperature_c = nan\n").starts_with("m.toml:2:"));
        assert!(err("[report]\noperator = \"\"\n").starts_with("m.toml:2: [report] operator is empty"));
        assert!(err("[report]\noperator = 7\n").starts_with("m.toml:2: [report] operator must be text"));
        assert!(err("[report]\noperator = \"a\\nb\"\n").starts_with("m.toml:2: [report] operator holds a control"));
        assert!(err("customer = \"x\"\n").starts_with("m.toml:1: unknown field `customer`"), "{}", err("customer = \"x\"\n"));
    }

    #[test]
    fn meta_file_keys_replace_the_robot_files() {
        let robot =
            robot_report_meta("joints = [\"R\"]\n[report]\ncustomer = \"A\"\noperator = \"B\"\n", Path::new("r.toml")).unwrap().unwrap();
        let m = robot.overridden_by(meta("[report]\noperator = \"C\"\n").unwrap());
        assert_eq!((m.customer.as_deref(), m.operator.as_deref()), (Some("A"), Some("C")));
        assert_eq!(robot_report_meta("joints = [\"R\"]\n", Path::new("r.toml")).unwrap(), None);
    }
}
