//! One robot per name: which robot a run drives, and the guard on every
//! command a skill sends.
//!
//! Skills reach robots only through the runtime's bus host calls (inline and
//! hosted alike), so the guard sits there. Before the first command to robot
//! `NAME` it asks who answers `robots/NAME/info` and counts the zenoh ids of
//! the replies: none (the call goes on and the skill reports a robot that
//! does not answer), one (that robot is the one the run drives, from then
//! on), or two and more (refused, naming all). While the run goes on a
//! watcher asks again every [`WATCH_EVERY`]: a second robot that joins on a
//! name stops every further command to that name, and the run says so.
//! Every reply to a skill's query on a robot is checked the same way.
//!
//! Liveliness cannot tell two robots apart: zenoh delivers one token per key
//! expression, however many sessions declare it (a second `robots/base/alive`
//! is neither announced nor its loss seen while the first lives), so the
//! count is of `info` replies, which every robot of the robot interface
//! answers.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

use mission_bus::Bus as Net;
use serde_json::Value;

use crate::model::mission::{Body, Mission, Param, State};
use crate::plugins::plugin::Registry;

/// How often the watcher asks again who answers each robot the run drives.
pub const WATCH_EVERY: Duration = Duration::from_millis(250);

/// How long one `info` query waits for every robot to answer. A robot
/// answers in milliseconds; zenoh ends the query early once every matching
/// queryable has replied.
pub const PROBE_TIMEOUT: Duration = Duration::from_secs(1);

/// Who answered a probe of one robot name.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Found {
    /// Nobody.
    None,
    /// One robot: its zenoh id.
    One(String),
    /// Two or more robots: their zenoh ids, sorted.
    Many(Vec<String>),
}

impl Found {
    /// Sorts the zenoh ids of the good `replies` into a [`Found`]. Error
    /// replies do not count: zenoh makes one itself ("Timeout") when a
    /// robot stops answering mid-query, named after a session that is no
    /// robot.
    pub fn of(replies: &[mission_bus::Reply]) -> Self {
        let mut ids: Vec<String> = replies
            .iter()
            .filter(|r| r.ok)
            .map(|r| r.from.clone().unwrap_or_else(|| "(unknown id)".into()))
            .collect();
        ids.sort();
        ids.dedup();
        match ids.len() {
            0 => Self::None,
            1 => Self::One(ids.remove(0)),
            _ => Self::Many(ids),
        }
    }
}

/// What the guard knows of one robot name.
#[derive(Debug, Clone, PartialEq, Eq)]
enum Seen {
    /// The robot the run drives: its zenoh id.
    Driven(String),
    /// Two robots or more answered: commands to the name are refused.
    Refused(Vec<String>),
}

/// Something the guard has to tell the run's journal.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Notice {
    /// The robot name.
    pub robot: String,
    /// The zenoh ids that answer on it now.
    pub zids: Vec<String>,
    /// True when commands to the name are refused from now on.
    pub refused: bool,
    /// What happened, for a person.
    pub message: String,
}

type Reporter = Box<dyn Fn(&Notice) + Send + Sync>;

/// Keeps a run's commands to one robot per name (see the module docs).
pub struct RobotGuard {
    net: Net,
    seen: Mutex<BTreeMap<String, Seen>>,
    reporter: Mutex<Option<Reporter>>,
    /// Notices made before a reporter was set (the pre-flight check).
    early: Mutex<Vec<Notice>>,
    stop: AtomicBool,
    wake: (Mutex<()>, Condvar),
    watcher: Mutex<Option<std::thread::JoinHandle<()>>>,
}

impl std::fmt::Debug for RobotGuard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RobotGuard")
            .field("seen", &self.seen)
            .finish_non_exhaustive()
    }
}

/// The robot name a key on the robot interface addresses (`robots/NAME/...`).
pub fn robot_of(key: &str) -> Option<&str> {
    robot_interface::split_key(key).map(|(robot, _)| robot)
}

fn is_wild(name: &str) -> bool {
    name.contains('*') || name.contains('$') || name.is_empty()
}

