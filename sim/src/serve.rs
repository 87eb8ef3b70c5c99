//! Serves a [`Sim`] over zenoh as robot interface v1
//! (`docs/robot-interface.md`), exactly as a robot driver would.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use mission_bus::{BadMessages, Bus, BusError, CallbackSubscription, Queryable, Token};
use robot_interface::{self as ri, ClockMode, Estop, Step, Twist};

use crate::physics::Sim;

/// A world being served (an office [`Sim`] as [`Server`], and so the hand
/// and the rope worlds). Dropping it stops the clock and withdraws the
/// robot's liveliness token.
pub struct WorldServer<W> {
    pub(crate) sim: Arc<Mutex<W>>,
    pub(crate) stop: Arc<AtomicBool>,
    pub(crate) clock: Option<JoinHandle<()>>,
    pub(crate) bad: Arc<BadMessages>,
    pub(crate) _decls: (Token, Vec<Queryable>, Vec<CallbackSubscription>),
}

/// An office world being served (robot `base`).
pub type Server = WorldServer<Sim>;

impl<W> std::fmt::Debug for WorldServer<W> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("WorldServer").finish_non_exhaustive()
    }
}

impl<W> WorldServer<W> {
    /// Runs `f` on the world (for tests and tools in the same process).
    pub fn with_sim<T>(&self, f: impl FnOnce(&mut W) -> T) -> T {
        f(&mut lock(&self.sim))
    }

    /// Messages received that did not parse.
    pub fn bad_messages(&self) -> u64 {
        self.bad.count()
    }
}

impl<W> Drop for WorldServer<W> {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Release);
        if let Some(t) = self.clock.take() {
            let _ = t.join();
        }
    }
}

impl Robot for Sim {
    fn time(&self) -> f64 {
        Sim::time(self)
    }
    fn publish_state(&self, bus: &Bus, robot: &str) {
        put_json(bus, robot, ri::STATE, &self.state());
        put_json(bus, robot, ri::OBJECTS, &self.objects());
    }
    fn estop(&mut self) {
        Sim::estop(self);
    }
}

pub(crate) fn lock<W>(sim: &Mutex<W>) -> MutexGuard<'_, W> {
    sim.lock().unwrap_or_else(|p| p.into_inner())
}

/// A world a server advances: one control period per [`Clocked::tick`].
pub(crate) trait Clocked: Send + 'static {
    /// Advances one period.
    fn tick(&mut self);
    /// The period (s).
    fn period(&self) -> f64;
    /// The state a step request is answered with (JSON).
    fn state_json(&self) -> Result<Vec<u8>, String>;
}

impl Clocked for Sim {
    fn tick(&mut self) {
        self.step();
    }
    fn period(&self) -> f64 {
        self.spec().period
    }
    fn state_json(&self) -> Result<Vec<u8>, String> {
        serde_json::to_vec(&self.state()).map_err(|e| e.to_string())
    }
}

/// A publisher called after every period.
pub(crate) type Publish<W> = Arc<dyn Fn(&W) + Send + Sync>;

/// A world served as a robot: what it publishes every period, and its e-stop.
pub(crate) trait Robot: Clocked {
    /// Robot time (s).
    fn time(&self) -> f64;
    /// Publishes the period's state and the world's sensors ([`publish`]
    /// adds the clock).
    fn publish_state(&self, bus: &Bus, robot: &str);
    /// Stops every actuator at once and holds (robot interface: E-stop).
    fn estop(&mut self);
}

/// Publishes a period: the world's state and sensors, then the clock.
pub(crate) fn publish<W: Robot>(w: &W, bus: &Bus, robot: &str) {
    w.publish_state(bus, robot);
    put_json(
        bus,
        robot,
        ri::CLOCK,
        &ri::Clock {
            t: w.time(),
            period: w.period(),
        },
    );
}

