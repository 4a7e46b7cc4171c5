//! The reference design's other two measurements: static response curves
//! and step-time scaling with mesh size.

use super::scene::*;
use anyhow::Result;
use std::path::Path;
use std::time::Instant;
use vesselsim::scene;
use vesselsim::{Real, Vec3};

/// A named curve of (x, y) points.
pub type Curve = (String, Vec<(Real, Real)>);

/// Response curves, as the reference design measured them: the static
/// force–indentation curve at a wall node (the mid-length outer node at
/// +x, pushed inward) for each model and several Young's moduli. Linear
/// models give straight lines; non-linear ones curve.
pub fn response_curves(models: &[&str], youngs: &[Real], forces: &[Real]) -> Result<Vec<Curve>> {
    use vesselsim::physics::linalg::CgSettings;
    use vesselsim::physics::statics::solve_static;
    let mut out = Vec::new();
    for &model in models {
        for &e in youngs {
            let mut curve = vec![(0.0, 0.0)];
            for &f in forces {
                let text = response_scene(model, e, f);
                let mut sim = scene::build(
                    "response",
                    &text,
                    &vesselsim_io::SceneDir::new(Path::new(".")),
                )?;
                // The outer node at +x, mid-length: move the load there.
                let node = sim
                    .mesh
                    .nodes()
                    .iter()
                    .enumerate()
                    .min_by(|a, b| {
                        let d = |p: &Vec3| (p - Vec3::new(0.0036, 0.0, 0.015)).norm();
                        d(a.1).total_cmp(&d(b.1))
                    })
                    .map(|(i, _)| i)
                    .unwrap_or(0);
                sim.system.loads.clear();
                sim.system.applied[node] = Vec3::new(-f, 0.0, 0.0);
                let mut x = sim.state.x.clone();
                let r = solve_static(
                    &sim.system,
                    &mut x,
                    1e-8,
                    30,
                    CgSettings {
                        max_iterations: 20_000,
                        tolerance: 1e-10,
                    },
                );
                let indent = -(x[node] - sim.mesh.nodes()[node]).x;
                if r.relative_residual.is_finite() && indent.is_finite() {
                    curve.push((indent * 1e3, f));
                }
            }
            out.push((format!("{model}, E = {:.0} kPa", e * 1e-3), curve));
        }
    }
    Ok(out)
}

/// Step time against node count for each model (single thread, CG with the
/// default preconditioner), and the fitted exponent of `time ∝ nodes^p`.
pub fn scaling(models: &[&str], sizes: &[[usize; 3]], steps: u64) -> Result<Vec<(Curve, Real)>> {
    let mut out = Vec::new();
    for &model in models {
        let mut pts = Vec::new();
        for &[around, along, through] in sizes {
            let text = scaling_scene(model, [around, along, through]);
            let mut sim = scene::build(
                "scaling",
                &text,
                &vesselsim_io::SceneDir::new(Path::new(".")),
            )?;
            eprintln!("… scaling {model}: {} nodes", sim.mesh.nodes().len());
            sim.prepare();
            sim.step()
                .map_err(|d| anyhow::anyhow!("scaling {model}: step refused: {d}"))?;
            // The 100k-node tube takes seconds a step for the non-linear
            // models: fewer samples there keep the run within minutes.
            let steps = if sim.mesh.nodes().len() > 50_000 {
                steps.min(5)
            } else {
                steps
            };
            let mut times = vesselsim::batch::step_times();
            for _ in 0..steps {
                let t0 = Instant::now();
                sim.step()
                    .map_err(|d| anyhow::anyhow!("scaling {model}: step refused: {d}"))?;
                times.saturating_record((t0.elapsed().as_nanos() as u64).max(1));
            }
            let median_us = vesselsim::batch::percentiles(&times).p50;
            pts.push((sim.mesh.nodes().len() as Real, median_us));
        }
        // Least squares on the logs.
        let n = pts.len() as Real;
        let (sx, sy) = pts
            .iter()
            .fold((0.0, 0.0), |(a, b), p| (a + p.0.ln(), b + p.1.ln()));
        let (mx, my) = (sx / n, sy / n);
        let (num, den) = pts.iter().fold((0.0, 0.0), |(a, b), p| {
            (
                a + (p.0.ln() - mx) * (p.1.ln() - my),
                b + (p.0.ln() - mx).powi(2),
            )
        });
        let exponent = if den > 0.0 { num / den } else { 0.0 };
        out.push(((model.to_string(), pts), exponent));
    }
    Ok(out)
}
