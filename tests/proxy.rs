//! A TCP proxy for fault tests: between a zenoh client and its router, on
//! loopback, it adds a delay to every byte each way, stalls the link (no
//! byte passes, the sockets stay open) or drops every connection. It ends
//! by itself after its lifetime, or when dropped.

use std::io::{Read, Write};
use std::net::{Shutdown, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, Sender, channel};
use std::sync::{Arc, Mutex};
use std::thread;
use std::time::{Duration, Instant};

/// What every connection through the proxy is made to suffer now.
#[derive(Debug, Default)]
struct Faults {
    delay_us: AtomicU64,
    stalled: AtomicBool,
    stop: AtomicBool,
    streams: Mutex<Vec<TcpStream>>,
}

/// A running proxy (see the module).
#[derive(Debug)]
pub struct FaultProxy {
    port: u16,
    faults: Arc<Faults>,
}

impl FaultProxy {
    /// Listens on a free port of 127.0.0.1 and forwards to
    /// `127.0.0.1:upstream`, for at most `lifetime`.
    pub fn start(upstream: u16, lifetime: Duration) -> Self {
        let listener = TcpListener::bind("127.0.0.1:0").expect("a loopback port");
        let port = listener.local_addr().expect("its address").port();
        listener.set_nonblocking(true).expect("non-blocking");
        let faults = Arc::new(Faults::default());
        let f = Arc::clone(&faults);
        thread::spawn(move || {
            let end = Instant::now() + lifetime;
            while !f.stop.load(Ordering::Acquire) && Instant::now() < end {
                match listener.accept() {
                    Ok((client, _)) => {
                        if let Ok(server) = TcpStream::connect(("127.0.0.1", upstream)) {
                            let _ = client.set_nonblocking(false);
                            connect(&f, client, server);
                        }
                    }
                    Err(_) => thread::sleep(Duration::from_millis(5)),
                }
            }
            f.stop.store(true, Ordering::Release);
            shut_all(&f);
        });
        Self { port, faults }
    }

    /// Where clients connect.
    pub fn port(&self) -> u16 {
        self.port
    }

    /// Adds `d` to every byte's way, each way.
    pub fn set_delay(&self, d: Duration) {
        self.faults.delay_us.store(d.as_micros() as u64, Ordering::Release);
    }

    /// Stops (`true`) or lets through again (`false`) every byte; what
    /// arrives meanwhile waits.
    pub fn stall(&self, on: bool) {
        self.faults.stalled.store(on, Ordering::Release);
    }

    /// Closes every connection through the proxy now (new ones are let in).
    pub fn drop_connections(&self) {
        shut_all(&self.faults);
    }
}

impl Drop for FaultProxy {
    fn drop(&mut self) {
        self.faults.stop.store(true, Ordering::Release);
        shut_all(&self.faults);
    }
}

fn shut_all(f: &Faults) {
    for s in f.streams.lock().unwrap().drain(..) {
        let _ = s.shutdown(Shutdown::Both);
    }
}

/// Pumps both ways between `a` and `b`.
fn connect(f: &Arc<Faults>, a: TcpStream, b: TcpStream) {
    {
        let mut streams = f.streams.lock().unwrap();
        streams.push(a.try_clone().expect("clone"));
        streams.push(b.try_clone().expect("clone"));
    }
    for (from, to) in [(a.try_clone().expect("clone"), b.try_clone().expect("clone")), (b, a)] {
        let (tx, rx) = channel();
        let fr = Arc::clone(f);
        thread::spawn(move || read_side(&fr, from, &tx));
        let fw = Arc::clone(f);
        thread::spawn(move || write_side(&fw, to, &rx));
    }
}

/// Reads what arrives, stamped with when it may leave.
fn read_side(f: &Faults, mut from: TcpStream, tx: &Sender<(Instant, Vec<u8>)>) {
    let mut buf = vec![0u8; 64 * 1024];
    loop {
        match from.read(&mut buf) {
            Ok(0) | Err(_) => return,
            Ok(n) => {
                let delay = Duration::from_micros(f.delay_us.load(Ordering::Acquire));
                if tx.send((Instant::now() + delay, buf[..n].to_vec())).is_err() {
                    return;
                }
            }
        }
    }
}

/// Writes what was read once its time has come and no stall holds it.
fn write_side(f: &Faults, mut to: TcpStream, rx: &Receiver<(Instant, Vec<u8>)>) {
    while let Ok((at, bytes)) = rx.recv() {
        loop {
            if f.stop.load(Ordering::Acquire) {
                return;
            }
            let now = Instant::now();
            if !f.stalled.load(Ordering::Acquire) && now >= at {
                break;
            }
            thread::sleep(
                at.saturating_duration_since(now)
                    .clamp(Duration::from_micros(200), Duration::from_millis(5)),
            );
        }
        if to.write_all(&bytes).is_err() {
            let _ = to.shutdown(Shutdown::Both);
            return;
        }
    }
    let _ = to.shutdown(Shutdown::Write);
}
