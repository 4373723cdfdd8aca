//! The seed paper's closed form (ERRATA-corrected) on simulated data.

mod common;
use axcal::calib::{identify, IdentifyOptions};
use axcal::sim::{presets, simulate, SimOptions};
use common::*;

#[test]
fn smoke() {
    for name in presets::NAMES {
        for readings in [false, true] {
            let robot = presets::by_name(name).unwrap();
            let s = simulate(&robot, &SimOptions { readings, ..Default::default() });
            let cal = identify(&s.robot, &s.dataset, &IdentifyOptions::default()).unwrap();
            let errs = axis_errors(&s.truth.chain, &cal.chain, &centroid(&s.truth.targets));
            println!("{name} readings={readings} rms={:.3e} errs={:?}", cal.residuals.rms, errs);
        }
    }
}
