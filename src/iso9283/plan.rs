//! `axcal iso9283 plan`: the test cube (edges parallel to the base frame),
//! its measuring plane on a diagonal, the five poses P1..P5, and the joint
//! values that reach them under the nominal model and, given a result,
//! under the calibrated one (docs/iso9283.md §2). The inverse kinematics is
//! the compensation's ([`crate::calib::nominal_ik`], [`crate::calib::compensate_row`]).

use crate::calib::compensate_pose::{compensate_pose, nominal_pose_ik, nominal_tool_pose, pose, pose_error, PoseModel, PoseSetup, Tool};
use crate::calib::{compensate_row, fit_limits, nominal_ik_within, Model, Registration, Robot, RowStatus};
use crate::error::{Error, Result};
use crate::geom::{Motion, Vec3};
use nalgebra::Point3;

pub use super::test_file::test_file;

/// Where P2..P5 sit: this fraction of the diagonal from its corner (the standard's 10 %).
pub const CORNER_FRACTION: f64 = 0.1;

/// A planned position counts as reached when the nominal IK's residual is within this (mm): a thousandth of a micrometre, far below any tracker.
pub const REACH_MM: f64 = 1e-6;

/// LM iterations a stage of the plan's nominal IK (compensate's 200,
/// `tol::IK_MAX_ITERATIONS`, let a position out of reach crawl 2 x 200
/// iterations from each of three seeds, most of `--cube auto`'s time); a
/// reachable one from P1's solution or the seeds converges in far fewer.
pub const PLAN_IK_ITERATIONS: usize = 40;

/// Relative precision of the largest edge found by bisection (`--cube auto`).
pub const EDGE_REL: f64 = 1e-3;

/// `--cube auto` without a centre: joint configurations sampled within the
/// limits (seeded) whose TCP positions are tried as centres, besides the TCP at home.
pub const CENTRE_CANDIDATES: usize = 48;

/// The centre's pattern search stops below this step, as a fraction of the edge.
pub const CENTRE_STEP_REL: f64 = 0.005;

/// Calibrated IK: a solve counts as reached within this (mm; the solve runs
/// to convergence, [`crate::calib::solve_ik`]).
pub const CALIBRATED_TOL_MM: f64 = 1e-3;

/// Calibrated IK: the position Jacobian's smallest singular value (mm/rad) below which a pose is near a singularity.
pub const SINGULAR_MM_PER_RAD: f64 = 10.0;

/// With `--orientation`, a planned pose counts as reached when the nominal
/// pose IK leaves at most this rotation (rad) besides [`REACH_MM`]: a
/// nanoradian, far below any 6-DoF probe.
pub const REACH_RAD: f64 = 1e-9;

/// With `--orientation` and a result, the calibrated pose IK counts as
/// reached within this rotation (rad; with [`CALIBRATED_TOL_MM`]).
pub const CALIBRATED_TOL_RAD: f64 = 1e-6;

/// The test cube: centre and edge length (base frame, mm).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cube {
    pub centre: Vec3,
    pub edge: f64,
}

impl Cube {
    /// The eight corners c + (L/2)(±1, ±1, ±1).
    pub fn corners(&self) -> [Vec3; 8] {
        let h = self.edge / 2.0;
        let mut out = [Vec3::zeros(); 8];
        for (k, o) in out.iter_mut().enumerate() {
            let s = |b: usize| if k >> b & 1 == 1 { 1.0 } else { -1.0 };
            *o = self.centre + h * Vec3::new(s(0), s(1), s(2));
        }
        out
    }

    /// The measuring plane: the diagonal plane holding the edge y = z = −L/2
    /// and the opposite edge y = z = +L/2, its corners in order around it:
    /// (−,−,−), (+,−,−), (+,+,+), (−,+,+) (times L/2, from the centre).
    pub fn plane(&self) -> [Vec3; 4] {
        let h = self.edge / 2.0;
        [(-1.0, -1.0, -1.0), (1.0, -1.0, -1.0), (1.0, 1.0, 1.0), (-1.0, 1.0, 1.0)].map(|(x, y, z)| self.centre + h * Vec3::new(x, y, z))
    }

