//! `vesseld multirate`: what a slower physics costs the hand. A recorded
//! tool trace is replayed through a scene with the physics at several rates
//! (1 000, 500, 200, 100 Hz by default) while a haptic loop at 1 kHz
//! renders the multirate local model `F = F₀ + K (x − x₀)` of the latest
//! physics sample at the trace's position (the client library's
//! [`HapticRenderer`], as `vessel-haptic` runs it), and the rendered force
//! is compared with the force of the same scene stepped at 1 kHz.
//!
//! Ideal transport: a physics step ending at `t` sees the trace's pose at
//! `t` and its sample is rendered from `t` on. What is measured is the
//! physics rate and the local model alone; the server's tick latency adds
//! one tick to every row alike. Each row also gives the zero-order hold
//! (rendering `F₀` alone), to show what the stiffness `K` buys, and the
//! physics' median step, to show what the rate saves.

use crate::svg::{self, Series};
use anyhow::{Context, Result};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;
use vesselsim::trace::ToolTrace;
use vesselsim::{scene, Real, Vec3};
use vesselsim_clients::haptic::{HapticRenderer, LocalModel};

/// The haptic loop's rate and the reference physics rate (Hz).
const HAPTIC_HZ: Real = 1000.0;

#[derive(clap::Args)]
pub struct MultirateArgs {
    /// Scene file(s) with a tool (repeat for several).
    #[arg(long, required = true)]
    pub scene: Vec<PathBuf>,
    /// The tool trace to replay (CSV, as `vesseld run --trace`).
    #[arg(long)]
    pub trace: PathBuf,
    /// Physics rates (Hz), each dividing 1 000.
    #[arg(long, value_delimiter = ',', default_value = "1000,500,200,100")]
    pub rates: Vec<Real>,
    /// Times (s) that split the trace into phases reported apart (e.g.
    /// press, slide, release: `0.5,1.0,1.5`).
    #[arg(long, value_delimiter = ',')]
    pub phases: Vec<Real>,
    /// Output folder (multirate.md and .csv; per scene an SVG and the
    /// rendered force at every instant, multirate_K.csv).
    #[arg(long, default_value = "docs")]
    pub out: PathBuf,
}

/// One replay at one physics rate.
struct Replay {
    /// Rendered force at each haptic instant (local model of the latest sample).
    rendered: Vec<Vec3>,
    /// The latest sample's `F₀` alone at each haptic instant.
    held: Vec<Vec3>,
    /// Median physics step (µs).
    step_us: Real,
    nodes: usize,
}

/// The error of a rendered history against the reference.
struct Error {
    /// RMS over the instants where either is in contact, relative to the
    /// reference's largest force.
    rms: Real,
    /// Largest error (N).
    max_n: Real,
}

fn error(rendered: &[Vec3], reference: &[Vec3], counted: impl Fn(usize) -> bool) -> Error {
    let scale = reference
        .iter()
        .map(|f| f.norm())
        .fold(0.0, Real::max)
        .max(1e-30);
    let (mut sum, mut count, mut max_n) = (0.0, 0usize, 0.0f64);
    for (i, (r, f)) in rendered.iter().zip(reference).enumerate() {
        if (r.norm() == 0.0 && f.norm() == 0.0) || !counted(i) {
            continue;
        }
        let e = (r - f).norm();
        sum += e * e;
        count += 1;
        max_n = max_n.max(e);
    }
    Error {
        rms: (sum / count.max(1) as Real).sqrt() / scale,
        max_n,
    }
}

/// The haptic instants within `window` instants of a change of the
/// reference's contact (touch or release): there the reference itself
/// jumps from one millisecond to the next, and a slower physics cannot
/// follow within its period.
fn near_contact_changes(reference: &[Vec3], window: usize) -> Vec<bool> {
    let on: Vec<bool> = reference.iter().map(|f| f.norm() > 0.0).collect();
    let mut near = vec![false; on.len()];
    for i in 1..on.len() {
        if on[i] != on[i - 1] {
            let (a, b) = (i.saturating_sub(window), (i + window).min(on.len()));
            near[a..b].fill(true);
        }
    }
    near
}

