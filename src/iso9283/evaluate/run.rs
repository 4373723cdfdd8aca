//! An ISO run read from a measurement file: the attained positions grouped
//! by commanded pose (`P<i>`) and cycle (`c<j>`), and the commanded joint values.

use crate::calib::{Dataset, Robot};
use crate::error::{Error, Result};
use crate::geom::{Mat3, Vec3};

/// A pose id of an ISO run, `P<i>-c<j>` (i, j ≥ 1; case-insensitive).
pub fn parse_pose_id(id: &str) -> Option<(usize, usize)> {
    let s = id.trim();
    let s = s.strip_prefix('P').or_else(|| s.strip_prefix('p'))?;
    let (i, j) = s.split_once('-')?;
    let j = j.strip_prefix('c').or_else(|| j.strip_prefix('C'))?;
    let ok = |t: &str| !t.is_empty() && t.bytes().all(|b| b.is_ascii_digit());
    if !ok(i) || !ok(j) {
        return None;
    }
    let (i, j) = (i.parse().ok()?, j.parse().ok()?);
    (i >= 1 && j >= 1).then_some((i, j))
}

/// The pose id of commanded pose `i`, cycle `j`: `P1-c01`.
pub fn pose_id(i: usize, j: usize) -> String {
    format!("P{i}-c{j:02}")
}

/// One attained position: cycle, position (tracker frame, mm), its
/// measurement covariance when the tracker noise is known (mm²), its order.
#[derive(Clone, Debug)]
pub struct Attained {
    pub cycle: usize,
    pub pos: Vec3,
    pub cov: Option<Mat3>,
    pub order: f64,
    pub line: usize,
}

/// An ISO run: per commanded pose (1-based, index i − 1) and target, the attained positions, by cycle.
#[derive(Clone, Debug)]
pub struct Run {
    pub targets: Vec<String>,
    /// `poses[i][t]`: attained positions of target t at pose P(i+1), cycles ascending.
    pub poses: Vec<Vec<Vec<Attained>>>,
    /// Commanded joint values of each pose (physical, rad / mm).
    pub commanded_q: Vec<Vec<f64>>,
    /// 1-based line of each pose's first row.
    pub lines: Vec<usize>,
}

/// Groups a dataset of an ISO run by pose and cycle. Commanded joint values:
/// `commanded` (per pose number, from the plan's file) or else the mean of
/// the readings over the pose's cycles. Every pose id must be `P<i>-c<j>`,
/// poses 1..=m all present, each with at least two cycles.
pub fn group(ds: &Dataset, robot: &Robot, commanded: Option<&[Vec<f64>]>) -> Result<Run> {
    let mut m = 0;
    let mut ids = Vec::with_capacity(ds.poses.len());
    for p in &ds.poses {
        let (i, j) = parse_pose_id(&p.id).ok_or_else(|| {
            Error::input(
                &ds.source,
                Some(p.line),
                format!("pose id '{}' is not of the ISO form P<i>-c<j> (e.g. P1-c01)", crate::error::cut(&p.id, 40)),
            )
        })?;
        // the run's table is poses × targets: bounded before it is made
        let (mp, mc) = (crate::limits::MAX_ISO_POSES, crate::limits::MAX_ISO_CYCLES);
        if i > mp || j > mc {
            return Err(Error::input(
                &ds.source,
                Some(p.line),
                format!("pose id '{}': an ISO run has poses P1..P{mp} and cycles c1..c{mc}", crate::error::cut(&p.id, 40)),
            ));
        }
        m = m.max(i);
        ids.push((i, j));
    }
    if m == 0 {
        return Err(Error::input(&ds.source, Some(ds.header_line.max(1)), "no poses"));
    }
    let nt = ds.targets.len();
    let mut poses: Vec<Vec<Vec<Attained>>> = vec![vec![Vec::new(); nt]; m];
    let mut lines = vec![0usize; m];
    let mut seen = vec![false; m];
    let mut qsum: Vec<Option<(Vec<f64>, usize)>> = vec![None; m];
    for (k, (p, &(i, j))) in ds.poses.iter().zip(&ids).enumerate() {
        if !seen[i - 1] {
            seen[i - 1] = true;
            lines[i - 1] = p.line;
        }
        if let Some(q) = &p.q {
            let e = qsum[i - 1].get_or_insert_with(|| (vec![0.0; q.len()], 0));
            for (a, b) in e.0.iter_mut().zip(q) {
                *a += b;
            }
            e.1 += 1;
        }
        for (t, pt) in p.points.iter().enumerate() {
            let Some(pt) = pt else { continue };
            let cov = match (pt.sigma, robot.tracker) {
                (Some(s), _) => Some(Mat3::identity() * s * s),
                (None, Some(tr)) => Some(tr.covariance(&pt.pos)),
                _ => None,
            };
            poses[i - 1][t].push(Attained { cycle: j, pos: pt.pos, cov, order: p.time.unwrap_or(k as f64), line: pt.line });
        }
    }
    for (i, per) in poses.iter_mut().enumerate() {
        if !seen[i] {
            return Err(Error::input(&ds.source, None, format!("pose P{} is missing (poses P1..P{m} are expected)", i + 1)));
        }
        for (t, a) in per.iter_mut().enumerate() {
            a.sort_by_key(|x| x.cycle);
            if a.len() == 1 {
                return Err(Error::input(
                    &ds.source,
                    Some(a[0].line),
                    format!("pose P{} target {} has one cycle: repeatability needs at least two", i + 1, ds.targets[t]),
                ));
            }
        }
        if per.iter().all(|a| a.is_empty()) {
            return Err(Error::input(&ds.source, Some(lines[i]), format!("pose P{} has no measured point", i + 1)));
        }
    }
    let commanded_q = match commanded {
        Some(c) => {
            if c.len() < m {
                return Err(Error::Options(format!("the commanded file gives {} poses, the measurements have P1..P{m}", c.len())));
            }
            c[..m].to_vec()
        }
        None => qsum
            .iter()
            .enumerate()
            .map(|(i, e)| {
                let (s, n) = e.as_ref().ok_or_else(|| {
                    Error::input(
                        &ds.source,
                        Some(lines[i]),
                        format!("pose P{} has no joint readings: give --commanded with the planned test file", i + 1),
                    )
                })?;
                Ok(s.iter().map(|v| v / *n as f64).collect())
            })
            .collect::<Result<Vec<_>>>()?,
    };
    Ok(Run { targets: ds.targets.clone(), poses, commanded_q, lines })
}

/// The commanded joint values per pose number from a planned test file
/// (`iso9283 plan`'s output, read as a measurement file): each pose's first cycle.
pub fn commanded_from_plan(ds: &Dataset) -> Result<Vec<Vec<f64>>> {
    let mut out: Vec<Option<Vec<f64>>> = Vec::new();
    for p in &ds.poses {
        let (i, _) = parse_pose_id(&p.id).ok_or_else(|| {
            Error::input(&ds.source, Some(p.line), format!("pose id '{}' is not of the ISO form P<i>-c<j>", crate::error::cut(&p.id, 40)))
        })?;
        let q = p.q.as_ref().ok_or_else(|| Error::input(&ds.source, Some(p.line), "the planned test file has no joint values (q1..qN)"))?;
        if out.len() < i {
            out.resize(i, None);
        }
        out[i - 1].get_or_insert_with(|| q.clone());
    }
    out.into_iter()
        .enumerate()
        .map(|(i, q)| q.ok_or_else(|| Error::input(&ds.source, None, format!("the planned test file has no pose P{}", i + 1))))
        .collect()
}
