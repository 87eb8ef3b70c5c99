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

/// The scene of `spec` with `tracks` drawn over it.
pub fn scene_svg(spec: &WorldSpec, tracks: &[Track]) -> String {
    let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for w in &spec.walls {
        x0 = x0.min(w.x - w.hx);
        x1 = x1.max(w.x + w.hx);
        y0 = y0.min(w.y - w.hy);
        y1 = y1.max(w.y + w.hy);
    }
    if x0 > x1 {
        (x0, y0, x1, y1) = (-2.0, -2.0, 2.0, 2.0);
    }
    let m = 0.2;
    let legend = 0.3 * tracks.len() as f64 + 0.4;
    let mut doc = Document::new()
        .set(
            "viewBox",
            (
                (x0 - m) * PX,
                -(y1 + m) * PX,
                (x1 - x0 + 2.0 * m) * PX,
                (y1 - y0 + 2.0 * m + legend) * PX,
            ),
        )
        .set("font-family", "sans-serif")
        .set("font-size", 14);
    doc = doc.add(
        Rectangle::new()
            .set("x", (x0 - m) * PX)
            .set("y", -(y1 + m) * PX)
            .set("width", (x1 - x0 + 2.0 * m) * PX)
            .set("height", (y1 - y0 + 2.0 * m + legend) * PX)
            .set("fill", "white"),
    );
    // A 1 m grid.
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
    for b in &spec.boxes {
        doc = doc.add(
            Polygon::new()
                .set("points", corners(b.pose, b.half.0, b.half.1))
                .set("fill", "#e8c07d")
                .set("stroke", "#8a6d3b")
                .set("stroke-width", 2),
        );
        doc = doc.add(
            Text::new(format!("{} ({} kg)", b.name, b.mass))
                .set("x", b.pose.x * PX)
                .set("y", -(b.pose.y - b.half.1) * PX + 16.0)
                .set("text-anchor", "middle"),
        );
    }
    let s = spec.start;
    let r = spec.base.radius;
    doc = doc.add(
        Circle::new()
            .set("cx", s.x * PX)
            .set("cy", -s.y * PX)
            .set("r", r * PX)
            .set("fill", "#9ecae1")
            .set("stroke", "#3182bd")
            .set("stroke-width", 2),
    );
    doc = doc.add(
        Line::new()
            .set("x1", s.x * PX)
            .set("y1", -s.y * PX)
            .set("x2", (s.x + r * s.theta.cos()) * PX)
            .set("y2", -(s.y + r * s.theta.sin()) * PX)
            .set("stroke", "#08519c")
            .set("stroke-width", 3),
    );
    for (i, t) in tracks.iter().enumerate() {
        let pts: Vec<String> = t
            .points
            .iter()
            .map(|(x, y)| format!("{:.1},{:.1}", x * PX, -y * PX))
            .collect();
        doc = doc.add(
            Polyline::new()
                .set("points", pts.join(" "))
                .set("fill", "none")
                .set("stroke", t.colour.as_str())
                .set("stroke-width", 3),
        );
        let ly = -(y0 - m) * PX + 25.0 + 30.0 * i as f64;
        doc = doc.add(
            Line::new()
                .set("x1", x0 * PX)
                .set("x2", x0 * PX + 40.0)
                .set("y1", ly - 5.0)
                .set("y2", ly - 5.0)
                .set("stroke", t.colour.as_str())
                .set("stroke-width", 3),
        );
        doc = doc.add(Text::new(t.label.clone()).set("x", x0 * PX + 50.0).set("y", ly));
    }
    doc.add(
        Text::new(format!("world `{}`  (grid 1 m)", spec.name))
            .set("x", x0 * PX)
            .set("y", -(y0 - m) * PX + legend * PX - 10.0),
    )
    .to_string()
}
