//! A small SVG writer for the sweep's plots: log–log scatter series with
//! an optional polyline (the Pareto front) per series. Written here rather
//! than pulled in with a plotting crate: a few scatter plots do not justify
//! a minute more of compile time on every CI run.

use std::fmt::Write;

pub struct Series {
    pub name: String,
    /// (x, y), both > 0.
    pub points: Vec<(f64, f64)>,
    /// Connected with a line (the Pareto front) instead of dots.
    pub line: bool,
}

const COLOURS: [&str; 8] = [
    "#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf",
];

/// What a plot marks besides its series: a vertical line at an x (a
/// rate a user must reach, with its name) and named points.
#[derive(Default)]
pub struct Marks<'a> {
    pub x_line: Option<(f64, &'a str)>,
    /// (x, y, text): a label beside the point.
    pub labels: &'a [(f64, f64, String)],
}

/// A log–log plot of `series`, `title` above, axis labels.
pub fn plot(title: &str, x_label: &str, y_label: &str, series: &[Series]) -> String {
    plot_axes(title, x_label, y_label, series, true, &Marks::default())
}

/// A log–log plot with `marks` drawn over the series.
pub fn plot_marked(
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    marks: &Marks,
) -> String {
    plot_axes(title, x_label, y_label, series, true, marks)
}

/// A linear plot (axes from zero), lines joining each series' points.
pub fn plot_linear(title: &str, x_label: &str, y_label: &str, series: &[Series]) -> String {
    plot_axes(title, x_label, y_label, series, false, &Marks::default())
}

