//! What the recorded motion says without dynamics: poses smoothed for the
//! kinematic decisions and their noise, the body point that stayed still,
//! a turn too small to fit that still places a pivot, axes along which the
//! joint point never moved, and joint hypotheses to start the fit from.

use super::{Recording, SLIP, SLIP_FLOOR};
use crate::model::{Joint, Wrench};

/// Arc (m) a point one diagonal from the pivot must sweep for a turn too
/// small to fit ([`STILL`](super::STILL)) to place the pivot ([`small_turn`]).
const SMALL_ARC: f64 = 0.003;
/// A joint point that travelled less than this (m, smoothed poses) along
/// an axis was held along it.
const STUCK: f64 = 0.01;

/// The body point an object that moved less than [`STILL`](super::STILL) turned about,
/// when it turned at all: a table held by one braked wheel, pulled straight
/// by stiff arms, turns a few milliradians about that wheel until the arms'
/// lateral stiffness and the other casters' friction stop it (office 133 of
/// the sweep: 2.8 mrad, 1.7 mm at the centre). That is too little motion
/// to fit dynamics to, but enough to place the pivot: a point a diagonal
/// away swept more than [`SMALL_ARC`] (and six times the smoothed pose
/// noise), the point stayed still within [`SLIP_FLOOR`] (or three times the
/// noise), and it lies on the footprint (10% margin) away from the middle
/// (a wheel's place: at least half way to the edge, as [`Belief::probe`]
/// asks of a turn worth probing).
///
/// [`Belief::probe`]: crate::manip::Belief::probe
pub(super) fn small_turn(rec: &Recording, smooth: &[(f64, f64, f64)]) -> Option<(f64, f64)> {
    let (hx, hy) = rec.half;
    let s0 = smooth[0];
    let turned = smooth.iter().map(|q| (q.2 - s0.2).abs()).fold(0.0, f64::max);
    let noise = smoothed_noise(&rec.poses, smooth);
    if turned * 2.0 * hx.hypot(hy) < SMALL_ARC.max(6.0 * noise) {
        return None;
    }
    let (wx, wy, rms) = still_point(smooth)?;
    let on_footprint = wx.abs() <= 1.1 * hx && wy.abs() <= 1.1 * hy;
    let off_middle = (wx / hx).hypot(wy / hy) >= 0.5;
    (rms < SLIP_FLOOR.max(SLIP * noise) && on_footprint && off_middle).then_some((wx.clamp(-hx, hx), wy.clamp(-hy, hy)))
}

/// The RMS noise (m) of a smoothed position: the raw positions' scatter
/// about the smoothed ones, over the square root of the window (11 poses).
pub(super) fn smoothed_noise(raw: &[(f64, f64, f64)], smooth: &[(f64, f64, f64)]) -> f64 {
    let ms = raw
        .iter()
        .zip(smooth)
        .map(|(r, s)| (r.0 - s.0).powi(2) + (r.1 - s.1).powi(2))
        .sum::<f64>()
        / raw.len().max(1) as f64;
    (ms / 11.0).sqrt()
}

/// Poses smoothed by a local linear fit over a window of 11 samples (pose
/// noise down by about 3x), for the kinematic decisions. In the interior
/// that is the centred mean; near the ends the window is one-sided and the
/// line is evaluated at the sample, so a motion that speeds up towards the
/// end of the recording (a pull stopped by an unexpected force) is not
/// flattened, as a one-sided mean would flatten it.
pub(super) fn smoothed(p: &[(f64, f64, f64)]) -> Vec<(f64, f64, f64)> {
    (0..p.len())
        .map(|i| {
            let (a, b) = (i.saturating_sub(5), (i + 5).min(p.len() - 1));
            let n = (b - a + 1) as f64;
            let tm = (a + b) as f64 / 2.0;
            let stt: f64 = (a..=b).map(|k| (k as f64 - tm).powi(2)).sum();
            let fit = |f: fn(&(f64, f64, f64)) -> f64| {
                let mean = p[a..=b].iter().map(f).sum::<f64>() / n;
                if stt <= 0.0 {
                    return mean;
                }
                let slope = (a..=b).map(|k| (k as f64 - tm) * f(&p[k])).sum::<f64>() / stt;
                mean + slope * (i as f64 - tm)
            };
            (fit(|q| q.0), fit(|q| q.1), fit(|q| q.2))
        })
        .collect()
}

/// An axis of the fitted joint along which the joint point never moved
/// although the robot pushed along it harder than a free axis resists: the
/// data bound its coefficient only from below, and a fit may leave it just
/// under the threshold (trading it against mass). Such an axis is
/// constrained for the robot, so its coefficient is raised to at least
/// 1.5x the threshold (a lower bound, as for a static object).
pub(super) fn stuck_axes(rec: &Recording, smooth: &[(f64, f64, f64)], mass: f64, mut j: Joint) -> Joint {
    let [fx_max, fy_max] = axis_forces(&rec.wrenches, smooth);
    let enough = enough_force(mass);
    let (mut tx, mut ty) = (0.0f64, 0.0f64);
    let a = smooth[0];
    let (ax, ay) = (
        a.0 + a.2.cos() * j.wx - a.2.sin() * j.wy,
        a.1 + a.2.sin() * j.wx + a.2.cos() * j.wy,
    );
    for q in smooth {
        let (c, s) = (q.2.cos(), q.2.sin());
        let (px, py) = (q.0 + c * j.wx - s * j.wy, q.1 + s * j.wx + c * j.wy);
        // Displacement of the joint point, in the object's axes now.
        let (dx, dy) = (px - ax, py - ay);
        tx = tx.max((c * dx + s * dy).abs());
        ty = ty.max((-s * dx + c * dy).abs());
    }
    let floor = 1.5 * crate::model::THRESHOLD;
    if tx < STUCK && fx_max > enough {
        j.mu_x = j.mu_x.max(floor);
    }
    if ty < STUCK && fy_max > enough {
        j.mu_y = j.mu_y.max(floor);
    }
    j
}

