use axcal::error::{Error, Result};
use axcal::formats::{
    merge_partials, parse_partials, parse_shard_spec, plan_shards, read_study_config, shard_spec_json, shard_study, write_json_atomic,
};
use axcal::io::{read_text, write_atomic};
use axcal::plot::{Chart, Style};
use axcal::sim::study::{merge, run, shard_trials, to_csv, to_markdown, Agg, Partials, StudyConfig};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};

#[derive(clap::Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct Args {
    #[command(subcommand)]
    sub: Option<Sub>,
    /// Study file (TOML): seed, trials, estimators, robot, [grid].
    #[arg(long)]
    config: Option<PathBuf>,
    /// Folder for study.csv, study.md, the plots and partials.json.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Run only shard I of N (0-based), e.g. 3/16 for a Slurm array task.
    #[arg(long)]
    shard: Option<String>,
    /// Worker threads (default: all cores). Results do not depend on it.
    #[arg(long)]
    threads: Option<usize>,
    /// Trials per grid point instead of the study file's: a count, or `auto`
    /// (JCGM 101 §7.9's adaptive procedure, with --tolerance).
    #[arg(long)]
    trials: Option<String>,
    /// With --trials auto: "2 significant digits" or "dir_urad=1,pos_mm=0.001".
    #[arg(long)]
    tolerance: Option<String>,
}

