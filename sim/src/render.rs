//! Pictures of a world: the walls, the objects, the robot's start, and
//! optionally a path, as SVG (1 px = 1 cm, y up).

use robot_interface::Pose;
use svg::Document;
use svg::node::element::{Circle, Line, Polygon, Polyline, Rectangle, Text};

use crate::physics::WorldSpec;

/// A path to draw over the scene, with its legend.
#[derive(Debug, Clone)]
pub struct Track {
    /// Legend text.
    pub label: String,
    /// Points (m, world frame).
    pub points: Vec<(f64, f64)>,
    /// Stroke colour.
    pub colour: String,
}

const PX: f64 = 100.0;

fn corners(p: Pose, hx: f64, hy: f64) -> String {
    let (c, s) = (p.theta.cos(), p.theta.sin());
    [(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)]
        .iter()
        .map(|(x, y)| format!("{:.1},{:.1}", (p.x + c * x - s * y) * PX, -(p.y + s * x + c * y) * PX))
        .collect::<Vec<_>>()
        .join(" ")
}

/// World bounds of `spec`'s walls: x0, y0, x1, y1.
fn bounds(spec: &WorldSpec) -> (f64, f64, f64, f64) {
    let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for w in &spec.walls {
        x0 = x0.min(w.x - w.hx);
        x1 = x1.max(w.x + w.hx);
        y0 = y0.min(w.y - w.hy);
        y1 = y1.max(w.y + w.hy);
    }
    if x0 > x1 {
        (-2.0, -2.0, 2.0, 2.0)
    } else {
        (x0, y0, x1, y1)
    }
}

const MARGIN: f64 = 0.2;

/// A document with the background, a 1 m grid and the walls, with room
/// for `legend` metres of legend below.
fn base_doc(spec: &WorldSpec, legend: f64) -> Document {
    let (x0, y0, x1, y1) = bounds(spec);
    let m = MARGIN;
    let (w, h) = ((x1 - x0 + 2.0 * m) * PX, (y1 - y0 + 2.0 * m + legend) * PX);
    let mut doc = Document::new()
        .set("viewBox", ((x0 - m) * PX, -(y1 + m) * PX, w, h))
        .set("width", w)
        .set("height", h)
        .set("font-family", "sans-serif")
        .set("font-size", 14);
    doc = doc.add(
        Rectangle::new()
            .set("x", (x0 - m) * PX)
            .set("y", -(y1 + m) * PX)
            .set("width", w)
            .set("height", h)
            .set("fill", "white"),
    );
    let mut gx = x0.ceil();
    while gx <= x1 {
        doc = doc.add(
            Line::new()
                .set("x1", gx * PX)
                .set("x2", gx * PX)
                .set("y1", -y1 * PX)
                .set("y2", -y0 * PX)
                .set("stroke", "#eee"),
        );
        gx += 1.0;
    }
    let mut gy = y0.ceil();
    while gy <= y1 {
        doc = doc.add(
            Line::new()
                .set("y1", -gy * PX)
                .set("y2", -gy * PX)
                .set("x1", x0 * PX)
                .set("x2", x1 * PX)
                .set("stroke", "#eee"),
        );
        gy += 1.0;
    }
    for w in &spec.walls {
        doc = doc.add(
            Rectangle::new()
                .set("x", (w.x - w.hx) * PX)
                .set("y", -(w.y + w.hy) * PX)
                .set("width", 2.0 * w.hx * PX)
                .set("height", 2.0 * w.hy * PX)
                .set("fill", "#444"),
        );
    }
    doc
}

fn table(doc: Document, name: &str, p: Pose, half: (f64, f64), fill: &str, label: bool) -> Document {
    let doc = doc.add(
        Polygon::new()
            .set("points", corners(p, half.0, half.1))
            .set("fill", fill)
            .set("stroke", "#8a6d3b")
            .set("stroke-width", 2),
    );
    if !label {
        return doc;
    }
    doc.add(
        Text::new(name)
            .set("x", p.x * PX)
            .set("y", -p.y * PX + 5.0)
            .set("text-anchor", "middle"),
    )
}

