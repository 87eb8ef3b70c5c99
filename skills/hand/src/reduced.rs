//! A reduced model of the hand world for MPPI's rollouts: the same hand
//! (the masses and inertias rapier computed for the links and the object,
//! the springs, tendons, joint limits and friction of [`HandParams`]) in
//! joint coordinates, with a contact solver written for this one scene.
//!
//! Each finger is three joint angles with their 3x3 mass matrix and the
//! centripetal terms of a planar chain; the object is a disc with its
//! pose; the springs and the joint damping are integrated implicitly. The
//! contacts (the disc against each of the six link capsules and the palm)
//! and the joint limits are velocity constraints solved by projected
//! Gauss-Seidel with Coulomb friction, warm-started from the last substep,
//! speculative while apart and pushed out at the rate rapier's contact
//! softness gives while overlapping. Every array has a fixed size: a step
//! allocates nothing, and a clone is a copy of a few hundred bytes.
//!
//! It is not rapier: rapier solves the links in maximal coordinates with
//! soft joints and four internal substeps per step. How far the two drift
//! apart over MPPI's horizon is measured by `cargo run --release -p hand
//! --example model_error` (docs/rolling.md); the speed it buys by the `mppi` bench.

use crate::params::{HandParams, ObjectParams, STEP, Side, pull_of_action};
use crate::world::{Contacts, HandState, HandWorld, TOUCH, finger_points};

/// Contact slots: link `j` of finger `f` is `3 f + j`, the palm is 6.
const CONTACTS: usize = 7;
/// Solver rows: a normal and a friction row per contact slot, then one
/// joint-limit row per joint.
const ROWS: usize = 2 * CONTACTS + 6;
/// Substeps per MDP step (5 ms each): 4 predict no better.
const SUBSTEPS: u32 = 2;
/// Gauss-Seidel sweeps per substep, warm-started: 6 predict no better.
const ITERATIONS: u32 = 4;
/// Constraints are made this far before contact (m): rapier's prediction
/// distance at the hand's length unit.
const PREDICTION: f64 = 0.002;
/// Overlap left uncorrected (m): rapier's allowed linear error.
const SLOP: f64 = 0.0005;
/// Rate at which an overlap is pushed out (1/s): rapier's contact
/// softness, a natural frequency of 30 Hz with a damping ratio of 10,
/// corrects `omega / (2 zeta)` of the overlap per second.
const PUSH_OUT: f64 = 2.0 * std::f64::consts::PI * 30.0 / 20.0;
/// Fastest correction of an overlap (m/s): rapier's largest corrective
/// velocity at the hand's length unit.
const MAX_PUSH: f64 = 0.3;

#[derive(Debug, Clone, Copy, Default)]
struct Row {
    /// Which finger the row acts on (0, 1), or 2 for the object alone.
    finger: usize,
    /// Jacobian over that finger's joint rates.
    jf: [f64; 3],
    /// Jacobian over the object's velocity.
    jo: [f64; 3],
    /// Inverse mass times the Jacobian: the velocity change per impulse.
    bf: [f64; 3],
    bo: [f64; 3],
    /// `1 / (J M^-1 J^T)`.
    inv_w: f64,
    /// Wanted velocity along the row.
    target: f64,
    /// For a friction row, its normal row; for a normal or limit row, itself.
    normal: usize,
    friction: f64,
}

/// The reduced hand: a copyable state and the constants to step it.
#[derive(Debug, Clone)]
pub struct ReducedHand {
    params: HandParams,
    object: ObjectParams,
    link_mass: [f64; 3],
    link_com: [f64; 3],
    link_inertia: [f64; 3],
    object_mass: f64,
    object_inertia: f64,
    angular_damping: f64,
    q: [[f64; 3]; 2],
    qd: [[f64; 3]; 2],
    x: [f64; 3],
    v: [f64; 3],
    pull: [f64; 2],
    contacts: Contacts,
    warm: [f64; ROWS],
}