/// Why a robot name cannot be driven, or a command not sent.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RobotError {
    /// Nothing answered the name's `info` in time.
    #[error("no robot answers as `{name}` (nothing replied on {key} within {seconds:.1} s)")]
    NoRobot {
        /// The robot name.
        name: String,
        /// The key asked.
        key: String,
        /// How long the guard waited.
        seconds: f64,
    },
    /// Two or more robots answer the name: it is refused.
    #[error("{message}")]
    TwoRobots {
        /// The robot name.
        name: String,
        /// Their zenoh ids.
        zids: Vec<String>,
        /// What the operator is told, naming them.
        message: String,
    },
    /// A key that names no one robot (`robots/*/...`).
    #[error("`{key}` names no one robot: a skill's command reaches only the robot it names (robots/NAME/...)")]
    Wildcard {
        /// The key.
        key: String,
    },
    /// The session could not ask.
    #[error("{0}")]
    Bus(String),
}

fn two_robots(name: &str, zids: &[String], driven: Option<&str>) -> RobotError {
    RobotError::TwoRobots {
        name: name.to_owned(),
        zids: zids.to_vec(),
        message: two_robots_message(name, zids, driven),
    }
}

fn two_robots_message(name: &str, zids: &[String], driven: Option<&str>) -> String {
    let named: Vec<String> = zids
        .iter()
        .map(|z| {
            if Some(z.as_str()) == driven {
                format!("{z} (the one this run drove)")
            } else {
                z.clone()
            }
        })
        .collect();
    format!(
        "{} robots answer as `{name}` (zenoh ids {}): commands to `{name}` are refused; stop all but one, or give them distinct names",
        zids.len(),
        named.join(", ")
    )
}

impl RobotGuard {
    /// A guard over the robots reached through `net`.
    pub fn new(net: Net) -> Arc<Self> {
        Arc::new(Self {
            net,
            seen: Mutex::new(BTreeMap::new()),
            reporter: Mutex::new(None),
            early: Mutex::new(Vec::new()),
            stop: AtomicBool::new(false),
            wake: (Mutex::new(()), Condvar::new()),
            watcher: Mutex::new(None),
        })
    }

    /// Who answers `robots/NAME/info` now.
    pub fn probe(&self, name: &str) -> Result<Found, RobotError> {
        let key = robot_interface::key(name, robot_interface::INFO);
        self.net
            .query(&key, None, PROBE_TIMEOUT)
            .map(|r| Found::of(&r))
            .map_err(|e| RobotError::Bus(e.to_string()))
    }

    /// The pre-flight check of a name the mission names: waits up to `wait`
    /// for a robot to answer, and takes it as the one the run drives.
    /// `Err` when none answers, or more than one (both named).
    pub fn verify(&self, name: &str, wait: Duration) -> Result<String, RobotError> {
        let end = Instant::now() + wait;
        loop {
            match self.probe(name)? {
                Found::One(z) => {
                    self.seen_set(name, Seen::Driven(z.clone()));
                    return Ok(z);
                }
                Found::Many(zids) => {
                    let m = two_robots(name, &zids, None);
                    self.seen_set(name, Seen::Refused(zids));
                    return Err(m);
                }
                Found::None if Instant::now() >= end => {
                    return Err(RobotError::NoRobot {
                        name: name.to_owned(),
                        key: robot_interface::key(name, robot_interface::INFO),
                        seconds: wait.as_secs_f64(),
                    });
                }
                Found::None => std::thread::sleep(Duration::from_millis(100)),
            }
        }
    }

    /// The robots the run drives now: name -> zenoh id.
    pub fn driven(&self) -> BTreeMap<String, String> {
        self.lock_seen()
            .iter()
            .filter_map(|(n, s)| match s {
                Seen::Driven(z) => Some((n.clone(), z.clone())),
                Seen::Refused(_) => None,
            })
            .collect()
    }

