//! Serves a [`Sim`] over zenoh as robot interface v1
//! (`docs/robot-interface.md`), exactly as a robot driver would.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use mission_bus::{BadMessages, Bus, BusError, CallbackSubscription, Queryable, Token};
use robot_interface::{self as ri, ClockMode, Estop, Step, Twist};

use crate::physics::Sim;

/// A world being served (an office [`Sim`] as [`Server`], a hand as
/// [`crate::hand::HandServer`]). Dropping it stops the clock and withdraws
/// the robot's liveliness token.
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

struct Out {
    bus: Bus,
    robot: String,
}

impl Out {
    fn publish(&self, sim: &Sim) {
        let put = |suffix: &str, v: serde_json::Value| {
            if let Err(e) = self.bus.put(&ri::key(&self.robot, suffix), v.to_string()) {
                tracing::debug!("publishing {suffix}: {e}");
            }
        };
        put(ri::STATE, serde_json::to_value(sim.state()).unwrap_or_default());
        put(ri::OBJECTS, serde_json::to_value(sim.objects()).unwrap_or_default());
        put(
            ri::CLOCK,
            serde_json::to_value(ri::Clock {
                t: sim.time(),
                period: sim.spec().period,
            })
            .unwrap_or_default(),
        );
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
        let sim = Arc::new(Mutex::new(sim));
        let bad = Arc::new(BadMessages::default());
        let out = Arc::new(Out {
            bus: bus.clone(),
            robot: robot.to_string(),
        });
        let key = |s: &str| ri::key(robot, s);
        let mut subs = Vec::new();
        let mut queryables = Vec::new();

        let (s, b, k) = (sim.clone(), bad.clone(), key(ri::CMD_TWIST));
        subs.push(
            bus.subscribe_with(&k.clone(), move |m| match serde_json::from_slice::<Twist>(&m.payload) {
                Ok(t) => lock(&s).set_twist(t),
                Err(e) => b.record(&k, e),
            })?,
        );
        let (s, b, k) = (sim.clone(), bad.clone(), key(ri::CMD_GRIPPERS));
        subs.push(bus.subscribe_with(&k.clone(), move |m| {
            match serde_json::from_slice::<ri::GripperTwists>(&m.payload) {
                Ok(g) => lock(&s).set_grippers(g),
                Err(e) => b.record(&k, e),
            }
        })?);
        let s = sim.clone();
        queryables.push(bus.queryable(&key(ri::GRASP), move |req| {
            let g: ri::GraspRequest = serde_json::from_slice(&req.payload)
                .map_err(|e| format!("a grasp request is {{\"object\": NAME}}: {e}"))?;
            let reply = lock(&s).grasp(&g.object)?;
            serde_json::to_vec(&reply).map_err(|e| e.to_string())
        })?);
        let s = sim.clone();
        queryables.push(bus.queryable(&key(ri::RELEASE), move |_| {
            serde_json::to_vec(&lock(&s).release()).map_err(|e| e.to_string())
        })?);
        let (s, b, k, o) = (sim.clone(), bad.clone(), key(ri::CMD_ESTOP), out.clone());
        subs.push(bus.subscribe_with(&k.clone(), move |m| {
            let from = serde_json::from_slice::<Estop>(&m.payload).map(|e| e.from);
            if let Err(e) = &from {
                // An e-stop is obeyed even when its payload is garbage.
                b.record(&k, e);
            }
            let mut g = lock(&s);
            g.estop();
            tracing::warn!("e-stop from {}", from.unwrap_or_default());
            o.publish(&g);
        })?);
        let s = sim.clone();
        queryables.push(bus.queryable(&key(ri::STATE), move |_| {
            serde_json::to_vec(&lock(&s).state()).map_err(|e| e.to_string())
        })?);
        let s = sim.clone();
        queryables.push(bus.queryable(&key(ri::OBJECTS), move |_| {
            serde_json::to_vec(&lock(&s).objects()).map_err(|e| e.to_string())
        })?);
        let map = lock(&sim).map();
        queryables.push(bus.queryable(&key(ri::MAP), move |_| {
            serde_json::to_vec(&map).map_err(|e| e.to_string())
        })?);
        let info = lock(&sim).info(robot, clock);
        queryables.push(bus.queryable(&key(ri::INFO), move |_| {
            serde_json::to_vec(&info).map_err(|e| e.to_string())
        })?);

        let stop = Arc::new(AtomicBool::new(false));
        let o = out.clone();
        let (step_q, clock_thread) = start_clock(
            bus,
            &sim,
            &key(ri::STEP),
            clock,
            Arc::new(move |g: &Sim| o.publish(g)),
            &stop,
        )?;
        queryables.extend(step_q);
        out.publish(&lock(&sim));
        let token = bus.declare_token(&key(ri::ALIVE))?;
        Ok(Self {
            sim,
            stop,
            clock: clock_thread,
            bad,
            _decls: (token, queryables, subs),
        })
    }
}