fn robot(doc: Document, p: Pose, r: f64) -> Document {
    doc.add(
        Circle::new()
            .set("cx", p.x * PX)
            .set("cy", -p.y * PX)
            .set("r", r * PX)
            .set("fill", "#9ecae1")
            .set("stroke", "#3182bd")
            .set("stroke-width", 2),
    )
    .add(
        Line::new()
            .set("x1", p.x * PX)
            .set("y1", -p.y * PX)
            .set("x2", (p.x + r * p.theta.cos()) * PX)
            .set("y2", -(p.y + r * p.theta.sin()) * PX)
            .set("stroke", "#08519c")
            .set("stroke-width", 3),
    )
}

fn polyline(doc: Document, points: &[(f64, f64)], colour: &str, dash: bool) -> Document {
    let pts: Vec<String> = points
        .iter()
        .map(|(x, y)| format!("{:.1},{:.1}", x * PX, -y * PX))
        .collect();
    let mut l = Polyline::new()
        .set("points", pts.join(" "))
        .set("fill", "none")
        .set("stroke", colour)
        .set("stroke-width", 3);
    if dash {
        l = l.set("stroke-dasharray", "10 6");
    }
    doc.add(l)
}

/// Legend lines below the scene, from the bottom of the world.
fn legend(mut doc: Document, spec: &WorldSpec, entries: &[(String, String, bool)], footer: &str) -> Document {
    let (x0, y0, _, _) = bounds(spec);
    for (i, (label, colour, dash)) in entries.iter().enumerate() {
        let ly = -(y0 - MARGIN) * PX + 25.0 + 30.0 * i as f64;
        let mut l = Line::new()
            .set("x1", x0 * PX)
            .set("x2", x0 * PX + 40.0)
            .set("y1", ly - 5.0)
            .set("y2", ly - 5.0)
            .set("stroke", colour.as_str())
            .set("stroke-width", 3);
        if *dash {
            l = l.set("stroke-dasharray", "10 6");
        }
        doc = doc
            .add(l)
            .add(Text::new(label.clone()).set("x", x0 * PX + 50.0).set("y", ly));
    }
    let ly = -(y0 - MARGIN) * PX + 25.0 + 30.0 * entries.len() as f64;
    doc.add(Text::new(footer).set("x", x0 * PX).set("y", ly))
}

/// The scene of `spec` with `tracks` drawn over it.
pub fn scene_svg(spec: &WorldSpec, tracks: &[Track]) -> String {
    let mut doc = base_doc(spec, 0.3 * tracks.len() as f64 + 0.4);
    for b in &spec.boxes {
        doc = table(
            doc,
            &format!("{} ({} kg)", b.name, b.mass),
            b.pose,
            b.half,
            "#e8c07d",
            true,
        );
    }
    doc = robot(doc, spec.start, spec.base.radius);
    for t in tracks {
        doc = polyline(doc, &t.points, &t.colour, false);
    }
    let entries: Vec<(String, String, bool)> = tracks
        .iter()
        .map(|t| (t.label.clone(), t.colour.clone(), false))
        .collect();
    legend(doc, spec, &entries, &format!("world `{}`  (grid 1 m)", spec.name)).to_string()
}

/// A manipulation plan to sketch: where the object is predicted to go and
/// the base with it.
#[derive(Debug, Clone)]
pub struct PlanSketch {
    /// The object's half extents (m).
    pub half: (f64, f64),
    /// Predicted object poses.
    pub object: Vec<Pose>,
    /// Predicted base positions.
    pub base: Vec<(f64, f64)>,
}

/// One key frame of a NAMO run, in the manner of Fig. 6 of the paper.
#[derive(Debug, Clone, Default)]
pub struct NamoFrame {
    /// Caption.
    pub title: String,
    /// Tables now: name, pose, half extents.
    pub tables: Vec<(String, Pose, (f64, f64))>,
    /// Learned joints to mark: table name and joint position (object
    /// frame), with the class.
    pub joints: Vec<(String, (f64, f64), String)>,
    /// The robot now.
    pub robot: Pose,
    /// Free-space regions: roadmap nodes of each.
    pub regions: Vec<Vec<(f64, f64)>>,
    /// The chosen plan, if any.
    pub plan: Option<PlanSketch>,
    /// What was executed so far: tracks (robot path, object paths).
    pub tracks: Vec<Track>,
    /// The goal.
    pub goal: Option<(f64, f64)>,
}

const REGION_COLOURS: [&str; 6] = ["#a1d99b", "#fdae6b", "#9ecae1", "#bcbddc", "#fa9fb5", "#d9d9d9"];

