//! A client of the robot interface (`docs/robot-interface.md`) for skills:
//! connect to a robot by name, command its base, advance one control period
//! at a time, and notice when the robot goes away.
//!
//! The same code drives a lockstep simulator (each [`RobotLink::tick`] asks
//! it to advance one period) and a real-time robot or simulator (each tick
//! waits for the robot's next state message).

use std::time::{Duration, Instant};

pub use robot_interface as msg;
use robot_interface::{ClockMode, Objects, RobotInfo, RobotState, Twist};

use crate::net::{BusError, Subscriber};
use crate::skill::{Context, Outcome, SkillError};

/// The outcome a skill should end with when its robot disappears.
pub const LINK_LOST: &str = "link_lost";

/// Why a robot call failed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LinkError {
    /// The skill was asked to halt.
    Halted,
    /// The robot's liveliness token went away or it stopped answering.
    Lost(String),
    /// Anything else (bad reply, no session, wrong interface version).
    Failed(String),
}

impl std::fmt::Display for LinkError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Halted => f.write_str("halted"),
            Self::Lost(m) | Self::Failed(m) => f.write_str(m),
        }
    }
}

impl From<BusError> for LinkError {
    fn from(e: BusError) -> Self {
        match e {
            BusError::Halted => Self::Halted,
            other => Self::Failed(other.to_string()),
        }
    }
}

impl From<LinkError> for SkillError {
    fn from(e: LinkError) -> Self {
        match e {
            LinkError::Halted => SkillError::Halted,
            other => SkillError::Failed(other.to_string()),
        }
    }
}

/// What a link error means for a skill: `Lost` ends it with [`LINK_LOST`]
/// (the robot went away: the mission decides), `Halted` is a halt (the
/// robot is stopped first, grippers too), anything else fails the state.
pub fn link_outcome<R>(e: LinkError, link: Option<&RobotLink<'_>>) -> Result<Outcome<R>, SkillError> {
    match e {
        LinkError::Lost(m) => Ok(Outcome::new(LINK_LOST).with_message(m)),
        LinkError::Halted => {
            if let Some(l) = link {
                let _ = l.stop();
            }
            Err(SkillError::Halted)
        }
        LinkError::Failed(m) => Err(SkillError::Failed(m)),
    }
}

/// A connection to one robot, for the duration of a skill run.
#[derive(Debug)]
pub struct RobotLink<'c> {
    ctx: &'c Context,
    name: String,
    info: RobotInfo,
    alive: Subscriber<'c>,
    states: Subscriber<'c>,
    objects: Subscriber<'c>,
    state: RobotState,
    latest_objects: Objects,
    /// The robot answers `objects` queries.
    objects_queryable: bool,
    /// How long the link may be down before the robot counts as lost.
    grace: Duration,
}

pub(crate) fn parse<T: serde::de::DeserializeOwned>(what: &str, bytes: &[u8]) -> Result<T, LinkError> {
    serde_json::from_slice(bytes).map_err(|e| LinkError::Failed(format!("{what} does not parse: {e}")))
}

impl<'c> RobotLink<'c> {
    /// Connects to robot `name`, waiting up to `timeout` for it to answer
    /// its `info` query; `Err(Lost)` when it does not.
    pub fn connect(ctx: &'c Context, name: &str, timeout: Duration) -> Result<Self, LinkError> {
        let key = |s| msg::key(name, s);
        let alive = ctx.watch_liveliness(&key(msg::ALIVE))?;
        let states = ctx.subscribe(&key(msg::STATE), 8)?;
        let objects = ctx.subscribe(&key(msg::OBJECTS), 8)?;
        let info: RobotInfo = query_info(ctx, name, timeout)?;
        let mut link = Self {
            ctx,
            name: name.to_string(),
            info,
            alive,
            states,
            objects,
            state: RobotState::default(),
            latest_objects: Objects::default(),
            objects_queryable: false,
            grace: link_grace(ctx),
        };
        await_token(&mut link.alive, name, timeout)?;
        let replies = ctx.query(&key(msg::STATE), &[], Duration::from_secs(2))?;
        match replies.iter().find(|r| r.ok) {
            Some(r) => link.state = parse("robot state", &r.payload)?,
            None => {
                return Err(LinkError::Lost(format!(
                    "robot `{name}` did not answer its state query"
                )));
            }
        }
        // Objects are published every period; a robot that also answers
        // them as a queryable gives a lockstep client their poses before
        // its first step.
        if let Some(r) = ctx
            .query(&key(msg::OBJECTS), &[], Duration::from_millis(500))?
            .iter()
            .find(|r| r.ok)
        {
            link.latest_objects = parse("objects", &r.payload)?;
            link.objects_queryable = true;
        }
        link.refresh()?;
        Ok(link)
    }

