//! Fig. 2 and Fig. 3 of the paper: gripper positions relative to the base
//! for a cart-pushing and a table-pulling trajectory, without (a) and with
//! (b) steering, over the grippers' workspace.
//!
//! Run: `cargo run -p namo --example steering_figures [OUT_DIR]`
//! (default `docs/figures`); writes `fig2-cart-push.svg` and
//! `fig3-table-pull.svg`, and prints how long each gripper spent outside
//! its workspace.

use std::path::PathBuf;

use namo::control::scenarios::{cart_push, run, table_pull};
use namo::control::{Pose, WholeBody, Workspace};
use plotters::prelude::*;

type Scenario = fn(bool) -> (WholeBody, Vec<[f64; 3]>);

fn outside(track: &[[Pose; 2]], ws: &Workspace) -> (usize, usize) {
    let l = track.iter().filter(|g| !ws.contains((g[0].x, g[0].y), true)).count();
    let r = track.iter().filter(|g| !ws.contains((g[1].x, g[1].y), false)).count();
    (l, r)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = PathBuf::from(std::env::args().nth(1).unwrap_or_else(|| "docs/figures".into()));
    std::fs::create_dir_all(&dir)?;
    let figures: [(&str, &str, Scenario); 2] = [
        ("fig2-cart-push.svg", "Fig. 2: cart pushing", cart_push),
        ("fig3-table-pull.svg", "Fig. 3: table pulling", table_pull),
    ];
    let dt = 0.02;
    for (file, title, scenario) in figures {
        let path = dir.join(file);
        let root = SVGBackend::new(&path, (900, 480)).into_drawing_area();
        root.fill(&WHITE)?;
        let root = root.titled(title, ("sans-serif", 22))?;
        let panels = root.split_evenly((1, 2));
        for (panel, steering) in panels.iter().zip([false, true]) {
            let (wb, plan) = scenario(steering);
            let ws = wb.config.workspace;
            let track = run(wb, &plan, dt);
            let (ol, or) = outside(&track, &ws);
            println!(
                "{title}, {}: left gripper outside its workspace {:.2} s, right {:.2} s (of {:.1} s)",
                if steering { "with steering" } else { "without steering" },
                ol as f64 * dt,
                or as f64 * dt,
                plan.len() as f64 * dt
            );
            // Top-down view of the base frame: y to the left, x forward (up).
            let mut chart = ChartBuilder::on(panel)
                .caption(
                    if steering {
                        "(b) with steering"
                    } else {
                        "(a) without steering"
                    },
                    ("sans-serif", 16),
                )
                .margin(12)
                .x_label_area_size(35)
                .y_label_area_size(45)
                .build_cartesian_2d(0.9f64..-0.9f64, 0.0f64..1.2f64)?;
            chart
                .configure_mesh()
                .x_desc("y in the base frame (m, left +)")
                .y_desc("x, forward (m)")
                .draw()?;
            for left in [true, false] {
                let (y0, y1) = if left { (ws.y.0, ws.y.1) } else { (-ws.y.1, -ws.y.0) };
                chart.draw_series(std::iter::once(Rectangle::new(
                    [(y0, ws.x.0), (y1, ws.x.1)],
                    ShapeStyle {
                        color: RGBColor(120, 170, 120).mix(0.25),
                        filled: true,
                        stroke_width: 0,
                    },
                )))?;
            }
            for (k, colour) in [(0usize, RGBColor(31, 119, 180)), (1, RGBColor(214, 39, 40))] {
                chart
                    .draw_series(LineSeries::new(
                        track.iter().map(|g| (g[k].y, g[k].x)),
                        colour.stroke_width(2),
                    ))?
                    .label(if k == 0 { "left gripper" } else { "right gripper" })
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2)));
            }
            chart.draw_series(std::iter::once(Circle::new((0.0, 0.0), 6, BLACK.filled())))?;
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperLeft)
                .border_style(BLACK)
                .background_style(WHITE.mix(0.8))
                .draw()?;
        }
        root.present()?;
        println!("wrote {}", path.display());
    }
    Ok(())
}