/// The largest net force the robot applied along each of the object's
/// axes `[x, y]` (N), each period's wrenches turned into the object frame
/// of that period's pose.
pub fn axis_forces(wrenches: &[Vec<Wrench>], poses: &[(f64, f64, f64)]) -> [f64; 2] {
    let mut out = [0.0f64; 2];
    for (ws, q) in wrenches.iter().zip(poses) {
        let (fx, fy) = ws.iter().fold((0.0, 0.0), |a, w| (a.0 + w.fx, a.1 + w.fy));
        let (c, s) = (q.2.cos(), q.2.sin());
        out[0] = out[0].max((c * fx + s * fy).abs());
        out[1] = out[1].max((-s * fx + c * fy).abs());
    }
    out
}

/// A force along an axis enough to move an object of `mass` along it if
/// its coefficient there were under the class threshold (N).
pub fn enough_force(mass: f64) -> f64 {
    crate::model::THRESHOLD * mass * crate::model::G
}

/// The body point that moved least (on poses as recorded): `min sum |R_t a + t_t - b|^2` over a
/// body point `a` and a world point `b` (linear least squares). Returns
/// `a` and the RMS distance the point moved from `b`.
pub fn still_point(p: &[(f64, f64, f64)]) -> Option<(f64, f64, f64)> {
    let mut ata = nalgebra::Matrix4::<f64>::zeros();
    let mut atb = nalgebra::Vector4::<f64>::zeros();
    for q in p {
        let (c, s) = (q.2.cos(), q.2.sin());
        for (row, t) in [([c, -s, -1.0, 0.0], q.0), ([s, c, 0.0, -1.0], q.1)] {
            let r = nalgebra::Vector4::from(row);
            ata += r * r.transpose();
            atb -= r * t;
        }
    }
    let x = ata.try_inverse()? * atb;
    let ms = p
        .iter()
        .map(|q| {
            let (c, s) = (q.2.cos(), q.2.sin());
            (q.0 + c * x[0] - s * x[1] - x[2]).powi(2) + (q.1 + s * x[0] + c * x[1] - x[3]).powi(2)
        })
        .sum::<f64>()
        / p.len() as f64;
    Some((x[0], x[1], ms.sqrt()))
}

/// Joint hypotheses read off the recorded motion (no dynamics): the body
/// point that stayed still, and the lever `w` of a wheel that resists one
/// body axis (`v_y + omega w_x = 0` or `v_x - omega w_y = 0`).
pub(super) fn kinematic_guesses(rec: &Recording) -> Vec<Joint> {
    let (hx, hy) = rec.half;
    let clamp = |v: f64, h: f64| v.clamp(-0.95 * h, 0.95 * h);
    let p = &rec.poses;
    let turned = p.iter().map(|q| (q.2 - p[0].2).abs()).fold(0.0, f64::max);
    if turned < 0.03 {
        return Vec::new();
    }
    let mut out = Vec::new();
    if let Some((wx, wy, _)) = still_point(p) {
        let (wx, wy) = (clamp(wx, hx), clamp(wy, hy));
        for mt in [0.02, 1.0] {
            out.push(Joint {
                wx,
                wy,
                mu_x: 1.5,
                mu_y: 1.5,
                mu_theta: mt,
            });
        }
    }
    // Wheels, from body-frame velocities (central differences over 5 samples).
    let k = 5;
    let (mut syw, mut sxw, mut sww) = (0.0, 0.0, 0.0);
    for i in k..p.len().saturating_sub(k) {
        let (a, b) = (p[i - k], p[i + k]);
        let dt = 2.0 * k as f64 * rec.dt;
        let (vx, vy, w) = ((b.0 - a.0) / dt, (b.1 - a.1) / dt, (b.2 - a.2) / dt);
        let th = p[i].2;
        let (bx, by) = (th.cos() * vx + th.sin() * vy, -th.sin() * vx + th.cos() * vy);
        syw += by * w;
        sxw += bx * w;
        sww += w * w;
    }
    if sww > 1e-9 {
        let wx = clamp(-syw / sww, hx);
        let wy = clamp(sxw / sww, hy);
        out.push(Joint {
            wx,
            wy: 0.0,
            mu_x: 0.05,
            mu_y: 1.5,
            mu_theta: 0.05,
        });
        out.push(Joint {
            wx: 0.0,
            wy,
            mu_x: 1.5,
            mu_y: 0.05,
            mu_theta: 0.05,
        });
    }
    out
}
