//! The study's files, in memory: the study file (TOML, or the same fields
//! as JSON) with its robot, the shard specs a sharded run hands out
//! (`axcal-study-shard`), the shards' partials, their checks and their
//! merge into the study's table. `axcal study` and the Python module share
//! these.

use super::robot::read_robot;
use super::sim::load_plan;
use crate::calib::Robot;
use crate::error::{Error, Result};
use crate::io::text::{line_of_offset, read_text};
use crate::sim::study::{merge, to_csv, to_markdown, Agg, Partials, StudyConfig};
use std::path::Path;

/// Reads a study file; `robot_file` is read relative to the study file's folder.
pub fn read_study_config(path: &Path) -> Result<(StudyConfig, Option<Robot>)> {
    let text = read_text(path)?;
    let cfg: StudyConfig = toml::from_str(&text)
        .map_err(|e| Error::input(path, e.span().map(|s| line_of_offset(&text, s.start)), e.message().trim().to_string()))?;
    study_robot(cfg, path, path.parent().unwrap_or(Path::new(".")), &text)
}

/// Line of the study file's key `key` (`key =` at a line's start, or
/// `"key":` in JSON); 1 when it is not written (a default).
fn line_of_key(text: &str, key: &str) -> usize {
    let json = format!("\"{key}\"");
    text.lines()
        .position(|l| {
            let t = l.trim_start();
            t.strip_prefix(key).is_some_and(|r| r.trim_start().starts_with('=')) || t.contains(&json) || t.starts_with(&format!("[{key}]"))
        })
        .map_or(1, |i| i + 1)
}

/// A study configuration given as JSON (the study file's fields; the Python
/// module passes a dict this way); `robot_file` is read relative to `base`,
/// `source` names the configuration in errors.
pub fn parse_study_config_json(text: &str, source: &Path, base: &Path) -> Result<(StudyConfig, Option<Robot>)> {
    let cfg: StudyConfig = serde_json::from_str(text).map_err(|e| Error::input(source, None, format!("study configuration: {e}")))?;
    study_robot(cfg, source, base, text)
}

fn study_robot(cfg: StudyConfig, source: &Path, base: &Path, text: &str) -> Result<(StudyConfig, Option<Robot>)> {
    study_robot_with(cfg, source, base, text, None)
}

/// What is wrong with a file a study file names (`robot_file`, `plan`)
/// that the study file's line says: nothing at the path, or a folder
/// there (a folder's name, `""` or `.`: the study's own folder). Anything
/// else there (a link that cannot be followed, an unreadable file) is the
/// reader's to name, the file and why (campaign seed 17; the fuzz test's
/// seed 11 #21224 found `robot_file = ""` named as the folder).
fn not_a_file(base: &Path, f: &str, key: &str) -> Option<String> {
    let p = base.join(f);
    if std::fs::symlink_metadata(&p).is_err() {
        Some(format!("{key} {}: no such file (read relative to the study file's folder)", crate::error::quote(f)))
    } else if p.is_dir() {
        Some(format!("{key} {}: is a folder, not a file", crate::error::quote(f)))
    } else {
        None
    }
}