    /// P1 at the centre; P2..P5 on the plane's diagonals, [`CORNER_FRACTION`]
    /// of the diagonal from the plane's corners in [`Cube::plane`]'s order.
    pub fn poses(&self) -> [Vec3; 5] {
        let p = self.plane();
        let f = 1.0 - 2.0 * CORNER_FRACTION;
        [
            self.centre,
            self.centre + f * (p[0] - self.centre),
            self.centre + f * (p[1] - self.centre),
            self.centre + f * (p[2] - self.centre),
            self.centre + f * (p[3] - self.centre),
        ]
    }
}

/// How the cube is chosen.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CubeSpec {
    Edge(f64),
    Auto,
}

/// What to plan.
#[derive(Clone, Debug)]
pub struct PlanOptions {
    pub cube: CubeSpec,
    /// Cube centre (base frame, mm); default: the TCP at home.
    pub centre: Option<Vec3>,
    pub cycles: usize,
    /// The target that is the TCP (default: the first).
    pub tcp: Option<String>,
    /// `--orientation`: the commanded orientation of the test poses (None:
    /// position only, the IK keeps the orientation near home's).
    pub orientation: Option<PoseOrientation>,
}

/// The commanded orientation of every test pose (`--orientation rx,ry,rz
/// [--tool NAME]`, docs/iso9283.md §2): the tool frame (a `[[tool]]`, or by
/// default the TCP target's point with the flange's axes) whose origin is
/// put at P1..P5, and its rotation in the base frame, the same at every pose.
#[derive(Clone, Debug)]
pub struct PoseOrientation {
    /// The tool (None: the TCP target's flange position, the flange's axes).
    pub tool: Option<Tool>,
    pub rotation: nalgebra::UnitQuaternion<f64>,
}

/// One planned pose.
#[derive(Clone, Debug)]
pub struct PlannedPose {
    /// Commanded TCP position, base frame (mm).
    pub position: Vec3,
    /// Joint values under the nominal model (physical, rad / mm).
    pub q_nominal: Vec<f64>,
    /// Joint values under the calibrated model, the filtered target (base
    /// frame) a nominal controller is sent, the position error left (mm).
    pub calibrated: Option<(Vec<f64>, Vec3, f64)>,
    /// With `--orientation`: the tool's rotation error left by the nominal
    /// IK and, with a result, by the calibrated one (rad).
    pub orientation_residual: Option<(f64, Option<f64>)>,
    /// Which targets the tracker sees (None: the robot file has no cell to check).
    pub visible: Option<Vec<bool>>,
}

/// A plan.
#[derive(Clone, Debug)]
pub struct Plan {
    pub cube: Cube,
    pub tcp: usize,
    /// Target names and their flange positions (mm).
    pub targets: Vec<(String, Vec3)>,
    pub poses: Vec<PlannedPose>,
    pub cycles: usize,
    /// Which checks were made ("limits", "tracker range and SMR cones").
    pub checks: Vec<String>,
    /// Checks not made, each with its reason (the CLI prints them as warnings).
    pub not_checked: Vec<String>,
    /// The registration the test file's x, y, z are predicted in (None: base frame).
    pub in_tracker_frame: bool,
    /// With `--orientation`: the tool used and the commanded rotation.
    pub orientation: Option<(Tool, nalgebra::UnitQuaternion<f64>)>,
}

/// Sum of |a| + |d| of the nominal rows: no point of the chain is farther from the base.
fn reach_bound(robot: &Robot, targets: &[(String, Vec3)]) -> f64 {
    let dh = robot.nominal.as_ref().map_or(0.0, |rows| rows.iter().map(|r| r.a.abs() + r.d.abs()).sum::<f64>());
    dh + targets.iter().map(|t| t.1.norm()).fold(0.0, f64::max)
}

/// A bound on how far the TCP of an all-revolute chain gets from a point
/// of the first axis (base frame): with `o_i` a point of axis `i` (each the
/// foot of the one before on the next axis), joint `i` turns everything
/// after it rigidly about `o_i`, so `|p - o_1| <= sum |o_(i+1) - o_i| +
/// |t - o_n|` for the TCP `t` at zero reading, whatever the joint values.
/// None with a prismatic joint (its travel has no bound here). Returns
/// (`o_1`, the bound).
fn reach_sphere(reg: &Registration, tcp: usize) -> Option<(Vec3, f64)> {
    let joints = &reg.chain_base.joints;
    if joints.is_empty() || joints.iter().any(|j| j.kind != crate::kin::JointKind::Revolute) {
        return None;
    }
    let t = (reg.flange_zero * Point3::from(reg.targets_flange.get(tcp).copied().flatten()?)).coords;
    let first = joints[0].line.point;
    let (mut o, mut bound) = (first, 0.0);
    for j in &joints[1..] {
        let next = j.line.foot(&o);
        bound += (next - o).norm();
        o = next;
    }
    bound += (t - o).norm();
    bound.is_finite().then_some((first, bound))
}

