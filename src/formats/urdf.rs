//! URDF out (`axcal convert --to urdf`, `--update NOMINAL.urdf`) and a
//! nominal model in (a user's URDF as the nominal kinematics).
//!
//! **Zero.** URDF joint value = the controller's physical joint value
//! (its reading after `[[coupling]]`): the result's axes, given at the
//! reference configuration (`reference_q`), are first moved to where every
//! joint value is zero ([`at_zero_reading`]). Without readings the reference
//! is home and its controller values are the robot file's `home_q`; with
//! readings it is already the zero.
//!
//! **Fresh export** ([`to_urdf`]). Every link frame is parallel to the
//! export frame at zero and sits at its joint's axis point: joint i's origin
//! is `p_i − p_{i−1}` (rpy 0) and its axis `n_i`, so URDF's forward
//! kinematics `T_i = T_{i−1} · Trans(o_i) · Rot(n_i, q_i)` is the product of
//! exponentials exactly. Each target is a fixed link on the last link; in
//! the base frame the tracker frame is a fixed link on the root.
//!
//! **Update** ([`update_urdf`]). The user's URDF keeps every element but
//! the `<origin>` of the chain's movable joints: the child frame of movable
//! joint i is the nominal one moved by the smallest rigid correction that
//! puts its axis on the calibrated axis (the minimal rotation between the
//! two directions, then the shift onto the calibrated line), so the axis in
//! the child frame is unchanged and visuals stay where they were relative to
//! their joint. Fixed joints inside the chain keep their origin. The
//! calibrated targets and the tracker frame are added as fixed joints.
//!
//! Lengths in metres and angles in radians, as URDF requires.

use crate::calib::{JointLimit, Model};
use crate::error::{Error, Result};
use crate::geom::{AxisLine, Motion, Vec3};
use crate::io::text::read_text;
use crate::kin::{Chain, Joint, JointKind};
use crate::limits;
use nalgebra::{Point3, Rotation3, Translation3, UnitQuaternion};
use std::fmt::Write as _;
use std::ops::Range;
use std::path::{Path, PathBuf};

/// How closely a URDF and a robot file's nominal model must agree (the reason is at [`crate::tol::NOMINAL_MATCH_MM`]).
pub use crate::tol::NOMINAL_MATCH_MM;

/// The model moved to zero joint values: the axes and targets where every
/// physical joint value is zero (see the module doc).
pub fn at_zero_reading(model: &Model) -> (Chain, Vec<(String, Vec3)>) {
    let theta0: Vec<f64> = model.reference_q.iter().map(|r| -r).collect();
    let lines = model.chain.axes_at(&theta0);
    let chain = Chain { joints: model.chain.joints.iter().zip(lines).map(|(j, line)| Joint { kind: j.kind, line }).collect() };
    let f = model.chain.forward(&theta0);
    let targets = model.targets.iter().map(|(n, t)| (n.clone(), (f * Point3::from(*t)).coords)).collect();
    (chain, targets)
}

/// What a fresh URDF holds.
pub struct UrdfSpec<'a> {
    pub name: &'a str,
    /// The chain at zero joint values in the export frame (mm).
    pub chain: &'a Chain,
    /// Targets at zero joint values, export frame (mm).
    pub targets: &'a [(String, Vec3)],
    /// Physical limits per joint (rad / mm); a revolute joint without one is
    /// `continuous`, a prismatic joint without one is refused.
    pub limits: &'a [Option<JointLimit>],
    /// `export_from_tracker` when the export frame is not the tracker frame:
    /// a fixed `tracker` link is added on the root.
    pub tracker: Option<Motion>,
    /// One sentence for the file's comment: which frame the root is.
    pub frame_note: &'a str,
}

fn xyz(v: &Vec3) -> String {
    format!("{:.15e} {:.15e} {:.15e}", v.x, v.y, v.z)
}

fn origin_elem(m: &Motion) -> String {
    let (r, p, y) = m.rotation.euler_angles();
    format!("<origin xyz=\"{}\" rpy=\"{:.17e} {:.17e} {:.17e}\"/>", xyz(&(m.translation.vector * 1e-3)), r, p, y)
}

