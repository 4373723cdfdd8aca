//! Issue #21 item 3: `identify --joint-angles latent` (each pose's joint
//! angles an eliminated unknown, σ_q and σ_c per joint by LS-VCE) on a
//! UR10-like simulation (`ur-like`, one target, 0.005 mm, 20″ reading noise
//! with the commanded angles beside the readings): `latent_700`, 700 free
//! poses (the whole fit: its rounds of re-weighting and refitting and each
//! round's group statistics). The 2,800-pose figure of the issue is the
//! CLI's (a criterion sample of ten of it would not be quick); its rounds
//! are those of this one's shape (17 against 10). `terms_auto_latent_300`:
//! `--terms auto` (no curves) on the first 300 of those poses, the latent
//! model weighed by the nested CV (full fit and outer folds).
//!
//! Quick: `cargo bench --bench latent -- --warm-up-time 1 --measurement-time 2`.

use axcal::calib::{identify, IdentifyOptions};
use axcal::sim::{presets, simulate, Noise, SimOptions};
use criterion::{criterion_group, criterion_main, Criterion};

fn bench(c: &mut Criterion) {
    let arcsec = std::f64::consts::PI / (180.0 * 3600.0);
    let s = simulate(
        &presets::ur_like(),
        &SimOptions {
            seed: 9,
            noise: Noise::Isotropic { sigma: 0.005 },
            readings: true,
            free_poses: 700,
            targets: 1,
            reading_noise: 20.0 * arcsec,
            ..Default::default()
        },
    );
    let opts = IdentifyOptions { latent: true, ..Default::default() };
    let r = identify(&s.robot, &s.dataset, &opts).expect("latent fit");
    let l = r.joint_angles.as_ref().expect("latent σs");
    eprintln!("latent bench: {} points, {} latent joints, {} rounds", s.dataset.point_count(), l.joints.len(), l.iterations);
    // --terms auto weighing the latent model (the full data's latent fit and
    // each outer fold's; issue #21's nested-CV auto): 300 of the same poses
    let mut small = s.dataset.clone();
    small.poses.truncate(300);
    if let Some(c) = small.commanded.as_mut() {
        c.truncate(300);
    }
    let auto = IdentifyOptions {
        auto_terms: Some(axcal::calib::terms_auto::AutoOptions { curves: false, ..Default::default() }),
        ..Default::default()
    };
    let a = identify(&s.robot, &small, &auto).expect("auto fit");
    let weighed = a.terms.as_ref().and_then(|t| t.selection.as_ref()).and_then(|s| s.nested.as_ref()).is_some_and(|n| n.latent.is_some());
    assert!(weighed, "latent bench: terms_auto_latent_300 must weigh the latent model, or it measures another path");
    let mut g = c.benchmark_group("latent");
    g.sample_size(10);
    g.bench_function("latent_700", |b| b.iter(|| identify(&s.robot, &s.dataset, &opts).expect("fit")));
    g.bench_function("terms_auto_latent_300", |b| b.iter(|| identify(&s.robot, &small, &auto).expect("auto fit")));
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
