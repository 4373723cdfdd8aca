//! URDF export and the robot file's `[[limits]]`.

/// `[[limits]]` are read in file units (degrees / length unit) to rad / mm,
/// and bad ones are refused with the line.
#[test]
fn limits_are_parsed_and_checked() {
    let d = tmpdir("limits");
    let p = d.join("limits.toml");
    std::fs::write(&p, "joints = [\"R\", \"P\"]\nlength_unit = \"m\"\n\n[[limits]]\njoint = 2\nmin = -0.5\nmax = 1.25\n\n[[limits]]\njoint = 1\nmin = -170\nmax = 170\n").unwrap();
    let r = axcal::formats::read_robot(&p).unwrap();
    let l1 = r.limit(0).unwrap();
    assert!((l1.min + 170f64.to_radians()).abs() < 1e-15 && (l1.max - 170f64.to_radians()).abs() < 1e-15);
    let l2 = r.limit(1).unwrap();
    assert_eq!((l2.min, l2.max), (-500.0, 1250.0));
    // Written back and read again: the same.
    let q = d.join("limits2.toml");
    std::fs::write(&q, axcal::formats::robot_to_toml(&r)).unwrap();
    let r2 = axcal::formats::read_robot(&q).unwrap();
    assert_eq!(r2.limits, r.limits);
    for (bad, what) in [
        ("[[limits]]\njoint = 3\nmin = 0\nmax = 1\n", "joints are 1..2"),
        ("[[limits]]\njoint = 1\nmin = 5\nmax = 1\n", "min < max"),
        ("[[limits]]\njoint = 1\nmin = 0\nmax = 1\n[[limits]]\njoint = 1\nmin = 0\nmax = 2\n", "twice"),
    ] {
        std::fs::write(&p, format!("joints = [\"R\", \"P\"]\n{bad}")).unwrap();
        let e = axcal::formats::read_robot(&p).unwrap_err().to_string();
        assert!(e.contains(what) && e.contains(":2:"), "{e}");
    }
}

mod common;
use axcal::formats::{read_measurements, read_result, read_robot};
use axcal::geom::{Motion, Vec3};
use nalgebra::{Point3, Translation3, UnitQuaternion};

// ---------------------------------------------------------------------------
// A minimal XML reader of the test's own (elements, attributes, comments,
// declarations): independent of axcal's URDF writer and of the parser axcal
// uses to read URDFs.

#[derive(Debug, Clone, PartialEq)]
struct El {
    name: String,
    attrs: Vec<(String, String)>,
    children: Vec<El>,
}

impl El {
    fn attr(&self, k: &str) -> Option<&str> {
        self.attrs.iter().find(|(a, _)| a == k).map(|(_, v)| v.as_str())
    }
    fn child(&self, k: &str) -> Option<&El> {
        self.children.iter().find(|c| c.name == k)
    }
    fn all(&self, k: &str) -> Vec<&El> {
        self.children.iter().filter(|c| c.name == k).collect()
    }
}

fn unescape(s: &str) -> String {
    s.replace("&quot;", "\"").replace("&lt;", "<").replace("&gt;", ">").replace("&apos;", "'").replace("&amp;", "&")
}

fn parse_xml(s: &str) -> El {
    let b = s.as_bytes();
    let mut i = 0;
    let mut stack: Vec<El> = vec![El { name: "#doc".into(), attrs: vec![], children: vec![] }];
    while i < b.len() {
        if b[i] != b'<' {
            i += 1;
            continue;
        }
        if s[i..].starts_with("<!--") {
            i += s[i..].find("-->").expect("comment closed") + 3;
        } else if s[i..].starts_with("<?") {
            i += s[i..].find("?>").expect("declaration closed") + 2;
        } else if s[i..].starts_with("</") {
            let end = i + s[i..].find('>').unwrap();
            let name = s[i + 2..end].trim();
            let el = stack.pop().unwrap();
            assert_eq!(el.name, name, "mismatched closing tag");
            stack.last_mut().unwrap().children.push(el);
            i = end + 1;
        } else {
            // an opening tag: name, then key="value" pairs, then > or />
            let mut j = i + 1;
            while !b[j].is_ascii_whitespace() && b[j] != b'>' && b[j] != b'/' {
                j += 1;
            }
            let mut el = El { name: s[i + 1..j].to_string(), attrs: vec![], children: vec![] };
            loop {
                while b[j].is_ascii_whitespace() {
                    j += 1;
                }
                if b[j] == b'>' {
                    stack.push(el);
                    i = j + 1;
                    break;
                }
                if b[j] == b'/' {
                    assert_eq!(b[j + 1], b'>');
                    stack.last_mut().unwrap().children.push(el);
                    i = j + 2;
                    break;
                }
                let eq = j + s[j..].find('=').unwrap();
                let key = s[j..eq].trim().to_string();
                let q = b[eq + 1];
                assert!(q == b'"' || q == b'\'');
                let vend = eq + 2 + s[eq + 2..].find(q as char).unwrap();
                el.attrs.push((key, unescape(&s[eq + 2..vend])));
                j = vend + 1;
            }
        }
    }
    assert_eq!(stack.len(), 1, "unclosed element");
    stack.pop().unwrap().children.into_iter().next().expect("a root element")
}

