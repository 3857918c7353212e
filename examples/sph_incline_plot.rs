//! Check 7's figure (Fig. 5.9-like): the deposit profiles `h(x)` of the SPH collapses down
//! inclines, from the lines `explore_incline` appends to `SPH_OUT`
//! (`theta sidewalls beta runout H t_end ke_density wall_s | x:h ...`).
//!
//! `cargo run --release --example sph_incline_plot -- <data.txt> <out_dir>` writes, for each of
//! Fig. 5.9's panels that has data — (a) periodic, β off; (b) periodic, β on; (c) sidewalls, β
//! off; (d) sidewalls, β on — `sph_incline_profiles_<panel>.svg` (labelled,
//! [`grainflow::plot::linear_svg`]) and `sph_incline_profiles_<panel>.png` (the same curves, one
//! colour per case in the order of the data file, axes 0-1.2 m by 0-0.2 m with ticks every
//! 0.1 m and 0.02 m; no text), and prints the table as Markdown.
use grainflow::plot::{linear_svg, Series};
use grainflow::suites::gas::png_rgb;

fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (data, out) = match &args[..] {
        [d, o] => (d, std::path::Path::new(o)),
        _ => return Err("usage: sph_incline_plot <data.txt> <out_dir>".into()),
    };
    let text = std::fs::read_to_string(data).map_err(|e| format!("{data}: {e}"))?;
    // per case: (sidewalls, β), θ, and its curves: the profiles at the times after the lift
    // (`@t` segments), then the deposit
    let mut cases: Vec<((bool, bool), f64, Vec<Series>)> = Vec::new();
    println!("| θ (°) | sidewalls | β | runout L (m) | H (m) | t after lift (s) | KE density (J/m³) | run time (s) |");
    println!("|---|---|---|---|---|---|---|---|");
    for line in text.lines().filter(|l| !l.trim().is_empty()) {
        let mut parts = line.split('|');
        let head = parts.next().unwrap_or_default();
        let h: Vec<&str> = head.split_whitespace().collect();
        if h.len() < 8 {
            return Err(format!("short line: {line}"));
        }
        let yes = |s: &str| if s == "1" { "yes" } else { "no" };
        println!(
            "| {} | {} | {} | {} | {} | {} | {} | {} |",
            h[0],
            yes(h[1]),
            if h[2] == "1" { "on" } else { "off" },
            h[3],
            h[4],
            h[5],
            h[6],
            h[7]
        );
        let deposit = parts.next().ok_or(format!("no `|` in: {line}"))?;
        let mut curves = Vec::new();
        for seg in parts {
            let seg = seg.trim();
            let (t, pts) = seg
                .strip_prefix('@')
                .and_then(|r| r.split_once(' '))
                .ok_or(format!("bad profile segment `{seg}`"))?;
            curves.push(Series {
                label: format!("θ = {}°, t = {t} s", h[0]),
                points: points(pts)?,
            });
        }
        curves.push(Series {
            label: format!("θ = {}°, end ({} s)", h[0], h[5]),
            points: points(deposit)?,
        });
        let theta: f64 = h[0].parse().map_err(|e| format!("θ `{}`: {e}", h[0]))?;
        cases.push(((h[1] == "1", h[2] == "1"), theta, curves));
    }
    cases.sort_by(|a, b| a.1.total_cmp(&b.1));
    std::fs::create_dir_all(out).map_err(|e| e.to_string())?;
    for (panel, key, what) in [
        ("a", (false, false), "periodic, β off"),
        ("b", (false, true), "periodic, β on"),
        ("c", (true, false), "sidewalls, β off"),
        ("d", (true, true), "sidewalls, β on"),
    ] {
        let inside: Vec<&Vec<Series>> = cases
            .iter()
            .filter(|(k, _, _)| *k == key)
            .map(|(_, _, c)| c)
            .collect();
        if !inside.is_empty() {
            write_panel(out, panel, what, &inside)?;
        }
    }
    Ok(())
}