/// [`study_robot`] with the robot file's text already in memory (a shard
/// spec carries it); a plan is still read from `base`.
fn study_robot_with(
    mut cfg: StudyConfig,
    source: &Path,
    base: &Path,
    text: &str,
    robot_text: Option<&str>,
) -> Result<(StudyConfig, Option<Robot>)> {
    let at = |key: &str, msg: String| Error::input(source, Some(line_of_key(text, key)), msg);
    let mut robot = match &cfg.robot_file {
        Some(f) => {
            let r = match robot_text {
                // the robot file's text carried by a shard spec: its errors
                // are the spec's (the file named may not be on this machine)
                Some(t) => super::robot::parse_robot(t, &base.join(f)).map_err(|e| match e {
                    Error::Input { line, msg, .. } => {
                        let inner = line.map_or(String::new(), |l| format!(" line {l}"));
                        at("robot_text", format!("robot_text (robot_file {}{inner}): {msg}", crate::error::quote(f)))
                    }
                    other => other,
                })?,
                None => {
                    if let Some(msg) = not_a_file(base, f, "robot_file") {
                        return Err(at("robot_file", msg));
                    }
                    read_robot(&base.join(f))?
                }
            };
            if r.nominal.is_none() {
                let msg = format!("robot_file {}: has no [[nominal]] model; a study simulates the robot from it", crate::error::quote(f));
                return Err(at("robot_file", msg));
            }
            Some(r)
        }
        None => {
            if crate::sim::presets::by_name(&cfg.robot).is_none() {
                let msg = format!(
                    "robot {}: use one of {} or robot_file",
                    crate::error::quote(&cfg.robot),
                    crate::sim::presets::NAMES.join(", ")
                );
                return Err(at("robot", msg));
            }
            None
        }
    };
    let joints = robot.as_ref().map_or_else(|| crate::sim::presets::by_name(&cfg.robot).map_or(6, |r| r.joints.len()), |r| r.joints.len());
    cfg.check_for(joints).map_err(|(key, m)| at(key, m))?;
    // A plan as the design (`axcal plan`'s CSV): the robot file holds its cell.
    if let Some(plan) = &cfg.plan {
        let r = robot.as_ref().ok_or_else(|| at("plan", "a study of a plan needs robot_file (the plan's cell)".into()))?;
        let readings = match cfg.grid.readings.as_slice() {
            [] => false,
            [r] => *r,
            _ => return Err(at("readings", "a study of a plan takes one grid.readings value (the plan's mode)".into())),
        };
        let rf = base.join(cfg.robot_file.as_deref().unwrap_or_default());
        let setup = crate::plan::Setup::new(r, &rf)?;
        let region = crate::plan::Region { bounds: setup.limits.clone(), poses: cfg.validation_poses, seed: cfg.seed }.sample();
        if let Some(msg) = not_a_file(base, plan, "plan") {
            return Err(at("plan", msg));
        }
        let (design, r2) = load_plan(&base.join(plan), r, &rf, readings, region)?;
        cfg.design = Some(design);
        robot = Some(r2);
        // the budget again, with the plan's poses
        cfg.check_for(joints).map_err(|(key, m)| at(key, m))?;
    }
    Ok((cfg, robot))
}

/// The `format` of a shard spec file.
pub const SHARD_SPEC_FORMAT: &str = "axcal-study-shard";

/// One shard of a study, self-contained (`axcal study plan`, docs/formats.md
/// "Shard spec"): the study configuration as given, the folder its
/// `robot_file` and `plan` are relative to (absolute), the robot file's text
/// as read when the shards were planned, and which shard (I, N). Running it
/// (`axcal study run`, Python `run_shard`) is a pure function of this.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShardSpec {
    pub format: String,
    pub version: u32,
    pub shard: (usize, usize),
    pub base: std::path::PathBuf,
    pub config: StudyConfig,
    #[serde(default)]
    pub robot_text: Option<String>,
    /// One round of an adaptive study ([`plan_round`]): the (grid point,
    /// block) pairs this spec runs. Absent: the blocks of shard I of N.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub blocks: Option<Vec<(usize, usize)>>,
    /// The spec file's text as read ([`parse_shard_spec`]), for the lines
    /// of its errors; None for a spec made in memory.
    #[serde(skip)]
    pub text: Option<String>,
}

/// The N shard specs of a study read from `base` (its `robot_file`'s text
/// is read here, once, and carried by every spec).
pub fn plan_shards(cfg: &StudyConfig, base: &Path, shards: usize) -> Result<Vec<ShardSpec>> {
    if !(1..=crate::limits::MAX_SHARDS).contains(&shards) {
        return Err(Error::Options(format!("--shards {shards}: use 1 to {}", crate::limits::MAX_SHARDS)));
    }
    if cfg.trials == crate::sim::study::Trials::Auto && shards > 1 {
        return Err(Error::Options(format!(
            "--shards {shards}: trials = \"auto\" runs in rounds, each decided by the ones before; plan it as one shard (or give a trial count)"
        )));
    }
    let base = std::path::absolute(base).map_err(|source| Error::Io { path: base.to_path_buf(), source })?;
    let robot_text = match &cfg.robot_file {
        Some(f) => Some(crate::io::read_text_with(&base.join(f), crate::io::MAX_TOML_BYTES, Some(crate::io::MAX_LINE_BYTES))?),
        None => None,
    };
    Ok((0..shards)
        .map(|i| ShardSpec {
            format: SHARD_SPEC_FORMAT.into(),
            version: 1,
            shard: (i, shards),
            base: base.clone(),
            config: cfg.clone(),
            robot_text: robot_text.clone(),
            blocks: None,
            text: None,
        })
        .collect())
}

