//! axcal study: statistics against the bound, reproducibility under
//! sharding and threads, linear scaling with σ.
mod common;

use axcal::sim::study::{merge, run, StudyConfig};
use std::path::PathBuf;
use std::process::Command;

fn cfg(text: &str) -> StudyConfig {
    toml::from_str(text).unwrap()
}

/// 2 σ × 3 estimators × 20 trials. An efficient estimator's RMS error over
/// 20 trials of a 2-D error (40 dof) has a relative spread of 1/√80 ≈ 11 %
/// per axis; the mean over 6 roughly independent axes ≈ 4.6 %; the band
/// 1 ± 4 × 4.6 % = [0.82, 1.18]. The closed form is clearly above (ERRATA:
/// 4-40×): > 2.
#[test]
fn small_study_against_the_bound() {
    let c = cfg("seed = 3\ntrials = 20\n[grid]\nsigma = [0.01, 0.04]\n");
    let parts = run(&c, None, (0, 1), &|_| {}).unwrap();
    let aggs = merge(&c, &[parts]).unwrap();
    let methods = c.methods().unwrap();
    for (g, _) in c.points().iter().enumerate() {
        for (k, m) in methods.iter().enumerate() {
            let a = &aggs[g][k];
            assert_eq!(a.failures, 0);
            let r: f64 = (0..6).map(|j| a.dir_rms(j) / a.dir_bound(j)).sum::<f64>() / 6.0;
            let rp: f64 = (0..6).map(|j| a.pos_rms(j) / a.pos_bound(j)).sum::<f64>() / 6.0;
            println!("grid {g} {}: mean ratio dir {r:.3} pos {rp:.3}", m.name());
            match m.name() {
                "chain" => assert!((0.82..=1.18).contains(&r) && (0.82..=1.18).contains(&rp), "chain {r} {rp}"),
                "closed-form" => assert!(r > 2.0 && rp > 2.0, "closed form {r} {rp}"),
                _ => assert!(r >= 0.82, "circle {r}"),
            }
        }
    }
}

/// Errors scale linearly with σ: the log-log slope of the chain's mean
/// direction and position errors over σ = 0.005-0.08 mm is within 0.9-1.1.
#[test]
fn errors_scale_linearly_with_sigma() {
    let c = cfg("seed = 5\ntrials = 30\nestimators = [\"chain\"]\n[grid]\nsigma = [0.005, 0.01, 0.02, 0.04, 0.08]\n");
    let aggs = merge(&c, &[run(&c, None, (0, 1), &|_| {}).unwrap()]).unwrap();
    let xs: Vec<f64> = c.points().iter().map(|p| p.sigma().ln()).collect();
    for (name, f) in [
        ("direction", (|a: &axcal::sim::study::Agg| (0..6).map(|j| a.dir_rms(j)).sum::<f64>()) as fn(&axcal::sim::study::Agg) -> f64),
        ("position", |a| (0..6).map(|j| a.pos_rms(j)).sum::<f64>()),
    ] {
        let ys: Vec<f64> = aggs.iter().map(|g| f(&g[0]).ln()).collect();
        let (mx, my) = (xs.iter().sum::<f64>() / xs.len() as f64, ys.iter().sum::<f64>() / ys.len() as f64);
        let slope = xs.iter().zip(&ys).map(|(x, y)| (x - mx) * (y - my)).sum::<f64>() / xs.iter().map(|x| (x - mx).powi(2)).sum::<f64>();
        println!("{name}: log-log slope {slope:.3}");
        assert!((0.9..=1.1).contains(&slope), "{name} slope {slope}");
    }
}

fn axcal(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_axcal")).args(args).output().unwrap()
}

/// Sharded runs merged give exactly the unsharded CSV, and 1 thread gives
/// exactly what 2 threads give.
#[test]
fn shards_and_threads_give_identical_bits() {
    let d = common::TempDir::new(&format!("axcal-study-{}", std::process::id()));
    let conf = d.join("s.toml");
    std::fs::write(&conf, "seed = 9\ntrials = 25\nestimators = [\"circle\", \"chain\"]\n[grid]\nsigma = [0.01, 0.03]\nposes = [8, 12]\n")
        .unwrap();
    let c = conf.to_str().unwrap();
    let run_to = |dir: &str, extra: &[&str]| {
        let mut args = vec!["study", "--config", c, "--out", dir];
        args.extend_from_slice(extra);
        let o = axcal(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    let (full1, full2) = (d.join("full1"), d.join("full2"));
    run_to(full1.to_str().unwrap(), &["--threads", "1"]);
    run_to(full2.to_str().unwrap(), &["--threads", "2"]);
    let csv1 = std::fs::read(full1.join("study.csv")).unwrap();
    assert_eq!(csv1, std::fs::read(full2.join("study.csv")).unwrap(), "1 thread == 2 threads");
    let shards: Vec<PathBuf> = (0..3).map(|i| d.join(format!("shard{i}"))).collect();
    for (i, s) in shards.iter().enumerate() {
        run_to(s.to_str().unwrap(), &["--shard", &format!("{i}/3")]);
    }
    let merged = d.join("merged");
    let mut args = vec!["study".to_string(), "merge".into()];
    args.extend(shards.iter().map(|s| s.to_string_lossy().into_owned()));
    args.extend(["--out".into(), merged.to_string_lossy().into_owned()]);
    let o = axcal(&args.iter().map(|s| s.as_str()).collect::<Vec<_>>());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(csv1, std::fs::read(merged.join("study.csv")).unwrap(), "merged shards == unsharded, byte for byte");
    // A missing shard is refused.
    let o = axcal(&["study", "merge", shards[0].to_str().unwrap(), shards[1].to_str().unwrap(), "--out", merged.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("missing"));
    // A bad study file names its line.
    std::fs::write(&conf, "seed = 9\ntrials = \"many\"\n").unwrap();
    let o = axcal(&["study", "--config", c, "--out", merged.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("s.toml:2"), "{}", String::from_utf8_lossy(&o.stderr));
}

/// The study files shipped beside their outputs (docs/studies/<name>/study.toml) parse and validate.
#[test]
fn shipped_study_files_are_valid() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/studies");
    let mut n = 0;
    for e in std::fs::read_dir(&root).unwrap() {
        let p = e.unwrap().path().join("study.toml");
        if !p.exists() {
            continue;
        }
        let cfg: axcal::sim::study::StudyConfig =
            toml::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        cfg.validate().unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        n += 1;
    }
    assert_eq!(n, 5, "errata, range, poses, quick, speed");
}