/// Puts `value` as JSON on `robots/{robot}/{suffix}`, logging a failure.
pub(crate) fn put_json(bus: &Bus, robot: &str, suffix: &str, value: &impl serde::Serialize) {
    match serde_json::to_vec(value) {
        Ok(v) => {
            if let Err(e) = bus.put(&ri::key(robot, suffix), v) {
                tracing::debug!("publishing {suffix}: {e}");
            }
        }
        Err(e) => tracing::debug!("encoding {suffix}: {e}"),
    }
}

/// The world-specific keys of a served world, declared by [`start_world`]'s
/// `setup`.
pub(crate) struct Decls<W> {
    pub(crate) sim: Arc<Mutex<W>>,
    pub(crate) bad: Arc<BadMessages>,
    pub(crate) bus: Bus,
    pub(crate) robot: String,
    queryables: Vec<Queryable>,
    /// The key suffixes `queryables` answer.
    served: Vec<String>,
    subs: Vec<CallbackSubscription>,
}

impl<W: Robot> Decls<W> {
    /// `robots/{robot}/{suffix}`.
    pub(crate) fn key(&self, suffix: &str) -> String {
        ri::key(&self.robot, suffix)
    }

    /// Obeys JSON commands of type `T` on `suffix`; a message that does not
    /// parse is counted (robot interface: Bad input) and handed to `bad`.
    pub(crate) fn command<T: serde::de::DeserializeOwned>(
        &mut self,
        suffix: &str,
        apply: impl Fn(&mut W, T) + Send + Sync + 'static,
        bad: impl Fn(&mut W) + Send + Sync + 'static,
    ) -> Result<(), BusError> {
        let (s, b, k) = (self.sim.clone(), self.bad.clone(), self.key(suffix));
        self.subs.push(self.bus.subscribe_with(&k.clone(), move |m| {
            // Only a JSON object is a command: serde would also read a
            // struct from an array (`[0.7, 0.2]`).
            let parsed = serde_json::from_slice::<serde_json::Value>(&m.payload).and_then(|v| {
                if v.is_object() {
                    serde_json::from_value::<T>(v)
                } else {
                    Err(serde::de::Error::custom("a command is a JSON object"))
                }
            });
            match parsed {
                Ok(c) => apply(&mut lock(&s), c),
                Err(e) => {
                    b.record(&k, e);
                    bad(&mut lock(&s));
                }
            }
        })?);
        Ok(())
    }

    /// Answers queries on `suffix` with `f(world, payload)`.
    pub(crate) fn answer(
        &mut self,
        suffix: &str,
        f: impl Fn(&mut W, &[u8]) -> Result<Vec<u8>, String> + Send + Sync + 'static,
    ) -> Result<(), BusError> {
        let s = self.sim.clone();
        self.queryables.push(
            self.bus
                .queryable(&self.key(suffix), move |req| f(&mut lock(&s), &req.payload))?,
        );
        self.served.push(suffix.to_string());
        Ok(())
    }

    /// Answers queries on `suffix` with `f(world)` as JSON.
    pub(crate) fn answer_json<T: serde::Serialize>(
        &mut self,
        suffix: &str,
        f: impl Fn(&W) -> T + Send + Sync + 'static,
    ) -> Result<(), BusError> {
        self.answer(suffix, move |w, _| serde_json::to_vec(&f(w)).map_err(|e| e.to_string()))
    }
}