fn limit_elem(kind: JointKind, l: &JointLimit) -> String {
    let (lo, hi) = match kind {
        JointKind::Revolute => (l.min, l.max),
        JointKind::Prismatic => (l.min * 1e-3, l.max * 1e-3),
    };
    // effort and velocity are required by URDF; 0 says "not given" (axcal knows neither).
    format!("\n    <limit lower=\"{lo:.17e}\" upper=\"{hi:.17e}\" effort=\"0\" velocity=\"0\"/>")
}

fn zero_note(has_terms: bool) -> &'static str {
    if has_terms {
        "URDF joint value = physical controller value (after [[coupling]]); NOTE: the result's joint-angle terms are not representable in URDF and are left out"
    } else {
        "URDF joint value = physical controller value (the reading after any [[coupling]]); 0 is the controller's zero"
    }
}

/// URDF text of a fresh export (module doc).
pub fn to_urdf(spec: &UrdfSpec) -> Result<String> {
    let m = 1e-3;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "<?xml version=\"1.0\"?>\n<!-- written by axcal {}: calibrated kinematics. Root link base_link = {}. {}. Lengths in m, angles in rad. -->",
        env!("CARGO_PKG_VERSION"),
        xml(spec.frame_note),
        zero_note(false)
    );
    let _ = writeln!(s, "<robot name=\"{}\">", xml(spec.name));
    let _ = writeln!(s, "  <link name=\"base_link\"/>");
    if let Some(t) = &spec.tracker {
        let _ = writeln!(
            s,
            "  <link name=\"tracker\"/>\n  <joint name=\"tracker_mount\" type=\"fixed\">\n    <parent link=\"base_link\"/>\n    <child link=\"tracker\"/>\n    {}\n  </joint>",
            origin_elem(t)
        );
    }
    let mut prev = Vec3::zeros();
    for (i, j) in spec.chain.joints.iter().enumerate() {
        let p = j.line.point;
        let n = j.line.dir;
        let o = (p - prev) * m;
        let parent = if i == 0 { "base_link".to_string() } else { format!("link{i}") };
        let limit = spec.limits.get(i).copied().flatten();
        let (kind, limit) = match (j.kind, limit) {
            (JointKind::Revolute, None) => ("continuous", String::new()),
            (JointKind::Revolute, Some(l)) => ("revolute", limit_elem(j.kind, &l)),
            (JointKind::Prismatic, Some(l)) => ("prismatic", limit_elem(j.kind, &l)),
            (JointKind::Prismatic, None) => {
                return Err(Error::Options(format!(
                    "joint {} is prismatic and URDF needs its limits: give them as [[limits]] in the robot file (--robot)",
                    i + 1
                )))
            }
        };
        let _ = writeln!(s, "  <link name=\"link{}\"/>", i + 1);
        let _ = writeln!(
            s,
            "  <joint name=\"joint{}\" type=\"{kind}\">\n    <parent link=\"{parent}\"/>\n    <child link=\"link{}\"/>\n    <origin xyz=\"{}\" rpy=\"0 0 0\"/>\n    <axis xyz=\"{:.17e} {:.17e} {:.17e}\"/>{limit}\n  </joint>",
            i + 1,
            i + 1,
            xyz(&o),
            n.x,
            n.y,
            n.z
        );
        prev = p;
    }
    let last = format!("link{}", spec.chain.len());
    for (tn, t) in spec.targets {
        let o = (t - prev) * m;
        let _ = writeln!(s, "  <link name=\"target_{}\"/>", xml(tn));
        let _ = writeln!(
            s,
            "  <joint name=\"target_{}_mount\" type=\"fixed\">\n    <parent link=\"{last}\"/>\n    <child link=\"target_{}\"/>\n    <origin xyz=\"{}\" rpy=\"0 0 0\"/>\n  </joint>",
            xml(tn),
            xml(tn),
            xyz(&o)
        );
    }
    s.push_str("</robot>\n");
    Ok(s)
}

use crate::io::xml_escape as xml;

