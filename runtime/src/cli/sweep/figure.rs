//! The sweep's figure, `sweep.svg`.

use std::fmt::Write as _;

use super::report::wilson;
use super::runs::{RunRecord, SweepPlan};

/// The figure: success rate per world with its interval (left), and the
/// durations of successful and failed runs as a histogram (right).
pub fn figure(plan: &SweepPlan, runs: &[RunRecord]) -> String {
    let (w, h) = (820.0, 320.0);
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\" font-family=\"sans-serif\" font-size=\"11\">\n<rect width=\"{w}\" height=\"{h}\" fill=\"white\"/>\n"
    );
    rates(&mut s, plan, runs);
    durations(&mut s, runs);
    s.push_str("</svg>\n");
    s
}

/// The plots' top and height.
const Y0: f64 = 30.0;
const PH: f64 = 240.0;

/// Left: the success rate of each world with its interval.
fn rates(s: &mut String, plan: &SweepPlan, runs: &[RunRecord]) {
    let (x0, y0, pw, ph) = (50.0, Y0, 300.0, PH);
    let _ = writeln!(
        s,
        "<text x=\"{}\" y=\"18\" font-size=\"13\">success rate, 95% interval</text>",
        x0
    );
    let _ = writeln!(
        s,
        "<line x1=\"{x0}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"black\"/>",
        y0 + ph,
        x0 + pw,
        y0 + ph
    );
    for t in [0.0, 0.5, 1.0] {
        let y = y0 + ph * (1.0 - t);
        let _ = writeln!(
            s,
            "<text x=\"{}\" y=\"{}\" text-anchor=\"end\">{:.0}%</text><line x1=\"{x0}\" y1=\"{y}\" x2=\"{}\" y2=\"{y}\" stroke=\"#ddd\"/>",
            x0 - 4.0,
            y + 4.0,
            t * 100.0,
            x0 + pw
        );
    }
    // One bar per world; past 12 worlds (a generated family) one bar for
    // them all, the per-world rates being in the report's table.
    let groups: Vec<(String, Vec<&RunRecord>)> = if plan.worlds.len() > 12 {
        vec![(format!("all {} worlds", plan.worlds.len()), runs.iter().collect())]
    } else {
        plan.worlds
            .iter()
            .map(|world| {
                let label = world.as_deref().unwrap_or("mission's world");
                let label = label.rsplit('/').next().unwrap_or(label).to_string();
                (label, runs.iter().filter(|r| &r.world == world).collect())
            })
            .collect()
    };
    let bw = pw / groups.len().max(1) as f64;
    for (i, (label, rs)) in groups.iter().enumerate() {
        let k = rs.iter().filter(|r| r.success).count();
        let p = k as f64 / rs.len().max(1) as f64;
        let (lo, hi) = wilson(k, rs.len());
        let (bx, bwidth) = if groups.len() == 1 {
            (x0 + pw * 0.35, pw * 0.3)
        } else {
            (x0 + bw * i as f64 + bw * 0.2, bw * 0.6)
        };
        let _ = writeln!(
            s,
            "<rect x=\"{bx:.1}\" y=\"{:.1}\" width=\"{bwidth:.1}\" height=\"{:.1}\" fill=\"#4a7bd0\"/>",
            y0 + ph * (1.0 - p),
            ph * p
        );
        let cx = bx + bwidth * 0.5;
        let _ = writeln!(
            s,
            "<line x1=\"{cx:.1}\" y1=\"{:.1}\" x2=\"{cx:.1}\" y2=\"{:.1}\" stroke=\"black\" stroke-width=\"1.5\"/>",
            y0 + ph * (1.0 - lo),
            y0 + ph * (1.0 - hi)
        );
        let _ = writeln!(
            s,
            "<text x=\"{cx:.1}\" y=\"{}\" text-anchor=\"middle\">{}</text>",
            y0 + ph + 14.0,
            xml(label)
        );
    }
}

/// Right: the durations of successful and failed runs as a histogram.
fn durations(s: &mut String, runs: &[RunRecord]) {
    let (y0, ph) = (Y0, PH);
    let (x1, pw2) = (440.0, 350.0);
    let d: Vec<(f64, bool)> = runs
        .iter()
        .filter(|r| r.duration.is_finite())
        .map(|r| (r.duration, r.success))
        .collect();
    let _ = writeln!(
        s,
        "<text x=\"{x1}\" y=\"18\" font-size=\"13\">durations (s): successes blue, failures red</text>"
    );
    let top = d.iter().map(|x| x.0).fold(0.0, f64::max).max(1e-3);
    let bins = 20usize;
    let mut hist = vec![(0usize, 0usize); bins];
    for (t, ok) in &d {
        let b = ((t / top) * bins as f64).floor().min(bins as f64 - 1.0) as usize;
        if *ok {
            hist[b].0 += 1;
        } else {
            hist[b].1 += 1;
        }
    }
    let most = hist.iter().map(|h| h.0 + h.1).max().unwrap_or(1).max(1) as f64;
    let bw2 = pw2 / bins as f64;
    for (i, (ok, bad)) in hist.iter().enumerate() {
        let x = x1 + bw2 * i as f64;
        let hs = ph * *ok as f64 / most;
        let hf = ph * *bad as f64 / most;
        let _ = writeln!(
            s,
            "<rect x=\"{x:.1}\" y=\"{:.1}\" width=\"{:.1}\" height=\"{hs:.1}\" fill=\"#4a7bd0\"/><rect x=\"{x:.1}\" y=\"{:.1}\" width=\"{:.1}\" height=\"{hf:.1}\" fill=\"#d04a4a\"/>",
            y0 + ph - hs,
            bw2 * 0.9,
            y0 + ph - hs - hf,
            bw2 * 0.9
        );
    }
    let _ = writeln!(
        s,
        "<line x1=\"{x1}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"black\"/><text x=\"{x1}\" y=\"{}\">0</text><text x=\"{}\" y=\"{}\" text-anchor=\"end\">{top:.2}</text><text x=\"{}\" y=\"{}\" text-anchor=\"end\">{most} runs</text>",
        y0 + ph,
        x1 + pw2,
        y0 + ph,
        y0 + ph + 14.0,
        x1 + pw2,
        y0 + ph + 14.0,
        x1 - 4.0,
        y0 + 8.0
    );
}

fn xml(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}