struct Solver<'a> {
    robot: &'a Robot,
    reg: Registration,
    tcp: usize,
    setup: Option<crate::plan::Setup>,
    /// The tool and its commanded rotation (base frame), with `--orientation`.
    orientation: Option<(Tool, nalgebra::UnitQuaternion<f64>)>,
    /// [`reach_sphere`] (without `--orientation`): a position outside it is
    /// unreachable without an IK solve (which crawls its 2 x 200 iterations
    /// from every seed before it gives up on a position out of reach).
    sphere: Option<(Vec3, f64)>,
    /// The point of the last cube [`Solver::feasible`] refused, tried first
    /// in the next (the cubes of a bisection fail at the same corner).
    last_refused: std::cell::Cell<usize>,
}

impl Solver<'_> {
    /// Nominal joint values that put the TCP at `p` (base frame), within limits and visibility; None when unreachable.
    fn solve(&self, p: &Vec3, seeds: &[&[f64]]) -> Option<Vec<f64>> {
        if let Some((o, r)) = self.sphere {
            if (p - o).norm() > r + REACH_MM {
                return None;
            }
        }
        let goal = (self.reg.tracker_from_base * Point3::from(*p)).coords;
        for s in seeds {
            let mut q = match &self.orientation {
                Some((tool, r)) => {
                    let goal = pose(*p, *r);
                    let Some(ik) = nominal_pose_ik(&self.reg, tool, &goal, s) else { continue };
                    if !ik.q.iter().all(|v| v.is_finite()) {
                        continue;
                    }
                    let (dp, dr) = pose_error(&nominal_tool_pose(&self.reg, tool, &ik.q), &goal);
                    if !(dp <= REACH_MM && dr <= REACH_RAD) {
                        continue;
                    }
                    ik.q
                }
                None => {
                    let Some(q) = nominal_ik_within(&self.reg, self.tcp, p, s, PLAN_IK_ITERATIONS) else { continue };
                    let Some(at) = self.reg.predict(&q, self.tcp) else { continue };
                    if !q.iter().all(|v| v.is_finite()) || (at - goal).norm() > REACH_MM {
                        continue;
                    }
                    q
                }
            };
            if !fit_limits(&mut q, &self.robot.joints, &self.robot.limits) {
                continue;
            }
            if let Some(s) = &self.setup {
                if !s.visible(&q).iter().all(|v| *v) {
                    continue;
                }
            }
            return Some(q);
        }
        None
    }

    /// The largest edge about `centre` above `floor` (bisection to
    /// [`EDGE_REL`] below `hi`), with the poses' joint values; None when no
    /// edge above `floor` (by [`EDGE_REL`]) is feasible.
    fn largest_about(&self, centre: &Vec3, seed: &[&[f64]], floor: f64, hi: f64) -> Option<(f64, Vec<Vec<f64>>)> {
        let (mut lo, mut hi) = (floor, hi);
        let mut best = None;
        if floor > 0.0 {
            let l = floor * (1.0 + EDGE_REL);
            if l >= hi {
                return None;
            }
            best = Some((l, self.feasible(&Cube { centre: *centre, edge: l }, seed)?));
            lo = l;
        }
        while hi - lo > EDGE_REL * hi.max(1.0) {
            let mid = 0.5 * (lo + hi);
            match self.feasible(&Cube { centre: *centre, edge: mid }, seed) {
                Some(q) => {
                    lo = mid;
                    best = Some((mid, q));
                }
                None => hi = mid,
            }
        }
        best
    }

    /// The largest cube over centres in the reachable workspace: the TCP at
    /// home and at [`CENTRE_CANDIDATES`] configurations sampled within the
    /// limits (seeded), each the centre of the largest cube about it; then a
    /// pattern search on the best centre along the three axes and the four
    /// space diagonals (both senses), the step halved from a quarter of the
    /// edge to [`CENTRE_STEP_REL`] of it. Returns the centre, edge, joint
    /// values and how many centres were tried.
    fn search(&self, home: &[f64], home_centre: Vec3, hi: f64) -> Option<(Vec3, f64, Vec<Vec<f64>>, usize)> {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(9283);
        let inv = self.reg.tracker_from_base.inverse();
        let mut cands = vec![(home_centre, home.to_vec())];
        for _ in 0..CENTRE_CANDIDATES {
            let q: Vec<f64> = (0..self.robot.joints.len())
                .map(|j| match (self.robot.limit(j), self.robot.joints[j]) {
                    (Some(l), _) => rng.random_range(l.min..=l.max),
                    (None, crate::kin::JointKind::Revolute) => rng.random_range(-std::f64::consts::PI..=std::f64::consts::PI),
                    (None, crate::kin::JointKind::Prismatic) => home[j],
                })
                .collect();
            if let Some(p) = self.reg.predict(&q, self.tcp) {
                cands.push(((inv * Point3::from(p)).coords, q));
            }
        }
        let mut tried = 0;
        let mut best: Option<(Vec3, f64, Vec<Vec<f64>>)> = None;
        for (c, q) in &cands {
            tried += 1;
            let floor = best.as_ref().map_or(0.0, |b| b.1);
            if let Some((l, qs)) = self.largest_about(c, &[q, home], floor, hi) {
                best = Some((*c, l, qs));
            }
        }
        let (mut c, mut l, mut qs) = best?;
        let dirs: Vec<Vec3> =
            [(1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0), (1.0, 1.0, 1.0), (1.0, -1.0, 1.0), (1.0, 1.0, -1.0), (-1.0, 1.0, 1.0)]
                .iter()
                .flat_map(|&(x, y, z)| {
                    let d = Vec3::new(x, y, z).normalize();
                    [d, -d]
                })
                .collect();
        let mut step = 0.25 * l;
        while step > CENTRE_STEP_REL * l {
            let mut moved = false;
            for d in &dirs {
                let c2 = c + d * step;
                tried += 1;
                if let Some((l2, q2)) = self.largest_about(&c2, &[home, &qs[0]], l, hi) {
                    (c, l, qs, moved) = (c2, l2, q2, true);
                    break;
                }
            }
            if !moved {
                step *= 0.5;
            }
        }
        Some((c, l, qs, tried))
    }

    /// Every corner and pose of the cube reached: the poses' joint values.
    /// `seeds`: the IK's starts for P1 (in order); the other poses start from P1's solution, then the seeds.
    fn feasible(&self, cube: &Cube, seeds: &[&[f64]]) -> Option<Vec<Vec<f64>>> {
        let poses = cube.poses();
        let q1 = self.solve(&poses[0], seeds)?;
        let mut rest: Vec<&[f64]> = vec![&q1];
        rest.extend_from_slice(seeds);
        // P2..P5 and the corners: each solved from P1's solution and the
        // seeds alone, so the order they are tried in changes no answer;
        // the one that refused the last cube goes first.
        let points: Vec<Vec3> = poses[1..].iter().copied().chain(cube.corners()).collect();
        let first = self.last_refused.get().min(points.len() - 1);
        let order = std::iter::once(first).chain((0..points.len()).filter(|&i| i != first));
        let mut solved: Vec<Option<Vec<f64>>> = vec![None; 4];
        for i in order {
            match self.solve(&points[i], &rest) {
                Some(q) if i < 4 => solved[i] = Some(q),
                Some(_) => {}
                None => {
                    self.last_refused.set(i);
                    return None;
                }
            }
        }
        let mut out = vec![q1.clone()];
        out.extend(solved.into_iter().map(|q| q.expect("P2..P5 solved")));
        Some(out)
    }
}