/// One `<joint>` of a URDF.
#[derive(Clone, Debug)]
pub struct UrdfJoint {
    pub name: String,
    /// `revolute`, `continuous`, `prismatic`, `fixed`, …
    pub kind: String,
    pub parent: String,
    pub child: String,
    /// parent_from_child at zero (mm).
    pub origin: Motion,
    /// Unit axis in the child frame.
    pub axis: Vec3,
    /// lower, upper (rad / mm) where a `<limit>` gives both.
    pub limit: Option<JointLimit>,
    /// Byte ranges in the text: the whole element, its `<origin>` (if any).
    range: Range<usize>,
    origin_range: Option<Range<usize>>,
    pub(crate) line: usize,
}

impl UrdfJoint {
    pub(crate) fn movable(&self) -> Option<JointKind> {
        match self.kind.as_str() {
            "revolute" | "continuous" => Some(JointKind::Revolute),
            "prismatic" => Some(JointKind::Prismatic),
            _ => None,
        }
    }
}

/// A parsed URDF: its text, links and joints.
#[derive(Clone, Debug)]
pub struct Urdf {
    pub path: PathBuf,
    pub text: String,
    pub name: String,
    pub links: Vec<String>,
    /// The line of each link's element (for errors about a link).
    pub(crate) link_lines: Vec<usize>,
    pub joints: Vec<UrdfJoint>,
}

/// The serial chain of a URDF from its root to a tip link.
#[derive(Clone, Debug)]
pub struct UrdfChain {
    pub root: String,
    pub tip: String,
    /// Indices into `Urdf::joints`, root to tip, fixed ones included.
    pub path: Vec<usize>,
    /// The movable ones among `path`.
    pub movable: Vec<usize>,
}

fn parse_floats(s: &str, n: usize) -> Option<Vec<f64>> {
    let v: Vec<f64> = s.split_whitespace().map(|x| x.parse::<f64>()).collect::<std::result::Result<_, _>>().ok()?;
    (v.len() == n && v.iter().all(|x| x.is_finite())).then_some(v)
}

/// Reads a URDF file (the parts kinematics needs; the rest is kept as text).
pub fn read_urdf(path: &Path) -> Result<Urdf> {
    let text = read_text(path)?;
    parse_urdf(path, text)
}