/// One NAMO key frame as SVG.
pub fn namo_frame_svg(spec: &WorldSpec, f: &NamoFrame) -> String {
    let mut entries: Vec<(String, String, bool)> = vec![
        ("planned object path and end pose".into(), "#2ca02c".into(), true),
        ("planned base path".into(), "#1f77b4".into(), true),
    ];
    for t in &f.tracks {
        if !entries.iter().any(|e| e.0 == t.label) {
            entries.push((t.label.clone(), t.colour.clone(), false));
        }
    }
    let mut doc = base_doc(spec, 0.3 * (entries.len() + 1) as f64 + 0.2);
    for (k, nodes) in f.regions.iter().enumerate() {
        for (x, y) in nodes {
            doc = doc.add(
                Circle::new()
                    .set("cx", x * PX)
                    .set("cy", -y * PX)
                    .set("r", 3)
                    .set("fill", REGION_COLOURS[k % REGION_COLOURS.len()]),
            );
        }
    }
    if let Some(g) = f.goal {
        doc = doc.add(
            Circle::new()
                .set("cx", g.0 * PX)
                .set("cy", -g.1 * PX)
                .set("r", 12)
                .set("fill", "none")
                .set("stroke", "#d62728")
                .set("stroke-width", 4),
        );
    }
    for (name, p, half) in &f.tables {
        doc = table(doc, name, *p, *half, "#e8c07d", true);
    }
    if let Some(plan) = &f.plan {
        if let Some(end) = plan.object.last() {
            doc = doc.add(
                Polygon::new()
                    .set("points", corners(*end, plan.half.0, plan.half.1))
                    .set("fill", "none")
                    .set("stroke", "#2ca02c")
                    .set("stroke-width", 3)
                    .set("stroke-dasharray", "10 6"),
            );
        }
        let centre: Vec<(f64, f64)> = plan.object.iter().map(|p| (p.x, p.y)).collect();
        doc = polyline(doc, &centre, "#2ca02c", true);
        doc = polyline(doc, &plan.base, "#1f77b4", true);
    }
    for (name, j, class) in &f.joints {
        if let Some((_, p, _)) = f.tables.iter().find(|(n, _, _)| n == name) {
            let (c, s) = (p.theta.cos(), p.theta.sin());
            let (x, y) = (p.x + c * j.0 - s * j.1, p.y + s * j.0 + c * j.1);
            doc = doc
                .add(
                    Circle::new()
                        .set("cx", x * PX)
                        .set("cy", -y * PX)
                        .set("r", 7)
                        .set("fill", "#d62728"),
                )
                .add(
                    Text::new(class.clone())
                        .set("x", x * PX + 10.0)
                        .set("y", -y * PX - 8.0)
                        .set("fill", "#d62728"),
                );
        }
    }
    for t in &f.tracks {
        doc = polyline(doc, &t.points, &t.colour, false);
    }
    doc = robot(doc, f.robot, spec.base.radius);
    legend(doc, spec, &entries, &f.title).to_string()
}

/// Frames side by side, `cols` per row, as one SVG.
pub fn compose_svg(frames: &[String], cols: usize) -> String {
    let size = |svg: &str, attr: &str| -> f64 {
        let key = format!("{attr}=\"");
        svg.find(&key)
            .and_then(|i| {
                let rest = &svg[i + key.len()..];
                rest[..rest.find('"')?].parse().ok()
            })
            .unwrap_or(800.0)
    };
    let cols = cols.max(1);
    let (w, h) = frames.iter().fold((0.0f64, 0.0f64), |(w, h), f| {
        (w.max(size(f, "width")), h.max(size(f, "height")))
    });
    let rows = frames.len().div_ceil(cols);
    let mut out = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{}\" height=\"{}\" viewBox=\"0 0 {} {}\">",
        w * cols as f64,
        h * rows as f64,
        w * cols as f64,
        h * rows as f64
    );
    for (i, f) in frames.iter().enumerate() {
        let (x, y) = ((i % cols) as f64 * w, (i / cols) as f64 * h);
        let body = f.trim_start_matches(|c| c != '<');
        out.push_str(&body.replacen("<svg ", &format!("<svg x=\"{x}\" y=\"{y}\" "), 1));
    }
    out.push_str("</svg>");
    out
}