    /// What the robot said about itself.
    pub fn info(&self) -> &RobotInfo {
        &self.info
    }

    /// The latest state received.
    pub fn state(&self) -> &RobotState {
        &self.state
    }

    /// The latest tracked objects received.
    pub fn objects(&self) -> &Objects {
        &self.latest_objects
    }

    /// Commands the base velocity (held until the next command or the
    /// robot's command timeout).
    pub fn twist(&self, v: f64, w: f64) -> Result<(), LinkError> {
        self.ctx
            .publish_json(&msg::key(&self.name, msg::CMD_TWIST), &Twist { v, w })?;
        Ok(())
    }

    /// Commands zero velocity (base and grippers).
    pub fn stop(&self) -> Result<(), LinkError> {
        if self.info.arms.is_some() {
            self.grippers([0.0; 3], [0.0; 3])?;
        }
        self.twist(0.0, 0.0)
    }

    /// Holds the robot still while the mission is paused ([`Self::stop`]
    /// every period, the clock still going); `Err(Halted)` when the skill is
    /// halted meanwhile. Returns at once when not paused.
    pub fn hold_while_paused(&mut self) -> Result<(), LinkError> {
        while self.ctx.is_paused() {
            self.stop()?;
            self.tick()?;
            if self.ctx.is_cancelled() {
                return Err(LinkError::Halted);
            }
        }
        Ok(())
    }

    /// Commands the gripper twists (base frame), held like a base twist.
    pub fn grippers(&self, left: [f64; 3], right: [f64; 3]) -> Result<(), LinkError> {
        self.ctx.publish_json(
            &msg::key(&self.name, msg::CMD_GRIPPERS),
            &msg::GripperTwists { left, right },
        )?;
        Ok(())
    }

    fn grasp_call(&self, what: &str, body: &[u8]) -> Result<msg::GraspReply, LinkError> {
        let replies = self
            .ctx
            .query(&msg::key(&self.name, what), body, Duration::from_secs(2))?;
        match replies.into_iter().next() {
            Some(r) if r.ok => parse("grasp reply", &r.payload),
            Some(r) => Err(LinkError::Failed(String::from_utf8_lossy(&r.payload).into_owned())),
            None => Err(LinkError::Lost(format!("robot `{}` did not answer {what}", self.name))),
        }
    }

    /// Grasps `object` with both grippers where they are; the robot refuses
    /// (with its reason) when a gripper is out of reach.
    pub fn grasp(&self, object: &str) -> Result<msg::GraspReply, LinkError> {
        let body = serde_json::to_vec(&msg::GraspRequest {
            object: object.to_string(),
        })
        .unwrap_or_default();
        self.grasp_call(msg::GRASP, &body)
    }

    /// Releases whatever is held.
    pub fn release(&self) -> Result<msg::GraspReply, LinkError> {
        self.grasp_call(msg::RELEASE, b"{}")
    }

    fn check_alive(&mut self) -> Result<(), LinkError> {
        check_alive(self.ctx, &mut self.alive, &self.name, self.grace).map(|_| ())
    }

    fn refresh(&mut self) -> Result<(), LinkError> {
        while let Some(s) = self.states.try_recv()? {
            self.state = parse("robot state", &s.payload)?;
        }
        while let Some(s) = self.objects.try_recv()? {
            self.latest_objects = parse("objects", &s.payload)?;
        }
        Ok(())
    }