/// Serves `sim` as robot `robot`: `setup` declares the world's own keys; then
/// the keys every world has (`cmd/estop`, `state`, `info`, the clock and
/// `step`, the liveliness token) are declared and the first state published.
pub(crate) fn start_world<W: Robot>(
    bus: &Bus,
    sim: W,
    robot: &str,
    clock: ClockMode,
    info: Vec<u8>,
    setup: impl FnOnce(&mut Decls<W>) -> Result<(), BusError>,
) -> Result<WorldServer<W>, BusError> {
    let mut d = Decls {
        sim: Arc::new(Mutex::new(sim)),
        bad: Arc::new(BadMessages::default()),
        bus: bus.clone(),
        robot: robot.to_string(),
        queryables: Vec::new(),
        served: Vec::new(),
        subs: Vec::new(),
    };
    setup(&mut d)?;
    let (s, b, k, pb, pr) = (
        d.sim.clone(),
        d.bad.clone(),
        d.key(ri::CMD_ESTOP),
        bus.clone(),
        robot.to_string(),
    );
    d.subs.push(bus.subscribe_with(&k.clone(), move |m| {
        let from = serde_json::from_slice::<Estop>(&m.payload).map(|e| e.from);
        if let Err(e) = &from {
            // An e-stop is obeyed even when its payload is garbage.
            b.record(&k, e);
        }
        let mut g = lock(&s);
        g.estop();
        tracing::warn!("e-stop from {}", from.unwrap_or_default());
        publish(&*g, &pb, &pr);
    })?);
    d.answer(ri::STATE, |w, _| w.state_json())?;
    let info = info_with_rejected(info, d.bad.clone(), &d.key(""))?;
    d.answer(ri::INFO, move |_, _| info())?;
    let stop = Arc::new(AtomicBool::new(false));
    let (pb, pr) = (bus.clone(), robot.to_string());
    let out: Publish<W> = Arc::new(move |g: &W| publish(g, &pb, &pr));
    let (step_q, clock_thread) = start_clock(bus, &d.sim, &d.key(ri::STEP), clock, out.clone(), &stop)?;
    if step_q.is_some() {
        d.served.push(ri::STEP.to_string());
    }
    d.queryables.extend(step_q);
    d.queryables.push(refuse_unserved(bus, robot, clock, d.served.clone())?);
    out(&lock(&d.sim));
    let token = bus.declare_token(&d.key(ri::ALIVE))?;
    Ok(WorldServer {
        sim: d.sim,
        stop,
        clock: clock_thread,
        bad: d.bad,
        _decls: (token, d.queryables, d.subs),
    })
}

/// The `info` reply: the world's info with `rejected`, the counts of
/// refused messages so far by key suffix (keys under `prefix`).
fn info_with_rejected(
    info: Vec<u8>,
    bad: Arc<BadMessages>,
    prefix: &str,
) -> Result<impl Fn() -> Result<Vec<u8>, String> + Send + Sync + 'static, BusError> {
    let value: serde_json::Value =
        serde_json::from_slice(&info).map_err(|e| BusError::Zenoh(format!("the robot's info is not JSON: {e}")))?;
    let prefix = prefix.to_string();
    Ok(move || {
        let mut v = value.clone();
        let rejected: serde_json::Map<String, serde_json::Value> = bad
            .by_key()
            .into_iter()
            .map(|(k, n)| (k.strip_prefix(&prefix).unwrap_or(&k).to_string(), n.into()))
            .collect();
        if let Some(m) = v.as_object_mut() {
            m.insert("rejected".into(), rejected.into());
        }
        serde_json::to_vec(&v).map_err(|e| e.to_string())
    })
}

/// Answers a query on any key of `robots/{robot}/` that the robot does not
/// serve with an error reply naming those it does (robot interface: Bad
/// input), so a client asking a real-time robot to `step`, or a misspelt
/// key, is told instead of waiting out its timeout. Queries with wildcards
/// and those on served keys get nothing from here.
fn refuse_unserved(bus: &Bus, robot: &str, clock: ClockMode, served: Vec<String>) -> Result<Queryable, BusError> {
    let prefix = ri::key(robot, "");
    let name = robot.to_string();
    bus.queryable_pages(&ri::key(robot, "**"), move |req| {
        let suffix = req.key.strip_prefix(&prefix).unwrap_or("");
        if req.key.contains(['*', '$']) || served.iter().any(|s| s == suffix) {
            return Ok(Vec::new());
        }
        let list = served.join(", ");
        if suffix == ri::STEP && clock == ClockMode::Realtime {
            Err(format!(
                "robot `{name}` runs in real time: it does not answer `step` (lockstep robots only); it serves {list}"
            ))
        } else {
            Err(format!("robot `{name}` does not serve `{suffix}`; it serves {list}"))
        }
    })
}

