//! `vesseld sweep`: the speed–accuracy trade-off ([`crate::sweep`]), the
//! models' response curves and their scaling with mesh size, written as
//! CSV, SVG plots and one Markdown report.

use crate::{svg, sweep};
use anyhow::{Context, Result};
use std::path::Path;
use std::process::ExitCode;

/// The models the response curves and the scaling cover.
const MODELS: [&str; 5] = [
    "tensor-mass",
    "fem-linear",
    "fem-corotational",
    "tensor-mass-stvk",
    "mass-spring",
];

/// `vesseld sweep`: the speed–accuracy trade-off, response curves and
/// scaling, written to `out`.
pub fn run(out: &Path, quick: bool, family: Option<&Path>) -> Result<ExitCode> {
    let family_path = family;
    let family = match &family {
        Some(f) => sweep::Family::load(f)?,
        None if quick => sweep::Family::quick(),
        None => sweep::Family::full(),
    };
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let t0 = std::time::Instant::now();
    let run = sweep::sweep(&family, |done, total| {
        eprintln!(
            "… {done}/{total} points, {:.0} s",
            t0.elapsed().as_secs_f64()
        );
    })?;
    let command = format!(
        "vesseld sweep{}{} --out {}",
        if quick { " --quick" } else { "" },
        family_path
            .map(|f| format!(" --family {}", f.display()))
            .unwrap_or_default(),
        out.display()
    );
    let write = |name: &str, text: String| write_file(out, name, text);
    write("tradeoff.csv", sweep::csv(&run.points))?;
    let mut md = sweep::markdown(&run, &command);
    for (name, svg) in sweep::plots(&run.points).map_err(anyhow::Error::msg)? {
        write(&name, svg)?;
    }
    md.push_str(&response_section(out, quick)?);
    md.push_str(&scaling_section(out, quick)?);
    write("tradeoff.md", md)?;
    eprintln!(
        "{} points in {:.0} s; wrote {}/tradeoff.md",
        run.points.len(),
        t0.elapsed().as_secs_f64(),
        out.display()
    );
    Ok(ExitCode::SUCCESS)
}

/// The static force–indentation curves of every model: `response.svg`
/// and the section of `tradeoff.md` that shows them.
fn response_section(out: &Path, quick: bool) -> Result<String> {
    let write = |name: &str, text: String| write_file(out, name, text);
    let mut md = String::new();
    eprintln!("… response curves");
    let forces: Vec<f64> = (1..=8).map(|k| 0.025 * k as f64).collect();
    let youngs = if quick {
        vec![5e5]
    } else {
        vec![2.5e5, 5e5, 1e6]
    };
    let curves = sweep::response_curves(&MODELS, &youngs, &forces)?;
    let series: Vec<svg::Series> = curves
        .iter()
        .map(|(name, pts)| svg::Series {
            name: name.clone(),
            points: pts.clone(),
            line: true,
        })
        .collect();
    write(
        "response.svg",
        svg::plot_linear(
            "force against indentation at a wall node (static)",
            "indentation (mm)",
            "force (N)",
            &series,
        )
        .map_err(anyhow::Error::msg)?,
    )?;
    md.push_str(
        "## Response curves

![response](response.svg)

The static force–indentation curve at the mid-length outer wall node of the reference tube
(468 nodes), pushed inward, for each model",
    );
    md.push_str(if quick {
        " (E = 500 kPa).
"
    } else {
        " at E = 250, 500 and 1000 kPa.
"
    });
    md.push_str(
        "Linear models (tensor-mass, linear FEM) are straight lines; corotational FEM and StVK
curve as the wall folds under the point load.

| curve | indentation at 0.1 N (mm) | at 0.2 N (mm) |
|---|---:|---:|
",
    );
    for (name, pts) in &curves {
        let at = |f: f64| {
            pts.iter()
                .find(|p| (p.1 - f).abs() < 1e-9)
                .map(|p| format!("{:.3}", p.0))
                .unwrap_or("–".into())
        };
        md.push_str(&format!(
            "| {name} | {} | {} |
",
            at(0.1),
            at(0.2)
        ));
    }
    Ok(md)
}

/// Step time against node count for every model: `scaling.svg` and its
/// section of `tradeoff.md`.
fn scaling_section(out: &Path, quick: bool) -> Result<String> {
    let write = |name: &str, text: String| write_file(out, name, text);
    let mut md = String::new();
    eprintln!("… scaling");
    let sizes: Vec<[usize; 3]> = if quick {
        vec![[18, 12, 1], [24, 16, 2], [36, 24, 3]]
    } else {
        vec![
            [18, 12, 1],
            [24, 16, 2],
            [36, 24, 3],
            [48, 36, 4],
            [72, 48, 6],
            // The shipped 100k-node tube (tet_tensor_mass_100k).
            [128, 200, 3],
        ]
    };
    let scaling = sweep::scaling(&MODELS, &sizes, if quick { 5 } else { 11 })?;
    let series: Vec<svg::Series> = scaling
        .iter()
        .map(|((name, pts), p)| svg::Series {
            name: format!("{name} (p = {p:.2})"),
            points: pts.clone(),
            line: true,
        })
        .collect();
    write(
        "scaling.svg",
        svg::plot(
            "step time against node count",
            "nodes",
            "step time (µs, median)",
            &series,
        )
        .map_err(anyhow::Error::msg)?,
    )?;
    md.push_str(
        "
## Scaling

![scaling](scaling.svg)

Median step time (one thread, implicit Euler at dt = 1 ms, CG with the default
preconditioner: a sparse Cholesky factor) against node count, with the fitted exponent
`time ∝ nodes^p`:

| model |",
    );
    for s in &sizes {
        md.push_str(&format!(" {}×{}×{} |", s[0], s[1], s[2]));
    }
    md.push_str(
        " p |
|---|",
    );
    for _ in &sizes {
        md.push_str("---:|");
    }
    md.push_str(
        "---:|
",
    );
    for ((name, pts), p) in &scaling {
        md.push_str(&format!("| {name} |"));
        for (n, t) in pts {
            md.push_str(&format!(" {t:.0} µs ({n:.0} nodes) |"));
        }
        md.push_str(&format!(
            " {p:.2} |
"
        ));
    }
    Ok(md)
}

fn write_file(out: &Path, name: &str, text: String) -> Result<()> {
    let p = out.join(name);
    std::fs::write(&p, text).with_context(|| format!("writing {}", p.display()))
}
