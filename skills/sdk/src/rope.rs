//! A client of a rope arm (robot interface, `kind: "rope_arm"`, seed 002):
//! connect, execute moves of eq. (14) and wait for them, let the rope settle,
//! read the detected control points, reset a simulated rope, notice when the
//! arm goes away.

use std::time::Duration;

use robot_interface::{
    self as msg, ArmState, ClockMode, GripperMove, MoveReport, RopeArmInfo, RopeDetection, RopeReset,
};

use crate::robot::{LinkError, Periodic, ask, check_alive, parse};
use crate::skill::Context;

/// Longest a move may take before the arm counts as stuck (s, robot time).
const MOVE_LIMIT: f64 = 60.0;

/// A connection to one rope arm, for the duration of a skill run.
#[derive(Debug)]
pub struct RopeLink<'c> {
    info: RopeArmInfo,
    link: Periodic<'c, ArmState, RopeDetection>,
    next_id: u64,
}

impl<'c> RopeLink<'c> {
    /// Connects to rope arm `name`, waiting up to `timeout` for its `info`;
    /// `Err(Lost)` when it does not answer, `Err(Failed)` when it is not a rope arm.
    pub fn connect(ctx: &'c Context, name: &str, timeout: Duration) -> Result<Self, LinkError> {
        let (link, value): (Periodic<ArmState, RopeDetection>, _) =
            Periodic::connect(ctx, name, "rope_arm", "a rope arm", msg::ROPE, timeout)?;
        let info: RopeArmInfo = serde_json::from_value(value)
            .map_err(|e| LinkError::Failed(format!("rope arm `{name}`'s info does not parse: {e}")))?;
        let next_id = link.state.last_move.map_or(1, |m| m.id + 1);
        Ok(Self { info, link, next_id })
    }

    /// What the arm said about itself.
    pub fn info(&self) -> &RopeArmInfo {
        &self.info
    }

    /// The latest state.
    pub fn state(&self) -> &ArmState {
        &self.link.state
    }

    /// The latest detection of the rope's control points.
    pub fn rope(&self) -> &RopeDetection {
        &self.link.sensed
    }

    /// Periods in `seconds` of robot time (at least one).
    pub fn periods(&self, seconds: f64) -> u32 {
        (seconds / self.info.period).ceil().clamp(1.0, f64::from(u32::MAX)) as u32
    }

    /// Sends a move (eq. 14, the gripper's frame); its id. A lockstep arm is
    /// asked for its state until it reports the move, so the next step runs it
    /// and a seeded run repeats exactly.
    pub fn send_move(&mut self, r: f64, theta: f64, phi: f64) -> Result<u64, LinkError> {
        let id = self.next_id;
        self.next_id += 1;
        self.link.ctx.publish_json(
            &msg::key(&self.link.name, msg::CMD_MOVE),
            &GripperMove { id, r, theta, phi },
        )?;
        if self.link.clock == ClockMode::Lockstep {
            let end = std::time::Instant::now() + Duration::from_secs(2);
            loop {
                let s: ArmState = ask(self.link.ctx, &self.link.name, msg::STATE)?;
                let seen = s.last_move.is_some_and(|m| m.id >= id) || s.estopped;
                self.link.state = s;
                if seen {
                    break;
                }
                if std::time::Instant::now() >= end {
                    check_alive(self.link.ctx, &mut self.link.alive, &self.link.name, self.link.grace)?;
                    return Err(LinkError::Lost(format!(
                        "rope arm `{}` did not take move {id} within 2 s",
                        self.link.name
                    )));
                }
                self.link
                    .ctx
                    .sleep(Duration::from_millis(1))
                    .map_err(|_| LinkError::Halted)?;
            }
        }
        Ok(id)
    }

    /// Stops the gripper where it is (a null move replaces the one under way).
    pub fn stop(&mut self) -> Result<(), LinkError> {
        self.send_move(0.0, 0.0, 0.0).map(drop)
    }

