//! `io::json::to_writer_finite`, the finite guard within the one
//! serialisation that `write_json_atomic` uses (issue #24 item 4: the
//! separate pass it replaced cost 1.5 % of a 720-point identify).

use serde_json::json;

/// The guard within the serialisation: the same text as `to_writer`
/// when every number is finite; else the first non-finite number's path
/// (as `first_non_finite` names it), and `write_json_atomic`
/// leaves an existing file as it was, with no temporary file beside it.
#[test]
fn the_guard_in_the_one_serialisation() {
    use axcal::io::json::Unwritten;
    let v = json!({"a": [1.5, -2, 3], "k": {"x": null, "y": [0.25, {"z": 1e300}]}, "s": "t"});
    assert_eq!(axcal::io::json::to_string_finite(&v).unwrap(), axcal::io::json::to_string(&v).unwrap());
    #[derive(serde::Serialize)]
    struct In {
        b: Option<f64>,
        c: (f32, f64),
    }
    #[derive(serde::Serialize)]
    struct Out {
        a: Vec<In>,
        m: std::collections::BTreeMap<&'static str, [f64; 2]>,
    }
    let ok = |b: f64| In { b: Some(b), c: (1.0, 2.0) };
    let mut o = Out { a: vec![ok(1.0), In { b: None, c: (0.5, f64::NAN) }], m: [("k", [0.0, 1.0])].into() };
    let path = |r: Result<String, Unwritten>| match r {
        Err(Unwritten::NonFinite(p)) => p,
        r => panic!("{r:?}"),
    };
    assert_eq!(path(axcal::io::json::to_string_finite(&o)), "a[1].c[1]");
    o.a[1].c = (f32::INFINITY, 0.0);
    assert_eq!(path(axcal::io::json::to_string_finite(&o)), "a[1].c[0]");
    o.a[1].c = (0.0, 0.0);
    o.m.insert("z", [0.0, f64::NEG_INFINITY]);
    assert_eq!(path(axcal::io::json::to_string_finite(&o)), "m.z[1]");
    o.m.remove("z");
    assert_eq!(axcal::io::json::to_string_finite(&o).unwrap(), axcal::io::json::to_string(&o).unwrap());
    let dir = std::env::temp_dir().join(format!("axcal-json-guard-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("r.json");
    std::fs::write(&f, "before\n").unwrap();
    o.a[0].b = Some(f64::NAN);
    let e = axcal::formats::write_json_atomic(&f, &o).unwrap_err().to_string();
    assert!(e.contains("a[0].b is not a finite number"), "{e}");
    assert_eq!(std::fs::read_to_string(&f).unwrap(), "before\n");
    let left: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(left, ["r.json"]);
    o.a[0].b = None;
    axcal::formats::write_json_atomic(&f, &o).unwrap();
    assert_eq!(std::fs::read_to_string(&f).unwrap(), axcal::io::json::to_string(&o).unwrap() + "\n");
    std::fs::remove_dir_all(&dir).unwrap();
}