fn dot3(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

/// Inverse of a symmetric positive definite 3x3 matrix.
fn inverse3(m: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let c00 = m[1][1] * m[2][2] - m[1][2] * m[2][1];
    let c01 = m[1][2] * m[2][0] - m[1][0] * m[2][2];
    let c02 = m[1][0] * m[2][1] - m[1][1] * m[2][0];
    let det = m[0][0] * c00 + m[0][1] * c01 + m[0][2] * c02;
    let inv = 1.0 / det;
    [
        [
            c00 * inv,
            (m[0][2] * m[2][1] - m[0][1] * m[2][2]) * inv,
            (m[0][1] * m[1][2] - m[0][2] * m[1][1]) * inv,
        ],
        [
            c01 * inv,
            (m[0][0] * m[2][2] - m[0][2] * m[2][0]) * inv,
            (m[0][2] * m[1][0] - m[0][0] * m[1][2]) * inv,
        ],
        [
            c02 * inv,
            (m[0][1] * m[2][0] - m[0][0] * m[2][1]) * inv,
            (m[0][0] * m[1][1] - m[0][1] * m[1][0]) * inv,
        ],
    ]
}

fn mul3(m: &[[f64; 3]; 3], v: &[f64; 3]) -> [f64; 3] {
    [dot3(&m[0], v), dot3(&m[1], v), dot3(&m[2], v)]
}

impl ReducedHand {
    /// The reduced model of `world`, in its state: the links' and the
    /// object's masses and inertias are the ones rapier computed for it.
    pub fn from_world(world: &HandWorld) -> Self {
        let (link_mass, link_inertia, object_mass, object_inertia) = world.inertias();
        let params = world.params().clone();
        let link_com = [params.links[0] * 0.5, params.links[1] * 0.5, params.links[2] * 0.5];
        let mut r = Self {
            object: *world.object(),
            link_mass,
            link_com,
            link_inertia,
            object_mass,
            object_inertia,
            angular_damping: world.object_angular_damping(),
            params,
            q: [[0.0; 3]; 2],
            qd: [[0.0; 3]; 2],
            x: [0.0; 3],
            v: [0.0; 3],
            pull: world.pull(),
            contacts: *world.contacts(),
            warm: [0.0; ROWS],
        };
        r.set_state(&world.state());
        r
    }

    /// The hand's parameters.
    pub fn params(&self) -> &HandParams {
        &self.params
    }

    /// The object's parameters.
    pub fn object(&self) -> &ObjectParams {
        &self.object
    }

    /// Puts the model in state `st`; the solver starts cold.
    pub fn set_state(&mut self, st: &HandState) {
        self.q = st.q;
        self.qd = st.qd;
        self.x = st.object;
        self.v = st.object_vel;
        self.warm = [0.0; ROWS];
    }

    /// The state of the MDP.
    pub fn state(&self) -> HandState {
        HandState {
            object: self.x,
            object_vel: self.v,
            q: self.q,
            qd: self.qd,
        }
    }

    /// Sets the tendon pulls (N), as [`HandWorld::set_pull`].
    pub fn set_pull(&mut self, pull: [f64; 2]) {
        self.pull = pull.map(crate::params::clamp_pull);
    }

    /// Sets the normalised action, as [`HandWorld::set_action`].
    pub fn set_action(&mut self, a: [f64; 2]) {
        self.set_pull([pull_of_action(a[0]), pull_of_action(a[1])]);
    }

    /// The tendon pulls (N).
    pub fn pull(&self) -> [f64; 2] {
        self.pull
    }

    /// What touched the object during the last step.
    pub fn contacts(&self) -> &Contacts {
        &self.contacts
    }

    /// Advances one MDP step (0.01 s).
    pub fn step(&mut self) {
        let dt = STEP / f64::from(SUBSTEPS);
        let mut contacts = Contacts::default();
        for _ in 0..SUBSTEPS {
            self.substep(dt, &mut contacts);
        }
        for f in &mut contacts.tip_force {
            *f /= f64::from(SUBSTEPS);
        }
        self.contacts = contacts;
    }

    fn table_friction(&mut self, dt: f64) {
        let mu_g = self.params.table_friction * 9.81;
        let speed = self.v[0].hypot(self.v[1]);
        if speed > 0.0 {
            let k = 1.0 - (mu_g * dt).min(speed) / speed;
            self.v[0] *= k;
            self.v[1] *= k;
        }
        let w = self.v[2];
        let dw = (2.0 * mu_g * dt / self.object.radius).min(w.abs());
        self.v[2] = w - dw * w.signum();
        self.v[2] /= 1.0 + dt * self.angular_damping;
    }

    fn substep(&mut self, dt: f64, contacts: &mut Contacts) {
        self.table_friction(dt);
        let p = &self.params;
        let (k, d) = (p.spring_k, p.joint_damping);
        let c = [self.x[0], self.x[1]];
        let radius = self.object.radius;
        let mu = 0.5 * (p.pad_friction + self.object.friction);
        let mut rows = [Row::default(); ROWS];
        let mut active = [false; ROWS];
        let mut minv = [[[0.0; 3]; 3]; 2];
        let mut gaps = [f64::INFINITY; CONTACTS];
        let inv_m = [
            1.0 / self.object_mass,
            1.0 / self.object_mass,
            1.0 / self.object_inertia,
        ];
        for side in Side::BOTH {
            let f = side.index();
            let s = side.sign();
            let q = self.q[f];
            let qd = self.qd[f];
            let (pts, phi) = finger_points(p, side, &q);
            let dir = [0, 1, 2].map(|j| [phi[j].sin(), -phi[j].cos()]);
            let com = [0, 1, 2].map(|j| {
                [
                    pts[j][0] + self.link_com[j] * dir[j][0],
                    pts[j][1] + self.link_com[j] * dir[j][1],
                ]
            });
            // Mass matrix and centripetal forces of the chain.
            let mut m = [[0.0; 3]; 3];
            let mut bias = [0.0; 3];
            let mut w_abs = [0.0; 3];
            let mut acc = 0.0;
            for j in 0..3 {
                acc += s * qd[j];
                w_abs[j] = acc;
            }
            for j in 0..3 {
                let mut a = [0.0; 2];
                for kk in 0..j {
                    let seg = sub(pts[kk + 1], pts[kk]);
                    a[0] -= w_abs[kk] * w_abs[kk] * seg[0];
                    a[1] -= w_abs[kk] * w_abs[kk] * seg[1];
                }
                let seg = sub(com[j], pts[j]);
                a[0] -= w_abs[j] * w_abs[j] * seg[0];
                a[1] -= w_abs[j] * w_abs[j] * seg[1];
                let rel = [0, 1, 2].map(|kk| sub(com[j], pts[kk]));
                for a_ in 0..=j {
                    // Column a_ of the COM Jacobian: s * perp(rel[a_]).
                    let ja = [-s * rel[a_][1], s * rel[a_][0]];
                    bias[a_] += self.link_mass[j] * (ja[0] * a[0] + ja[1] * a[1]);
                    for b_ in 0..=j {
                        m[a_][b_] += self.link_mass[j] * (rel[a_][0] * rel[b_][0] + rel[a_][1] * rel[b_][1])
                            + self.link_inertia[j];
                    }
                }
            }
            // Implicit springs and damping.
            let mut rhs = mul3(&m, &qd);
            for j in 0..3 {
                m[j][j] += dt * (d + dt * k);
                let tau = p.moment_arm[j] * self.pull[f] + k * (p.spring_rest - q[j]) - bias[j];
                rhs[j] += dt * tau;
            }
            minv[f] = inverse3(&m);
            self.qd[f] = mul3(&minv[f], &rhs);
            // The disc against each link capsule.
            for j in 0..3 {
                let (a0, a1) = (pts[j], pts[j + 1]);
                let e = sub(a1, a0);
                let len2 = (e[0] * e[0] + e[1] * e[1]).max(1e-12);
                let t = ((c[0] - a0[0]) * e[0] + (c[1] - a0[1]) * e[1]) / len2;
                let t = t.clamp(0.0, 1.0);
                let close = [a0[0] + t * e[0], a0[1] + t * e[1]];
                let dv = sub(c, close);
                let dist = dv[0].hypot(dv[1]);
                let gap = dist - radius - p.link_radius;
                let slot = 3 * f + j;
                gaps[slot] = gap;
                if gap >= PREDICTION || dist < 1e-9 {
                    continue;
                }
                let n = [dv[0] / dist, dv[1] / dist];
                let tan = [-n[1], n[0]];
                let at = [close[0] + p.link_radius * n[0], close[1] + p.link_radius * n[1]];
                let mut jn = [0.0; 3];
                let mut jt = [0.0; 3];
                for kk in 0..=j {
                    let r = sub(at, pts[kk]);
                    jn[kk] = -s * cross(r, n);
                    jt[kk] = -s * cross(r, tan);
                }
                rows[2 * slot] = Row {
                    finger: f,
                    jf: jn,
                    jo: [n[0], n[1], 0.0],
                    target: contact_target(gap, dt),
                    normal: 2 * slot,
                    ..Row::default()
                };
                rows[2 * slot + 1] = Row {
                    finger: f,
                    jf: jt,
                    jo: [tan[0], tan[1], -radius],
                    normal: 2 * slot,
                    friction: mu,
                    ..Row::default()
                };
                active[2 * slot] = true;
                active[2 * slot + 1] = true;
            }
            // Joint limits.
            for j in 0..3 {
                let (lo, hi) = p.joint_limits[j];
                let r = 2 * CONTACTS + 3 * f + j;
                let (gap, sign) = if q[j] - lo < hi - q[j] {
                    (q[j] - lo, 1.0)
                } else {
                    (hi - q[j], -1.0)
                };
                if gap >= 0.05 {
                    continue;
                }
                let mut jf = [0.0; 3];
                jf[j] = sign;
                rows[r] = Row {
                    finger: f,
                    jf,
                    target: limit_target(gap, dt),
                    normal: r,
                    ..Row::default()
                };
                active[r] = true;
            }
        }
        // The disc against the palm's lower face.
        let palm = p.link_radius;
        let gap = palm - (c[1] + radius);
        gaps[6] = gap;
        if gap < PREDICTION {
            rows[12] = Row {
                finger: 2,
                jo: [0.0, -1.0, 0.0],
                target: contact_target(gap, dt),
                normal: 12,
                ..Row::default()
            };
            rows[13] = Row {
                finger: 2,
                jo: [1.0, 0.0, -radius],
                normal: 12,
                friction: 0.5 * (p.pad_friction + self.object.friction),
                ..Row::default()
            };
            active[12] = true;
            active[13] = true;
        }
        for (i, row) in rows.iter_mut().enumerate() {
            if !active[i] {
                self.warm[i] = 0.0;
                continue;
            }
            let mut w = 0.0;
            if row.finger < 2 {
                row.bf = mul3(&minv[row.finger], &row.jf);
                w += dot3(&row.jf, &row.bf);
            }
            row.bo = [row.jo[0] * inv_m[0], row.jo[1] * inv_m[1], row.jo[2] * inv_m[2]];
            w += dot3(&row.jo, &row.bo);
            row.inv_w = if w > 1e-15 { 1.0 / w } else { 0.0 };
        }
        // Warm start, then Gauss-Seidel.
        let mut lambda = [0.0; ROWS];
        for i in 0..ROWS {
            if active[i] && self.warm[i] != 0.0 {
                lambda[i] = self.warm[i];
                self.apply(&rows[i], lambda[i]);
            }
        }
        for _ in 0..ITERATIONS {
            for i in 0..ROWS {
                if !active[i] {
                    continue;
                }
                let row = &rows[i];
                let vel = self.row_velocity(row);
                let mut l = lambda[i] + (row.target - vel) * row.inv_w;
                if row.normal == i {
                    l = l.max(0.0);
                } else {
                    let bound = row.friction * lambda[row.normal];
                    l = l.clamp(-bound, bound);
                }
                let dl = l - lambda[i];
                if dl != 0.0 {
                    self.apply(row, dl);
                    lambda[i] = l;
                }
            }
        }
        self.warm = lambda;
        // Integrate positions.
        for f in 0..2 {
            for j in 0..3 {
                self.q[f][j] += dt * self.qd[f][j];
            }
        }
        for i in 0..3 {
            self.x[i] += dt * self.v[i];
        }
        for side in Side::BOTH {
            let f = side.index();
            for j in 0..3 {
                let slot = 3 * f + j;
                if lambda[2 * slot] > 0.0 || gaps[slot] < TOUCH {
                    contacts.links[f][j] = true;
                }
            }
            contacts.tip_force[f] += lambda[2 * (3 * f + 2)] / dt;
        }
    }

    fn row_velocity(&self, row: &Row) -> f64 {
        let mut v = dot3(&row.jo, &self.v);
        if row.finger < 2 {
            v += dot3(&row.jf, &self.qd[row.finger]);
        }
        v
    }

    fn apply(&mut self, row: &Row, impulse: f64) {
        if row.finger < 2 {
            for (q, b) in self.qd[row.finger].iter_mut().zip(&row.bf) {
                *q += b * impulse;
            }
        }
        for (v, b) in self.v.iter_mut().zip(&row.bo) {
            *v += b * impulse;
        }
    }
}

/// Wanted separating velocity of a contact with gap `gap` (m): it may
/// close what is left of the gap in one substep; an overlap past the slop
/// is pushed out at the softness rate.
fn contact_target(gap: f64, dt: f64) -> f64 {
    if gap > 0.0 {
        -gap / dt
    } else {
        (PUSH_OUT * (-gap - SLOP).max(0.0)).min(MAX_PUSH)
    }
}

/// The same for a joint limit (rad).
fn limit_target(gap: f64, dt: f64) -> f64 {
    if gap > 0.0 { -gap / dt } else { 0.2 * -gap / dt }
}