/// Plans an ISO 9283 test. `calibrated`: the result's model and its
/// registration (the base frame in the tracker frame, the flange targets).
pub fn plan(robot: &Robot, robot_path: &std::path::Path, calibrated: Option<(&Model, &Registration)>, o: &PlanOptions) -> Result<Plan> {
    if robot.nominal.is_none() {
        return Err(Error::input(robot_path, None, "iso9283 plan needs the nominal model: [[nominal]] DH rows"));
    }
    if o.cycles < 2 {
        return Err(Error::Options(format!("--cycles {}: repeatability needs at least 2 (the standard's 30)", o.cycles)));
    }
    if o.cycles > crate::limits::MAX_ISO_CYCLES {
        return Err(Error::Options(format!(
            "--cycles {}: at most {} (five poses a cycle, the most poses simulate takes; the standard's 30)",
            o.cycles,
            crate::limits::MAX_ISO_CYCLES
        )));
    }
    let targets: Vec<(String, Vec3)> = match calibrated {
        Some((_, reg)) => reg.names.iter().zip(&reg.targets_flange).filter_map(|(n, t)| Some((n.clone(), (*t)?))).collect(),
        None if !robot.cell.targets.is_empty() => robot.cell.targets.iter().map(|t| (t.name.clone(), t.position)).collect(),
        None => vec![("TCP".to_string(), Vec3::zeros())],
    };
    if targets.is_empty() {
        return Err(Error::Options("the result's registration places no target on the flange".into()));
    }
    let tcp = match &o.tcp {
        Some(n) => targets.iter().position(|t| &t.0 == n).ok_or_else(|| {
            Error::Options(format!(
                "--tcp '{}' is not a target ({})",
                crate::error::cut(n, 40),
                targets.iter().map(|t| t.0.as_str()).collect::<Vec<_>>().join(", ")
            ))
        })?,
        None => 0,
    };
    let reg = match calibrated {
        Some((_, r)) => r.clone(),
        None => Registration::from_parts(
            robot,
            Motion::identity(),
            targets.iter().map(|t| t.0.clone()).collect(),
            targets.iter().map(|t| Some(t.1)).collect(),
            0.0,
        )?,
    };
    let (setup, not_checked) = cell_setup(robot, robot_path)?;
    let mut checks = vec!["reach (nominal IK)".to_string()];
    if robot.limits.iter().any(|l| l.is_some()) {
        checks.push("[[limits]]".into());
    }
    if setup.is_some() {
        checks.push("tracker range and SMR cones ([tracker] position_in_base, max_range, [[target]])".into());
    }
    let orientation = o.orientation.as_ref().map(|po| {
        let tool = po.tool.clone().unwrap_or_else(|| Tool {
            name: format!("{} (the flange's axes)", targets[tcp].0),
            frame: Motion::from_parts(nalgebra::Translation3::from(targets[tcp].1), nalgebra::UnitQuaternion::identity()),
        });
        (tool, po.rotation)
    });
    if orientation.is_some() {
        checks.push("the commanded orientation (nominal pose IK)".into());
    }
    let sphere = if orientation.is_none() { reach_sphere(&reg, tcp) } else { None };
    let solver = Solver { robot, reg, tcp, setup, orientation, sphere, last_refused: std::cell::Cell::new(0) };
    let home = robot.home_q.clone();
    let centre = match o.centre {
        Some(c) => c,
        None => {
            let p =
                solver.reg.predict(&home, tcp).ok_or_else(|| Error::Degenerate("the nominal model cannot place the TCP at home".into()))?;
            (solver.reg.tracker_from_base.inverse() * Point3::from(p)).coords
        }
    };
    let (cube, qs) = match o.cube {
        CubeSpec::Edge(l) => {
            let cube = Cube { centre, edge: l };
            let qs = solver.feasible(&cube, &[&home]).ok_or_else(|| {
                Error::Options(format!("the cube of edge {l:.1} mm about ({:.1}, {:.1}, {:.1}) is not reachable (corners and poses, within limits and seen): try --cube auto", centre.x, centre.y, centre.z))
            })?;
            (cube, qs)
        }
        CubeSpec::Auto if o.centre.is_some() => {
            let (l, qs) = solver.largest_about(&centre, &[&home], 0.0, 2.0 * reach_bound(robot, &targets)).ok_or_else(|| {
                Error::Options("no test cube is reachable about the centre (within limits and seen): give another --centre".into())
            })?;
            (Cube { centre, edge: l }, qs)
        }
        CubeSpec::Auto => {
            let (c, l, qs, tried) = solver.search(&home, centre, 2.0 * reach_bound(robot, &targets)).ok_or_else(|| {
                Error::Options(
                    "no test cube is reachable in the workspace (none about the TCP at home nor about any sampled configuration, within limits and seen): give --centre and --cube".into(),
                )
            })?;
            checks.push(format!("largest cube over {tried} centres (sampled configurations and a pattern search)"));
            (Cube { centre: c, edge: l }, qs)
        }
    };
    let pose_model = match (calibrated, &solver.orientation) {
        (Some((m, r)), Some(_)) => {
            let rows = robot.nominal.as_ref().expect("checked");
            Some(PoseModel::new(m, r, rows, crate::tol::PARALLEL_AXES_DEG)?)
        }
        _ => None,
    };
    let mut poses = Vec::new();
    for (p, q) in cube.poses().iter().zip(qs) {
        let mut orientation_residual = solver.orientation.as_ref().map(|(tool, r)| {
            let (_, dr) = pose_error(&nominal_tool_pose(&solver.reg, tool, &q), &pose(*p, *r));
            (dr, None)
        });
        let calibrated = match calibrated {
            Some((_, r)) if solver.orientation.is_some() => {
                let (tool, rot) = solver.orientation.as_ref().expect("checked");
                let setup = PoseSetup {
                    model: pose_model.as_ref().expect("made with the orientation"),
                    reg: r,
                    robot,
                    tol_mm: CALIBRATED_TOL_MM,
                    tol_rad: CALIBRATED_TOL_RAD,
                    singular: SINGULAR_MM_PER_RAD,
                };
                let row = compensate_pose(&setup, tool, &pose(*p, *rot), Some(&q), (&[], None));
                match (row.status, row.q, row.filtered, row.residual) {
                    (RowStatus::Ok | RowStatus::NearSingularity, Some(qc), Some(f), Some((dp, dr))) => {
                        if let Some(o) = orientation_residual.as_mut() {
                            o.1 = Some(dr);
                        }
                        Some((qc, f.translation.vector, dp))
                    }
                    (s, ..) => {
                        return Err(Error::Options(format!(
                            "the calibrated model does not reach pose ({:.1}, {:.1}, {:.1}) with the commanded orientation: {}",
                            p.x,
                            p.y,
                            p.z,
                            s.name()
                        )))
                    }
                }
            }
            Some((m, r)) => {
                let row = compensate_row(m, r, robot, tcp, &targets[tcp].0, p, Some(&q), CALIBRATED_TOL_MM, SINGULAR_MM_PER_RAD);
                match (row.status, row.solution) {
                    (RowStatus::Ok | RowStatus::NearSingularity, Some(c)) => Some((c.q, c.filtered, c.residual)),
                    (s, _) => {
                        return Err(Error::Options(format!(
                            "the calibrated model does not reach pose ({:.1}, {:.1}, {:.1}): {}",
                            p.x,
                            p.y,
                            p.z,
                            s.name()
                        )))
                    }
                }
            }
            None => None,
        };
        let visible = solver.setup.as_ref().map(|s| s.visible(calibrated.as_ref().map_or(&q, |c| &c.0)));
        poses.push(PlannedPose { position: *p, q_nominal: q, calibrated, visible, orientation_residual });
    }
    let orientation = solver.orientation.clone();
    Ok(Plan { cube, tcp, targets, poses, cycles: o.cycles, checks, not_checked, in_tracker_frame: calibrated.is_some(), orientation })
}

/// The cell to check visibility in: plan's [`crate::plan::Setup`] when the
/// robot file places the tracker (`[tracker] position_in_base`); a robot
/// file that places it but lacks what the check needs is refused with
/// Setup's reason; one that does not place it gets no check, said in the
/// second value (printed as a warning, written in the test file's header).
fn cell_setup(robot: &Robot, robot_path: &std::path::Path) -> Result<(Option<crate::plan::Setup>, Vec<String>)> {
    if robot.cell.tracker_in_base.is_none() {
        return Ok((
            None,
            vec!["the tracker's range and the SMR cones: the robot file does not place the tracker ([tracker] position_in_base = [x, y, z], with [[target]] normals and cones)".into()],
        ));
    }
    match crate::plan::Setup::new(robot, robot_path) {
        Ok(s) => Ok((Some(s), Vec::new())),
        Err(e) => {
            let why = match &e {
                Error::Input { msg, .. } => msg.clone(),
                other => other.to_string(),
            };
            Err(Error::input(
                robot_path,
                None,
                format!("the robot file places the tracker ([tracker] position_in_base), so iso9283 plan checks its range and the SMR cones, but {why}"),
            ))
        }
    }
}