fn floats(s: Option<&str>, default: [f64; 3]) -> Vec3 {
    match s {
        Some(s) => {
            let v: Vec<f64> = s.split_whitespace().map(|x| x.parse().unwrap()).collect();
            assert_eq!(v.len(), 3);
            Vec3::new(v[0], v[1], v[2])
        }
        None => Vec3::from(default),
    }
}

/// URDF's `<origin>`: translation (m → mm) then rpy as fixed-axis X, Y, Z
/// rotations, R = Rz(yaw) Ry(pitch) Rx(roll), written out by hand.
fn origin(j: &El) -> Motion {
    let (xyz, rpy) = match j.child("origin") {
        Some(o) => (floats(o.attr("xyz"), [0.0; 3]), floats(o.attr("rpy"), [0.0; 3])),
        None => (Vec3::zeros(), Vec3::zeros()),
    };
    let rx = UnitQuaternion::from_axis_angle(&Vec3::x_axis(), rpy.x);
    let ry = UnitQuaternion::from_axis_angle(&Vec3::y_axis(), rpy.y);
    let rz = UnitQuaternion::from_axis_angle(&Vec3::z_axis(), rpy.z);
    Motion::from_parts(Translation3::from(xyz * 1000.0), rz * ry * rx)
}

/// A URDF read by the test: joints by child link.
struct TestUrdf {
    root: El,
}

impl TestUrdf {
    fn new(text: &str) -> TestUrdf {
        let root = parse_xml(text);
        assert_eq!(root.name, "robot");
        TestUrdf { root }
    }
    fn joint_to(&self, link: &str) -> Option<&El> {
        self.root.all("joint").into_iter().find(|j| j.child("child").unwrap().attr("link") == Some(link))
    }
    /// The joints from the root link to `link`, root first.
    fn path(&self, link: &str) -> Vec<&El> {
        let mut out = vec![];
        let mut l = link.to_string();
        while let Some(j) = self.joint_to(&l) {
            out.push(j);
            l = j.child("parent").unwrap().attr("link").unwrap().to_string();
        }
        out.reverse();
        out
    }
    /// The root-frame pose of `link` with movable joint values `q` (rad / mm)
    /// in path order: T = Π origin · motion(axis, q).
    fn fk(&self, link: &str, q: &[f64]) -> Motion {
        let mut t = Motion::identity();
        let mut k = 0;
        for j in self.path(link) {
            t *= origin(j);
            let ty = j.attr("type").unwrap();
            if ty == "fixed" {
                continue;
            }
            let axis = floats(j.child("axis").and_then(|a| a.attr("xyz")), [1.0, 0.0, 0.0]).normalize();
            t *= match ty {
                "revolute" | "continuous" => Motion::from_parts(Translation3::identity(), UnitQuaternion::from_scaled_axis(axis * q[k])),
                "prismatic" => Motion::from_parts(Translation3::from(axis * q[k]), UnitQuaternion::identity()),
                other => panic!("joint type {other}"),
            };
            k += 1;
        }
        assert_eq!(k, q.len(), "movable joints on the path to {link}");
        t
    }
    /// tracker_from_root from the URDF's fixed tracker link.
    fn tracker_from_root(&self, tracker_link: &str) -> Motion {
        match self.joint_to(tracker_link) {
            Some(j) => {
                assert_eq!(j.attr("type"), Some("fixed"));
                origin(j).inverse()
            }
            None => Motion::identity(),
        }
    }
}