    /// Sets where notices go (the run's journal), and hands it those made
    /// before.
    pub fn set_reporter(&self, f: impl Fn(&Notice) + Send + Sync + 'static) {
        let early = std::mem::take(&mut *self.early.lock().unwrap_or_else(|e| e.into_inner()));
        for n in &early {
            f(n);
        }
        *self.reporter.lock().unwrap_or_else(|e| e.into_inner()) = Some(Box::new(f));
    }

    fn report(&self, n: Notice) {
        if n.refused {
            eprintln!("mission: error: {}", n.message);
        }
        match &*self.reporter.lock().unwrap_or_else(|e| e.into_inner()) {
            Some(f) => f(&n),
            None => self.early.lock().unwrap_or_else(|e| e.into_inner()).push(n),
        }
    }

    fn lock_seen(&self) -> std::sync::MutexGuard<'_, BTreeMap<String, Seen>> {
        self.seen.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn seen_set(&self, name: &str, s: Seen) {
        self.lock_seen().insert(name.to_string(), s);
    }

    /// Whether a skill may send a command (a put or a query) on `key`.
    /// Keys outside `robots/` pass. A robot seen for the first time is
    /// probed first. `Err` says why not.
    pub fn admit(&self, key: &str) -> Result<(), RobotError> {
        let Some(name) = robot_of(key) else { return Ok(()) };
        if is_wild(name) {
            return Err(RobotError::Wildcard { key: key.to_owned() });
        }
        match self.lock_seen().get(name) {
            Some(Seen::Driven(_)) => return Ok(()),
            Some(Seen::Refused(zids)) => return Err(two_robots(name, zids, None)),
            None => {}
        }
        match self.probe(name)? {
            // Nobody yet: the call goes on and finds nobody either.
            Found::None => Ok(()),
            Found::One(z) => {
                self.found(name, z);
                Ok(())
            }
            Found::Many(zids) => Err(self.refuse(name, zids)),
        }
    }

    /// Checks the replies a skill's query on `key` got: replies from two
    /// robots refuse the name (and the replies are not handed on).
    pub fn check_replies(&self, key: &str, replies: &[mission_bus::Reply]) -> Result<(), RobotError> {
        let Some(name) = robot_of(key) else { return Ok(()) };
        match Found::of(replies) {
            Found::Many(zids) => Err(self.refuse(name, zids)),
            Found::One(z) => {
                let seen = self.lock_seen().get(name).cloned();
                match seen {
                    Some(Seen::Driven(d)) if d != z => Err(self.refuse(name, vec![d, z])),
                    Some(Seen::Refused(zids)) => Err(two_robots(name, &zids, None)),
                    Some(Seen::Driven(_)) => Ok(()),
                    None => {
                        self.found(name, z);
                        Ok(())
                    }
                }
            }
            Found::None => Ok(()),
        }
    }

    fn found(&self, name: &str, zid: String) {
        let first = !self.lock_seen().contains_key(name);
        self.seen_set(name, Seen::Driven(zid.clone()));
        if first {
            self.report(Notice {
                robot: name.to_string(),
                zids: vec![zid.clone()],
                refused: false,
                message: format!("drives robot `{name}` (zenoh id {zid})"),
            });
        }
    }

    /// Refuses `name` from now on; the message. Reported once, however
    /// many threads see the second robot at the same time.
    fn refuse(&self, name: &str, mut zids: Vec<String>) -> RobotError {
        zids.sort();
        zids.dedup();
        let driven = {
            let mut seen = self.lock_seen();
            let driven = match seen.get(name) {
                Some(Seen::Driven(d)) => Some(d.clone()),
                Some(Seen::Refused(before)) => return two_robots(name, before, None),
                None => None,
            };
            seen.insert(name.to_string(), Seen::Refused(zids.clone()));
            driven
        };
        let e = two_robots(name, &zids, driven.as_deref());
        self.report(Notice {
            robot: name.to_string(),
            zids,
            refused: true,
            message: e.to_string(),
        });
        e
    }

