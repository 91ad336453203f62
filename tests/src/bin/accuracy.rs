//! The accuracy-cost atlas: every configuration of `atlas` on Sod, the
//! Alfven wave, Sedov and Orszag-Tang; a table per problem, the observed
//! convergence orders, the Pareto front of error against wall time, and a
//! PNG plot per problem. `cargo xtask accuracy [--quick]` runs it.
//!
//! ```text
//! accuracy [--quick] [--output FILE.md] [--figures DIR]
//! ```
//!
//! With `--quick` (the CI smoke test) the set is small and the run fails
//! unless every row is present and every observed order reaches its
//! problem's floor (`Problem::smallest_quick_order`).

use phantom_rs_validation::atlas::{self, Config, Knob, Outcome};
use sph_analysis::plot::{LinePlot, Scale, Series, render_lines};
use sph_io::scene::DivergenceControl as D;
use sph_kernels::KernelChoice as K;
use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Debug, Clone, Copy, PartialEq)]
enum Problem {
    Sod,
    Alfven,
    Sedov,
    OrszagTang,
}

impl Problem {
    fn name(self) -> &'static str {
        match self {
            Problem::Sod => "Sod (t = 0.2)",
            Problem::Alfven => "Alfven wave (one period, ideal MHD)",
            Problem::Sedov => "Sedov (t = 0.1)",
            Problem::OrszagTang => "Orszag-Tang (t = 0.5)",
        }
    }
    fn file(self) -> &'static str {
        match self {
            Problem::Sod => "sod",
            Problem::Alfven => "alfven",
            Problem::Sedov => "sedov",
            Problem::OrszagTang => "orszag-tang",
        }
    }
    fn error_name(self) -> &'static str {
        match self {
            Problem::Sod => "L1(rho)",
            Problem::Alfven => "L2(B_perp)",
            Problem::Sedov => "|R - R_s|/R_s",
            Problem::OrszagTang => "time-mean <h|div B|/|B|>",
        }
    }
    /// The smallest convergence order the quick atlas accepts between its
    /// two resolutions: set from what the error can do and what the quick
    /// run measured (M4, 2 threads).
    fn smallest_quick_order(self) -> f64 {
        match self {
            // L1 across discontinuities converges at first order at best;
            // measured 0.63 from 32 to 64 (the Sod tests assert 0.5 too).
            Problem::Sod => 0.5,
            // A smooth wave: second order asymptotically; the cubic kernel
            // at 16 -> 32 per wavelength measures 1.10.
            Problem::Alfven => 0.8,
            // The density peak trails the shock by a fraction of h that
            // shrinks slowly: measured 0.14 from 16 to 24, so only "the
            // error does not grow" is asserted here; tests/tests/sedov.rs
            // asserts the radius in units of h.
            Problem::Sedov => 0.0,
            // The div B error with cleaning, measured 1.10 from 16 to 24.
            Problem::OrszagTang => 0.8,
        }
    }
    fn resolution_name(self) -> &'static str {
        match self {
            Problem::Sod => "particles across the left half",
            Problem::Alfven => "particles per wavelength",
            Problem::Sedov => "lattice cells per axis",
            Problem::OrszagTang => "lattice cells along x and y",
        }
    }
    fn run(self, config: Config) -> Result<Outcome, String> {
        match self {
            Problem::Sod => atlas::sod(config).map(|(o, _)| o),
            Problem::Alfven => atlas::alfven(
                config,
                sph_mhd::MhdParams {
                    resistivity: sph_mhd::Resistivity::None,
                    ..sph_mhd::MhdParams::default()
                },
                1.0,
            )
            .map(|(o, _)| o),
            Problem::Sedov => atlas::sedov(config),
            Problem::OrszagTang => atlas::orszag_tang(config, 0.5),
        }
    }
}

/// (kernel, knob, resolutions) per problem.
type Plan = Vec<(Problem, Vec<(K, Knob, Vec<usize>)>)>;