/// `x:h x:h ...` as points.
fn points(text: &str) -> Result<Vec<(f64, f64)>, String> {
    text.split_whitespace()
        .map(|p| {
            let (x, y) = p.split_once(':').ok_or(format!("bad point {p}"))?;
            Ok((
                x.parse::<f64>().map_err(|e| e.to_string())?,
                y.parse::<f64>().map_err(|e| e.to_string())?,
            ))
        })
        .collect()
}

/// One panel of the figure: `sph_incline_profiles_<panel>.{svg,png}` in `out`.
///
/// One colour per case (θ), lighter for the earlier profile times, full for the deposit.
fn write_panel(
    out: &std::path::Path,
    panel: &str,
    what: &str,
    cases: &[&Vec<Series>],
) -> Result<(), String> {
    let series: Vec<Series> = cases.iter().flat_map(|c| c.iter().cloned()).collect();
    let series = &series[..];
    let svg = linear_svg(
        &format!(
            "SPH collapse down inclines ({panel}) {what}: deposit h(x) at the end of each run (check 7, Fig. 5.9{panel})"
        ),
        "x along the plane (m)",
        "h normal to the plane (m)",
        series,
    );
    let name = format!("sph_incline_profiles_{panel}");
    std::fs::write(out.join(format!("{name}.svg")), svg).map_err(|e| e.to_string())?;
    // PNG: 900 × 300 plot area inside a 20 px margin.
    let (w, hgt, m) = (940usize, 340usize, 20usize);
    let mut rgb = vec![255u8; w * hgt * 3];
    let put = |x: usize, y: usize, c: [u8; 3], rgb: &mut Vec<u8>| {
        if x < w && y < hgt {
            rgb[(y * w + x) * 3..(y * w + x) * 3 + 3].copy_from_slice(&c);
        }
    };
    let (xmax, ymax) = (1.2, 0.2);
    // clamped to the axes (an early profile can splash above them)
    let px = |x: f64| m + (x.clamp(0.0, xmax) / xmax * (w - 2 * m) as f64).round() as usize;
    let py = |y: f64| hgt - m - (y.clamp(0.0, ymax) / ymax * (hgt - 2 * m) as f64).round() as usize;
    let grey = [200, 200, 200];
    for k in 0..=12 {
        let x = px(0.1 * k as f64);
        for y in m..=hgt - m {
            put(x, y, grey, &mut rgb);
        }
    }
    for k in 0..=10 {
        let y = py(0.02 * k as f64);
        for x in m..=w - m {
            put(x, y, grey, &mut rgb);
        }
    }
    let colours: [[u8; 3]; 8] = [
        [31, 119, 180],
        [255, 127, 14],
        [44, 160, 44],
        [214, 39, 40],
        [148, 103, 189],
        [140, 86, 75],
        [227, 119, 194],
        [23, 190, 207],
    ];
    let shaded = cases
        .iter()
        .zip(colours.iter().cycle())
        .flat_map(|(c, base)| {
            let k = c.len();
            c.iter().enumerate().map(move |(i, s)| {
                // the deposit in the full colour, earlier profiles mixed with white
                let w = 0.6 * (k - 1 - i) as f64 / (k.max(2) - 1) as f64;
                let mix = base.map(|v| (v as f64 + w * (255.0 - v as f64)).round() as u8);
                (s, mix)
            })
        });
    for (s, c) in shaded {
        for seg in s.points.windows(2) {
            let (x0, y0, x1, y1) = (
                px(seg[0].0) as f64,
                py(seg[0].1) as f64,
                px(seg[1].0) as f64,
                py(seg[1].1) as f64,
            );
            let n = (x1 - x0).abs().max((y1 - y0).abs()).max(1.0) as usize;
            for i in 0..=n {
                let t = i as f64 / n as f64;
                let (x, y) = (x0 + t * (x1 - x0), y0 + t * (y1 - y0));
                for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                    put(x as usize + dx, y as usize + dy, c, &mut rgb);
                }
            }
        }
    }
    std::fs::write(
        out.join(format!("{name}.png")),
        png_rgb(w as u32, hgt as u32, &rgb),
    )
    .map_err(|e| e.to_string())?;
    Ok(())
}
