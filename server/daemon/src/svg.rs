//! The sweep's and multirate's plots, drawn by plotters into SVG: log–log
//! or linear scatter series, a polyline per series that asks for one (the
//! Pareto front), a marked rate and labelled points. The legend sits in
//! its own column right of the axes, so it covers no point.

use plotters::coord::ranged1d::{Ranged, ValueFormatter};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

pub struct Series {
    pub name: String,
    /// (x, y), both > 0.
    pub points: Vec<(f64, f64)>,
    /// Connected with a line (the Pareto front) instead of dots.
    pub line: bool,
}

const COLOURS: [RGBColor; 8] = [
    RGBColor(0x1f, 0x77, 0xb4),
    RGBColor(0xd6, 0x27, 0x28),
    RGBColor(0x2c, 0xa0, 0x2c),
    RGBColor(0x94, 0x67, 0xbd),
    RGBColor(0xff, 0x7f, 0x0e),
    RGBColor(0x8c, 0x56, 0x4b),
    RGBColor(0xe3, 0x77, 0xc2),
    RGBColor(0x17, 0xbe, 0xcf),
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
pub fn plot(
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
) -> Result<String, String> {
    plot_axes(title, x_label, y_label, series, true, &Marks::default())
}

/// A log–log plot with `marks` drawn over the series.
pub fn plot_marked(
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    marks: &Marks,
) -> Result<String, String> {
    plot_axes(title, x_label, y_label, series, true, marks)
}

/// A linear plot (axes from zero), lines joining each series' points.
pub fn plot_linear(
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
) -> Result<String, String> {
    plot_axes(title, x_label, y_label, series, false, &Marks::default())
}

/// What a plot shows, and which points its axes can draw (positive on a
/// log axis, finite on a linear one).
struct Figure<'a> {
    series: &'a [Series],
    marks: &'a Marks<'a>,
    log: bool,
}

impl Figure<'_> {
    fn keep(&self, p: &(f64, f64)) -> bool {
        if self.log {
            p.0 > 0.0 && p.1 > 0.0
        } else {
            p.0.is_finite() && p.1.is_finite()
        }
    }

    /// The axes' ranges: every kept point and the marked rate; whole
    /// decades on a log axis, from zero (or below) on a linear one.
    fn ranges(&self) -> ((f64, f64), (f64, f64)) {
        let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, 0.0f64, f64::INFINITY, 0.0f64);
        for &(x, y) in self.series.iter().flat_map(|s| s.points.iter()) {
            if self.keep(&(x, y)) {
                (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
            }
        }
        if !x0.is_finite() {
            (x0, x1, y0, y1) = (1.0, 10.0, 1.0, 10.0);
        }
        if let Some((x, _)) = self.marks.x_line {
            // The marked rate is always on the axis, even when every point
            // is on one side of it.
            (x0, x1) = (x0.min(x), x1.max(x));
        }
        let decades = |lo: f64, hi: f64| {
            let (a, b) = (lo.log10().floor(), hi.log10().ceil());
            (10f64.powf(a), 10f64.powf(b.max(a + 1.0)))
        };
        let from_zero = |lo: f64, hi: f64| (lo.min(0.0), hi.max(1e-30) * 1.05);
        if self.log {
            (decades(x0, x1), decades(y0, y1))
        } else {
            (from_zero(x0, x1), from_zero(y0, y1))
        }
    }
}

fn plot_axes(
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    log: bool,
    marks: &Marks,
) -> Result<String, String> {
    let fig = Figure { series, marks, log };
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, (960, 560)).into_drawing_area();
        // Into a string nothing fails but a bug; a plot that did is the
        // report's error, not a half-drawn file.
        draw(&root, &fig, [title, x_label, y_label]).map_err(|e| format!("plot {title:?}: {e}"))?;
    }
    Ok(out)
}

type Area<'b> = DrawingArea<SVGBackend<'b>, plotters::coord::Shift>;
type DrawError = DrawingAreaErrorKind<std::io::Error>;

/// The frame, the axes and everything on them, and the legend.
fn draw(root: &Area, fig: &Figure, [title, x_label, y_label]: [&str; 3]) -> Result<(), String> {
    let e = |e: DrawError| e.to_string();
    root.fill(&WHITE).map_err(e)?;
    let root = root.titled(title, ("sans-serif", 17)).map_err(e)?;
    // The legend's own column: no legend box over the points.
    let (axes, legend) = root.split_horizontally(700);
    let ((x0, x1), (y0, y1)) = fig.ranges();
    let mut builder = ChartBuilder::on(&axes);
    builder
        .margin(12)
        .x_label_area_size(42)
        .y_label_area_size(72);
    if fig.log {
        let mut chart = builder
            .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())
            .map_err(e)?;
        on_axes(&mut chart, fig, x_label, y_label)?;
    } else {
        let mut chart = builder
            .build_cartesian_2d(RangedCoordf64::from(x0..x1), RangedCoordf64::from(y0..y1))
            .map_err(e)?;
        on_axes(&mut chart, fig, x_label, y_label)?;
    }
    draw_legend(&legend, fig.series).map_err(e)
}

