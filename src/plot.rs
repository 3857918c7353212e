//! Small SVG line plots on log-log or linear axes (`grainflow sweep`, the validation figures), with
//! no plotting dependency.

/// One series: label and points `(x, y)`; non-positive values are skipped on log axes, non-finite
/// ones on both.
#[derive(Clone, Debug)]
pub struct Series {
    pub label: String,
    pub points: Vec<(f64, f64)>,
}

fn nice_decades(lo: f64, hi: f64) -> (f64, f64) {
    (
        lo.log10().floor(),
        hi.log10().ceil().max(lo.log10().floor() + 1.0),
    )
}

/// Renders an SVG with log-log axes, decade grid lines, labels and a legend.
pub fn loglog_svg(title: &str, xlabel: &str, ylabel: &str, series: &[Series]) -> String {
    svg(title, xlabel, ylabel, series, Axes::LogLog)
}

/// Renders an SVG with linear axes (ticks at 1, 2 or 5 × 10^k), labels and a legend.
pub fn linear_svg(title: &str, xlabel: &str, ylabel: &str, series: &[Series]) -> String {
    svg(title, xlabel, ylabel, series, Axes::Linear)
}

#[derive(Clone, Copy, PartialEq)]
enum Axes {
    LogLog,
    Linear,
}

/// A tick step of 1, 2 or 5 × 10^k giving at most about eight intervals over `[lo, hi]`.
fn nice_step(lo: f64, hi: f64) -> f64 {
    let raw = ((hi - lo) / 8.0).max(f64::MIN_POSITIVE);
    let k = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * k)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * k)
}

/// The axis range and tick positions (in plot coordinates: log10 values on log axes).
fn axis(lo: f64, hi: f64, axes: Axes, empty: bool) -> (f64, f64, Vec<(f64, String)>) {
    if empty {
        return (0.0, 1.0, vec![(0.0, "0".into()), (1.0, "1".into())]);
    }
    match axes {
        Axes::LogLog => {
            let (a, b) = nice_decades(lo, hi);
            let ticks = ((a as i64)..=(b as i64))
                .map(|d| (d as f64, format!("1e{d}")))
                .collect();
            (a, b, ticks)
        }
        Axes::Linear => {
            let (lo, hi) = if hi > lo {
                (lo, hi)
            } else {
                (lo - 0.5 * lo.abs().max(1.0), hi + 0.5 * hi.abs().max(1.0))
            };
            let st = nice_step(lo, hi);
            let (a, b) = ((lo / st).floor() * st, (hi / st).ceil() * st);
            let n = ((b - a) / st).round() as i64;
            let ticks = (0..=n)
                .map(|i| {
                    let v = a + i as f64 * st;
                    (v, format!("{}", (v / st).round() * st))
                })
                .collect();
            (a, b, ticks)
        }
    }
}