/// The next round of an adaptive study (`trials = "auto"`) as at most
/// `shards` specs, given every part completed so far (`done`, any order):
/// the blocks [`crate::sim::study::next_round`] names from the completed
/// blocks in block order, dealt round-robin; empty when every grid point
/// has stopped. The decision depends on the completed blocks only, so the
/// study's table does not depend on the executor, the shard count or the
/// order parts arrive in. `spec`: the study's one spec (`plan_shards(.., 1)`).
pub fn plan_round(spec: &ShardSpec, done: &[Partials], shards: usize) -> Result<Vec<ShardSpec>> {
    if !(1..=crate::limits::MAX_SHARDS).contains(&shards) {
        return Err(Error::Options(format!("shards {shards}: use 1 to {}", crate::limits::MAX_SHARDS)));
    }
    if spec.config.trials != crate::sim::study::Trials::Auto {
        return Err(Error::Options("the study has a trial count: its shards are planned once (study plan), not in rounds".into()));
    }
    let (cfg, _) = shard_study(spec, Path::new("<shard spec>"))?;
    let same = |c: &StudyConfig| toml::to_string(c).ok() == toml::to_string(&cfg).ok();
    if let Some(bad) = done.iter().find(|p| p.config.as_ref().is_none_or(|c| !same(c))) {
        return Err(Error::Options(format!("part {}/{} belongs to another study (its configuration differs)", bad.shard.0, bad.shard.1)));
    }
    let all: Vec<_> = done.iter().flat_map(|p| p.blocks.iter().cloned()).collect();
    let work = crate::sim::study::next_round(&cfg, &all)?;
    let n = shards.min(work.len());
    Ok((0..n)
        .map(|i| ShardSpec { shard: (i, n), blocks: Some(work.iter().copied().skip(i).step_by(n).collect()), ..spec.clone() })
        .collect())
}

/// Runs a spec: its blocks of a round ([`plan_round`]), else shard I of N
/// of the study. A pure function of the spec.
pub fn run_spec(spec: &ShardSpec, source: &Path, progress: &(dyn Fn(usize) + Sync)) -> Result<Partials> {
    let (cfg, robot) = shard_study(spec, source)?;
    match &spec.blocks {
        Some(work) => {
            let blocks = crate::sim::study::run_blocks(&cfg, robot.as_ref(), work, progress)?;
            Ok(Partials { config: Some(cfg), shard: spec.shard, blocks })
        }
        None => crate::sim::study::run(&cfg, robot.as_ref(), spec.shard, progress),
    }
}

/// A shard spec file's text (`io::json` layout, final newline).
pub fn shard_spec_json(spec: &ShardSpec) -> Result<String> {
    crate::io::json::to_string(spec).map(|s| s + "\n").map_err(|e| Error::Options(format!("shard spec: {e}")))
}

/// Parses a shard spec (`path` names it in errors) and checks its shard.
pub fn parse_shard_spec(text: &str, path: &Path) -> Result<ShardSpec> {
    let mut spec: ShardSpec = serde_json::from_str(text).map_err(|e| Error::input(path, Some(e.line()), format!("shard spec: {e}")))?;
    spec.text = Some(text.to_string());
    if spec.format != SHARD_SPEC_FORMAT || spec.version != 1 {
        let key = if spec.format != SHARD_SPEC_FORMAT { "format" } else { "version" };
        return Err(Error::input(
            path,
            Some(line_of_key(text, key)),
            format!("not a shard spec: format '{}' version {} (want {SHARD_SPEC_FORMAT} 1)", spec.format, spec.version),
        ));
    }
    let (i, n) = spec.shard;
    if n == 0 || i >= n || n > crate::limits::MAX_SHARDS {
        return Err(Error::input(
            path,
            Some(line_of_key(text, "shard")),
            format!("shard {i}/{n}: need 0 ≤ I < N ≤ {}", crate::limits::MAX_SHARDS),
        ));
    }
    if let Some(b) = &spec.blocks {
        check_round_blocks(&spec.config, b)
            .map_err(|m| Error::input(path, Some(line_of_key(text, "blocks")), format!("shard spec: {m}")))?;
    }
    Ok(spec)
}

/// The blocks of a round spec: an adaptive study's, each once, each within
/// a grid point and under the study's most trials.
fn check_round_blocks(cfg: &StudyConfig, blocks: &[(usize, usize)]) -> std::result::Result<(), String> {
    use crate::sim::study::{Trials, BLOCK, MAX_AUTO_TRIALS};
    if cfg.trials != Trials::Auto {
        return Err("blocks are given for a study with a trial count (only the rounds of trials = \"auto\" list their blocks)".into());
    }
    if blocks.is_empty() {
        return Err("blocks is empty".into());
    }
    let points = cfg.points().len();
    let cap = cfg.max_trials.unwrap_or(MAX_AUTO_TRIALS).div_ceil(BLOCK);
    let mut seen = std::collections::BTreeSet::new();
    for &(g, b) in blocks {
        if g >= points || b >= cap {
            return Err(format!("block [{g}, {b}] is not a block of this study ({points} grid points, at most {cap} blocks each)"));
        }
        if !seen.insert((g, b)) {
            return Err(format!("block [{g}, {b}] is listed twice"));
        }
    }
    Ok(())
}