fn parse_urdf(path: &Path, text: String) -> Result<Urdf> {
    let doc = roxmltree::Document::parse(&text).map_err(|e| Error::input(path, Some(e.pos().row as usize), format!("URDF: {e}")))?;
    let line = |n: &roxmltree::Node| doc.text_pos_at(n.range().start).row as usize;
    let root = doc.root_element();
    if root.tag_name().name() != "robot" {
        return Err(Error::input(path, Some(line(&root)), "URDF: the root element is not <robot>"));
    }
    let name = root.attribute("name").unwrap_or("").to_string();
    let mut links = Vec::new();
    let mut link_lines = Vec::new();
    let mut joints = Vec::new();
    for el in root.children().filter(|n| n.is_element()) {
        match el.tag_name().name() {
            "link" => {
                links.push(el.attribute("name").unwrap_or("").to_string());
                link_lines.push(line(&el));
            }
            "joint" => {
                let l = line(&el);
                let bad = |msg: String| Error::input(path, Some(l), format!("URDF joint: {msg}"));
                let jname = el.attribute("name").ok_or_else(|| bad("a <joint> without a name".into()))?.to_string();
                let kind = el.attribute("type").ok_or_else(|| bad(format!("'{jname}' has no type")))?.to_string();
                let child_el = |tag: &str| el.children().find(|c| c.is_element() && c.tag_name().name() == tag);
                let link_of = |tag: &str| -> Result<String> {
                    child_el(tag)
                        .and_then(|c| c.attribute("link"))
                        .map(str::to_string)
                        .ok_or_else(|| bad(format!("'{jname}' has no <{tag} link=…>")))
                };
                let (parent, child) = (link_of("parent")?, link_of("child")?);
                let (mut origin, mut origin_range) = (Motion::identity(), None);
                if let Some(o) = child_el("origin") {
                    let xyz = parse_floats(o.attribute("xyz").unwrap_or("0 0 0"), 3)
                        .ok_or_else(|| bad(format!("'{jname}': origin xyz is not three finite numbers")))?;
                    let rpy = parse_floats(o.attribute("rpy").unwrap_or("0 0 0"), 3)
                        .ok_or_else(|| bad(format!("'{jname}': origin rpy is not three finite numbers")))?;
                    for v in &xyz {
                        // (clamped: 1e308 m is beyond the limit, not infinite)
                        let mm = (v * 1e3).clamp(-f64::MAX, f64::MAX);
                        limits::check_length(mm, *v, &format!("'{jname}': origin xyz (m)")).map_err(bad)?;
                    }
                    for v in &rpy {
                        limits::check_angle_deg(v.to_degrees(), &format!("'{jname}': origin rpy (rad)")).map_err(bad)?;
                    }
                    origin = Motion::from_parts(
                        Translation3::new(xyz[0] * 1e3, xyz[1] * 1e3, xyz[2] * 1e3),
                        UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
                    );
                    origin_range = Some(o.range());
                }
                let axis = match child_el("axis") {
                    Some(a) => {
                        let v = parse_floats(a.attribute("xyz").unwrap_or("1 0 0"), 3)
                            .ok_or_else(|| bad(format!("'{jname}': axis xyz is not three finite numbers")))?;
                        let v = Vec3::new(v[0], v[1], v[2]);
                        if v.norm() < crate::tol::ZERO_DIRECTION {
                            return Err(bad(format!("'{jname}': axis is zero")));
                        }
                        v.normalize()
                    }
                    None => Vec3::x(),
                };
                let scale = if kind == "prismatic" { 1e3 } else { 1.0 };
                let limit = child_el("limit").and_then(|lim| {
                    let lo = lim.attribute("lower")?.trim().parse::<f64>().ok()?;
                    let hi = lim.attribute("upper")?.trim().parse::<f64>().ok()?;
                    (lo.is_finite() && hi.is_finite() && lo < hi).then_some(JointLimit { min: lo * scale, max: hi * scale })
                });
                joints.push(UrdfJoint { name: jname, kind, parent, child, origin, axis, limit, range: el.range(), origin_range, line: l });
            }
            _ => {}
        }
    }
    // Every joint names links of this file (as urdfdom requires).
    for j in &joints {
        for (role, l) in [("parent", &j.parent), ("child", &j.child)] {
            if !links.contains(l) {
                return Err(Error::input(
                    path,
                    Some(j.line),
                    format!("URDF joint '{}': its {role} link '{l}' is not a <link> of this file", j.name),
                ));
            }
        }
    }
    Ok(Urdf { path: path.to_path_buf(), text, name, links, link_lines, joints })
}

impl Urdf {
    fn child_joints<'a>(&'a self, link: &'a str) -> impl Iterator<Item = usize> + 'a {
        self.joints.iter().enumerate().filter(move |(_, j)| j.parent == link).map(|(i, _)| i)
    }

    fn err(&self, msg: String) -> Error {
        Error::input(&self.path, None, format!("URDF: {msg}"))
    }

