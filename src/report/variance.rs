//! The report's "Noise from the data" section (issue #21 item 6): the
//! variance components `identify --variance-components` estimated (each σ
//! with its 1σ, redundancy and rows, the rounds taken) and, with a verify
//! file, the held-out errors over their predicted 1σ (the components and
//! the calibration's parameter covariance) against the ratio's 95 % band.

use super::table::{c, esc, sig, Table};
use super::{Ctx, Part};

/// The section, None when the result holds no variance components.
pub(super) fn section(cx: &Ctx) -> Option<Part> {
    let v = cx.r.variance_components.as_ref()?;
    let mut t = Table::new(
        "variance-components",
        &format!("Noise estimated from the data ({}): each component's σ with its 1σ, the degrees of freedom its rows carry (redundancy) and their count", esc(&v.method)),
        &["component", "σ", "1σ", "unit", "redundancy", "rows"],
    );
    for k in &v.components {
        t.rows.push(vec![
            c(k.component.clone()),
            c(sig(k.sigma, 4)),
            c(k.std.map_or("at its boundary".into(), |s| sig(s, 2))),
            c(k.unit.clone()),
            c(sig(k.redundancy, 5)),
            c(format!("{}", k.rows)),
        ]);
    }
    let mut h = String::from("<section id=\"variance\"><h2>Noise from the data</h2>\n");
    h.push_str(&format!(
        "<p>The noise of the measurements was estimated from the calibration's own residuals (variance components, LS-VCE/REML) in {} rounds{}; the rows are weighed with these σs and every quoted uncertainty uses them.</p>\n",
        v.iterations,
        if v.converged { "" } else { " (the factors had not settled: treat them as approximate)" }
    ));
    h.push_str(&t.html());
    if let Some(r) = cx.verify.and_then(|f| f.noise_ratio.as_ref()) {
        // with upper bounds of held σs in it the ratio is conservative: only the band's top judges it
        let inside = (r.upper_bounds || r.band_95[0] <= r.rms_error_over_sigma) && r.rms_error_over_sigma <= r.band_95[1];
        h.push_str(&format!(
            "<p>On the {} held-out points of {} poses the errors over their predicted 1σ ({}) have RMS {} (95 % band {}-{} were the noise as estimated): {}.{}</p>\n",
            r.points,
            r.poses,
            if r.with_parameter_covariance { "the components and the calibration's parameter covariance" } else { "the components alone" },
            sig(r.rms_error_over_sigma, 3),
            sig(r.band_95[0], 3),
            sig(r.band_95[1], 3),
            match (inside, r.upper_bounds && r.rms_error_over_sigma < r.band_95[0]) {
                (true, true) => "below the band, as expected where some σs are the upper bounds of ones held at their boundary: the quoted σs are conservative",
                (true, false) => "inside, the quoted σs describe the held-out errors",
                (false, _) => "outside, the held-out errors are not described by the quoted σs",
            },
            r.noise_only.map_or(String::new(), |n| format!(" With the measurement noise alone: {}.", sig(n, 3)))
        ));
    }
    h.push_str("</section>\n");
    let mut p = Part::html(h);
    p.tables.push(t);
    Some(p)
}