fn plan(quick: bool) -> Plan {
    use Knob::*;
    if quick {
        return vec![
            (Problem::Sod, vec![(K::CubicM4, Default, vec![32, 64])]),
            (Problem::Alfven, vec![(K::CubicM4, Default, vec![16, 32])]),
            (Problem::Sedov, vec![(K::CubicM4, Default, vec![16, 24])]),
            (
                Problem::OrszagTang,
                vec![(K::CubicM4, Divergence(D::Cleaning), vec![16, 24])],
            ),
        ];
    }
    vec![
        (
            Problem::Sod,
            vec![
                (K::CubicM4, Default, vec![32, 64, 128]),
                (K::CubicM4, ViscositySwitch, vec![32, 64, 128]),
                (K::CubicM4, HTolerance(1e-2), vec![32, 64, 128]),
                (K::QuinticM6, Default, vec![32, 64]),
                (K::WendlandC4, Default, vec![32, 64, 128]),
            ],
        ),
        (
            Problem::Alfven,
            vec![
                (K::CubicM4, Default, vec![16, 32, 64]),
                (K::CubicM4, HTolerance(1e-2), vec![16, 32, 64]),
                (K::QuinticM6, Default, vec![16, 32, 64]),
                (K::WendlandC4, Default, vec![16, 32, 64]),
            ],
        ),
        (
            Problem::Sedov,
            vec![
                (K::CubicM4, Default, vec![16, 24, 32]),
                (K::CubicM4, ViscositySwitch, vec![16, 24, 32]),
                (K::WendlandC4, Default, vec![16, 24, 32]),
                (K::QuinticM6, Default, vec![16, 24]),
            ],
        ),
        (
            Problem::OrszagTang,
            vec![
                (K::CubicM4, Divergence(D::Cleaning), vec![16, 32, 64]),
                (K::CubicM4, Divergence(D::Resistivity), vec![16, 32, 64]),
                (K::CubicM4, Divergence(D::None), vec![16, 32]),
                (K::CubicM4, Divergence(D::EulerPotentials), vec![16, 32]),
                (K::WendlandC4, Divergence(D::Cleaning), vec![16, 32]),
            ],
        ),
    ]
}

struct Row {
    kernel: K,
    knob: Knob,
    resolution: usize,
    outcome: Result<Outcome, String>,
}

fn series_label(kernel: K, knob: Knob) -> String {
    format!("{kernel}, {}", knob.label())
}