fn svg(title: &str, xlabel: &str, ylabel: &str, series: &[Series], axes: Axes) -> String {
    let (w, h, ml, mr, mt, mb) = (640.0, 440.0, 80.0, 20.0, 40.0, 60.0);
    let keep = |x: f64, y: f64| {
        x.is_finite() && y.is_finite() && (axes == Axes::Linear || (x > 0.0 && y > 0.0))
    };
    let tr = |v: f64| if axes == Axes::LogLog { v.log10() } else { v };
    let pts: Vec<(f64, f64)> = series
        .iter()
        .flat_map(|s| s.points.iter().copied())
        .filter(|(x, y)| keep(*x, *y))
        .collect();
    let (xmin, xmax) = pts
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.0), b.max(p.0)));
    let (ymin, ymax) = pts
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.1), b.max(p.1)));
    let (x0, x1, xticks) = axis(xmin, xmax, axes, pts.is_empty());
    let (y0, y1, yticks) = axis(ymin, ymax, axes, pts.is_empty());
    // Plot coordinates (log10 values on log axes) to pixels, and data values to pixels.
    let px = |t: f64| ml + (t - x0) / (x1 - x0) * (w - ml - mr);
    let py = |t: f64| h - mb - (t - y0) / (y1 - y0) * (h - mt - mb);
    let sx = |x: f64| px(tr(x));
    let sy = |y: f64| py(tr(y));
    let mut s = format!("<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" font-family=\"sans-serif\" font-size=\"12\">\n");
    s.push_str(&format!(
        "<rect width=\"{w}\" height=\"{h}\" fill=\"white\"/>\n"
    ));
    s.push_str(&format!(
        "<text x=\"{}\" y=\"24\" text-anchor=\"middle\" font-size=\"14\">{title}</text>\n",
        w / 2.0
    ));
    for (t, label) in &xticks {
        let x = px(*t);
        s.push_str(&format!(
            "<line x1=\"{x}\" y1=\"{mt}\" x2=\"{x}\" y2=\"{}\" stroke=\"#ddd\"/>\n",
            h - mb
        ));
        s.push_str(&format!(
            "<text x=\"{x}\" y=\"{}\" text-anchor=\"middle\">{label}</text>\n",
            h - mb + 16.0
        ));
    }
    for (t, label) in &yticks {
        let y = py(*t);
        s.push_str(&format!(
            "<line x1=\"{ml}\" y1=\"{y}\" x2=\"{}\" y2=\"{y}\" stroke=\"#ddd\"/>\n",
            w - mr
        ));
        s.push_str(&format!(
            "<text x=\"{}\" y=\"{}\" text-anchor=\"end\">{label}</text>\n",
            ml - 6.0,
            y + 4.0
        ));
    }
    s.push_str(&format!(
        "<rect x=\"{ml}\" y=\"{mt}\" width=\"{}\" height=\"{}\" fill=\"none\" stroke=\"black\"/>\n",
        w - ml - mr,
        h - mt - mb
    ));
    s.push_str(&format!(
        "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">{xlabel}</text>\n",
        (w + ml - mr) / 2.0,
        h - 16.0
    ));
    s.push_str(&format!("<text x=\"18\" y=\"{}\" text-anchor=\"middle\" transform=\"rotate(-90 18 {})\">{ylabel}</text>\n", (h - mb + mt) / 2.0, (h - mb + mt) / 2.0));
    let colors = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e"];
    for (i, se) in series.iter().enumerate() {
        let c = colors[i % colors.len()];
        let p: Vec<String> = se
            .points
            .iter()
            .filter(|(x, y)| keep(*x, *y))
            .map(|(x, y)| format!("{:.2},{:.2}", sx(*x), sy(*y)))
            .collect();
        s.push_str(&format!(
            "<polyline fill=\"none\" stroke=\"{c}\" stroke-width=\"2\" points=\"{}\"/>\n",
            p.join(" ")
        ));
        for q in &p {
            let (a, b) = q.split_once(',').unwrap_or(("0", "0"));
            s.push_str(&format!(
                "<circle cx=\"{a}\" cy=\"{b}\" r=\"3\" fill=\"{c}\"/>\n"
            ));
        }
        s.push_str(&format!(
            "<text x=\"{}\" y=\"{}\" fill=\"{c}\">{}</text>\n",
            ml + 10.0,
            mt + 16.0 + 16.0 * i as f64,
            se.label
        ));
    }
    s.push_str("</svg>\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn linear_ticks_are_one_two_five_steps_covering_the_data() {
        assert_eq!(nice_step(0.0, 7.0), 1.0);
        assert_eq!(nice_step(0.0, 15.0), 2.0);
        assert_eq!(nice_step(-3e4, 1.7e4), 1e4);
        let (a, b, ticks) = axis(-0.3, 16.6e3, Axes::Linear, false);
        assert!(a <= -0.3 && b >= 16.6e3, "{a} {b}");
        assert_eq!(ticks.first().map(|t| t.0), Some(a));
        assert_eq!(ticks.last().map(|t| t.0), Some(b));
    }

    #[test]
    fn linear_plot_keeps_zero_and_negative_points_log_plot_drops_them() {
        let series = [Series {
            label: "s".into(),
            points: vec![(0.0, 0.0), (1.0, -2.0), (2.0, 3.0), (3.0, f64::NAN)],
        }];
        let lin = linear_svg("t", "x", "y", &series);
        let log = loglog_svg("t", "x", "y", &series);
        assert_eq!(lin.matches("<circle").count(), 3);
        assert_eq!(log.matches("<circle").count(), 1);
    }
}