/// Replays `trace` through the scene at `rate` Hz physics under a 1 kHz
/// haptic loop; a refused step ends the study with its reason.
fn replay(file: &Path, trace: &ToolTrace, rate: Real, instants: usize) -> Result<Replay> {
    let text = std::fs::read_to_string(file)
        .with_context(|| format!("{}: cannot read", file.display()))?;
    let dir = file.parent().unwrap_or(Path::new("."));
    let mut sim = scene::build(
        &file.display().to_string(),
        &text,
        &vesselsim_io::SceneDir::new(dir),
    )
    .with_context(|| format!("{}", file.display()))?;
    anyhow::ensure!(
        sim.contact.is_some(),
        "{}: the scene has no [tool]; the study renders the tool's force",
        file.display()
    );
    let dt = 1.0 / rate;
    sim.set_dt(dt)
        .map_err(|e| anyhow::anyhow!("{}: --rates {rate}: {e}", file.display()))?;
    sim.prepare();
    // No device limit and no staleness cut: the study measures the local
    // model itself, and a clamp would hide its error (a slow physics'
    // samples are up to 10 ms old by design, not stale).
    let renderer = HapticRenderer {
        max_force_n: Real::INFINITY,
        stale_after_s: Real::INFINITY,
    };
    let per = (HAPTIC_HZ / rate).round() as usize;
    let (mut rendered, mut held) = (Vec::with_capacity(instants), Vec::with_capacity(instants));
    let mut times = Vec::new();
    let mut hint = 0;
    let mut model = None;
    for i in 1..=instants {
        if i % per == 0 {
            let t = i as Real / HAPTIC_HZ;
            let (p, q) = trace.pose_at(t, &mut hint);
            let q = q.into_inner();
            sim.set_tool_pose([p.x, p.y, p.z], [q.w, q.i, q.j, q.k]);
            let t0 = Instant::now();
            let stepped = sim.step();
            times.push(t0.elapsed().as_secs_f64() * 1e6);
            stepped.map_err(|d| {
                anyhow::anyhow!(
                    "{}: physics at {rate} Hz: step {} refused: {d}",
                    file.display(),
                    sim.steps + 1
                )
            })?;
            let s = sim.tool_sample();
            let x0 = sim.contact.as_ref().map(|c| c.tool.pose.position);
            let x0 = x0.unwrap_or_else(Vec3::zeros);
            model = Some(LocalModel {
                in_contact: s.in_contact,
                force: [s.force.x, s.force.y, s.force.z],
                tool_position: [x0.x, x0.y, x0.z],
                stiffness: std::array::from_fn(|k| s.stiffness[(k / 3, k % 3)]),
                tick: sim.steps,
                fault: false,
            });
        }
        let x = trace.pose_at(i as Real / HAPTIC_HZ, &mut hint).0;
        let (f, f0) = match &model {
            Some(m) => (
                renderer.render(m, [x.x, x.y, x.z], 0.0).force,
                if m.in_contact { m.force } else { [0.0; 3] },
            ),
            None => ([0.0; 3], [0.0; 3]),
        };
        rendered.push(Vec3::from(f));
        held.push(Vec3::from(f0));
    }
    times.sort_by(|a, b| a.total_cmp(b));
    Ok(Replay {
        rendered,
        held,
        step_us: times.get(times.len() / 2).copied().unwrap_or(0.0),
        nodes: sim.mesh.nodes().len(),
    })
}