    /// Advances one control period and returns the new state. Lockstep:
    /// asks the robot to step; real time: waits for its next state. Fails
    /// with `Lost` when the robot's token goes away or it stays silent for
    /// longer than its lease (2 s).
    pub fn tick(&mut self) -> Result<&RobotState, LinkError> {
        self.check_alive()?;
        match self.info.clock {
            ClockMode::Lockstep => {
                let reply = lockstep_step(self.ctx, &self.name, &mut self.alive, 1, self.grace)?;
                self.state = parse("step reply", &reply)?;
                // Objects published during the step may still be on their
                // way; a robot that answers them as a queryable gives the
                // poses after this very step, so a lockstep run sees the
                // same poses every time (reproducible). Otherwise take what
                // has arrived.
                while let Some(s) = self.objects.try_recv()? {
                    self.latest_objects = parse("objects", &s.payload)?;
                }
                if self.objects_queryable {
                    let key = msg::key(&self.name, msg::OBJECTS);
                    if let Some(r) = self.ctx.query(&key, &[], SILENT)?.into_iter().find(|r| r.ok) {
                        self.latest_objects = parse("objects", &r.payload)?;
                    }
                }
                while self.states.try_recv()?.is_some() {}
            }
            ClockMode::Realtime => {
                let reply = wait_state(self.ctx, &mut self.states, &mut self.alive, &self.name, self.grace)?;
                self.state = parse("robot state", &reply)?;
                self.refresh()?;
            }
        }
        self.check_alive()?;
        Ok(&self.state)
    }
}

/// How long a robot may stay silent before it counts as lost.
const SILENT: Duration = Duration::from_secs(2);

/// Asks robot `name` for its `info` until it answers or `timeout` passes,
/// and checks its interface version.
pub(crate) fn query_info<I: serde::de::DeserializeOwned>(
    ctx: &Context,
    name: &str,
    timeout: Duration,
) -> Result<I, LinkError> {
    let key = msg::key(name, msg::INFO);
    let end = Instant::now() + timeout;
    let value: serde_json::Value = loop {
        ctx.check().map_err(|_| LinkError::Halted)?;
        let left = end.saturating_duration_since(Instant::now());
        let replies = ctx.query(
            &key,
            &[],
            left.clamp(Duration::from_millis(100), Duration::from_secs(1)),
        )?;
        if let Some(r) = replies.iter().find(|r| r.ok) {
            break parse("robot info", &r.payload)?;
        }
        if Instant::now() >= end {
            return Err(LinkError::Lost(format!(
                "robot `{name}` did not answer on {key} within {:.1} s (is the simulator or driver running, and connected?)",
                timeout.as_secs_f64()
            )));
        }
        ctx.sleep(Duration::from_millis(100)).map_err(|_| LinkError::Halted)?;
    };
    let version = value.get("interface").and_then(serde_json::Value::as_u64);
    if version != Some(u64::from(msg::INTERFACE_VERSION)) {
        return Err(LinkError::Failed(format!(
            "robot `{name}` speaks robot interface {}, this skill speaks {}",
            version.map_or("(none)".to_string(), |v| v.to_string()),
            msg::INTERFACE_VERSION
        )));
    }
    serde_json::from_value(value).map_err(|e| LinkError::Failed(format!("robot `{name}`'s info does not parse: {e}")))
}

/// Queries robot `name`'s item `what` and parses the first good reply.
pub(crate) fn ask<T: serde::de::DeserializeOwned>(ctx: &Context, name: &str, what: &str) -> Result<T, LinkError> {
    let replies = ctx.query(&msg::key(name, what), &[], SILENT)?;
    match replies.iter().find(|r| r.ok) {
        Some(r) => parse(what, &r.payload),
        None => Err(LinkError::Lost(format!(
            "robot `{name}` did not answer its {what} query"
        ))),
    }
}

/// Waits (up to `timeout`, at least 1 s) until robot `name`'s liveliness
/// token is seen: a robot that answers queries but never declares it is not
/// commanded (robot interface: Liveliness).
pub(crate) fn await_token(alive: &mut Subscriber<'_>, name: &str, timeout: Duration) -> Result<(), LinkError> {
    let end = Instant::now() + timeout.max(Duration::from_secs(1));
    loop {
        let left = end.saturating_duration_since(Instant::now());
        match alive.recv(left.min(Duration::from_millis(100)))? {
            Some(s) if s.put => return Ok(()),
            Some(s) => return Err(gone(name, &s.key)),
            None if left.is_zero() => {
                return Err(LinkError::Failed(format!(
                    "robot `{name}` answers but holds no liveliness token `{}`: a robot is not commanded until it \
                     declares one (docs/robot-interface.md, Liveliness)",
                    msg::key(name, msg::ALIVE)
                )));
            }
            None => {}
        }
    }
}

/// How long a robot's link may be down before a skill gives up on it
/// when the runtime does not say (an older runtime).
pub const DEFAULT_LINK_GRACE: Duration = Duration::from_secs(5);

