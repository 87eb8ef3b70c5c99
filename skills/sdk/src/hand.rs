//! A client of a two-finger hand (robot interface, `kind: "bata_hand"`):
//! connect, command the tendons, advance, read the joints, contacts and
//! the object, notice when the hand goes away.

use std::time::Duration;

use robot_interface::{self as msg, ClockMode, HandInfo, HandState, ObjectState, Objects, TendonCommand};

use crate::net::Subscriber;
use crate::robot::{LinkError, ask, check_alive, lockstep_step, parse, query_info, wait_state};
use crate::skill::Context;

/// A connection to one hand, for the duration of a skill run.
#[derive(Debug)]
pub struct HandLink<'c> {
    ctx: &'c Context,
    name: String,
    info: HandInfo,
    alive: Subscriber<'c>,
    states: Subscriber<'c>,
    objects: Subscriber<'c>,
    state: HandState,
    latest_objects: Objects,
}

impl<'c> HandLink<'c> {
    /// Connects to hand `name`, waiting up to `timeout` for its `info`;
    /// `Err(Lost)` when it does not answer, `Err(Failed)` when it is not a
    /// hand.
    pub fn connect(ctx: &'c Context, name: &str, timeout: Duration) -> Result<Self, LinkError> {
        let key = |s| msg::key(name, s);
        let alive = ctx.watch_liveliness(&key(msg::ALIVE))?;
        let states = ctx.subscribe(&key(msg::STATE), 8)?;
        let objects = ctx.subscribe(&key(msg::OBJECTS), 8)?;
        let value: serde_json::Value = query_info(ctx, name, timeout)?;
        if value.get("kind").and_then(|k| k.as_str()) != Some("bata_hand") {
            return Err(LinkError::Failed(format!(
                "robot `{name}` is a {}, not a two-finger hand (kind `bata_hand`)",
                value
                    .get("kind")
                    .and_then(|k| k.as_str())
                    .unwrap_or("robot of unknown kind")
            )));
        }
        let info: HandInfo = serde_json::from_value(value)
            .map_err(|e| LinkError::Failed(format!("hand `{name}`'s info does not parse: {e}")))?;
        let mut link = Self {
            ctx,
            name: name.to_string(),
            info,
            alive,
            states,
            objects,
            state: HandState::default(),
            latest_objects: Objects::default(),
        };
        check_alive(&mut link.alive, name)?;
        link.state = link.ask(msg::STATE)?;
        link.latest_objects = link.ask(msg::OBJECTS)?;
        Ok(link)
    }

    fn ask<T: serde::de::DeserializeOwned>(&self, what: &str) -> Result<T, LinkError> {
        ask(self.ctx, &self.name, what)
    }

    /// What the hand said about itself.
    pub fn info(&self) -> &HandInfo {
        &self.info
    }

    /// The latest state.
    pub fn state(&self) -> &HandState {
        &self.state
    }

    /// The object the hand holds, as last reported.
    pub fn object(&self) -> Option<&ObjectState> {
        self.latest_objects
            .objects
            .iter()
            .find(|o| o.name == self.info.object.name)
    }

    /// Commands the tendon forces (N, `[-10, 0]`, negative pulls), held
    /// until the next command.
    pub fn tendons(&self, right: f64, left: f64) -> Result<(), LinkError> {
        self.ctx
            .publish_json(&msg::key(&self.name, msg::CMD_TENDONS), &TendonCommand { right, left })?;
        Ok(())
    }

    /// Advances `periods` periods (lockstep: one step request; real time:
    /// waits for that many states) and reads the object after them.
    pub fn tick(&mut self, periods: u32) -> Result<&HandState, LinkError> {
        check_alive(&mut self.alive, &self.name)?;
        match self.info.clock {
            ClockMode::Lockstep => {
                let reply = lockstep_step(self.ctx, &self.name, &mut self.alive, periods.max(1))?;
                self.state = parse("step reply", &reply)?;
                self.latest_objects = self.ask(msg::OBJECTS)?;
                while self.states.try_recv()?.is_some() {}
                while self.objects.try_recv()?.is_some() {}
            }
            ClockMode::Realtime => {
                for _ in 0..periods.max(1) {
                    let reply = wait_state(&mut self.states, &mut self.alive, &self.name)?;
                    self.state = parse("hand state", &reply)?;
                }
                while let Some(s) = self.objects.try_recv()? {
                    self.latest_objects = parse("objects", &s.payload)?;
                }
            }
        }
        check_alive(&mut self.alive, &self.name)?;
        Ok(&self.state)
    }

    /// Keeps the tendons as they are and the clock going while the mission
    /// is paused (a hand holding an object keeps holding it);
    /// `Err(Halted)` when halted meanwhile.
    pub fn hold_while_paused(&mut self, periods: u32) -> Result<(), LinkError> {
        while self.ctx.is_paused() {
            self.tick(periods)?;
            if self.ctx.is_cancelled() {
                return Err(LinkError::Halted);
            }
        }
        Ok(())
    }
}