    /// The chain from the root link to `tip` (or, without one, to the leaf
    /// with the most movable joints, refused if two such leaves disagree).
    /// `joints`, when given, is the robot file's joint list the chain must match.
    pub fn chain(&self, tip: Option<&str>, joints: Option<&[JointKind]>) -> Result<UrdfChain> {
        let roots: Vec<usize> = (0..self.links.len()).filter(|&l| !self.joints.iter().any(|j| j.child == self.links[l])).collect();
        let root = match roots.as_slice() {
            [r] => self.links[*r].clone(),
            [] => {
                let line = self.link_lines.first().copied();
                return Err(Error::input(&self.path, line, "URDF: no root link (every link is some joint's child)".to_string()));
            }
            [first, second, ..] => {
                // placed at the second: the first root is the usual base
                return Err(Error::input(
                    &self.path,
                    Some(self.link_lines[*second]),
                    format!(
                        "URDF: link '{}' is a second root link (no joint has it as child; the first is '{}'): one tree, one root",
                        self.links[*second], self.links[*first]
                    ),
                ));
            }
        };
        // Depth-first: every path from the root to a link.
        let mut paths: Vec<(String, Vec<usize>)> = Vec::new();
        let mut stack = vec![(root.clone(), Vec::<usize>::new())];
        while let Some((link, path)) = stack.pop() {
            if path.len() > self.joints.len() {
                let line = path.last().map(|&j| self.joints[j].line);
                return Err(Error::input(&self.path, line, "URDF: the joints form a cycle".to_string()));
            }
            paths.push((link.clone(), path.clone()));
            for j in self.child_joints(&link) {
                let mut p = path.clone();
                p.push(j);
                stack.push((self.joints[j].child.clone(), p));
            }
        }
        let movable = |p: &[usize]| -> Vec<usize> { p.iter().copied().filter(|&j| self.joints[j].movable().is_some()).collect() };
        let (tip, path) = match tip {
            Some(t) => paths
                .iter()
                .find(|(l, _)| l == t)
                .cloned()
                .ok_or_else(|| self.err(format!("no link '{t}' reachable from the root '{root}'")))?,
            None => {
                let best = paths.iter().map(|(_, p)| movable(p).len()).max().unwrap_or(0);
                let leaves: Vec<&(String, Vec<usize>)> =
                    paths.iter().filter(|(l, p)| movable(p).len() == best && self.child_joints(l).next().is_none()).collect();
                let first = leaves.first().ok_or_else(|| self.err("no movable joint".into()))?;
                if leaves.iter().any(|(_, p)| movable(p) != movable(&first.1)) {
                    return Err(self.err(format!(
                        "more than one chain of {best} movable joints (to {}): name the tip link",
                        leaves.iter().map(|(l, _)| l.as_str()).collect::<Vec<_>>().join(", ")
                    )));
                }
                // Stop at the last movable joint's child: the chain, not its tool.
                let mut p = first.1.clone();
                while p.last().is_some_and(|&j| self.joints[j].movable().is_none()) {
                    p.pop();
                }
                (p.last().map_or(root.clone(), |&j| self.joints[j].child.clone()), p)
            }
        };
        let mv = movable(&path);
        for &j in &path {
            let k = &self.joints[j].kind;
            if !matches!(k.as_str(), "revolute" | "continuous" | "prismatic" | "fixed") {
                return Err(Error::input(
                    &self.path,
                    Some(self.joints[j].line),
                    format!(
                        "URDF joint '{}' is {k}: only revolute, continuous, prismatic and fixed joints make a serial chain",
                        self.joints[j].name
                    ),
                ));
            }
        }
        if let Some(kinds) = joints {
            let got: Vec<JointKind> = mv.iter().map(|&j| self.joints[j].movable().expect("movable")).collect();
            if got != kinds {
                let show = |k: &[JointKind]| k.iter().map(|k| k.letter()).collect::<String>();
                return Err(self.err(format!(
                    "the chain {root} → {tip} has joints {} ({}), the robot file {}",
                    show(&got),
                    mv.iter().map(|&j| self.joints[j].name.as_str()).collect::<Vec<_>>().join(", "),
                    show(kinds)
                )));
            }
        }
        Ok(UrdfChain { root, tip, path, movable: mv })
    }

    /// Each link frame of `c.path` at zero joint values, root frame (mm):
    /// `frames[k]` is the child frame of `c.path[k]`.
    pub fn frames(&self, c: &UrdfChain) -> Vec<Motion> {
        let mut f = Motion::identity();
        c.path
            .iter()
            .map(|&j| {
                f *= self.joints[j].origin;
                f
            })
            .collect()
    }

    /// The nominal chain in the root frame at zero joint values (mm), the
    /// tip frame, and the limits of the movable joints.
    pub fn nominal(&self, c: &UrdfChain) -> (Chain, Motion, Vec<Option<JointLimit>>) {
        let frames = self.frames(c);
        let mut joints = Vec::new();
        let mut limits = Vec::new();
        for (k, &j) in c.path.iter().enumerate() {
            let uj = &self.joints[j];
            if let Some(kind) = uj.movable() {
                let f = &frames[k];
                joints.push(Joint { kind, line: AxisLine::new(f.translation.vector, (f.rotation * uj.axis).normalize()) });
                limits.push(uj.limit);
            }
        }
        (Chain { joints }, frames.last().copied().unwrap_or_else(Motion::identity), limits)
    }
}