/// `vesseld multirate`.
pub fn run(args: &MultirateArgs) -> Result<ExitCode> {
    for &r in &args.rates {
        let per = HAPTIC_HZ / r;
        anyhow::ensure!(
            r > 0.0 && r <= HAPTIC_HZ && (per - per.round()).abs() < 1e-9,
            "--rates {r}: expected a rate in Hz that divides {HAPTIC_HZ}"
        );
    }
    let trace = vesselsim_io::trace::read(&args.trace).map_err(|e| anyhow::anyhow!("{e}"))?;
    let (t0, t1) = trace.span();
    anyhow::ensure!(
        t0 <= 0.0 && t1 >= 0.01,
        "{}: the trace spans {t0} to {t1} s; expected it to start at 0 and last at least 10 ms",
        args.trace.display()
    );
    let mut last = 0.0;
    for &t in &args.phases {
        anyhow::ensure!(
            t > last && t < t1,
            "--phases {t}: expected increasing times inside the trace (0 to {t1} s)"
        );
        last = t;
    }
    let instants = (t1 * HAPTIC_HZ).floor() as usize;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let mut md = header(args);
    let mut rows = Vec::new();
    for (si, file) in args.scene.iter().enumerate() {
        let (text, scene_rows) = scene_section(args, si, file, &trace, instants)?;
        md.push_str(&text);
        rows.extend(scene_rows);
    }
    let csv = crate::csv_out::table(
        &[
            "scene",
            "nodes",
            "rate_hz",
            "step_us",
            "sustained_rms_error",
            "sustained_max_error_n",
            "sustained_hold_rms_error",
            "rms_error",
            "max_error_n",
            "hold_rms_error",
        ],
        rows,
    );
    for (name, text) in [("multirate.md", md), ("multirate.csv", csv)] {
        let p = args.out.join(name);
        std::fs::write(&p, text).with_context(|| format!("writing {}", p.display()))?;
    }
    eprintln!("wrote {}/multirate.md", args.out.display());
    Ok(ExitCode::SUCCESS)
}

/// The report's title and the command that made it.
fn header(args: &MultirateArgs) -> String {
    let list = |v: &[Real]| {
        v.iter()
            .map(|r| r.to_string())
            .collect::<Vec<_>>()
            .join(",")
    };
    let phases = if args.phases.is_empty() {
        String::new()
    } else {
        format!(" --phases {}", list(&args.phases))
    };
    format!(
        "# Multirate haptics: the physics rate against the rendered force\n\n\
         `vesseld multirate --trace {} --rates {}{phases} {}` ({}). The haptic loop renders \
         `F₀ + K (x − x₀)` at 1 kHz from the latest physics sample; the reference is the \
         same scene stepped at 1 kHz. Error: RMS over the instants in contact, relative to the \
         reference's largest force; max in mN. *Hold* renders `F₀` alone. Step: median physics \
         step on this machine, single thread; CPU: step × rate.\n\n",
        args.trace.display(),
        list(&args.rates),
        args.scene
            .iter()
            .map(|s| format!("--scene {}", s.display()))
            .collect::<Vec<_>>()
            .join(" "),
        crate::sweep::today(),
    )
}