/// The run's link grace (`link_grace:` of the mission, `--link-grace`),
/// from the runtime's `link.grace` service.
pub fn link_grace(ctx: &Context) -> Duration {
    ctx.host_call("link.grace", &serde_json::Value::Null)
        .get("seconds")
        .and_then(serde_json::Value::as_f64)
        .filter(|s| s.is_finite() && *s >= 0.0)
        .map_or(DEFAULT_LINK_GRACE, |s| Duration::from_secs_f64(s.min(3600.0)))
}

/// Reads robot `name`'s liveliness: `Ok(false)` when nothing changed,
/// `Ok(true)` when its token went away and came back within `grace` (the
/// link was down: a router restarting, a robot reconnecting), `Err(Lost)`
/// when it did not come back.
pub(crate) fn check_alive(
    ctx: &Context,
    alive: &mut Subscriber<'_>,
    name: &str,
    grace: Duration,
) -> Result<bool, LinkError> {
    let mut rode_out = false;
    while let Some(s) = alive.try_recv()? {
        if !s.put {
            ride_out(ctx, alive, name, &s.key, grace)?;
            rode_out = true;
        }
    }
    Ok(rode_out)
}

/// Robot `name`'s token went away: waits up to `grace` for it to come
/// back, sending the robot nothing meanwhile (its own command timeout stops
/// it). Says so in the skill's log (the journal, the trace with `-v`).
fn ride_out(
    ctx: &Context,
    alive: &mut Subscriber<'_>,
    name: &str,
    token: &str,
    grace: Duration,
) -> Result<(), LinkError> {
    if grace.is_zero() {
        return Err(gone(name, token));
    }
    ctx.log(
        crate::skill::Level::Warn,
        format!(
            "link to robot `{name}` is down (its liveliness token {token} is gone); holding up to {:.1} s for it to come back",
            grace.as_secs_f64()
        ),
    );
    let down = Instant::now();
    let end = down + grace;
    loop {
        if ctx.is_cancelled() {
            return Err(LinkError::Halted);
        }
        let left = end.saturating_duration_since(Instant::now());
        match alive.recv(left.min(Duration::from_millis(100)))? {
            Some(s) if s.put => {
                ctx.log(
                    crate::skill::Level::Info,
                    format!(
                        "link to robot `{name}` is back after {:.1} s",
                        down.elapsed().as_secs_f64()
                    ),
                );
                return Ok(());
            }
            Some(_) => {}
            None if left.is_zero() => {
                return Err(LinkError::Lost(format!(
                    "robot `{name}` went away (its liveliness token {token} is gone) and did not come back within {:.1} s",
                    grace.as_secs_f64()
                )));
            }
            None => {}
        }
    }
}

fn gone(name: &str, token: &str) -> LinkError {
    LinkError::Lost(format!(
        "robot `{name}` went away (its liveliness token {token} is gone)"
    ))
}

/// Asks a lockstep robot to advance `periods` periods; its reply (the
/// state after them).
pub(crate) fn lockstep_step(
    ctx: &Context,
    name: &str,
    alive: &mut Subscriber<'_>,
    periods: u32,
    grace: Duration,
) -> Result<Vec<u8>, LinkError> {
    let key = msg::key(name, msg::STEP);
    let req = serde_json::to_vec(&msg::Step { periods }).unwrap_or_default();
    let mut end = Instant::now() + SILENT;
    loop {
        let left = end.saturating_duration_since(Instant::now());
        match ctx
            .query(&key, &req, left.max(Duration::from_millis(100)))?
            .into_iter()
            .next()
        {
            Some(r) if r.ok => return Ok(r.payload),
            Some(r) => {
                return Err(LinkError::Failed(format!(
                    "robot `{name}` refused to step: {}",
                    String::from_utf8_lossy(&r.payload)
                )));
            }
            // A link that was down and came back: ask again.
            None if check_alive(ctx, alive, name, grace)? => end = Instant::now() + SILENT,
            // No answer at once (its step queryable not routed here yet,
            // a router between): ask again until it is silent too long.
            None if Instant::now() < end => {
                // Wall time: the mission's clock would step this robot.
                std::thread::sleep(Duration::from_millis(20));
                if ctx.is_cancelled() {
                    return Err(LinkError::Halted);
                }
            }
            None => {
                return Err(LinkError::Lost(format!(
                    "robot `{name}` did not answer a step within {} s",
                    SILENT.as_secs()
                )));
            }
        }
    }
}

