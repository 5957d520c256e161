//! Pictures as SVG (and an HTML animation): the phase portraits of Figs. 4–6, the step
//! lengths of Fig. 7 and a stick-figure view of the gait. Plain text, no dependencies; any
//! browser shows them.

use std::fmt::Write as _;

use common::Side;

use crate::runner::Frame;

/// A line series: name, colour, points.
pub struct Line<'a> {
    /// Legend text.
    pub name: String,
    /// CSS colour.
    pub color: &'a str,
    /// (x, y) points.
    pub points: Vec<(f64, f64)>,
    /// Draw markers instead of a line.
    pub markers: bool,
}

fn nice_ticks(lo: f64, hi: f64) -> Vec<f64> {
    let span = (hi - lo).max(1e-12);
    let raw = span / 5.0;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| span / s <= 6.0)
        .unwrap_or(10.0 * mag);
    let mut t = (lo / step).ceil() * step;
    let mut out = vec![];
    while t <= hi + 1e-12 {
        out.push(if t.abs() < step * 1e-9 { 0.0 } else { t });
        t += step;
    }
    out
}

/// A tick value without floating-point noise (0.15, not 0.15000000000000002).
fn tick_label(t: f64) -> f64 {
    (t * 1e9).round() / 1e9
}

/// A rectangle drawn over a plot (a range: x0..x1 × y0..y1, in data units).
pub struct Rect<'a> {
    /// Legend text.
    pub name: String,
    /// CSS colour.
    pub color: &'a str,
    /// Lower and upper x.
    pub x: (f64, f64),
    /// Lower and upper y.
    pub y: (f64, f64),
    /// Dashed outline (else solid).
    pub dashed: bool,
}

/// The opening of a `w` × `h` picture (px) on white with `title` centred at its top: what
/// [`plot`] and [`bars`] draw on; the caller closes the `<svg>`.
fn titled_page(w: f64, h: f64, title: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="sans-serif" font-size="12">"#
    );
    let _ = writeln!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
    let _ = writeln!(
        s,
        r#"<text x="{}" y="24" text-anchor="middle" font-size="15">{title}</text>"#,
        w / 2.0
    );
    s
}

/// An x-y plot with axes, ticks, labels and a legend.
pub fn plot(title: &str, xlabel: &str, ylabel: &str, lines: &[Line]) -> String {
    plot_with_rects(title, xlabel, ylabel, lines, &[])
}