#[derive(clap::Subcommand)]
enum Sub {
    /// Combine the shard outputs of one study into the unsharded result.
    Merge {
        /// Folders holding partials-*.json of the shards.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Where to write the merged outputs (default: the first folder).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Write N self-contained shard specs (shard-I-of-N.json) for any batch system.
    Plan {
        /// Study file (TOML).
        #[arg(long)]
        config: PathBuf,
        /// Number of shards.
        #[arg(long)]
        shards: usize,
        /// Folder for the spec files.
        #[arg(long)]
        out: PathBuf,
    },
    /// Run one shard spec (from `study plan`): writes partials-I-of-N.json.
    Run {
        /// A shard spec file.
        spec: PathBuf,
        /// Folder for the partials (and, for a spec 0/1, the study's outputs).
        #[arg(long)]
        out: PathBuf,
        /// Worker threads (default: all cores). Results do not depend on it.
        #[arg(long)]
        threads: Option<usize>,
    },
}

fn parse_shard(s: &str) -> Result<(usize, usize)> {
    let bad = || Error::Options(format!("--shard '{s}': use I/N with 0 ≤ I < N"));
    let (i, n) = s.split_once('/').ok_or_else(bad)?;
    let (i, n): (usize, usize) = (i.trim().parse().map_err(|_| bad())?, n.trim().parse().map_err(|_| bad())?);
    if n == 0 || i >= n {
        return Err(bad());
    }
    Ok((i, n))
}

pub fn run_cli(a: Args) -> Result<()> {
    match a.sub {
        Some(Sub::Merge { dirs, out }) => return merge_cli(&dirs, out.as_deref()),
        Some(Sub::Plan { config, shards, out }) => return plan_cli(&config, shards, &out),
        Some(Sub::Run { spec, out, threads }) => return run_spec_cli(&spec, &out, threads),
        None => {}
    }
    let config = a.config.ok_or_else(|| Error::Options("study needs --config STUDY.toml (or: study merge|plan|run ...)".into()))?;
    let out = a.out.ok_or_else(|| Error::Options("study needs --out DIR".into()))?;
    let shard = a.shard.as_deref().map(parse_shard).transpose()?.unwrap_or((0, 1));
    check_threads(a.threads)?;
    // The outputs, checked before any trial: an existing non-folder --out,
    // an output that is an input (the study file, its robot file or plan).
    axcal::io::check_out_dir(&out)?;
    let (mut cfg, robot) = read_study_config(&config)?;
    if let Some(t) = &a.trials {
        cfg.trials = axcal::sim::study::Trials::parse(t)?;
        if cfg.trials != axcal::sim::study::Trials::Auto {
            cfg.tolerance = None;
            cfg.max_trials = None;
        }
    }
    if let Some(t) = &a.tolerance {
        cfg.tolerance = Some(axcal::sim::study::Tolerance::parse(t)?);
    }
    let joints = robot.as_ref().map_or_else(|| axcal::sim::presets::by_name(&cfg.robot).map_or(6, |r| r.joints.len()), |r| r.joints.len());
    cfg.check_for(joints).map_err(|(key, m)| Error::Options(format!("{m} (with --trials/--tolerance; the study file's {key})")))?;
    let base = config.parent().unwrap_or(Path::new("."));
    let inputs: Vec<PathBuf> = std::iter::once(config.clone())
        .chain(cfg.robot_file.iter().chain(&cfg.plan).map(|f| base.join(f)))
        .chain(robot.as_ref().and_then(|r| r.nominal_urdf.clone()))
        .collect();
    let names = if shard.1 > 1 { vec![format!("partials-{}-of-{}.json", shard.0, shard.1)] } else { output_names() };
    check_outputs(&out, &names, &inputs)?;
    warn_long(&cfg, joints, shard.1);
    execute(&cfg, robot.as_ref(), shard, a.threads, &out)
}

/// A study that may run long (its most work, an adaptive one at its cap,
/// beyond [`axcal::limits::STUDY_WARN_WORK`]) says so before the first
/// trial, in CPU time at the measured cost of a fitted pose. Of one shard
/// of `shards` (`--shard`, `study run`), the figure is the whole study's.
fn warn_long(cfg: &StudyConfig, joints: usize, shards: usize) {
    let w = cfg.most_work(joints);
    if w > axcal::limits::STUDY_WARN_WORK {
        let cpu = w * axcal::limits::STUDY_SECONDS_PER_POSE;
        let (n, unit) = if cpu < 7200.0 { (cpu / 60.0, "minutes") } else { (cpu / 3600.0, "hours") };
        eprintln!(
            "axcal: warning: this study may fit up to {} poses{}, about {n:.0} CPU-{unit}{}",
            axcal::limits::show(w),
            if cfg.trials == axcal::sim::study::Trials::Auto { " (trials = \"auto\" at its cap: set max_trials to bound it)" } else { "" },
            if shards > 1 { format!(" (the whole study: this shard runs about 1/{shards} of it)") } else { String::new() }
        );
    }
}

fn check_threads(threads: Option<usize>) -> Result<()> {
    if let Some(t) = threads {
        axcal::limits::check_count(t, (1, axcal::limits::MAX_THREADS), "--threads").map_err(Error::Options)?;
    }
    Ok(())
}

/// `study run`: one shard spec, its outputs checked as `study --shard`'s.
fn run_spec_cli(spec: &Path, out: &Path, threads: Option<usize>) -> Result<()> {
    check_threads(threads)?;
    axcal::io::check_out_dir(out)?;
    let text = read_text(spec)?;
    let s = parse_shard_spec(&text, spec)?;
    if s.blocks.is_some() {
        let line = text.lines().position(|l| l.contains("\"blocks\"")).map_or(1, |i| i + 1);
        return Err(Error::input(
            spec,
            Some(line),
            "this spec is one round of an adaptive study (it lists its blocks): rounds are planned and run by a driver, axcal.study(config, executor=...) in Python; from the command line run the study in one process (axcal study --trials auto)",
        ));
    }
    let (cfg, robot) = shard_study(&s, spec)?;
    let names = if s.shard.1 > 1 { vec![format!("partials-{}-of-{}.json", s.shard.0, s.shard.1)] } else { output_names() };
    let mut inputs = vec![spec.to_path_buf()];
    inputs.extend(cfg.robot_file.iter().chain(&cfg.plan).map(|f| s.base.join(f)));
    inputs.extend(robot.as_ref().and_then(|r| r.nominal_urdf.clone()));
    check_outputs(out, &names, &inputs)?;
    // as `study` does: a long run says so before its first trial
    let joints = robot.as_ref().map_or_else(|| axcal::sim::presets::by_name(&cfg.robot).map_or(6, |r| r.joints.len()), |r| r.joints.len());
    warn_long(&cfg, joints, s.shard.1);
    execute(&cfg, robot.as_ref(), s.shard, threads, out)
}

/// `study plan`: the shard specs, one file each (written atomically).
fn plan_cli(config: &Path, shards: usize, out: &Path) -> Result<()> {
    axcal::io::check_out_dir(out)?;
    let (cfg, robot) = read_study_config(config)?;
    let base = config.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let specs = plan_shards(&cfg, base, shards)?;
    let names: Vec<String> = specs.iter().map(|s| format!("shard-{}-of-{}.json", s.shard.0, s.shard.1)).collect();
    let inputs: Vec<PathBuf> = std::iter::once(config.to_path_buf())
        .chain(cfg.robot_file.iter().chain(&cfg.plan).map(|f| base.join(f)))
        .chain(robot.and_then(|r| r.nominal_urdf))
        .collect();
    check_outputs(out, &names, &inputs)?;
    std::fs::create_dir_all(out).map_err(|source| Error::Io { path: out.to_path_buf(), source })?;
    for (s, name) in specs.iter().zip(&names) {
        write_atomic(&out.join(name), shard_spec_json(s)?.as_bytes())?;
    }
    println!(
        "wrote {} shard specs to {} ({} trials in all); run each with: axcal study run SPEC --out DIR, then: axcal study merge DIR...",
        specs.len(),
        out.display(),
        shard_trials(&cfg, (0, 1))
    );
    Ok(())
}

fn execute(
    cfg: &StudyConfig,
    robot: Option<&axcal::calib::Robot>,
    shard: (usize, usize),
    threads: Option<usize>,
    out: &Path,
) -> Result<()> {
    let total = shard_trials(cfg, shard);
    let bar = ProgressBar::new(total as u64);
    bar.set_style(ProgressStyle::with_template("{bar:40} {pos}/{len} trials, {elapsed} elapsed, ETA {eta}").expect("template"));
    let progress = |n: usize| bar.set_position(n as u64);
    let parts = match threads {
        Some(t) => rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build()
            .map_err(|e| Error::Options(e.to_string()))?
            .install(|| run(cfg, robot, shard, &progress))?,
        None => run(cfg, robot, shard, &progress)?,
    };
    bar.finish_and_clear();
    std::fs::create_dir_all(out).map_err(|source| Error::Io { path: out.to_path_buf(), source })?;
    if shard.1 > 1 {
        let p = out.join(format!("partials-{}-of-{}.json", shard.0, shard.1));
        write_json_atomic(&p, &parts)?;
        println!("wrote {} ({total} trials); combine the shards with: axcal study merge DIR...", p.display());
        return Ok(());
    }
    write_json_atomic(&out.join("partials.json"), &parts)?;
    let n_axes = robot.map_or_else(|| axcal::sim::presets::by_name(&cfg.robot).map_or(0, |r| r.joints.len()), |r| r.joints.len());
    write_outputs(cfg, &merge(cfg, &[parts])?, n_axes, out)
}

fn merge_cli(dirs: &[PathBuf], out: Option<&Path>) -> Result<()> {
    let out = out.map(Path::to_path_buf).unwrap_or_else(|| dirs[0].clone());
    axcal::io::check_out_dir(&out)?;
    let mut parts: Vec<(PathBuf, String, Partials)> = Vec::new();
    for d in dirs {
        let entries = std::fs::read_dir(d).map_err(|source| Error::Io { path: d.clone(), source })?;
        let mut files: Vec<PathBuf> = entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| {
                p.file_name().is_some_and(|n| n.to_string_lossy().starts_with("partials") && n.to_string_lossy().ends_with(".json"))
            })
            .collect();
        files.sort();
        for f in files {
            let text = read_text(&f)?;
            let p = parse_partials(&text, &f)?;
            parts.push((f, text, p));
        }
    }
    if parts.is_empty() {
        return Err(Error::Options("no partials-*.json in the given folders".into()));
    }
    let inputs: Vec<PathBuf> = parts.iter().map(|(f, _, _)| f.clone()).collect();
    let names: Vec<String> = output_names().into_iter().filter(|n| n != "partials.json").collect();
    check_outputs(&out, &names, &inputs)?;
    // Shards of one study, each block once (located at the partial's line).
    let (first, _, fp) = &parts[0];
    let same = |c: &Option<StudyConfig>| {
        c.as_ref().and_then(|c| toml::to_string(c).ok()) == fp.config.as_ref().and_then(|c| toml::to_string(c).ok())
    };
    let mut seen: std::collections::BTreeMap<(usize, usize, usize), &Path> = std::collections::BTreeMap::new();
    for (f, text, p) in &parts {
        if !same(&p.config) {
            let line = text.find("\"config\"").map_or(1, |o| axcal::io::line_of_offset(text, o));
            return Err(Error::input(
                f,
                Some(line),
                format!("partials of another study than {} (the configurations differ)", first.display()),
            ));
        }
        for (i, (g, k, b, _)) in p.blocks.iter().enumerate() {
            if let Some(other) = seen.insert((*g, *k, *b), f) {
                let line = axcal::formats::partials_line(text, i, "trials");
                return Err(Error::input(
                    f,
                    Some(line),
                    format!("block {b} of grid point {g} (estimator {k}) is also in {}", other.display()),
                ));
            }
        }
    }
    let only: Vec<Partials> = parts.iter().map(|(_, _, p)| p.clone()).collect();
    let table = merge_partials(&only).map_err(|e| match e {
        // a block no shard holds: the study's folders as a whole
        Error::Options(m) => Error::input(&dirs[0], None, m),
        e => e,
    })?;
    write_outputs(&table.config, &table.aggs, table.n_axes, &out)
}

