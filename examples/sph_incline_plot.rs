//! Check 7's figure (Fig. 5.9-like): the deposit profiles `h(x)` of the SPH collapses down
//! inclines, from the lines `explore_incline` appends to `SPH_OUT`
//! (`theta sidewalls beta runout H t_end ke_density wall_s | x:h ...`).
//!
//! `cargo run --release --example sph_incline_plot -- <data.txt> <out_dir>` writes
//! `sph_incline_profiles.svg` (labelled, [`grainflow::plot::linear_svg`]) and
//! `sph_incline_profiles.png` (the same curves, one colour per case in the order of the data
//! file, axes 0-1.2 m by 0-0.16 m with ticks every 0.1 m and 0.02 m; no text), and prints the
//! table as Markdown.
use grainflow::plot::{linear_svg, Series};
use grainflow::suites::gas::png_rgb;

fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (data, out) = match &args[..] {
        [d, o] => (d, std::path::Path::new(o)),
        _ => return Err("usage: sph_incline_plot <data.txt> <out_dir>".into()),
    };
    let text = std::fs::read_to_string(data).map_err(|e| format!("{data}: {e}"))?;
    let mut series = Vec::new();
    println!("| θ (°) | sidewalls | β | runout L (m) | H (m) | t after lift (s) | KE density (J/m³) | run time (s) |");
    println!("|---|---|---|---|---|---|---|---|");
    for line in text.lines().filter(|l| !l.trim().is_empty()) {
        let (head, prof) = line.split_once('|').ok_or(format!("no `|` in: {line}"))?;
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
        let points = prof
            .split_whitespace()
            .map(|p| {
                let (x, y) = p.split_once(':').ok_or(format!("bad point {p}"))?;
                Ok((
                    x.parse::<f64>().map_err(|e| e.to_string())?,
                    y.parse::<f64>().map_err(|e| e.to_string())?,
                ))
            })
            .collect::<Result<Vec<_>, String>>()?;
        series.push(Series {
            label: format!(
                "θ = {}°, {}, β {}",
                h[0],
                if h[1] == "1" { "sidewalls" } else { "periodic" },
                if h[2] == "1" { "on" } else { "off" }
            ),
            points,
        });
    }
    let svg = linear_svg(
        "SPH collapse down inclines: deposit h(x) at the end of each run (check 7, Fig. 5.9)",
        "x along the plane (m)",
        "h normal to the plane (m)",
        &series,
    );
    std::fs::create_dir_all(out).map_err(|e| e.to_string())?;
    std::fs::write(out.join("sph_incline_profiles.svg"), svg).map_err(|e| e.to_string())?;
    // PNG: 900 × 300 plot area inside a 20 px margin.
    let (w, hgt, m) = (940usize, 340usize, 20usize);
    let mut rgb = vec![255u8; w * hgt * 3];
    let put = |x: usize, y: usize, c: [u8; 3], rgb: &mut Vec<u8>| {
        if x < w && y < hgt {
            rgb[(y * w + x) * 3..(y * w + x) * 3 + 3].copy_from_slice(&c);
        }
    };
    let (xmax, ymax) = (1.2, 0.16);
    let px = |x: f64| m + (x / xmax * (w - 2 * m) as f64).round() as usize;
    let py = |y: f64| hgt - m - (y / ymax * (hgt - 2 * m) as f64).round() as usize;
    let grey = [200, 200, 200];
    for k in 0..=12 {
        let x = px(0.1 * k as f64);
        for y in m..=hgt - m {
            put(x, y, grey, &mut rgb);
        }
    }
    for k in 0..=8 {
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
    for (s, c) in series.iter().zip(colours.iter().cycle()) {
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
                    put(x as usize + dx, y as usize + dy, *c, &mut rgb);
                }
            }
        }
    }
    std::fs::write(
        out.join("sph_incline_profiles.png"),
        png_rgb(w as u32, hgt as u32, &rgb),
    )
    .map_err(|e| e.to_string())?;
    Ok(())
}