/// Several pictures (each a whole `<svg>` as [`plot`] makes them, 640 × 480) in a row.
pub fn row(panels: &[String]) -> String {
    let (w, h) = (640.0, 480.0);
    let mut s = String::new();
    let total = w * panels.len() as f64;
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{total}" height="{h}" viewBox="0 0 {total} {h}">"#
    );
    for (k, p) in panels.iter().enumerate() {
        let body = p.replacen("<svg ", &format!(r#"<svg x="{}" y="0" "#, w * k as f64), 1);
        s.push_str(&body);
    }
    s.push_str("</svg>\n");
    s
}

/// [`plot`] with rectangles drawn over it (the axes include them).
pub fn plot_with_rects(
    title: &str,
    xlabel: &str,
    ylabel: &str,
    lines: &[Line],
    rects: &[Rect],
) -> String {
    let (w, h, ml, mr, mt, mb) = (640.0, 480.0, 70.0, 20.0, 40.0, 55.0);
    let corners: Vec<(f64, f64)> = rects
        .iter()
        .flat_map(|r| [(r.x.0, r.y.0), (r.x.1, r.y.1)])
        .collect();
    let pts = lines.iter().flat_map(|l| l.points.iter()).chain(&corners);
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for &(x, y) in pts {
        if x.is_finite() && y.is_finite() {
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
    }
    if !x0.is_finite() {
        (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
    }
    let pad = |a: f64, b: f64| {
        let p = ((b - a) * 0.05).max(1e-6);
        (a - p, b + p)
    };
    let ((x0, x1), (y0, y1)) = (pad(x0, x1), pad(y0, y1));
    let sx = |x: f64| ml + (x - x0) / (x1 - x0) * (w - ml - mr);
    let sy = |y: f64| h - mb - (y - y0) / (y1 - y0) * (h - mt - mb);
    let mut s = titled_page(w, h, title);
    let _ = writeln!(
        s,
        r#"<rect x="{ml}" y="{mt}" width="{}" height="{}" fill="none" stroke="black"/>"#,
        w - ml - mr,
        h - mt - mb
    );
    for t in nice_ticks(x0, x1) {
        let x = sx(t);
        let t = tick_label(t);
        let _ = writeln!(
            s,
            r##"<line x1="{x:.1}" y1="{}" x2="{x:.1}" y2="{mt}" stroke="#ddd"/><text x="{x:.1}" y="{}" text-anchor="middle">{t}</text>"##,
            h - mb,
            h - mb + 16.0
        );
    }
    for t in nice_ticks(y0, y1) {
        let y = sy(t);
        let t = tick_label(t);
        let _ = writeln!(
            s,
            r##"<line x1="{ml}" y1="{y:.1}" x2="{}" y2="{y:.1}" stroke="#ddd"/><text x="{}" y="{:.1}" text-anchor="end">{t}</text>"##,
            w - mr,
            ml - 6.0,
            y + 4.0
        );
    }
    let _ = writeln!(
        s,
        r#"<text x="{}" y="{}" text-anchor="middle">{xlabel}</text>"#,
        (ml + w - mr) / 2.0,
        h - 12.0
    );
    let _ = writeln!(
        s,
        r#"<text transform="translate(16 {}) rotate(-90)" text-anchor="middle">{ylabel}</text>"#,
        (mt + h - mb) / 2.0
    );
    for (k, l) in lines.iter().enumerate() {
        if l.markers {
            for &(x, y) in &l.points {
                let _ = writeln!(
                    s,
                    r#"<circle cx="{:.1}" cy="{:.1}" r="3" fill="{}"/>"#,
                    sx(x),
                    sy(y),
                    l.color
                );
            }
        } else {
            let mut d = String::new();
            // At most about 4000 vertices per line: the picture looks the same, the file stays small.
            let every = l.points.len().div_ceil(4000).max(1);
            for (i, &(x, y)) in l.points.iter().step_by(every).enumerate() {
                let _ = write!(
                    d,
                    "{}{:.1},{:.1} ",
                    if i == 0 { "M" } else { "L" },
                    sx(x),
                    sy(y)
                );
            }
            let _ = writeln!(
                s,
                r#"<path d="{d}" fill="none" stroke="{}" stroke-width="1.2"/>"#,
                l.color
            );
        }
        let ly = mt + 16.0 + 18.0 * k as f64;
        let _ = writeln!(
            s,
            r#"<rect x="{}" y="{}" width="14" height="4" fill="{}"/><text x="{}" y="{}">{}</text>"#,
            ml + 12.0,
            ly - 6.0,
            l.color,
            ml + 32.0,
            ly,
            l.name
        );
    }
    for (k, r) in rects.iter().enumerate() {
        let dash = if r.dashed {
            r#" stroke-dasharray="6 4""#
        } else {
            ""
        };
        let (px0, px1, py0, py1) = (sx(r.x.0), sx(r.x.1), sy(r.y.1), sy(r.y.0));
        let _ = writeln!(
            s,
            r#"<rect x="{px0:.1}" y="{py0:.1}" width="{:.1}" height="{:.1}" fill="none" stroke="{}" stroke-width="2"{dash}/>"#,
            px1 - px0,
            py1 - py0,
            r.color
        );
        let ly = mt + 16.0 + 18.0 * (lines.len() + k) as f64;
        let _ = writeln!(
            s,
            r#"<line x1="{}" y1="{}" x2="{}" y2="{}" stroke="{}" stroke-width="2"{dash}/><text x="{}" y="{}">{}</text>"#,
            ml + 10.0,
            ly - 4.0,
            ml + 28.0,
            ly - 4.0,
            r.color,
            ml + 32.0,
            ly,
            r.name
        );
    }
    s.push_str("</svg>\n");
    s
}

/// One series of a bar chart: a bar per group (NaN: none).
pub struct Bars<'a> {
    /// Legend text.
    pub name: String,
    /// CSS colour.
    pub color: &'a str,
    /// One value per group, in the units of the y axis.
    pub values: Vec<f64>,
}

/// The colour of the k-th run overlaid in a picture (the first is D = 25 and the second
/// D = 50 wherever both are drawn); in the stick figure, the right (first) and left (second)
/// body side.
pub const RUN_COLORS: [&str; 4] = ["#d62728", "#1f77b4", "#2ca02c", "#9467bd"];

/// Light versions of the first two [`RUN_COLORS`]: a second series of the same run; in the
/// stick figure, the right and left arm.
pub const RUN_COLORS_LIGHT: [&str; 2] = ["#ff9896", "#aec7e8"];

/// The paper's own values (its boxes and tolerance bands) in a picture.
pub const PAPER_COLOR: &str = "#2ca02c";

/// Colours for the series of a chart, in order.
pub const PALETTE: [&str; 6] = [
    "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b",
];

/// A grouped bar chart, 640 × 480 (wider with many bars): one group of bars per entry of
/// `groups` (its label under it), one bar per series in each, each bar's value written over
/// it. `log_y`: a logarithmic y axis (values ≤ 0 not drawn), for data spanning decades.
pub fn bars(title: &str, ylabel: &str, groups: &[String], series: &[Bars], log_y: bool) -> String {
    let nbars = (groups.len() * series.len()).max(1) as f64;
    let (w, h, ml, mr, mt, mb) = (
        (140.0 + 34.0 * nbars).max(640.0),
        480.0,
        70.0,
        20.0,
        40.0,
        70.0,
    );
    let f = |v: f64| if log_y { v.log10() } else { v };
    let vals: Vec<f64> = series
        .iter()
        .flat_map(|s| s.values.iter().copied())
        .filter(|v| v.is_finite() && (!log_y || *v > 0.0))
        .map(f)
        .collect();
    let (mut y0, mut y1) = vals
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    if !y0.is_finite() {
        (y0, y1) = (0.0, 1.0);
    }
    if log_y {
        (y0, y1) = (y0.floor(), y1.ceil().max(y0.floor() + 1.0));
    } else {
        y0 = y0.min(0.0);
        y1 = (y1 + 0.12 * (y1 - y0)).max(y0 + 1e-9);
    }
    let sy = |v: f64| h - mb - (v - y0) / (y1 - y0) * (h - mt - mb);
    let mut s = titled_page(w, h, title);
    let ticks: Vec<f64> = if log_y {
        (y0 as i32..=y1 as i32).map(f64::from).collect()
    } else {
        nice_ticks(y0, y1)
    };
    for t in ticks {
        let y = sy(t);
        let label = if log_y {
            tick_label(10f64.powf(t))
        } else {
            tick_label(t)
        };
        let _ = writeln!(
            s,
            r##"<line x1="{ml}" y1="{y:.1}" x2="{}" y2="{y:.1}" stroke="#ddd"/><text x="{}" y="{:.1}" text-anchor="end">{label}</text>"##,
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
        r#"<text transform="translate(16 {}) rotate(-90)" text-anchor="middle">{ylabel}</text>"#,
        (mt + h - mb) / 2.0
    );
    let gw = (w - ml - mr) / groups.len().max(1) as f64;
    let bw = gw * 0.8 / series.len().max(1) as f64;
    let base = if log_y { y0 } else { 0.0f64.max(y0) };
    for (g, label) in groups.iter().enumerate() {
        let gx = ml + gw * g as f64;
        let _ = writeln!(
            s,
            r#"<text x="{:.1}" y="{}" text-anchor="middle">{label}</text>"#,
            gx + gw / 2.0,
            h - mb + 18.0
        );
        for (k, ser) in series.iter().enumerate() {
            let Some(&v) = ser.values.get(g) else {
                continue;
            };
            if !v.is_finite() || (log_y && v <= 0.0) {
                continue;
            }
            let x = gx + gw * 0.1 + bw * k as f64;
            let (top, bottom) = (sy(f(v).max(base)), sy(base));
            let _ = writeln!(
                s,
                r#"<rect class="bar" x="{x:.1}" y="{top:.1}" width="{:.1}" height="{:.1}" fill="{}"/><text x="{:.1}" y="{:.1}" text-anchor="middle" font-size="10">{}</text>"#,
                bw * 0.92,
                (bottom - top).max(0.0),
                ser.color,
                x + bw * 0.46,
                top - 3.0,
                tick_label((v * 100.0).round() / 100.0)
            );
        }
    }
    // As many legend entries a row as fit, each as wide as the longest name.
    let longest = series
        .iter()
        .map(|b| b.name.chars().count())
        .max()
        .unwrap_or(0);
    let item = 28.0 + 6.5 * longest as f64;
    let per_row = (((w - ml - 12.0) / item).floor() as usize).max(1);
    for (k, ser) in series.iter().enumerate() {
        let (lx, ly) = (
            ml + 12.0 + item * (k % per_row) as f64,
            h - 28.0 + 16.0 * (k / per_row) as f64,
        );
        let _ = writeln!(
            s,
            r#"<rect x="{lx}" y="{}" width="12" height="12" fill="{}"/><text x="{}" y="{ly}">{}</text>"#,
            ly - 10.0,
            ser.color,
            lx + 16.0,
            ser.name
        );
    }
    s.push_str("</svg>\n");
    s
}

fn link_color(i: usize, support: Side) -> &'static str {
    // Links 2..4 are the support leg chain (right-rooted order: r_foot, r_lower, r_upper, waist,
    // l_upper, l_lower, l_foot, ...): colour legs by body side, not by role.
    let _ = support;
    match i {
        0..=2 => RUN_COLORS[0],
        4..=6 => RUN_COLORS[1],
        10..=12 => RUN_COLORS_LIGHT[0],
        13..=15 => RUN_COLORS_LIGHT[1],
        _ => "#333333",
    }
}

/// A strobe picture of the gait: every `every`-th frame drawn side by side in world x.
pub fn strobe(frames: &[Frame], every: usize) -> String {
    let sel: Vec<&Frame> = frames.iter().step_by(every.max(1)).collect();
    let (mut x0, mut x1) = (f64::INFINITY, f64::NEG_INFINITY);
    for f in &sel {
        for s in &f.segments {
            x0 = x0.min(s[0].min(s[2]));
            x1 = x1.max(s[0].max(s[2]));
        }
    }
    if !x0.is_finite() {
        (x0, x1) = (0.0, 1.0);
    }
    let scale = 300.0; // px per m
    let (w, h) = ((x1 - x0 + 0.6) * scale, 2.0 * scale);
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w:.0}" height="{h:.0}" viewBox="0 0 {w:.0} {h:.0}" font-family="sans-serif" font-size="12">"#
    );
    let _ = writeln!(
        s,
        r##"<rect width="100%" height="100%" fill="white"/><line x1="0" y1="{:.1}" x2="{w:.0}" y2="{:.1}" stroke="#666" stroke-width="2"/>"##,
        h - 0.1 * scale,
        h - 0.1 * scale
    );
    for (k, f) in sel.iter().enumerate() {
        let opacity = 0.25 + 0.75 * (k as f64 + 1.0) / sel.len() as f64;
        let _ = writeln!(s, r#"<g opacity="{opacity:.2}">"#);
        for (i, seg) in f.segments.iter().enumerate() {
            let px = |x: f64| (x - x0 + 0.3) * scale;
            let pz = |z: f64| h - 0.1 * scale - z * scale;
            let _ = writeln!(
                s,
                r#"<line x1="{:.1}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="{}" stroke-width="4" stroke-linecap="round"/>"#,
                px(seg[0]),
                pz(seg[1]),
                px(seg[2]),
                pz(seg[3]),
                link_color(i, f.support)
            );
        }
        let _ = writeln!(s, "</g>");
    }
    s.push_str("</svg>\n");
    s
}

/// three.js (npm `three`), the parts the page uses, bundled and minified by
/// `scripts/vendor-three.sh`; MIT, its licence header kept inside.
const THREE_JS: &str = include_str!("../assets/three.min.js");
/// The page's view code.
const GAIT_JS: &str = include_str!("../assets/gait.js");

/// A self-contained HTML page (three.js inside, opens offline) showing the walk in 3-D: every
/// link's visual box at each frame, in an orbit view, a top view (the trunk twist about z and
/// the arms' counter-swing) and a side view, with a time slider. In a browser without WebGL the
/// page draws the top and side views with the canvas's 2-D context and says in place of the
/// orbit view that it needs WebGL. `sizes` are the boxes' sizes ([`crate::runner::box_sizes`]),
/// `fps` the frames' rate.
pub fn animation(title: &str, frames: &[Frame], sizes: &[[f64; 3]], fps: f64) -> String {
    let mut data = String::new();
    let list = |v: &mut String, items: &mut dyn Iterator<Item = String>| {
        v.push('[');
        for (k, it) in items.enumerate() {
            if k > 0 {
                v.push(',');
            }
            v.push_str(&it);
        }
        v.push(']');
    };
    let _ = write!(data, "{{\"fps\":{fps},\"sizes\":");
    list(
        &mut data,
        &mut sizes
            .iter()
            .map(|s| format!("[{:.4},{:.4},{:.4}]", s[0], s[1], s[2])),
    );
    data.push_str(",\"colors\":");
    list(
        &mut data,
        &mut (0..sizes.len()).map(|i| format!("\"{}\"", link_color(i, Side::Right))),
    );
    data.push_str(",\"t\":");
    list(&mut data, &mut frames.iter().map(|f| format!("{:.4}", f.t)));
    data.push_str(",\"support\":");
    list(
        &mut data,
        &mut frames.iter().map(|f| format!("\"{}\"", f.support.name())),
    );
    data.push_str(",\"frames\":");
    list(
        &mut data,
        &mut frames.iter().map(|f| {
            let mut v = String::from("[");
            for (i, p) in f.boxes.iter().enumerate() {
                if i > 0 {
                    v.push(',');
                }
                let _ = write!(
                    v,
                    "{:.4},{:.4},{:.4},{:.5},{:.5},{:.5},{:.5}",
                    p[0], p[1], p[2], p[3], p[4], p[5], p[6]
                );
            }
            v.push(']');
            v
        }),
    );
    data.push('}');
    let title = title.replace('&', "&amp;").replace('<', "&lt;");
    let mut page = String::with_capacity(THREE_JS.len() + GAIT_JS.len() + data.len() + 4096);
    let _ = write!(
        page,
        r#"<!doctype html><html><head><meta charset="utf-8"><title>{title}</title>
<style>
body {{ font-family: sans-serif; margin: 12px; }}
#stage {{ position: relative; width: 1200px; height: 600px; border: 1px solid #ccc; }}
#view {{ width: 1200px; height: 600px; display: block; }}
#orbit-area {{ position: absolute; left: 0; top: 0; width: 720px; height: 600px; }}
#no-webgl {{ position: absolute; left: 0; top: 0; width: 720px; height: 600px; box-sizing: border-box; padding: 40px; display: flex; align-items: center; justify-content: center; text-align: center; font-size: 16px; color: #333; background: #f4f4f4; border-right: 1px solid #ccc; }}
#no-webgl[hidden] {{ display: none; }}
.label {{ position: absolute; font-size: 12px; color: #555; background: rgba(255,255,255,0.7); padding: 2px 4px; pointer-events: none; }}
#controls {{ margin-top: 8px; display: flex; gap: 12px; align-items: center; }}
#time {{ width: 700px; }}
</style></head>
<body><h3>{title}</h3>
<div id="stage"><canvas id="view" width="1200" height="600"></canvas><div id="orbit-area"></div>
<div id="no-webgl" hidden>The 3-D view needs WebGL, which this browser does not offer (or has turned off). The top and side views on the right are drawn without it.</div>
<div class="label" id="label-3d" style="left:6px;top:6px">3-D: drag to turn, wheel to zoom, right-drag to pan</div>
<div class="label" style="left:726px;top:6px">top view (x forward →, y left ↑): trunk twist, arm swing</div>
<div class="label" style="left:726px;top:306px">side view (x forward →, z up ↑)</div></div>
<div id="controls"><button id="play">pause</button>
<input id="time" type="range" min="0" max="0" value="0" step="1">
<label>speed <select id="speed"><option value="0.25">¼×</option><option value="0.5">½×</option><option value="1" selected>1×</option><option value="2">2×</option></select></label>
<span id="readout">t = 0.00 s</span></div>
<p>Every link's box as simulated. Red: right leg, blue: left leg; light red and light blue: the right and left arm; grey: the waist, the trunk and the head.</p>
<script>
"#
    );
    page.push_str(THREE_JS);
    page.push_str("\n</script>\n<script>\nwindow.GAIT = ");
    page.push_str(&data);
    page.push_str(";\n</script>\n<script>\n");
    page.push_str(GAIT_JS);
    page.push_str("</script></body></html>\n");
    page
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bars_of(svg: &str, color: &str) -> Vec<f64> {
        // Each bar: `<rect class="bar" x=".." y=".." width=".." height="H" fill="COLOR"/>`.
        svg.lines()
            .filter(|l| {
                l.starts_with(r#"<rect class="bar""#) && l.contains(&format!(r#"fill="{color}""#))
            })
            .filter_map(|l| {
                let h = l.split("height=\"").nth(1)?.split('"').next()?;
                h.parse().ok()
            })
            .collect()
    }

    #[test]
    fn bars_are_as_tall_as_their_values_and_missing_values_draw_none() {
        let groups = vec!["a".to_owned(), "b".to_owned(), "c".to_owned()];
        let s = bars(
            "t",
            "y",
            &groups,
            &[
                Bars {
                    name: "one".into(),
                    color: PALETTE[0],
                    values: vec![1.0, 2.0, f64::NAN],
                },
                Bars {
                    name: "two".into(),
                    color: PALETTE[1],
                    values: vec![4.0, 0.0, 3.0],
                },
            ],
            false,
        );
        let (one, two) = (bars_of(&s, PALETTE[0]), bars_of(&s, PALETTE[1]));
        assert_eq!(one.len(), 2, "{s}");
        assert_eq!(two.len(), 3, "{s}");
        // Linear axis from 0: heights in proportion to the values.
        assert!((one[1] / one[0] - 2.0).abs() < 0.01, "{one:?}");
        assert!((two[0] / one[0] - 4.0).abs() < 0.01, "{one:?} {two:?}");
        assert!(two[1].abs() < 1e-9, "{two:?}");
    }

    #[test]
    fn a_log_axis_draws_decades_evenly_and_skips_values_that_are_not_positive() {
        let groups = vec!["a".to_owned(), "b".to_owned(), "c".to_owned()];
        let s = bars(
            "t",
            "y",
            &groups,
            &[Bars {
                name: "one".into(),
                color: PALETTE[0],
                values: vec![1.0, 10.0, 0.0],
            }],
            true,
        );
        let h = bars_of(&s, PALETTE[0]);
        assert_eq!(h.len(), 2, "{s}");
        // The axis runs over whole decades from 1: 1 is at the bottom, 10 at the top.
        assert!(h[0].abs() < 1e-9 && h[1] > 300.0, "{h:?}");
    }
}