    /// Advances `periods` periods (lockstep: one step request; real time:
    /// waits for that many states) and reads the rope after them.
    pub fn tick(&mut self, periods: u32) -> Result<&ArmState, LinkError> {
        self.link.tick(periods)?;
        Ok(&self.link.state)
    }

    /// Executes one move and waits until the gripper stands, then `settle`
    /// seconds more for the rope to come to rest; the move as executed.
    /// While the mission is paused the arm waits before the move; a halt stops
    /// the gripper and returns `Err(Halted)`.
    pub fn execute(&mut self, r: f64, theta: f64, phi: f64, settle: f64) -> Result<MoveReport, LinkError> {
        self.hold_while_paused()?;
        let id = self.send_move(r, theta, phi)?;
        // The move takes at least its translation and rotation at peak speed on
        // a cosine profile (less when the working area cuts it short): step
        // through most of that at once, then in tenths of a second.
        let i = &self.info;
        let half_pi = std::f64::consts::FRAC_PI_2;
        let expected = half_pi * r.abs().min(i.max_translation) / i.linear_speed
            + half_pi * phi.abs().min(i.max_rotation) / i.angular_speed;
        let chunk = self.periods(0.1);
        let start = self.link.state.t;
        let first = (expected / i.period).floor() as u32;
        if expected.is_finite() && first > chunk {
            self.tick(first - chunk)?;
        }
        loop {
            if self.link.ctx.is_cancelled() {
                let _ = self.stop();
                return Err(LinkError::Halted);
            }
            let s = self.tick(chunk)?;
            if let Some(m) = s.last_move.filter(|m| m.id == id && m.done) {
                if settle > 0.0 {
                    self.tick(self.periods(settle))?;
                }
                return Ok(m);
            }
            if s.estopped {
                return Err(LinkError::Failed(format!("rope arm `{}` is e-stopped", self.link.name)));
            }
            if s.t - start > MOVE_LIMIT {
                let _ = self.stop();
                return Err(LinkError::Failed(format!(
                    "rope arm `{}` did not finish move {id} within {MOVE_LIMIT} s",
                    self.link.name
                )));
            }
        }
    }

    /// Lays the rope out again with the gripper home (simulators; see
    /// [`RopeArmInfo::can_reset`]), bent by `curvature` (rad/m) if given.
    pub fn reset(&mut self, curvature: Option<f64>) -> Result<(), LinkError> {
        if !self.info.can_reset {
            return Err(LinkError::Failed(format!(
                "rope arm `{}` cannot reset its rope (a real arm: lay it out by hand and run without resets)",
                self.link.name
            )));
        }
        let req = serde_json::to_vec(&RopeReset { curvature }).unwrap_or_default();
        let key = msg::key(&self.link.name, msg::RESET);
        match self
            .link
            .ctx
            .query(&key, &req, Duration::from_secs(2))?
            .into_iter()
            .next()
        {
            Some(r) if r.ok => self.link.state = parse("reset reply", &r.payload)?,
            Some(r) => {
                return Err(LinkError::Failed(format!(
                    "rope arm `{}` refused to reset: {}",
                    self.link.name,
                    String::from_utf8_lossy(&r.payload)
                )));
            }
            None => {
                check_alive(self.link.ctx, &mut self.link.alive, &self.link.name, self.link.grace)?;
                return Err(LinkError::Lost(format!(
                    "rope arm `{}` did not answer a reset",
                    self.link.name
                )));
            }
        }
        self.link.sensed = ask(self.link.ctx, &self.link.name, msg::ROPE)?;
        Ok(())
    }

    /// Keeps the clock going while the mission is paused (the gripper stands);
    /// `Err(Halted)` when halted meanwhile.
    pub fn hold_while_paused(&mut self) -> Result<(), LinkError> {
        while self.link.ctx.is_paused() {
            self.tick(self.periods(0.1))?;
            if self.link.ctx.is_cancelled() {
                return Err(LinkError::Halted);
            }
        }
        Ok(())
    }
}