/// The files a whole study writes into its folder (`plots` names them).
fn output_names() -> Vec<String> {
    let mut v: Vec<String> = ["partials.json", "study.csv", "study.md"].iter().map(|s| s.to_string()).collect();
    v.extend(["sigma", "range", "poses"].iter().map(|k| format!("study_vs_{k}.svg")));
    v
}

/// Refuses an output file in `out` that is one of `inputs` (compared after
/// resolving links) or a path axcal would not replace (super::check_not_input).
fn check_outputs(out: &Path, names: &[String], inputs: &[PathBuf]) -> Result<()> {
    let ins: Vec<&Path> = inputs.iter().map(PathBuf::as_path).collect();
    if out.is_dir() {
        for n in names {
            super::check_not_input(&out.join(n), &ins)?;
        }
    } else {
        for n in names {
            super::check_not_input_path(&out.join(n), &ins)?;
        }
    }
    Ok(())
}

fn write_outputs(cfg: &StudyConfig, aggs: &[Vec<Agg>], n_axes: usize, out: &Path) -> Result<()> {
    std::fs::create_dir_all(out).map_err(|source| Error::Io { path: out.to_path_buf(), source })?;
    let csv = to_csv(cfg, aggs, n_axes);
    let md = to_markdown(cfg, aggs, n_axes);
    write_atomic(&out.join("study.csv"), csv.as_bytes())?;
    write_atomic(&out.join("study.md"), md.as_bytes())?;
    let plots = plots(cfg, aggs, n_axes);
    for (name, svg) in &plots {
        write_atomic(&out.join(name), svg.as_bytes())?;
    }
    print!("{md}");
    println!("\nwrote {} (study.csv, study.md, {} plots)", out.display(), plots.len());
    Ok(())
}

