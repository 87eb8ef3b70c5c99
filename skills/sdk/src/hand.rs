//! A client of a two-finger hand (robot interface, `kind: "bata_hand"`):
//! connect, command the tendons, advance, read the joints, contacts and
//! the object, notice when the hand goes away.

use std::time::Duration;

use robot_interface::{self as msg, HandInfo, HandState, ObjectState, Objects, TendonCommand};

use crate::robot::{LinkError, Periodic};
use crate::skill::Context;

/// A connection to one hand, for the duration of a skill run.
#[derive(Debug)]
pub struct HandLink<'c> {
    info: HandInfo,
    link: Periodic<'c, HandState, Objects>,
}

impl<'c> HandLink<'c> {
    /// Connects to hand `name`, waiting up to `timeout` for its `info`;
    /// `Err(Lost)` when it does not answer, `Err(Failed)` when it is not a
    /// hand.
    pub fn connect(ctx: &'c Context, name: &str, timeout: Duration) -> Result<Self, LinkError> {
        let (link, value) = Periodic::connect(ctx, name, "bata_hand", "a two-finger hand", msg::OBJECTS, timeout)?;
        let info: HandInfo = serde_json::from_value(value)
            .map_err(|e| LinkError::Failed(format!("hand `{name}`'s info does not parse: {e}")))?;
        Ok(Self { info, link })
    }

    /// What the hand said about itself.
    pub fn info(&self) -> &HandInfo {
        &self.info
    }

    /// The latest state.
    pub fn state(&self) -> &HandState {
        &self.link.state
    }

    /// The object the hand holds, as last reported.
    pub fn object(&self) -> Option<&ObjectState> {
        self.link
            .sensed
            .objects
            .iter()
            .find(|o| o.name == self.info.object.name)
    }

    /// Commands the tendon forces (N, `[-10, 0]`, negative pulls), held
    /// until the next command.
    pub fn tendons(&self, right: f64, left: f64) -> Result<(), LinkError> {
        self.link.ctx.publish_json(
            &msg::key(&self.link.name, msg::CMD_TENDONS),
            &TendonCommand { right, left },
        )?;
        Ok(())
    }

    /// Advances `periods` periods (lockstep: one step request; real time:
    /// waits for that many states) and reads the object after them.
    pub fn tick(&mut self, periods: u32) -> Result<&HandState, LinkError> {
        self.link.tick(periods)?;
        Ok(&self.link.state)
    }

    /// Keeps the tendons as they are and the clock going while the mission
    /// is paused (a hand holding an object keeps holding it);
    /// `Err(Halted)` when halted meanwhile.
    pub fn hold_while_paused(&mut self, periods: u32) -> Result<(), LinkError> {
        while self.link.ctx.is_paused() {
            self.tick(periods)?;
            if self.link.ctx.is_cancelled() {
                return Err(LinkError::Halted);
            }
        }
        Ok(())
    }
}