/// The clock of a served world: a `step` queryable (lockstep) or a thread
/// stepping at the wall clock (real time) until `stop`.
pub(crate) fn start_clock<W: Clocked>(
    bus: &Bus,
    sim: &Arc<Mutex<W>>,
    step_key: &str,
    clock: ClockMode,
    publish: Publish<W>,
    stop: &Arc<AtomicBool>,
) -> Result<(Option<Queryable>, Option<JoinHandle<()>>), BusError> {
    match clock {
        ClockMode::Lockstep => {
            let s = sim.clone();
            let q = bus.queryable(step_key, move |req| {
                let step: Step = if req.payload.is_empty() {
                    Step::default()
                } else {
                    serde_json::from_slice(&req.payload)
                        .map_err(|e| format!("a step request is {{\"periods\": N}}: {e}"))?
                };
                if step.periods == 0 || step.periods > MAX_STEP {
                    return Err(format!("periods must be 1..={MAX_STEP}, got {}", step.periods));
                }
                let mut g = lock(&s);
                for _ in 0..step.periods {
                    g.tick();
                    publish(&g);
                }
                g.state_json()
            })?;
            Ok((Some(q), None))
        }
        ClockMode::Realtime => {
            let (s, st) = (sim.clone(), stop.clone());
            let period = Duration::from_secs_f64(lock(sim).period());
            let t = std::thread::Builder::new()
                .name("sim clock".into())
                .spawn(move || {
                    let mut next = Instant::now();
                    while !st.load(Ordering::Acquire) {
                        {
                            let mut g = lock(&s);
                            g.tick();
                            publish(&g);
                        }
                        next += period;
                        let now = Instant::now();
                        if next > now {
                            std::thread::sleep(next - now);
                        } else {
                            next = now;
                        }
                    }
                })
                .map_err(|e| BusError::Zenoh(format!("cannot start the clock thread: {e}")))?;
            Ok((None, Some(t)))
        }
    }
}

/// Largest number of periods one lockstep request may ask for.
pub const MAX_STEP: u32 = 100_000;

impl Server {
    /// Serves `sim` as robot `robot` on `bus` with the given clock.
    pub fn start(bus: &Bus, sim: Sim, robot: &str, clock: ClockMode) -> Result<Self, BusError> {
        let info = serde_json::to_vec(&sim.info(robot, clock)).map_err(|e| BusError::Zenoh(e.to_string()))?;
        let map = sim.map();
        start_world(bus, sim, robot, clock, info, |d| {
            // A command the robot cannot read stops that actuator: the last
            // good one must not stay in force.
            d.command::<Twist>(ri::CMD_TWIST, |w, t| w.set_twist(t), |w| w.set_twist(Twist::default()))?;
            d.command::<ri::GripperTwists>(
                ri::CMD_GRIPPERS,
                |w, g| w.set_grippers(g),
                |w| {
                    w.set_grippers(ri::GripperTwists::default());
                },
            )?;
            d.answer(ri::GRASP, |w, payload| {
                let g: ri::GraspRequest = serde_json::from_slice(payload)
                    .map_err(|e| format!("a grasp request is {{\"object\": NAME}}: {e}"))?;
                let reply = w.grasp(&g.object)?;
                serde_json::to_vec(&reply).map_err(|e| e.to_string())
            })?;
            d.answer(ri::RELEASE, |w, _| {
                serde_json::to_vec(&w.release()).map_err(|e| e.to_string())
            })?;
            d.answer_json(ri::OBJECTS, Sim::objects)?;
            d.answer_json(ri::MAP, move |_| map.clone())
        })
    }
}