fn plot_axes(
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    log: bool,
    marks: &Marks,
) -> String {
    let (w, h, ml, mr, mt, mb) = (820.0, 560.0, 80.0, 200.0, 40.0, 60.0);
    let keep = |p: &(f64, f64)| {
        if log {
            p.0 > 0.0 && p.1 > 0.0
        } else {
            p.0.is_finite() && p.1.is_finite()
        }
    };
    let pts = series
        .iter()
        .flat_map(|s| s.points.iter())
        .filter(|p| keep(p));
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, 0.0f64, f64::INFINITY, 0.0f64);
    for &(x, y) in pts {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if !x0.is_finite() {
        (x0, x1, y0, y1) = (1.0, 10.0, 1.0, 10.0);
    }
    if let Some((x, _)) = marks.x_line {
        // The marked rate is always on the axis, even when every point is
        // on one side of it.
        x0 = x0.min(x);
        x1 = x1.max(x);
    }
    let tr = |v: f64| if log { v.log10() } else { v };
    let (lx0, lx1, ly0, ly1) = if log {
        (
            x0.log10().floor(),
            x1.log10().ceil().max(x0.log10().floor() + 1.0),
            y0.log10().floor(),
            y1.log10().ceil().max(y0.log10().floor() + 1.0),
        )
    } else {
        (
            0.0f64.min(x0),
            x1.max(1e-30) * 1.05,
            0.0f64.min(y0),
            y1.max(1e-30) * 1.05,
        )
    };
    let px = |x: f64| ml + (tr(x) - lx0) / (lx1 - lx0) * (w - ml - mr);
    let py = |y: f64| h - mb - (tr(y) - ly0) / (ly1 - ly0) * (h - mt - mb);
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" font-family="sans-serif" font-size="12">"#
    );
    let _ = writeln!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
    let _ = writeln!(
        s,
        r#"<text x="{}" y="22" font-size="15" text-anchor="middle">{}</text>"#,
        (w - mr + ml) / 2.0,
        esc(title)
    );
    // Grid and ticks: powers of ten (log) or five even steps (linear).
    let ticks = |lo: f64, hi: f64| -> Vec<(f64, String)> {
        if log {
            ((lo as i32)..=(hi as i32))
                .map(|k| (10f64.powi(k), format!("1e{k}")))
                .collect()
        } else {
            (0..=5)
                .map(|i| {
                    let v = lo + (hi - lo) * i as f64 / 5.0;
                    (v, format!("{v:.3}"))
                })
                .collect()
        }
    };
    for (v, label) in ticks(lx0, lx1) {
        let x = px(v);
        let _ = writeln!(
            s,
            r##"<line x1="{x}" y1="{mt}" x2="{x}" y2="{}" stroke="#ddd"/><text x="{x}" y="{}" text-anchor="middle">{label}</text>"##,
            h - mb,
            h - mb + 16.0
        );
    }
    for (v, label) in ticks(ly0, ly1) {
        let y = py(v);
        let _ = writeln!(
            s,
            r##"<line x1="{ml}" y1="{y}" x2="{}" y2="{y}" stroke="#ddd"/><text x="{}" y="{}" text-anchor="end">{label}</text>"##,
            w - mr,
            ml - 6.0,
            y + 4.0
        );
    }
    let _ = writeln!(
        s,
        r#"<rect x="{ml}" y="{mt}" width="{}" height="{}" fill="none" stroke="black"/>"#,
        w - ml - mr,
        h - mt - mb
    );
    let _ = writeln!(
        s,
        r#"<text x="{}" y="{}" text-anchor="middle">{}</text>"#,
        (w - mr + ml) / 2.0,
        h - 18.0,
        esc(x_label)
    );
    let _ = writeln!(
        s,
        r#"<text x="18" y="{}" text-anchor="middle" transform="rotate(-90 18 {})">{}</text>"#,
        (h - mb + mt) / 2.0,
        (h - mb + mt) / 2.0,
        esc(y_label)
    );
    for (legend, (k, se)) in series.iter().enumerate().enumerate() {
        let c = COLOURS[k % COLOURS.len()];
        let visible: Vec<(f64, f64)> = se.points.iter().copied().filter(keep).collect();
        if se.line {
            let path: Vec<String> = visible
                .iter()
                .map(|&(x, y)| format!("{:.1},{:.1}", px(x), py(y)))
                .collect();
            let _ = writeln!(
                s,
                r#"<polyline points="{}" fill="none" stroke="{c}" stroke-width="1.5" stroke-dasharray="4 3"/>"#,
                path.join(" ")
            );
        } else {
            for &(x, y) in &visible {
                let _ = writeln!(
                    s,
                    r#"<circle cx="{:.1}" cy="{:.1}" r="3.5" fill="{c}" fill-opacity="0.75"/>"#,
                    px(x),
                    py(y)
                );
            }
        }
        let ly = mt + 14.0 + 18.0 * legend as f64;
        let lx = w - mr + 12.0;
        if se.line {
            let _ = writeln!(
                s,
                r#"<line x1="{lx}" y1="{}" x2="{}" y2="{}" stroke="{c}" stroke-dasharray="4 3"/>"#,
                ly - 4.0,
                lx + 14.0,
                ly - 4.0
            );
        } else {
            let _ = writeln!(
                s,
                r#"<circle cx="{}" cy="{}" r="4" fill="{c}"/>"#,
                lx + 7.0,
                ly - 4.0
            );
        }
        let _ = writeln!(
            s,
            r#"<text x="{}" y="{ly}">{}</text>"#,
            lx + 20.0,
            esc(&se.name)
        );
    }
    if let Some((x, name)) = marks.x_line {
        // Only within the axes: a rate off the plot is not drawn at its edge.
        let xp = px(x);
        if (ml..=w - mr).contains(&xp) {
            let _ = writeln!(
                s,
                r##"<line x1="{xp:.1}" y1="{mt}" x2="{xp:.1}" y2="{}" stroke="#555" stroke-width="1.2" stroke-dasharray="8 4"/><text x="{:.1}" y="{}" fill="#555">{}</text>"##,
                h - mb,
                xp + 4.0,
                mt + 14.0,
                esc(name)
            );
        }
    }
    for (x, y, text) in marks.labels {
        if keep(&(*x, *y)) {
            let _ = writeln!(
                s,
                r##"<text x="{:.1}" y="{:.1}" font-size="9" fill="#333">{}</text>"##,
                px(*x) + 5.0,
                py(*y) - 5.0,
                esc(text)
            );
        }
    }
    s.push_str("</svg>\n");
    s
}

fn esc(t: &str) -> String {
    t.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// The points no other point beats on both (higher x, lower y): the Pareto
/// front of error against step rate, sorted by x.
pub fn pareto(points: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let mut p: Vec<(f64, f64)> = points
        .iter()
        .copied()
        .filter(|q| q.0 > 0.0 && q.1 > 0.0)
        .collect();
    // Fastest first; keep each point more accurate than all faster ones.
    p.sort_by(|a, b| b.0.total_cmp(&a.0));
    let mut front = Vec::new();
    let mut best = f64::INFINITY;
    for q in p {
        if q.1 < best {
            best = q.1;
            front.push(q);
        }
    }
    front.reverse();
    front
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_pareto_front_keeps_only_undominated_points() {
        let pts = [
            (100.0, 0.1),
            (50.0, 0.05),
            (80.0, 0.2),
            (10.0, 0.01),
            (20.0, 0.5),
        ];
        let f = pareto(&pts);
        assert_eq!(f, vec![(10.0, 0.01), (50.0, 0.05), (100.0, 0.1)]);
        let svg = plot(
            "t",
            "x",
            "y",
            &[Series {
                name: "a".into(),
                points: pts.to_vec(),
                line: false,
            }],
        );
        assert!(svg.starts_with("<svg") && svg.matches("<circle").count() == 5 + 1);
    }
}
