//! A URDF parsed: its links and joints ([`Urdf`], [`read_urdf`]) and the
//! serial chain from its root to a tip ([`UrdfChain`]), with the nominal
//! kinematics along it.

use crate::calib::JointLimit;
use crate::error::{Error, Result};
use crate::geom::{AxisLine, Motion, Vec3};
use crate::io::text::read_text;
use crate::kin::{Chain, Joint, JointKind};
use crate::limits;
use nalgebra::{Translation3, UnitQuaternion};
use std::ops::Range;
use std::path::{Path, PathBuf};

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
    pub(super) range: Range<usize>,
    pub(super) origin_range: Option<Range<usize>>,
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

/// The numbers axcal reads from a `<joint>` of the root, by element: the
/// origin and axis of every joint, and the limits of a revolute or
/// prismatic one (a continuous joint's are ignored, as URDF says).
fn read_attributes(el: &roxmltree::Node) -> &'static [&'static str] {
    // (a joint of the root <robot>: a <transmission>'s <joint> is not one)
    let of_root = |j: &roxmltree::Node| j.parent().and_then(|r| r.parent()).is_some_and(|d| d.is_root());
    let Some(joint) = el.parent().filter(|p| p.tag_name().name() == "joint" && of_root(p)) else {
        return &[];
    };
    match el.tag_name().name() {
        "origin" => &["xyz", "rpy"],
        "axis" => &["xyz"],
        "limit" if matches!(joint.attribute("type"), Some("revolute" | "prismatic")) => &["lower", "upper"],
        _ => &[],
    }
}

/// The first attribute of `names` on an element of `doc` that holds a
/// token reading as a non-finite f64 (`nan`, `inf`, `1e999`): refused at
/// its element's line. A token that is no number at all is left to the
/// URDF's own readers. `why` ends the message.
fn first_non_finite(
    path: &Path,
    doc: &roxmltree::Document,
    names: fn(&roxmltree::Node) -> &'static [&'static str],
    why: &str,
) -> Result<()> {
    for el in doc.descendants().filter(roxmltree::Node::is_element) {
        let wanted = names(&el);
        for a in el.attributes().filter(|a| wanted.contains(&a.name())) {
            if let Some(t) = a.value().split_whitespace().find(|t| t.parse::<f64>().is_ok_and(|v| !v.is_finite())) {
                return Err(Error::input(
                    path,
                    Some(doc.text_pos_at(el.range().start).row as usize),
                    format!(
                        "URDF <{}>: {} = {} holds {}, not a finite number{why}",
                        el.tag_name().name(),
                        a.name(),
                        crate::error::quote(a.value()),
                        crate::error::quote(t)
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// What axcal reads finite: a joint's origin, axis and (revolute,
/// prismatic) limits, refused at the element's line. The rest of the file
/// is not axcal's to judge: urdfdom (its `boost::lexical_cast` readers)
/// takes `effort="inf"` or a `nan` in a colour, so such a URDF is read.
fn read_numbers_finite(path: &Path, doc: &roxmltree::Document) -> Result<()> {
    first_non_finite(path, doc, read_attributes, "")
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
    read_numbers_finite(path, &doc)?;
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

    pub(super) fn err(&self, msg: String) -> Error {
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