/// One scene: its reference, each rate's replay, the tables (overall and
/// per phase), the plot and the history; returns the Markdown and the
/// summary CSV rows.
fn scene_section(
    args: &MultirateArgs,
    si: usize,
    file: &Path,
    trace: &ToolTrace,
    instants: usize,
) -> Result<(String, Vec<Vec<String>>)> {
    eprintln!("… {}: reference at 1 kHz", file.display());
    let reference = replay(file, trace, HAPTIC_HZ, instants)?;
    let fmax = reference
        .rendered
        .iter()
        .map(|f| f.norm())
        .fold(0.0, Real::max);
    let window = args
        .rates
        .iter()
        .map(|r| (HAPTIC_HZ / r).round() as usize)
        .max()
        .unwrap_or(1);
    let near = near_contact_changes(&reference.rendered, window);
    let changes = near.iter().filter(|&&b| b).count();
    let mut md = format!(
        "## {} ({} nodes; largest reference force {:.1} mN)\n\n\
         {changes} of {instants} instants lie within {window} ms (the slowest physics \
         period) of a touch or a release of the reference; *sustained* leaves them out.\n\n\
         | physics rate | step | CPU | sustained: F₀ + K dx (max) | sustained: hold F₀ (max) \
         | all: F₀ + K dx (max) | all: hold F₀ |\n\
         |---:|---:|---:|---:|---:|---:|---:|\n",
        file.display(),
        reference.nodes,
        fmax * 1e3
    );
    let mut csv = Vec::new();
    let mut phases = phase_header(&args.phases, instants);
    let mut series = vec![Series {
        name: "1 kHz physics (reference)".into(),
        points: magnitude(&reference.rendered),
        line: true,
    }];
    let mut histories = Vec::new();
    for &rate in &args.rates {
        eprintln!("… {}: physics at {rate} Hz", file.display());
        let r = replay(file, trace, rate, instants)?;
        let f = &reference.rendered;
        let sustained = |i: usize| !near[i];
        let (e, h) = (error(&r.rendered, f, |_| true), error(&r.held, f, |_| true));
        let (es, hs) = (
            error(&r.rendered, f, sustained),
            error(&r.held, f, sustained),
        );
        md.push_str(&format!(
            "| {rate} Hz | {:.0} µs | {:.0} % | {:.2} % ({:.2} mN) | {:.2} % ({:.2} mN) | {:.2} % ({:.2} mN) | {:.2} % |\n",
            r.step_us,
            r.step_us * rate * 1e-4,
            es.rms * 100.0,
            es.max_n * 1e3,
            hs.rms * 100.0,
            hs.max_n * 1e3,
            e.rms * 100.0,
            e.max_n * 1e3,
            h.rms * 100.0,
        ));
        csv.push(vec![
            file.display().to_string(),
            r.nodes.to_string(),
            rate.to_string(),
            format!("{:.1}", r.step_us),
            format!("{:.6e}", es.rms),
            format!("{:.6e}", es.max_n),
            format!("{:.6e}", hs.rms),
            format!("{:.6e}", e.rms),
            format!("{:.6e}", e.max_n),
            format!("{:.6e}", h.rms),
        ]);
        phases.push_str(&phase_row(rate, &args.phases, &r, f));
        if rate < HAPTIC_HZ {
            series.push(Series {
                name: format!("{rate} Hz physics, F₀ + K dx"),
                points: magnitude(&r.rendered),
                line: true,
            });
        }
        histories.push((rate, r.rendered));
    }
    if !args.phases.is_empty() {
        md.push('\n');
        md.push_str(&phases);
    }
    let write = |name: String, text: String| {
        let p = args.out.join(&name);
        std::fs::write(&p, text).with_context(|| format!("writing {}", p.display()))
    };
    write(
        format!("multirate_{si}.csv"),
        history_csv(&reference.rendered, &histories),
    )?;
    let name = format!("multirate_{si}.svg");
    write(
        name.clone(),
        svg::plot_linear(
            &format!("Rendered force at 1 kHz, {}", file.display()),
            "time (s)",
            "|F| (mN)",
            &series,
        )
        .map_err(anyhow::Error::msg)?,
    )?;
    md.push_str(&format!("\n![rendered force]({name})\n\n"));
    Ok((md, csv))
}

/// The haptic instants of phase `k` of `bounds` (times in s).
fn phase_range(bounds: &[Real], k: usize, instants: usize) -> std::ops::Range<usize> {
    let at = |t: Real| ((t * HAPTIC_HZ).round() as usize).min(instants);
    let start = if k == 0 { 0 } else { at(bounds[k - 1]) };
    let end = bounds.get(k).map_or(instants, |&t| at(t));
    start..end
}

/// The per-phase table's head: one column per phase, both renderings.
fn phase_header(bounds: &[Real], instants: usize) -> String {
    let mut s = String::from("Per phase of the trace, error with K / hold F₀:\n\n| physics rate |");
    for k in 0..=bounds.len() {
        let r = phase_range(bounds, k, instants);
        s.push_str(&format!(
            " {:.2}–{:.2} s |",
            r.start as Real / HAPTIC_HZ,
            r.end as Real / HAPTIC_HZ
        ));
    }
    s.push_str("\n|---:|");
    s.push_str(&"---:|".repeat(bounds.len() + 1));
    s.push('\n');
    s
}