/// Mean over axes of (error RMS, bound, half-width of its 95 % Monte Carlo
/// interval). The half-width is the mean of the axes' half-widths: exact when
/// the axes' errors are fully correlated, an over-estimate otherwise.
fn mean_dir(a: &Agg, n: usize) -> (f64, f64, f64) {
    let n = n.min(a.dir2.len()).max(1);
    let half = (0..n).map(|j| {
        let (lo, hi) = a.dir_rms_ci95(j);
        0.5 * (hi - lo)
    });
    (
        (0..n).map(|j| a.dir_rms(j)).sum::<f64>() / n as f64,
        (0..n).map(|j| a.dir_bound(j)).sum::<f64>() / n as f64,
        half.sum::<f64>() / n as f64,
    )
}

fn plots(cfg: &StudyConfig, aggs: &[Vec<Agg>], n: usize) -> Vec<(String, String)> {
    let points = cfg.points();
    let methods = cfg.methods().unwrap_or_default();
    let mut out = Vec::new();
    let varies = |f: &dyn Fn(&axcal::sim::study::Point) -> f64| {
        let mut v: Vec<f64> = points.iter().map(f).collect();
        v.sort_by(f64::total_cmp);
        v.dedup();
        v.len() > 1
    };
    let others_same = |a: &axcal::sim::study::Point, b: &axcal::sim::study::Point, skip: &str| {
        (skip == "sigma" || a.noise == b.noise)
            && (skip == "range" || a.range_deg == b.range_deg)
            && (skip == "poses" || a.poses == b.poses)
            && a.targets == b.targets
            && a.target_distance == b.target_distance
            && a.outlier_fraction == b.outlier_fraction
            && a.readings == b.readings
    };
    for (key, label, f) in [
        ("sigma", "noise σ per coordinate (mm)", (|p: &axcal::sim::study::Point| p.sigma()) as fn(&axcal::sim::study::Point) -> f64),
        ("range", "sweep range (deg)", |p| p.range_deg),
        ("poses", "poses per sweep (count)", |p| p.poses as f64),
    ] {
        if !varies(&|p| f(p)) {
            continue;
        }
        let base = &points[0];
        let idx: Vec<usize> = (0..points.len()).filter(|&g| others_same(&points[g], base, key)).collect();
        let trials = cfg.trials;
        let mut c = if key == "sigma" {
            Chart::new(
                &format!("direction error vs noise ({trials} trials per point)"),
                label,
                "direction error RMS, mean over axes (µrad)",
            )
        } else {
            Chart::new(
                &format!("error / Cramér–Rao bound vs {} ({trials} trials per point)", label.split(" (").next().unwrap_or(label)),
                label,
                "RMS error / Cramér–Rao bound (ratio), mean over axes",
            )
        };
        c.width = 720.0;
        c.height = 440.0;
        c.dodge = true;
        c.y.log = true;
        c.x.log = key != "range";
        c.x.values = idx.iter().map(|&g| f(&points[g])).collect();
        for (k, m) in methods.iter().enumerate() {
            let mut pts = Vec::new();
            let mut err = Vec::new();
            for &g in &idx {
                let (e, b, half) = mean_dir(&aggs[g][k], n);
                let scale = if key == "sigma" { 1e6 } else { 1.0 / b };
                pts.push((f(&points[g]), e * scale));
                err.push(half.is_finite().then_some(((e - half) * scale, (e + half) * scale)));
            }
            c.add(m.name(), pts, Style::LinePoints).err = err;
        }
        if key == "sigma" {
            let pts: Vec<(f64, f64)> = idx.iter().map(|&g| (f(&points[g]), mean_dir(&aggs[g][0], n).1 * 1e6)).collect();
            c.add("Cramér–Rao bound", pts, Style::Dashed);
        } else {
            let pts: Vec<(f64, f64)> = idx.iter().map(|&g| (f(&points[g]), 1.0)).collect();
            c.add("bound (ratio 1)", pts, Style::Dashed);
        }
        out.push((format!("study_vs_{key}.svg"), c.render()));
    }
    out
}