/// The study of a spec, checked as a study file is: (configuration, robot).
/// The robot comes from the spec's text; a `plan` is read from `base`.
pub fn shard_study(spec: &ShardSpec, source: &Path) -> Result<(StudyConfig, Option<Robot>)> {
    let text = match &spec.text {
        Some(t) => t.clone(),
        None => crate::io::json::to_string(&spec.config).map_err(|e| Error::Options(format!("shard spec: {e}")))?,
    };
    study_robot_with(spec.config.clone(), source, &spec.base, &text, spec.robot_text.as_deref())
}

/// Parses one shard's partials (`partials*.json` as `axcal study` writes it).
/// Every block is checked against the study it names (grid point,
/// estimator and block in range, its trial count the block's, failures at
/// most the trials, one histogram entry per axis and successful trial,
/// every sum finite and not negative, one axis count throughout); errors
/// name the line of the block.
pub fn parse_partials(text: &str, path: &Path) -> Result<Partials> {
    let p: Partials = serde_json::from_str(text).map_err(|e| Error::input(path, Some(e.line()), format!("partials: {e}")))?;
    check_partials(&p, text).map_err(|(line, m)| Error::input(path, Some(line), format!("partials: {m}")))?;
    Ok(p)
}

/// Line of field `field` of block `i` (the (i+1)-th `"trials"` after
/// `"blocks"`: an Agg's first field), else of the block, else of `"blocks"`.
pub fn partials_line(text: &str, i: usize, field: &str) -> usize {
    let Some(start) = text.find("\"blocks\"") else { return 1 };
    let mut at = start;
    for _ in 0..=i {
        match text[at..].find("\"trials\"") {
            Some(o) => at += o + 1,
            None => return line_of_offset(text, start),
        }
    }
    let at = at - 1;
    let f = format!("\"{field}\"");
    let end = text[at + 1..].find("\"trials\"").map_or(text.len(), |o| at + 1 + o);
    let off = text[at..end].find(&f).map_or(at, |o| at + o);
    line_of_offset(text, off)
}