/// The rotation of least angle taking unit `a` to unit `b`.
fn minimal_rotation(a: &Vec3, b: &Vec3) -> UnitQuaternion<f64> {
    UnitQuaternion::rotation_between(a, b).unwrap_or_else(|| {
        // anti-parallel: half a turn about any perpendicular
        let p = crate::geom::any_perpendicular(a);
        UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(p), std::f64::consts::PI)
    })
}

/// The user's URDF with the calibrated kinematics (module doc).
/// `chain`/`targets`: calibrated, zero joint values, in the URDF's root frame (mm);
/// `root_from_tracker` places the tracker frame.
pub fn update_urdf(urdf: &Urdf, c: &UrdfChain, chain: &Chain, targets: &[(String, Vec3)], root_from_tracker: &Motion) -> Result<String> {
    if chain.len() != c.movable.len() {
        return Err(urdf.err(format!("the chain has {} movable joints, the result {} axes", c.movable.len(), chain.len())));
    }
    let nominal_frames = urdf.frames(c);
    let mut calibrated = Vec::with_capacity(c.path.len());
    let mut edits: Vec<(Range<usize>, String)> = Vec::new();
    let mut prev = Motion::identity();
    let mut axis_i = 0;
    for (k, &j) in c.path.iter().enumerate() {
        let uj = &urdf.joints[j];
        let f = if uj.movable().is_some() {
            let nf = nominal_frames[k];
            let line = &chain.joints[axis_i].line;
            axis_i += 1;
            let nominal_dir = nf.rotation * uj.axis;
            let rot = minimal_rotation(&nominal_dir, &line.dir) * nf.rotation;
            let origin = match uj.movable() {
                // a prismatic axis has no position: keep the frame's origin
                Some(JointKind::Prismatic) => nf.translation.vector,
                _ => line.foot(&nf.translation.vector),
            };
            let cf = Motion::from_parts(Translation3::from(origin), rot);
            let rel = prev.inverse() * cf;
            let text = format!(
                "<origin xyz=\"{}\" rpy=\"{:.17e} {:.17e} {:.17e}\"/>",
                xyz(&(rel.translation.vector * 1e-3)),
                rel.rotation.euler_angles().0,
                rel.rotation.euler_angles().1,
                rel.rotation.euler_angles().2
            );
            match &uj.origin_range {
                Some(r) => edits.push((r.clone(), text)),
                None => {
                    // no <origin>: insert one after the opening tag
                    let open = urdf.text[uj.range.clone()].find('>').expect("an element has a '>'") + uj.range.start + 1;
                    edits.push((open..open, format!("\n    {text}")));
                }
            }
            cf
        } else {
            prev * uj.origin
        };
        calibrated.push(f);
        prev = f;
    }
    let tip_frame = calibrated.last().copied().unwrap_or_else(Motion::identity);
    let mut added = String::new();
    let _ = writeln!(added, "  <!-- added by axcal {}: the tracker frame and the calibrated targets (SMRs) -->", env!("CARGO_PKG_VERSION"));
    let _ = writeln!(
        added,
        "  <link name=\"axcal_tracker\"/>\n  <joint name=\"axcal_tracker_mount\" type=\"fixed\">\n    <parent link=\"{}\"/>\n    <child link=\"axcal_tracker\"/>\n    {}\n  </joint>",
        xml(&c.root),
        origin_elem(root_from_tracker)
    );
    for (tn, t) in targets {
        let o = tip_frame.inverse() * Point3::from(*t);
        let _ = writeln!(
            added,
            "  <link name=\"axcal_target_{}\"/>\n  <joint name=\"axcal_target_{}_mount\" type=\"fixed\">\n    <parent link=\"{}\"/>\n    <child link=\"axcal_target_{}\"/>\n    <origin xyz=\"{}\" rpy=\"0 0 0\"/>\n  </joint>",
            xml(tn),
            xml(tn),
            xml(&c.tip),
            xml(tn),
            xyz(&(o.coords * 1e-3))
        );
    }
    let end = urdf.text.rfind("</robot>").ok_or_else(|| urdf.err("no closing </robot>".into()))?;
    edits.push((end..end, added));
    edits.sort_by_key(|(r, _)| r.start);
    let mut out = String::with_capacity(urdf.text.len() + 4096);
    let mut at = 0;
    for (r, t) in &edits {
        out.push_str(&urdf.text[at..r.start]);
        out.push_str(t);
        at = r.end;
    }
    out.push_str(&urdf.text[at..]);
    // The header comment after the XML declaration (or first).
    let note = format!(
        "<!-- updated by axcal {} from {}: the origins of the movable joints {} → {} are calibrated; everything else is the original. Root link {} = the robot's base frame. {}. -->\n",
        env!("CARGO_PKG_VERSION"),
        xml(&urdf.path.file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default()),
        xml(&c.root),
        xml(&c.tip),
        xml(&c.root),
        zero_note(false)
    );
    let insert_at = if out.trim_start().starts_with("<?xml") { out.find("?>").map_or(0, |i| i + 2) } else { 0 };
    let sep = if insert_at > 0 { "\n" } else { "" };
    out.insert_str(insert_at, &format!("{sep}{note}"));
    Ok(out)
}