fn run_ok(args: &[&str]) -> String {
    let o = common::axcal(args);
    assert!(o.status.success(), "axcal {args:?}: {}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8(o.stdout).unwrap()
}

/// The URDF's prediction of every validation point (from its controller
/// readings, physical) against verify's model prediction and verify's
/// after-distance: both to 1e-6 mm. `target_link` maps a target name to its link.
fn check_against_verify(
    urdf: &str,
    tracker_link: &str,
    target_link: &dyn Fn(&str) -> String,
    robot: &std::path::Path,
    result: &std::path::Path,
    validation: &std::path::Path,
) -> usize {
    let u = TestUrdf::new(urdf);
    let robot = read_robot(robot).unwrap();
    let res = read_result(result).unwrap();
    let ds = read_measurements(validation, &robot).unwrap();
    let model = res.model();
    let v = axcal::calib::verify(&model, None, &ds).unwrap();
    let tracker_from_root = u.tracker_from_root(tracker_link);
    let mut n = 0;
    let mut k = 0;
    for p in &ds.poses {
        let q = p.q.as_ref().unwrap();
        for (t, pt) in p.points.iter().enumerate() {
            let Some(pt) = pt else { continue };
            let name = &ds.targets[t];
            let got = (tracker_from_root * u.fk(&target_link(name), q) * Point3::origin()).coords;
            let want = model.predict(q, name).unwrap();
            assert!(
                (got - want).norm() < 1e-6,
                "pose {} target {name}: URDF {got} vs verify's model {want}: {} mm",
                p.id,
                (got - want).norm()
            );
            let check = &v.points[k];
            assert_eq!((&check.pose, &check.target), (&p.id, name));
            assert!(((got - pt.pos).norm() - check.after).abs() < 1e-6);
            k += 1;
            n += 1;
        }
    }
    assert!(n > 0);
    n
}

fn tmpdir(name: &str) -> common::TempDir {
    common::TempDir::new(&format!("axcal-urdf-{}-{name}", std::process::id()))
}

fn identify(robot: &str, meas: &str, out: &std::path::Path) {
    run_ok(&["identify", "--robot", robot, "--measurements", meas, "--out", out.to_str().unwrap(), "--quiet"]);
}

/// With readings and without (where URDF zero used to be the sweep home,
/// 343 mm RMS off): the URDF fed the controller's readings of the validation
/// poses predicts what verify predicts, in the tracker and the base frame.
#[test]
fn urdf_at_controller_readings_matches_verify() {
    for fx in ["example-readings", "example"] {
        let d = tmpdir(fx);
        let res = d.join("r.json");
        let robot = common::fixture(&format!("{fx}/robot.toml"));
        identify(&robot, &common::fixture(&format!("{fx}/measurements.csv")), &res);
        let val = common::fixture(&format!("{fx}/validation.csv"));
        for frame in ["tracker", "base"] {
            let urdf = run_ok(&["convert", "--from", res.to_str().unwrap(), "--to", "urdf", "--frame", frame, "--robot", &robot]);
            assert!(urdf.contains("0 is the controller's zero"));
            assert_eq!(urdf.matches("type=\"continuous\"").count(), 6, "no [[limits]]: continuous");
            let n = check_against_verify(
                &urdf,
                "tracker",
                &|t| format!("target_{t}"),
                std::path::Path::new(&robot),
                &res,
                std::path::Path::new(&val),
            );
            assert_eq!(n, 40, "{fx} {frame}");
        }
    }
}

/// A prismatic joint (SCARA) with [[limits]]: limits in URDF units, FK right;
/// without limits the export is refused (no made-up range).
#[test]
fn urdf_with_a_prismatic_joint() {
    let d = tmpdir("scara");
    run_ok(&["simulate", "--preset", "scara", "--seed", "3", "--noise", "0.005", "--readings", "--out-dir", d.to_str().unwrap()]);
    let robot = d.join("robot.toml");
    let res = d.join("r.json");
    identify(robot.to_str().unwrap(), d.join("measurements.csv").to_str().unwrap(), &res);
    let o = common::axcal(&["convert", "--from", res.to_str().unwrap(), "--to", "urdf", "--robot", robot.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("joint 3 is prismatic"), "{}", String::from_utf8_lossy(&o.stderr));
    let mut text = std::fs::read_to_string(&robot).unwrap();
    text.push_str("\n[[limits]]\njoint = 3\nmin = -150\nmax = 250\n\n[[limits]]\njoint = 1\nmin = -120\nmax = 120\n");
    std::fs::write(&robot, text).unwrap();
    for frame in ["tracker", "base"] {
        let urdf =
            run_ok(&["convert", "--from", res.to_str().unwrap(), "--to", "urdf", "--frame", frame, "--robot", robot.to_str().unwrap()]);
        let u = TestUrdf::new(&urdf);
        let j3 = u.root.all("joint").into_iter().find(|j| j.attr("name") == Some("joint3")).unwrap();
        assert_eq!(j3.attr("type"), Some("prismatic"));
        let lim = j3.child("limit").unwrap();
        let f = |k: &str| lim.attr(k).unwrap().parse::<f64>().unwrap();
        assert!((f("lower") + 0.150).abs() < 1e-15 && (f("upper") - 0.250).abs() < 1e-15, "metres");
        let j1 = u.root.all("joint").into_iter().find(|j| j.attr("name") == Some("joint1")).unwrap();
        assert_eq!(j1.attr("type"), Some("revolute"));
        assert!((j1.child("limit").unwrap().attr("upper").unwrap().parse::<f64>().unwrap() - 120f64.to_radians()).abs() < 1e-15);
        check_against_verify(&urdf, "tracker", &|t| format!("target_{t}"), &robot, &res, &d.join("validation.csv"));
    }
}

/// `--update` on the shipped UR5-like URDF: its links (visuals, inertias),
/// names and fixed joints are kept, and its FK at the controller readings
/// (tool-side targets added on its tip, tracker on its root) matches verify.
#[test]
fn urdf_update_of_a_nominal_urdf() {
    let d = tmpdir("ur5");
    run_ok(&[
        "simulate",
        "--robot",
        &common::fixture("ur5/robot.toml"),
        "--seed",
        "5",
        "--noise",
        "0.01",
        "--readings",
        "--out-dir",
        d.to_str().unwrap(),
    ]);
    let robot = d.join("robot.toml");
    let res = d.join("r.json");
    identify(robot.to_str().unwrap(), d.join("measurements.csv").to_str().unwrap(), &res);
    let nominal_path = common::fixture("ur5/ur5.urdf");
    let nominal = std::fs::read_to_string(&nominal_path).unwrap();
    let urdf = run_ok(&[
        "convert",
        "--from",
        res.to_str().unwrap(),
        "--to",
        "urdf",
        "--update",
        &nominal_path,
        "--robot",
        robot.to_str().unwrap(),
    ]);
    let (before, after) = (TestUrdf::new(&nominal), TestUrdf::new(&urdf));
    // Every original link is there unchanged; every original joint keeps
    // its name, type, parent, child, axis and limit; fixed ones their origin.
    for l in before.root.all("link") {
        assert!(after.root.all("link").contains(&l), "link {:?} changed", l.attr("name"));
    }
    let mut moved = 0;
    for j in before.root.all("joint") {
        let a = after.root.all("joint").into_iter().find(|x| x.attr("name") == j.attr("name")).expect("joint kept");
        for k in ["parent", "child", "axis", "limit"] {
            assert_eq!(a.child(k), j.child(k), "{:?} {k}", j.attr("name"));
        }
        assert_eq!(a.attrs, j.attrs);
        if j.attr("type") == Some("fixed") {
            assert_eq!(a.child("origin"), j.child("origin"));
        } else if a.child("origin") != j.child("origin") {
            moved += 1;
        }
    }
    assert_eq!(moved, 6, "every movable joint's origin calibrated");
    assert!(urdf.contains("updated by axcal"));
    check_against_verify(&urdf, "axcal_tracker", &|t| format!("axcal_target_{t}"), &robot, &res, &d.join("validation.csv"));
    // The targets hang off the tip link wrist_3_link.
    assert_eq!(after.joint_to("axcal_target_S1").unwrap().child("parent").unwrap().attr("link"), Some("wrist_3_link"));

    // A URDF of another robot is refused, with its path.
    let o = common::axcal(&[
        "convert",
        "--from",
        res.to_str().unwrap(),
        "--to",
        "urdf",
        "--update",
        &nominal_path,
        "--robot",
        &common::fixture("example/robot.toml"),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("ur5.urdf"), "{}", String::from_utf8_lossy(&o.stderr));
}
