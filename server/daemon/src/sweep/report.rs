//! The sweep's reports: the CSV, the SVG plots and the Markdown table.

use super::problem::*;
use super::run::*;
use crate::svg::{self, Series};

pub fn csv(points: &[Point]) -> String {
    crate::csv_out::table(
        &[
            "problem",
            "model",
            "around",
            "along",
            "through",
            "nodes",
            "solver",
            "dt_s",
            "steps_per_s",
            "error",
            "error_fine_dt",
            "error_estimate",
        ],
        points.iter().map(|p| {
            vec![
                p.problem.name().to_string(),
                p.model.to_string(),
                p.mesh[0].to_string(),
                p.mesh[1].to_string(),
                p.mesh[2].to_string(),
                p.nodes.to_string(),
                p.solver.name().to_string(),
                format!("{:e}", p.dt),
                format!("{:.1}", p.steps_per_s),
                format!("{:.6e}", p.error),
                format!("{:.6e}", p.error_fine_dt),
                p.error_estimate
                    .map_or_else(String::new, |e| format!("{e:.6e}")),
            ]
        }),
    )
}

/// One SVG per problem: error against step rate, a series per model and
/// the Pareto front.
pub fn plots(points: &[Point]) -> Result<Vec<(String, String)>, String> {
    let mut out = Vec::new();
    for p in PROBLEMS {
        if !points.iter().any(|q| q.problem == p) {
            continue;
        }
        let here: Vec<&Point> = points
            .iter()
            .filter(|q| q.problem == p && q.error.is_finite())
            .collect();
        let mut models: Vec<&str> = here.iter().map(|q| q.model).collect();
        models.dedup();
        models.sort_unstable();
        models.dedup();
        let mut series: Vec<Series> = models
            .iter()
            .map(|m| Series {
                name: m.to_string(),
                points: here
                    .iter()
                    .filter(|q| q.model == *m)
                    .map(|q| (q.steps_per_s, q.error))
                    .collect(),
                line: false,
            })
            .collect();
        let all: Vec<(f64, f64)> = here.iter().map(|q| (q.steps_per_s, q.error)).collect();
        let front = svg::pareto(&all);
        // Each point of the front named by its configuration.
        let labels: Vec<(f64, f64, String)> = front
            .iter()
            .filter_map(|&(x, y)| {
                here.iter()
                    .find(|q| q.steps_per_s == x && q.error == y)
                    .map(|q| (x, y, q.label()))
            })
            .collect();
        series.push(Series {
            name: "Pareto front".into(),
            points: front,
            line: true,
        });
        out.push((
            format!("tradeoff_{}.svg", p.name()),
            svg::plot_marked(
                &format!("{}: error against step rate", p.name()),
                "steps per second (single thread)",
                "relative error",
                &series,
                &svg::Marks {
                    x_line: Some((1000.0, "1 kHz")),
                    labels: &labels,
                },
            )?,
        ));
    }
    Ok(out)
}

/// Today's date (UTC) as YYYY-MM-DD, from the system clock (the civil
/// calendar from days since 1970, Hinnant's algorithm: no date crate for
/// one line of a report).
pub fn today() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0) as i64;
    let z = secs.div_euclid(86_400) + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + (m <= 2) as i64;
    format!("{y:04}-{m:02}-{d:02}")
}

pub fn markdown(sweep: &Sweep, command: &str) -> String {
    let points = &sweep.points;
    let mut s = String::new();
    s.push_str("# The speed–accuracy trade\n\n");
    s.push_str(&format!(
        "Generated on {} (UTC) by `{command}` on the project's shared 2-core VM (step rates are\nsingle-thread, one over the median step, and noisy: read ratios, not digits). See `server/daemon/src/sweep.rs` for the\nproblems and the reference runs. The figures: `tradeoff_pressure.svg`, `tradeoff_indent.svg`,\n`tradeoff_drag.svg`, `tradeoff_felt.svg` (error against step rate, one colour per model, the dashed line the\nPareto front with each of its points named, the vertical line 1 kHz); the numbers: `tradeoff.csv`.\n\n`error` is against the mesh-converged reference run at the point's own time step: what the mesh\nand the model cost at the rate the point runs. `at {} ms` is against the same reference at dt = {} ms:\nthat and the time step's cost together (each problem says what the time step alone costs the\nreference).\n\n",
        today(),
        sweep.fine_dt * 1e3,
        sweep.fine_dt * 1e3
    ));
    for p in PROBLEMS {
        if !points.iter().any(|q| q.problem == p) {
            continue;
        }
        s.push_str(&format!("## {}\n\n![{0}](tradeoff_{0}.svg)\n\n", p.name()));
        s.push_str(&format!("| model | mesh (around×along×through) | nodes | solver | dt (s) | steps/s | error | at {} ms |\n|---|---|---:|---|---:|---:|---:|---:|\n", sweep.fine_dt * 1e3));
        let here: Vec<&Point> = points.iter().filter(|q| q.problem == p).collect();
        let front: Vec<(f64, f64)> = svg::pareto(
            &here
                .iter()
                .map(|q| (q.steps_per_s, q.error))
                .collect::<Vec<_>>(),
        );
        for q in here {
            let on_front = front.contains(&(q.steps_per_s, q.error));
            s.push_str(&format!(
                "| {} | {}×{}×{} | {} | {} | {:e} | {:.0} | {}{:.2e}{} | {:.2e} |\n",
                q.model,
                q.mesh[0],
                q.mesh[1],
                q.mesh[2],
                q.nodes,
                q.solver.name(),
                q.dt,
                q.steps_per_s,
                if on_front { "**" } else { "" },
                q.error,
                if on_front { "**" } else { "" },
                q.error_fine_dt
            ));
        }
        s.push_str("\nBold: on the Pareto front (no faster configuration is more accurate).\n");
        for t in sweep.time_steps.iter().filter(|t| t.problem == p) {
            s.push_str(&format!(
                "The reference itself at dt = {} ms is {:.2e} off its run at {} ms.\n",
                t.dt * 1e3,
                t.error,
                sweep.fine_dt * 1e3
            ));
        }
        s.push('\n');
    }
    s
}