    /// Asks again, every [`WATCH_EVERY`] until [`RobotGuard::finish`], who
    /// answers each robot the run drives.
    pub fn watch(self: &Arc<Self>) {
        let me = Arc::clone(self);
        let t = std::thread::Builder::new().name("robot-guard".into()).spawn(move || {
            while !me.stop.load(Ordering::Acquire) {
                for (name, driven) in me.driven() {
                    match me.probe(&name) {
                        Ok(Found::Many(zids)) => {
                            me.refuse(&name, zids);
                        }
                        // Another robot answers and the driven one is gone:
                        // it is not the robot the run drove either.
                        Ok(Found::One(z)) if z != driven => {
                            me.refuse(&name, vec![driven, z]);
                        }
                        // Gone (its skill sees link_lost): whoever answers
                        // next is probed afresh before any command.
                        Ok(Found::None) => {
                            me.lock_seen().remove(&name);
                            me.report(Notice {
                                robot: name.clone(),
                                zids: Vec::new(),
                                refused: false,
                                message: format!("robot `{name}` (zenoh id {driven}) no longer answers"),
                            });
                        }
                        _ => {}
                    }
                }
                let g = me.wake.0.lock().unwrap_or_else(|e| e.into_inner());
                if me.stop.load(Ordering::Acquire) {
                    break;
                }
                let _ = me.wake.1.wait_timeout(g, WATCH_EVERY);
            }
        });
        match t {
            Ok(t) => *self.watcher.lock().unwrap_or_else(|e| e.into_inner()) = Some(t),
            Err(e) => tracing::error!("cannot start the robot guard's watcher: {e}"),
        }
    }

    /// Stops the watcher.
    pub fn finish(&self) {
        self.stop.store(true, Ordering::Release);
        {
            let _g = self.wake.0.lock().unwrap_or_else(|e| e.into_inner());
            self.wake.1.notify_all();
        }
        if let Some(t) = self.watcher.lock().unwrap_or_else(|e| e.into_inner()).take() {
            let _ = t.join();
        }
    }
}

impl Drop for RobotGuard {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Release);
    }
}

