//! A result file's axes, compared with another fit's within their quoted
//! σ (tests/reliability*.rs: a fit that dropped a gross point against the
//! fit of the clean file).

use std::path::Path;

/// A result file's JSON.
pub fn json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

/// An axis of a result: direction, its 1σ (rad), a point on it, its 1σ (mm).
pub type Axis = ([f64; 3], f64, [f64; 3], f64);

pub fn axes_of(v: &serde_json::Value) -> Vec<Axis> {
    let v3 = |a: &serde_json::Value| -> [f64; 3] { std::array::from_fn(|i| a[i].as_f64().unwrap()) };
    v["axes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| (v3(&a["direction"]), a["direction_std_urad"].as_f64().unwrap() * 1e-6, v3(&a["point"]), a["point_std"].as_f64().unwrap()))
        .collect()
}

/// Each axis of `got` within 5 of its quoted σ of `want`'s: the angle
/// between the directions, and the distance of `got`'s point from `want`'s
/// line (a point on an axis is free along it).
pub fn assert_axes_near(got: &[Axis], want: &[Axis], what: &str) {
    assert_eq!(got.len(), want.len());
    for (j, ((a, sa, p, sp), (b, _, q, _))) in got.iter().zip(want).enumerate() {
        let cos = (0..3).map(|i| a[i] * b[i]).sum::<f64>().clamp(-1.0, 1.0);
        let angle = cos.acos();
        assert!(angle < 5.0 * sa.max(1e-9), "{what}: axis {} {angle:e} rad from the clean fit (1σ {sa:e})", j + 1);
        let w = [p[0] - q[0], p[1] - q[1], p[2] - q[2]];
        let cross = [w[1] * b[2] - w[2] * b[1], w[2] * b[0] - w[0] * b[2], w[0] * b[1] - w[1] * b[0]];
        let off = cross.iter().map(|c| c * c).sum::<f64>().sqrt();
        assert!(off < 5.0 * sp.max(1e-9), "{what}: axis {} {off:e} mm off the clean fit's line (1σ {sp:e})", j + 1);
    }
}