fn check_partials(p: &Partials, text: &str) -> std::result::Result<(), (usize, String)> {
    use crate::sim::study::BLOCK;
    let head = |key: &str| text.find(&format!("\"{key}\"")).map_or(1, |o| line_of_offset(text, o));
    let cfg = p.config.as_ref().ok_or_else(|| (head("config"), "no study configuration (write partials with axcal study)".to_string()))?;
    cfg.check().map_err(|(k, m)| (text.find(&format!("\"{k}\"")).map_or(head("config"), |o| line_of_offset(text, o)), m))?;
    let (si, sn) = p.shard;
    if sn == 0 || si >= sn {
        return Err((head("shard"), format!("shard [{si}, {sn}]: must be [I, N] with 0 <= I < N")));
    }
    let (points, methods) = (cfg.grid_size(), cfg.estimators.len());
    use crate::sim::study::{Trials, MAX_AUTO_TRIALS};
    // an adaptive study's blocks: any up to its most trials, each full
    let nblocks = match cfg.trials {
        Trials::Fixed(n) => n.div_ceil(BLOCK),
        Trials::Auto => cfg.max_trials.unwrap_or(MAX_AUTO_TRIALS).div_ceil(BLOCK),
    };
    let mut axes = None;
    for (i, (g, k, b, a)) in p.blocks.iter().enumerate() {
        let at = |field: &str, m: String| (partials_line(text, i, field), format!("block {i}: {m}"));
        if *g >= points || *k >= methods || *b >= nblocks {
            return Err(at(
                "trials",
                format!(
                    "[{g}, {k}, {b}] is not a block of this study (grid points 0..{points}, estimators 0..{methods}, blocks 0..{nblocks})"
                ),
            ));
        }
        let want = match cfg.trials {
            Trials::Fixed(n) => BLOCK.min(n - b * BLOCK),
            Trials::Auto => BLOCK,
        };
        if a.trials != want {
            return Err(at("trials", format!("trials {}: block {b} of a study of {} trials holds {want}", a.trials, cfg.trials)));
        }
        if a.failures > a.trials {
            return Err(at("failures", format!("failures {} exceed the block's {} trials", a.failures, a.trials)));
        }
        let n = a.dir2.len();
        if n == 0 || n > crate::limits::MAX_JOINTS {
            return Err(at("dir2", format!("{n} axes: a robot has 1 to {} joints", crate::limits::MAX_JOINTS)));
        }
        if *axes.get_or_insert(n) != n {
            return Err(at("dir2", format!("{n} axes, other blocks {}", axes.unwrap_or(n))));
        }
        for (field, len) in
            [("pos2", a.pos2.len()), ("bdir2", a.bdir2.len()), ("bpos2", a.bpos2.len()), ("hdir", a.hdir.len()), ("hpos", a.hpos.len())]
        {
            if len != n {
                return Err(at(field, format!("{field} has {len} entries for {n} axes")));
            }
        }
        let sums = [("dir2", &a.dir2), ("pos2", &a.pos2), ("bdir2", &a.bdir2), ("bpos2", &a.bpos2)];
        let max = crate::limits::MAX_PARTIAL_SUM;
        for (field, v) in sums {
            if let Some(x) = v.iter().find(|x| !(x.is_finite() && (0.0..=max).contains(*x))) {
                return Err(at(
                    field,
                    format!(
                        "{field} holds {}: sums of squares are finite, not negative and at most {}",
                        crate::limits::show(*x),
                        crate::limits::show(max)
                    ),
                ));
            }
        }
        for (field, x) in [("target2", a.target2), ("val2", a.val2), ("model_val2", a.model_val2), ("seconds", a.seconds)] {
            if !(x.is_finite() && (0.0..=max).contains(&x)) {
                return Err(at(
                    field,
                    format!("{field} is {}: must be finite, not negative and at most {}", crate::limits::show(x), crate::limits::show(max)),
                ));
            }
        }
        let ok = (a.trials - a.failures) as u64;
        for (field, h) in [("hdir", &a.hdir), ("hpos", &a.hpos)] {
            for (j, m) in h.iter().enumerate() {
                let count = m.values().try_fold(0u64, |acc, c| acc.checked_add(*c));
                if count != Some(ok) {
                    return Err(at(
                        field,
                        format!(
                            "{field}[{j}] counts {} errors for {ok} successful trials",
                            count.map_or("too many".into(), |c| c.to_string())
                        ),
                    ));
                }
                if let Some(bin) = m.keys().find(|b| **b > crate::sim::study::MAX_BIN) {
                    return Err(at(
                        field,
                        format!("{field}[{j}] has bin {bin}: the histogram's bins end at {}", crate::sim::study::MAX_BIN),
                    ));
                }
            }
        }
    }
    Ok(())
}

/// The partials as `axcal study` writes them (`io::json` layout, final newline).
pub fn partials_json(parts: &Partials) -> Result<String> {
    crate::io::json::to_string(parts).map(|s| s + "\n").map_err(|e| Error::Options(format!("partials: {e}")))
}

/// A study's table: the folded sums per grid point and estimator.
pub struct StudyTable {
    pub config: StudyConfig,
    pub aggs: Vec<Vec<Agg>>,
    pub n_axes: usize,
}

impl StudyTable {
    /// `study.csv`.
    pub fn csv(&self) -> String {
        to_csv(&self.config, &self.aggs, self.n_axes)
    }
    /// `study.md`.
    pub fn markdown(&self) -> String {
        to_markdown(&self.config, &self.aggs, self.n_axes)
    }
}

/// Merges the partials of one study (one unsharded run, or every shard in
/// any order) into its table; refuses shards of different studies and
/// missing or repeated blocks. The same bits as one unsharded run.
pub fn merge_partials(parts: &[Partials]) -> Result<StudyTable> {
    let cfg = parts.first().and_then(|p| p.config.clone()).ok_or_else(|| Error::Options("no partials to merge".into()))?;
    let same = |c: &StudyConfig| toml::to_string(c).ok() == toml::to_string(&cfg).ok();
    if let Some(bad) = parts.iter().find(|p| p.config.as_ref().is_none_or(|c| !same(c))) {
        return Err(Error::Options(format!("shard {}/{} belongs to another study (its configuration differs)", bad.shard.0, bad.shard.1)));
    }
    let aggs = merge(&cfg, parts)?;
    let n_axes = aggs.iter().flatten().map(|a| a.dir2.len()).max().unwrap_or(0);
    Ok(StudyTable { config: cfg, aggs, n_axes })
}
