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

/// An x-y plot with axes, ticks, labels and a legend.
pub fn plot(title: &str, xlabel: &str, ylabel: &str, lines: &[Line]) -> String {
    let (w, h, ml, mr, mt, mb) = (640.0, 480.0, 70.0, 20.0, 40.0, 55.0);
    let pts = lines.iter().flat_map(|l| l.points.iter());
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
    s.push_str("</svg>\n");
    s
}

fn link_color(i: usize, support: Side) -> &'static str {
    // Links 2..4 are the support leg chain (right-rooted order: r_foot, r_lower, r_upper, waist,
    // l_upper, l_lower, l_foot, ...): colour legs by body side, not by role.
    let _ = support;
    match i {
        0..=2 => "#d62728",
        4..=6 => "#1f77b4",
        10..=12 => "#ff9896",
        13..=15 => "#aec7e8",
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

/// A self-contained HTML page animating the stick figure (canvas + the frames as JSON).
pub fn animation(title: &str, frames: &[Frame], fps: f64) -> String {
    let mut data = String::from("[");
    for (k, f) in frames.iter().enumerate() {
        if k > 0 {
            data.push(',');
        }
        data.push('[');
        for (i, s) in f.segments.iter().enumerate() {
            if i > 0 {
                data.push(',');
            }
            let _ = write!(data, "[{:.4},{:.4},{:.4},{:.4}]", s[0], s[1], s[2], s[3]);
        }
        data.push(']');
    }
    data.push(']');
    let colors: String = (0..17)
        .map(|i| format!("\"{}\"", link_color(i, Side::Right)))
        .collect::<Vec<_>>()
        .join(",");
    format!(
        r#"<!doctype html><html><head><meta charset="utf-8"><title>{title}</title></head>
<body style="font-family:sans-serif"><h3>{title}</h3>
<canvas id="c" width="900" height="600" style="border:1px solid #ccc"></canvas><br>
<button onclick="playing=!playing">play / pause</button> <span id="t"></span>
<p>Side view (x forward to the right, z up). Red: right leg and arm, blue: left. The view follows the robot.</p>
<script>
const F={data}; const C=[{colors}]; const fps={fps}; let k=0, playing=true;
const cv=document.getElementById('c'), g=cv.getContext('2d'), S=300;
function draw(){{ const f=F[k]; let cx=0; for(const s of f) cx+=s[0]+s[2]; cx/=2*f.length;
 g.fillStyle='white'; g.fillRect(0,0,cv.width,cv.height);
 const X=x=>cv.width/2+(x-cx)*S, Z=z=>cv.height-40-z*S;
 g.strokeStyle='#666'; g.lineWidth=2; g.beginPath(); g.moveTo(0,Z(0)); g.lineTo(cv.width,Z(0)); g.stroke();
 for(let m=Math.floor(cx-2);m<=cx+2;m++){{ g.fillStyle='#999'; g.fillText(m+' m',X(m),Z(0)+14); }}
 f.forEach((s,i)=>{{ g.strokeStyle=C[i]; g.lineWidth=7; g.lineCap='round'; g.beginPath(); g.moveTo(X(s[0]),Z(s[1])); g.lineTo(X(s[2]),Z(s[3])); g.stroke(); }});
 document.getElementById('t').textContent='t = '+(k/fps).toFixed(2)+' s';
 if(playing) k=(k+1)%F.length; }}
setInterval(draw, 1000/fps);
</script></body></html>
"#
    )
}