/// The rigid motion `X` with `X · a_j ≈ b_j` for two chains that describe the
/// same robot in different frames, from their axis lines at several joint
/// configurations (directions by Kabsch, then the translation that puts
/// every line on its partner by linear least squares). Returns `X` and the
/// largest remaining line distance (mm) at the configurations' reference points.
pub fn align_chains(a: &Chain, b: &Chain) -> Option<(Motion, f64)> {
    let n = a.len();
    if n != b.len() || n == 0 {
        return None;
    }
    let configs: Vec<Vec<f64>> =
        (0..4).map(|k| (0..n).map(|j| if k == 0 { 0.0 } else { (((k * 7 + j * 5) % 11) as f64 - 5.0) * 0.21 }).collect()).collect();
    let mut la = Vec::new();
    let mut lb = Vec::new();
    for q in &configs {
        la.extend(a.axes_at(q));
        lb.extend(b.axes_at(q));
    }
    // Rotation: Kabsch on directions (no centring: directions are free vectors).
    let h: nalgebra::Matrix3<f64> = la.iter().zip(&lb).map(|(x, y)| x.dir * y.dir.transpose()).sum();
    let svd = h.svd(true, true);
    let (u, vt) = (svd.u?, svd.v_t?);
    let mut d = nalgebra::Matrix3::identity();
    if (vt.transpose() * u.transpose()).determinant() < 0.0 {
        d[(2, 2)] = -1.0;
    }
    let r = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(vt.transpose() * d * u.transpose()));
    // Translation: Σ (I − n nᵀ) t = Σ (I − n nᵀ)(p_b − R p_a), revolute lines only
    // (a prismatic line's position means nothing).
    let mut m = nalgebra::Matrix3::zeros();
    let mut rhs = Vec3::zeros();
    for (j, (x, y)) in la.iter().zip(&lb).enumerate() {
        if a.joints[j % n].kind == JointKind::Prismatic {
            continue;
        }
        let p = nalgebra::Matrix3::identity() - y.dir * y.dir.transpose();
        m += p;
        rhs += p * (y.point - r * x.point);
    }
    let t = m.lu().solve(&rhs).unwrap_or_default();
    let x = Motion::from_parts(Translation3::from(t), r);
    let worst = la
        .iter()
        .zip(&lb)
        .enumerate()
        .map(|(j, (p, q))| {
            let moved = p.transformed(&x);
            let dir = (moved.dir - q.dir).norm() * 1000.0;
            let pos = if a.joints[j % n].kind == JointKind::Prismatic { 0.0 } else { q.distance(&moved.point) };
            dir.max(pos)
        })
        .fold(0.0, f64::max);
    Some((x, worst))
}