fn phase_row(rate: Real, bounds: &[Real], r: &Replay, reference: &[Vec3]) -> String {
    let mut s = format!("| {rate} Hz |");
    for k in 0..=bounds.len() {
        let range = phase_range(bounds, k, reference.len());
        let inside = |i: usize| range.contains(&i);
        let (e, h) = (
            error(&r.rendered, reference, inside),
            error(&r.held, reference, inside),
        );
        s.push_str(&format!(
            " {:.2} % / {:.2} % |",
            e.rms * 100.0,
            h.rms * 100.0
        ));
    }
    s.push('\n');
    s
}

/// The rendered forces at every haptic instant: the reference's, then
/// each rate's (N).
fn history_csv(reference: &[Vec3], rates: &[(Real, Vec<Vec3>)]) -> String {
    let mut header: Vec<String> = ["t_s", "ref_fx", "ref_fy", "ref_fz"]
        .map(String::from)
        .into();
    for (rate, _) in rates {
        header.extend(["fx", "fy", "fz"].map(|c| format!("{c}_{rate}hz")));
    }
    let header: Vec<&str> = header.iter().map(String::as_str).collect();
    let forces = |g: Vec3| [g.x, g.y, g.z].map(|c| format!("{c:e}"));
    let rows = reference.iter().enumerate().map(|(i, f)| {
        let mut row = vec![format!("{:.3}", (i + 1) as Real / HAPTIC_HZ)];
        row.extend(forces(*f));
        for (_, h) in rates {
            row.extend(forces(h[i]));
        }
        row
    });
    crate::csv_out::table(&header, rows)
}

/// `(t, |F| in mN)` at every haptic instant.
fn magnitude(f: &[Vec3]) -> Vec<(Real, Real)> {
    f.iter()
        .enumerate()
        .map(|(i, v)| ((i + 1) as Real / HAPTIC_HZ, v.norm() * 1e3))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_error_counts_only_instants_in_contact_and_is_relative_to_the_peak() {
        let reference = [
            Vec3::zeros(),
            Vec3::new(0.0, 0.0, 2.0),
            Vec3::new(0.0, 0.0, 1.0),
        ];
        let rendered = [
            Vec3::zeros(),
            Vec3::new(0.0, 0.0, 2.0),
            Vec3::new(0.0, 0.0, 0.0),
        ];
        let e = error(&rendered, &reference, |_| true);
        // Two instants counted (one exact, one 1 N off): RMS √(1/2) N over a 2 N peak.
        assert!((e.rms - (0.5f64).sqrt() / 2.0).abs() < 1e-12, "{}", e.rms);
        assert_eq!(e.max_n, 1.0);
        // Leaving out the last instant leaves only the exact one.
        let e = error(&rendered, &reference, |i| i < 2);
        assert_eq!((e.rms, e.max_n), (0.0, 0.0));
    }

    #[test]
    fn phases_cover_the_trace_once() {
        // 2 000 instants split at 0.5, 1.0 and 1.5 s: four phases end to end.
        let b = [0.5, 1.0, 1.5];
        let r: Vec<_> = (0..4).map(|k| phase_range(&b, k, 2000)).collect();
        assert_eq!(r, vec![0..500, 500..1000, 1000..1500, 1500..2000]);
        assert_eq!(phase_range(&[], 0, 2000), 0..2000);
    }

    #[test]
    fn instants_near_a_touch_or_a_release_are_marked() {
        let z = Vec3::zeros();
        let f = Vec3::x();
        let reference = [z, z, z, f, f, f, f, f, z, z];
        let near = near_contact_changes(&reference, 1);
        // Touch between 2 and 3, release between 7 and 8.
        let expect = [
            false, false, true, true, false, false, false, true, true, false,
        ];
        assert_eq!(near, expect);
    }
}