/// Waits for a real-time robot's next state message.
pub(crate) fn wait_state(
    ctx: &Context,
    states: &mut Subscriber<'_>,
    alive: &mut Subscriber<'_>,
    name: &str,
    grace: Duration,
) -> Result<Vec<u8>, LinkError> {
    let mut end = Instant::now() + SILENT;
    loop {
        let left = end.saturating_duration_since(Instant::now());
        if let Some(s) = states.recv(left.min(Duration::from_millis(100)))? {
            return Ok(s.payload);
        }
        if check_alive(ctx, alive, name, grace)? {
            // Back after the link was down: its states come again.
            end = Instant::now() + SILENT;
            continue;
        }
        if left.is_zero() {
            return Err(LinkError::Lost(format!(
                "robot `{name}` sent no state for {} s",
                SILENT.as_secs()
            )));
        }
    }
}

/// The connection shared by links to robots of a given `kind` that publish a
/// state and one sensor message every period and answer both as queryables
/// (the hand: `objects`; the rope arm: `rope`).
#[derive(Debug)]
pub(crate) struct Periodic<'c, S, O> {
    pub(crate) ctx: &'c Context,
    pub(crate) name: String,
    pub(crate) clock: ClockMode,
    pub(crate) alive: Subscriber<'c>,
    /// How long the link may be down before the robot counts as lost.
    pub(crate) grace: Duration,
    states: Subscriber<'c>,
    sensor: Subscriber<'c>,
    sensor_key: &'static str,
    /// The latest state.
    pub(crate) state: S,
    /// The latest sensor message.
    pub(crate) sensed: O,
}

impl<'c, S: serde::de::DeserializeOwned, O: serde::de::DeserializeOwned> Periodic<'c, S, O> {
    /// Connects to robot `name`, which must say `kind` (`what` names it in
    /// errors); its info as JSON.
    pub(crate) fn connect(
        ctx: &'c Context,
        name: &str,
        kind: &str,
        what: &str,
        sensor_key: &'static str,
        timeout: Duration,
    ) -> Result<(Self, serde_json::Value), LinkError> {
        let key = |s| msg::key(name, s);
        let mut alive = ctx.watch_liveliness(&key(msg::ALIVE))?;
        let states = ctx.subscribe(&key(msg::STATE), 8)?;
        let sensor = ctx.subscribe(&key(sensor_key), 8)?;
        let value: serde_json::Value = query_info(ctx, name, timeout)?;
        if value.get("kind").and_then(|k| k.as_str()) != Some(kind) {
            return Err(LinkError::Failed(format!(
                "robot `{name}` is a {}, not {what} (kind `{kind}`)",
                value
                    .get("kind")
                    .and_then(|k| k.as_str())
                    .unwrap_or("robot of unknown kind")
            )));
        }
        let clock = serde_json::from_value(value.get("clock").cloned().unwrap_or_default())
            .map_err(|e| LinkError::Failed(format!("robot `{name}`'s info has no usable clock: {e}")))?;
        await_token(&mut alive, name, timeout)?;
        let state = ask(ctx, name, msg::STATE)?;
        let sensed = ask(ctx, name, sensor_key)?;
        Ok((
            Self {
                ctx,
                name: name.to_string(),
                clock,
                alive,
                grace: link_grace(ctx),
                states,
                sensor,
                sensor_key,
                state,
                sensed,
            },
            value,
        ))
    }

    /// Advances `periods` periods (lockstep: one step request, then the
    /// sensor asked for; real time: that many states waited for) and reads
    /// the sensor after them.
    pub(crate) fn tick(&mut self, periods: u32) -> Result<(), LinkError> {
        check_alive(self.ctx, &mut self.alive, &self.name, self.grace)?;
        match self.clock {
            ClockMode::Lockstep => {
                let reply = lockstep_step(self.ctx, &self.name, &mut self.alive, periods.max(1), self.grace)?;
                self.state = parse("step reply", &reply)?;
                self.sensed = ask(self.ctx, &self.name, self.sensor_key)?;
                while self.states.try_recv()?.is_some() {}
                while self.sensor.try_recv()?.is_some() {}
            }
            ClockMode::Realtime => {
                for _ in 0..periods.max(1) {
                    let reply = wait_state(self.ctx, &mut self.states, &mut self.alive, &self.name, self.grace)?;
                    self.state = parse("state", &reply)?;
                }
                while let Some(s) = self.sensor.try_recv()? {
                    self.sensed = parse(self.sensor_key, &s.payload)?;
                }
            }
        }
        check_alive(self.ctx, &mut self.alive, &self.name, self.grace).map(|_| ())
    }
}