fn report(
    problem: Problem,
    rows: &[Row],
    figures: Option<&PathBuf>,
) -> Result<(String, Vec<f64>), String> {
    let mut s = format!(
        "## {}\n\nError: {}; resolution: {}.\n\n| kernel | option | resolution | particles | steps | particle-steps | wall s | error |\n|---|---|---|---|---|---|---|---|\n",
        problem.name(),
        problem.error_name(),
        problem.resolution_name()
    );
    for r in rows {
        match &r.outcome {
            Ok(o) => {
                let _ = writeln!(
                    s,
                    "| {} | {} | {} | {} | {} | {:.3e} | {:.1} | {:.3e} |",
                    r.kernel,
                    r.knob.label(),
                    r.resolution,
                    o.particles,
                    o.steps,
                    o.particle_steps(),
                    o.wall_seconds,
                    o.error
                );
            }
            Err(e) => {
                let _ = writeln!(
                    s,
                    "| {} | {} | {} | failed: {e} | | | | |",
                    r.kernel,
                    r.knob.label(),
                    r.resolution
                );
            }
        }
    }
    // Orders along each series.
    let mut orders = Vec::new();
    s += "\nObserved orders (between successive resolutions):\n\n";
    let mut labels: Vec<(K, Knob)> = Vec::new();
    for r in rows {
        if !labels.contains(&(r.kernel, r.knob)) {
            labels.push((r.kernel, r.knob));
        }
    }
    let mut plot_series = Vec::new();
    for (kernel, knob) in &labels {
        let points: Vec<(usize, Outcome)> = rows
            .iter()
            .filter(|r| r.kernel == *kernel && r.knob == *knob)
            .filter_map(|r| r.outcome.as_ref().ok().map(|o| (r.resolution, *o)))
            .collect();
        let mut line = format!("- {}:", series_label(*kernel, *knob));
        for w in points.windows(2) {
            let q = atlas::order((w[0].0, w[1].0), (w[0].1.error, w[1].1.error));
            orders.push(q);
            let _ = write!(line, " {} -> {}: {q:.2};", w[0].0, w[1].0);
        }
        s += &line;
        s += "\n";
        plot_series.push(Series {
            label: series_label(*kernel, *knob),
            x: points.iter().map(|p| p.1.wall_seconds).collect(),
            y: points.iter().map(|p| p.1.error).collect(),
            spread: None,
            dashed: false,
        });
    }
    // The Pareto front of (wall time, error).
    let done: Vec<&Row> = rows.iter().filter(|r| r.outcome.is_ok()).collect();
    let points: Vec<(f64, f64)> = done
        .iter()
        .map(|r| {
            let o = r.outcome.as_ref().expect("filtered");
            (o.wall_seconds, o.error)
        })
        .collect();
    let front = atlas::pareto_front(&points);
    s += "\nPareto front (no other run is both faster and more accurate), fastest first:\n\n";
    for &i in &front {
        let r = done[i];
        let _ = writeln!(
            s,
            "- {} at {}: {:.3e} in {:.1} s",
            series_label(r.kernel, r.knob),
            r.resolution,
            points[i].1,
            points[i].0
        );
    }
    plot_series.push(Series {
        label: "Pareto front".into(),
        x: front.iter().map(|&i| points[i].0).collect(),
        y: front.iter().map(|&i| points[i].1).collect(),
        spread: None,
        dashed: true,
    });
    if let Some(dir) = figures {
        let png = render_lines(&LinePlot {
            title: format!("{}: error against wall time", problem.name()),
            x_label: "wall time (s, 2 threads)".into(),
            y_label: problem.error_name().into(),
            x_scale: Scale::Log,
            y_scale: Scale::Log,
            series: plot_series,
            size: (900, 600),
        })
        .map_err(|e| e.to_string())?;
        let path = dir.join(format!("{}.png", problem.file()));
        std::fs::write(&path, png).map_err(|e| format!("{}: {e}", path.display()))?;
        let _ = writeln!(
            s,
            "\n![{}](figures/accuracy/{}.png)",
            problem.name(),
            problem.file()
        );
    }
    s += "\n";
    Ok((s, orders))
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let quick = args.iter().any(|a| a == "--quick");
    let value = |flag: &str| {
        args.iter()
            .position(|a| a == flag)
            .and_then(|i| args.get(i + 1))
            .map(PathBuf::from)
    };
    let output = value("--output");
    let figures = value("--figures");
    if let Some(dir) = &figures
        && let Err(e) = std::fs::create_dir_all(dir)
    {
        eprintln!("accuracy: {}: {e}", dir.display());
        return ExitCode::FAILURE;
    }
    let started = std::time::Instant::now();
    let mut text = format!(
        "# Accuracy against cost\n\nMade by `cargo xtask accuracy{}` on {} threads (M4 = cubic, M6 = quintic, \
         C4 = Wendland C4 at their usual hfact; options: the Cullen-Dehnen viscosity switch alpha in \
         [0, 1] in place of alpha = 1, an h-rho tolerance of 1e-2 in place of 1e-4, the \
         divergence-control mode). Wall times include set-up; compare them within one run.\n\n",
        if quick { " --quick" } else { "" },
        rayon::current_num_threads()
    );
    let mut all_orders = Vec::new();
    let mut failures = 0;
    for (problem, series) in plan(quick) {
        let mut rows = Vec::new();
        for (kernel, knob, resolutions) in series {
            for resolution in resolutions {
                let config = Config {
                    kernel,
                    resolution,
                    knob,
                };
                let outcome = problem.run(config);
                match &outcome {
                    Ok(o) => eprintln!(
                        "accuracy: {} {kernel} {} {resolution}: error {:.3e}, {:.1} s",
                        problem.file(),
                        knob.label(),
                        o.error,
                        o.wall_seconds
                    ),
                    Err(e) => {
                        failures += 1;
                        eprintln!(
                            "accuracy: {} {kernel} {} {resolution}: {e}",
                            problem.file(),
                            knob.label()
                        );
                    }
                }
                rows.push(Row {
                    kernel,
                    knob,
                    resolution,
                    outcome,
                });
            }
        }
        match report(problem, &rows, figures.as_ref()) {
            Ok((section, orders)) => {
                text += &section;
                all_orders.extend(orders.into_iter().map(|q| (problem, q)));
            }
            Err(e) => {
                eprintln!("accuracy: {}: {e}", problem.file());
                return ExitCode::FAILURE;
            }
        }
    }
    let _ = writeln!(
        text,
        "The whole atlas took {:.0} s.",
        started.elapsed().as_secs_f64()
    );
    match &output {
        Some(path) => {
            let tmp = path.with_extension("md.tmp");
            if let Err(e) = std::fs::write(&tmp, &text).and_then(|_| std::fs::rename(&tmp, path)) {
                eprintln!("accuracy: {}: {e}", path.display());
                return ExitCode::FAILURE;
            }
            eprintln!("accuracy: wrote {}", path.display());
        }
        None => print!("{text}"),
    }
    if quick {
        if failures > 0 {
            eprintln!("accuracy: {failures} run(s) failed");
            return ExitCode::FAILURE;
        }
        if let Some((problem, q)) = all_orders
            .iter()
            .find(|(problem, q)| q.is_nan() || *q < problem.smallest_quick_order())
        {
            eprintln!(
                "accuracy: {}: observed convergence order {q:.3} is below {}",
                problem.name(),
                problem.smallest_quick_order()
            );
            return ExitCode::FAILURE;
        }
        eprintln!(
            "accuracy: quick atlas complete; orders {:?}",
            all_orders
                .iter()
                .map(|(p, q)| (p.file(), (q * 100.0).round() / 100.0))
                .collect::<Vec<_>>()
        );
    }
    ExitCode::SUCCESS
}
