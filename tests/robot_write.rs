//! The robot file's writer (`formats::robot::write`, `toml::to_string` on a
//! serde struct) against its reader: a robot holding every table the
//! reader knows is written, read back and compared with the robot read
//! from the hand-written file (all fields, by their `Debug` text: every
//! float to the bit); the written text is a fixed point (written again
//! after reading, the same bytes). The `[nominal_urdf]` robot keeps its
//! URDF, links and the URDF's limits.

mod common;
use axcal::calib::Robot;
use axcal::formats::{parse_robot, robot_to_toml};
use std::path::Path;

/// Every table and key of the robot file (length unit m, so every length
/// is scaled on the way in and out), with quotes and a backslash in the name.
const FULL: &str = r#"name = "cell \"A\" \\ 7"
length_unit = "m"
joints = ["R", "R", "R", "R", "R", "P"]
home_q = [10.0, -20, 15.5, 20, 40, 0.25]
gravity = [0.0, 0.6, -0.8]

[tracker]
sigma_range = 0.00001
sigma_angle_urad = 2.5
position = [0.1, 0.2, 0.3]
max_range = 20
position_in_base = [3.0, 0.4, 0.6]

[[target]]
name = "S1"
position = [0.1, 0.0, 0.06]
normal = [0.0, 0.0, 1.0]
cone_deg = 25

[[target]]
name = "S2"
position = [-0.03, 0.095, 0.04]

[[terms]]
joint = 2
use = ["scale", "harmonic1"]

[[terms]]
joint = 3
use = ["gravity"]

[[mass]]
link = 3
kg = 12.5
com = [0.1, 0.0, 0.05]

[[coupling]]
joint = 5
with = 4
factor = -0.5

[[limits]]
joint = 1
min = -170
max = 170.25

[[limits]]
joint = 6
min = 0.0
max = 0.5

[[fix]]
name = "axis 1 direction"

[[fix]]
name = "target S2"
from = "nominal"

[[nominal]]
theta = 0
d = 0.445
a = 0.15
alpha = -90

[[nominal]]
theta = -90
d = 0
a = 0.7
alpha = 0

[[nominal]]
theta = 0
d = 0
a = 0.115
alpha = -90

[[nominal]]
theta = 0
d = 0.795
a = 0
alpha = 90

[[nominal]]
theta = 0
d = 0
a = 0
alpha = -90

[[nominal]]
theta = 0
d = 0.085
a = 0
alpha = 0

[[tool]]
name = "gripper"
xyz = [0.0, 0.0, 0.15]
rpy_deg = [10.0, 90.0, -30.0]

[[tool]]
name = "pen"
xyz = [0.01, 0.0, 0.1]

[[prior]]
parameter = "target S1 x"
value = 0.1
sigma = 0.00002

[[prior]]
parameter = "axis 2 direction"
sigma = 0.001

[[prior]]
parameter = "joint 2 dh a"
value = 0.7
sigma = 0.0001

[report]
customer = "ACME \"Robotics\""
robot_model = "IRB 2600"
robot_serial = "26-0042"
controller = "IRC5"
tracker_model = "AT960"
tracker_serial = "T-1"
operator = "J. Doe"
date = 2026-12-24
temperature_c = 21.5
"#;

fn read(text: &str, path: &Path) -> Robot {
    parse_robot(text, path).unwrap_or_else(|e| panic!("{e}\n{text}"))
}

/// The robot's every field as text, with where each came from (lines of
/// the file it was read from) left out.
fn fields(r: &Robot) -> String {
    let mut r = r.clone();
    r.joints_line = None;
    // where the nominal's lengths were stated (bd28dd0: the reach's blame) is the read file and
    // its line; what is there ("[[nominal]] row 2") is the robot's
    if let Some(at) = &mut r.nominal_at {
        (at.0, at.1) = (Default::default(), None);
    }
    for f in &mut r.fix {
        f.source.clear();
    }
    for p in &mut r.priors {
        p.source.clear();
    }
    format!("{r:#?}")
}

/// Written, read back: the same robot; written again: the same text.
fn round_trip(r: &Robot, path: &Path) -> String {
    let text = robot_to_toml(r);
    let back = read(&text, path);
    assert_eq!(fields(&back), fields(r), "written:\n{text}");
    assert_eq!(robot_to_toml(&back), text, "the written text is a fixed point");
    text
}

#[test]
fn every_table_round_trips() {
    let p = Path::new("robot.toml");
    let r = read(FULL, p);
    // (what the file gave is all there: the reader's own tests check the values)
    assert_eq!((r.tools.len(), r.priors.len(), r.fix.len(), r.cell.targets.len()), (2, 3, 2, 2));
    assert_eq!(r.report.as_ref().and_then(|m| m.temperature_c), Some(21.5));
    let text = round_trip(&r, p);
    for table in [
        "[tracker]",
        "[[target]]",
        "[[terms]]",
        "[[mass]]",
        "[[coupling]]",
        "[[limits]]",
        "[[fix]]",
        "[[nominal]]",
        "[[tool]]",
        "[[prior]]",
        "[report]",
    ] {
        assert!(text.contains(&format!("\n{table}\n")), "{table} written:\n{text}");
    }
    // An axis prior is written without a value (the reader refuses one);
    // the identity tool without an orientation.
    assert!(text.contains("parameter = \"axis 2 direction\"\nsigma = 0.001\n"), "{text}");
    assert!(text.contains("name = \"pen\"\nxyz = [0.01, 0, 0.1]\n\n"), "{text}");
    // Integral values without a decimal point, as before the serde writer.
    assert!(text.contains("cone_deg = 25\n") && text.contains("theta = -90\n"), "{text}");
}

#[test]
fn a_nominal_urdf_is_written_as_its_table() {
    let path = Path::new(&common::fixture("ur5/robot-urdf.toml")).to_path_buf();
    let r = axcal::formats::read_robot(&path).unwrap();
    assert!(r.nominal_urdf_table.limits_from_urdf && r.limits.iter().all(Option::is_some));
    let text = round_trip(&r, &path);
    let urdf = std::path::absolute(common::fixture("ur5/ur5.urdf")).unwrap();
    assert!(
        text.contains(&format!(
            "[nominal_urdf]\nfile = {:?}\nbase_link = \"base_link_inertia\"\ntip_link = \"tool0\"\n",
            urdf.display().to_string()
        )),
        "{text}"
    );
    // The URDF gives the rows and limits: neither is written beside it.
    assert!(!text.contains("[[nominal]]") && !text.contains("[[limits]]"), "{text}");
    // Read from another folder: the same (the path is absolute).
    let elsewhere = std::env::temp_dir().join("axcal-robot-write").join("robot.toml");
    assert_eq!(fields(&read(&text, &elsewhere)), fields(&r));
}