/// The robot names a mission's states give their skills' `robot`
/// parameter, as written or by default; names read from the blackboard
/// (`robot: $who`) are known only when the state starts, and checked then.
pub fn named_robots(mission: &Mission, registry: &Registry) -> Vec<String> {
    fn walk(states: &[State], registry: &Registry, out: &mut Vec<String>) {
        for s in states {
            match &s.body {
                Body::Skill(c) => {
                    let Some(entry) = registry.skills.get(&c.skill) else {
                        continue;
                    };
                    let Some(schema) = entry.manifest.params.get("properties").and_then(|p| p.get("robot")) else {
                        continue;
                    };
                    let given = match &c.params {
                        Param::Obj(kv) => kv.iter().find(|(k, _)| k == "robot").map(|(_, v)| v),
                        Param::Lit(Value::Object(m)) => match m.get("robot") {
                            Some(Value::String(n)) => {
                                out.push(n.clone());
                                continue;
                            }
                            Some(_) => continue,
                            None => None,
                        },
                        _ => None,
                    };
                    match given {
                        Some(Param::Lit(Value::String(n))) => out.push(n.clone()),
                        Some(_) => {}
                        None => {
                            if let Some(Value::String(n)) = schema.get("default") {
                                out.push(n.clone());
                            }
                        }
                    }
                }
                Body::Machine(m) => walk(&m.states, registry, out),
                Body::Concurrent(c) => walk(&c.branches, registry, out),
                Body::Tree(t) => walk(&t.children, registry, out),
                Body::Set(_) | Body::Choice => {}
            }
        }
    }
    let mut out = Vec::new();
    walk(&mission.root.states, registry, &mut out);
    out.sort();
    out.dedup();
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use mission_bus::{Bus, BusOptions, Queryable};

    fn port() -> u16 {
        std::net::TcpListener::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port()
    }

    /// A session on `hub`'s network answering `robots/NAME/info`.
    fn robot(hub: u16, name: &str) -> (Bus, Queryable) {
        let b = Bus::open(&BusOptions::connect_to(format!("tcp/127.0.0.1:{hub}"))).unwrap();
        let q = b
            .queryable(&robot_interface::key(name, robot_interface::INFO), |_| {
                Ok(b"{}".to_vec())
            })
            .unwrap();
        (b, q)
    }

    fn reply(ok: bool, from: &str) -> mission_bus::Reply {
        mission_bus::Reply {
            key: "robots/base/info".into(),
            payload: Vec::new(),
            ok,
            from: Some(from.into()),
        }
    }

    #[test]
    fn replies_count_by_zenoh_id_and_errors_are_no_robot() {
        assert_eq!(Found::of(&[]), Found::None);
        assert_eq!(Found::of(&[reply(true, "a"), reply(true, "a")]), Found::One("a".into()));
        // zenoh's own "Timeout" error reply, named after the asker.
        assert_eq!(
            Found::of(&[reply(true, "a"), reply(false, "me")]),
            Found::One("a".into())
        );
        assert_eq!(
            Found::of(&[reply(true, "b"), reply(true, "a")]),
            Found::Many(vec!["a".into(), "b".into()])
        );
        assert_eq!(robot_of("robots/base/cmd/twist"), Some("base"));
        assert_eq!(robot_of("missions/x/events"), None);
    }

    #[test]
    fn one_robot_is_driven_two_are_refused_and_a_second_joining_stops_commands() {
        let hub = port();
        let net = Bus::open(&BusOptions::listen_port(hub)).unwrap();
        let (a, _qa) = robot(hub, "base");
        let guard = RobotGuard::new(net.clone());
        let notices = Arc::new(Mutex::new(Vec::new()));
        let n2 = notices.clone();
        guard.set_reporter(move |n| n2.lock().unwrap().push(n.clone()));

        assert_eq!(guard.verify("base", Duration::from_secs(2)), Ok(a.zid()));
        assert_eq!(guard.driven().get("base"), Some(&a.zid()));
        assert!(guard.admit("robots/base/cmd/twist").is_ok());
        assert!(guard.admit("missions/run/events").is_ok());
        let wild = guard.admit("robots/*/cmd/twist").unwrap_err().to_string();
        assert!(wild.contains("names no one robot"), "{wild}");
        // Nobody answers `ghost`: the call goes on, nothing is recorded.
        assert!(guard.admit("robots/ghost/cmd/twist").is_ok());
        assert!(!guard.driven().contains_key("ghost"));
        let none = guard.verify("ghost", Duration::from_millis(200)).unwrap_err();
        assert!(
            matches!(&none, RobotError::NoRobot { name, .. } if name == "ghost"),
            "{none:?}"
        );
        let none = none.to_string();
        assert!(none.starts_with("no robot answers as `ghost`"), "{none}");

        guard.watch();
        let (b, _qb) = robot(hub, "base");
        let end = Instant::now() + Duration::from_secs(5);
        while guard.admit("robots/base/cmd/twist").is_ok() {
            assert!(Instant::now() < end, "the second robot was not seen");
            std::thread::sleep(Duration::from_millis(20));
        }
        guard.finish();
        let m = guard.admit("robots/base/step").unwrap_err().to_string();
        assert!(m.contains(&a.zid()) && m.contains(&b.zid()), "{m}");
        let n = notices.lock().unwrap().clone();
        assert_eq!(n.len(), 1, "reported once: {n:?}");
        assert!(n[0].refused && n[0].message.contains("the one this run drove"), "{n:?}");
        assert!(guard.driven().is_empty());

        // A fresh guard finds both at once and names them.
        let fresh = RobotGuard::new(net);
        let m = fresh.verify("base", Duration::from_secs(1)).unwrap_err();
        assert!(
            matches!(&m, RobotError::TwoRobots { zids, .. } if zids.len() == 2),
            "{m:?}"
        );
        let m = m.to_string();
        assert!(
            m.starts_with("2 robots answer as `base`") && m.contains(&a.zid()) && m.contains(&b.zid()),
            "{m}"
        );
    }
}