fn on_axes<X, Y>(
    chart: &mut ChartContext<'_, SVGBackend<'_>, Cartesian2d<X, Y>>,
    fig: &Figure,
    x_label: &str,
    y_label: &str,
) -> Result<(), String>
where
    X: Ranged<ValueType = f64> + ValueFormatter<f64>,
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    let e = |e: DrawError| e.to_string();
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .light_line_style(WHITE)
        .bold_line_style(RGBColor(0xdd, 0xdd, 0xdd))
        .draw()
        .map_err(e)?;
    for (k, se) in fig.series.iter().enumerate() {
        let c = COLOURS[k % COLOURS.len()];
        let visible: Vec<(f64, f64)> = se.points.iter().copied().filter(|p| fig.keep(p)).collect();
        if se.line {
            chart
                .draw_series(LineSeries::new(visible, c.stroke_width(2)))
                .map_err(e)?;
        } else {
            chart
                .draw_series(
                    visible
                        .into_iter()
                        .map(|p| Circle::new(p, 3.5, c.mix(0.75).filled())),
                )
                .map_err(e)?;
        }
    }
    let (xs, ys) = (chart.x_range(), chart.y_range());
    if let Some((x, name)) = fig.marks.x_line {
        let grey = RGBColor(0x55, 0x55, 0x55);
        // Only within the axes: a rate off the plot is not drawn at its edge.
        if xs.start <= x && x <= xs.end {
            chart
                .draw_series(DashedLineSeries::new(
                    [(x, ys.start), (x, ys.end)],
                    8,
                    4,
                    grey.stroke_width(1),
                ))
                .map_err(e)?;
            chart
                .draw_series(std::iter::once(Text::new(
                    name.to_string(),
                    (x, ys.end),
                    ("sans-serif", 12).into_font().color(&grey),
                )))
                .map_err(e)?;
        }
    }
    let label = ("sans-serif", 9)
        .into_font()
        .color(&RGBColor(0x33, 0x33, 0x33));
    for (x, y, text) in fig.marks.labels.iter().filter(|l| fig.keep(&(l.0, l.1))) {
        chart
            .draw_series(std::iter::once(Text::new(
                text.clone(),
                (*x, *y),
                label.clone(),
            )))
            .map_err(e)?;
    }
    Ok(())
}

/// One row per series, its mark and its name, in the column beside the
/// axes.
fn draw_legend(area: &Area, series: &[Series]) -> Result<(), DrawError> {
    for (k, se) in series.iter().enumerate() {
        let c = COLOURS[k % COLOURS.len()];
        let y = 30 + 18 * k as i32;
        if se.line {
            area.draw(&PathElement::new([(8, y), (22, y)], c.stroke_width(2)))?;
        } else {
            area.draw(&Circle::new((15, y), 3.5, c.mix(0.75).filled()))?;
        }
        area.draw(&Text::new(se.name.clone(), (28, y - 6), ("sans-serif", 12)))?;
    }
    Ok(())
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

/// The text of every `<text>` element, trimmed (tests read plots by it).
#[cfg(test)]
pub(crate) fn texts(svg: &str) -> Vec<String> {
    svg.split("<text")
        .skip(1)
        .filter_map(|t| {
            Some(
                t.split_once('>')?
                    .1
                    .split_once("</text>")?
                    .0
                    .trim()
                    .to_string(),
            )
        })
        .collect()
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
        )
        .unwrap();
        assert!(svg.starts_with("<svg") && svg.matches("<circle").count() == 5 + 1);
    }

    #[test]
    fn marks_labels_and_the_legend_are_drawn_and_the_legend_is_beside_the_axes() {
        let series = [
            Series {
                name: "fem-corotational 12×8×1 direct".into(),
                points: vec![(300.0, 0.2), (3000.0, 0.02)],
                line: false,
            },
            Series {
                name: "Pareto front".into(),
                points: vec![(300.0, 0.2), (3000.0, 0.02)],
                line: true,
            },
        ];
        let labels = [(3000.0, 0.02, "p2 <fine>".to_string())];
        let svg = plot_marked(
            "error & rate",
            "steps/s",
            "error",
            &series,
            &Marks {
                x_line: Some((1000.0, "1 kHz")),
                labels: &labels,
            },
        )
        .unwrap();
        let shown = texts(&svg);
        for text in [
            "1 kHz",
            "Pareto front",
            "fem-corotational 12×8×1 direct",
            "p2 &lt;fine&gt;",
            "error &amp; rate",
        ] {
            assert!(shown.iter().any(|t| t == text), "{text} not in {shown:?}");
        }
        // The legend's names start right of the axes' last x.
        let right_of_axes = svg
            .split("<text")
            .filter(|t| t.contains("Pareto front"))
            .filter_map(|t| {
                t.split("x=\"")
                    .nth(1)?
                    .split('"')
                    .next()?
                    .parse::<f64>()
                    .ok()
            })
            .all(|x| x > 700.0);
        assert!(right_of_axes, "the legend is over the axes");
        assert_eq!(svg.matches("<circle").count(), 2 + 1);
    }
}
