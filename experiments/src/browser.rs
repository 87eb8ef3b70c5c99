//! A real browser for the web monitor's tests and benchmark: Debian's
//! `chromium`, headless, driven over WebDriver by `chromedriver` (both
//! installed by `.ci/run` when missing), and `mission web` processes.
//!
//! Chromium is told to stay on loopback: no background networking, no
//! component updates, no media-router discovery, and a resolver that maps
//! every host name except 127.0.0.1 to "not found".

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use fantoccini::{Client, ClientBuilder};
use serde_json::{Value, json};

/// A chromedriver process and a headless chromium session on it. Both end
/// with this value (the session is closed, the driver, our child, killed).
pub struct Browser {
    /// The WebDriver client.
    pub client: Client,
    driver: Child,
    /// The runtime the client's futures run on.
    pub rt: tokio::runtime::Runtime,
}

impl std::fmt::Debug for Browser {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Browser")
    }
}

fn find(names: &[&str]) -> Option<std::path::PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .flat_map(|d| names.iter().map(move |n| d.join(n)))
        .find(|p| p.is_file())
}

impl Browser {
    /// Starts chromedriver on a free loopback port and a headless chromium
    /// window of `width` x `height`.
    pub fn start(width: u32, height: u32) -> Self {
        let chromium = find(&["chromium", "chromium-browser"])
            .expect("chromium is not installed (apt-get install chromium chromium-driver; .ci/run does it)");
        let driver_bin = find(&["chromedriver"])
            .expect("chromedriver is not installed (apt-get install chromium-driver; .ci/run does it)");
        let port = crate::free_port();
        let driver = Command::new(driver_bin)
            .arg(format!("--port={port}"))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("chromedriver starts");
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .expect("a tokio runtime");
        let caps = json!({
            "browserName": "chrome",
            "goog:chromeOptions": {
                "binary": chromium,
                "args": [
                    "--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                    format!("--window-size={width},{height}"),
                    "--disable-background-networking", "--disable-component-update", "--disable-sync",
                    "--disable-default-apps", "--no-first-run", "--no-default-browser-check",
                    "--disable-domain-reliability", "--disable-client-side-phishing-detection",
                    "--metrics-recording-only", "--no-pings", "--dns-prefetch-disable",
                    "--disable-features=MediaRouter,OptimizationHints,Translate,AutofillServerCommunication,CertificateTransparencyComponentUpdater,InterestFeedContentSuggestions",
                    "--host-resolver-rules=MAP * ~NOTFOUND , EXCLUDE 127.0.0.1",
                    "--proxy-server=direct://", "--proxy-bypass-list=*",
                ],
            }
        });
        let caps = match caps {
            Value::Object(m) => m,
            _ => unreachable!(),
        };
        let url = format!("http://127.0.0.1:{port}");
        let end = Instant::now() + Duration::from_secs(30);
        let client = loop {
            let connector = hyper_util::client::legacy::connect::HttpConnector::new();
            let attempt = rt.block_on(ClientBuilder::new(connector).capabilities(caps.clone()).connect(&url));
            match attempt {
                Ok(c) => break c,
                Err(e) if Instant::now() > end => panic!("chromium did not start over WebDriver: {e}"),
                Err(_) => std::thread::sleep(Duration::from_millis(200)),
            }
        };
        Self { client, driver, rt }
    }

    /// Opens `url`.
    pub fn goto(&self, url: &str) {
        self.rt.block_on(self.client.goto(url)).expect("the page opens");
    }

    /// Runs `script` (a function body; `arguments` are `args`) in the page.
    pub fn js(&self, script: &str, args: Vec<Value>) -> Value {
        self.rt
            .block_on(self.client.execute(script, args))
            .unwrap_or_else(|e| panic!("script failed: {e}\n{script}"))
    }

    /// Clicks the element `css` selects.
    pub fn click(&self, css: &str) {
        self.rt.block_on(async {
            let e = self
                .client
                .find(fantoccini::Locator::Css(css))
                .await
                .unwrap_or_else(|e| panic!("{css}: {e}"));
            e.click().await.unwrap_or_else(|e| panic!("click {css}: {e}"));
        });
    }

    /// Polls `script` until it returns something truthy, or panics with
    /// `what` after `timeout`.
    pub fn wait_for(&self, what: &str, timeout: Duration, script: &str) -> Value {
        let end = Instant::now() + timeout;
        loop {
            let v = self.js(script, Vec::new());
            let truthy = !matches!(&v, Value::Null | Value::Bool(false))
                && v.as_array().is_none_or(|a| !a.is_empty())
                && v.as_u64() != Some(0);
            if truthy {
                return v;
            }
            if Instant::now() >= end {
                let err = self.js(
                    "return window.monitor ? window.monitor.lastError || null : 'no monitor'",
                    Vec::new(),
                );
                panic!("timed out waiting for {what} (the page's last error: {err})");
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// A PNG of the window.
    pub fn screenshot(&self, path: &Path) {
        let png = self.rt.block_on(self.client.screenshot()).expect("a screenshot");
        std::fs::write(path, png).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    }
}

impl Drop for Browser {
    fn drop(&mut self) {
        let c = self.client.clone();
        let _ = self
            .rt
            .block_on(async move { tokio::time::timeout(Duration::from_secs(5), c.close()).await });
        let _ = self.driver.kill();
        let _ = self.driver.wait();
    }
}

/// A `mission web` process (ended, if still serving, with this value).
pub struct Web {
    child: Child,
    /// The page's address as it printed it.
    pub url: String,
}

impl std::fmt::Debug for Web {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Web").field("url", &self.url).finish()
    }
}

impl Web {
    /// Starts `mission web ARGS --exit-after 10min` and reads its address.
    pub fn start(args: &[&str]) -> Self {
        let mut child = crate::mission_cmd()
            .arg("web")
            .args(args)
            .args(["--exit-after", "10min"])
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("mission web starts");
        let mut first = String::new();
        BufReader::new(child.stdout.take().expect("stdout"))
            .read_line(&mut first)
            .expect("mission web prints its address");
        let url = first.trim().to_owned();
        assert!(url.starts_with("http://"), "mission web printed `{url}`");
        Self { child, url }
    }

    /// The process id (for its memory use).
    pub fn pid(&self) -> u32 {
        self.child.id()
    }
}

impl Drop for Web {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// The states active after each event of a journal: `(seq, elapsed,
/// active paths sorted)`, the reference the page is checked against.
pub fn active_after_each(events: &[mission_runtime::engine::events::Event]) -> Vec<(u64, f64, Vec<String>)> {
    use mission_runtime::engine::events::Kind;
    let mut active = std::collections::BTreeSet::new();
    let mut out = Vec::new();
    for e in events {
        match e.event {
            Kind::StateEntered => {
                active.insert(e.state.clone().unwrap_or_default());
            }
            Kind::StateExited => {
                active.remove(e.state.as_deref().unwrap_or_default());
            }
            Kind::MissionFinished => active.clear(),
            _ => {}
        }
        out.push((e.seq, e.elapsed, active.iter().cloned().collect()));
    }
    out
}

/// What the page shows now: the seq its graph is drawn for and the states
/// highlighted active in it (read in one script, so they belong together).
pub const PAGE_ACTIVE: &str = "const g = document.getElementById('graph'); \
    return [Number(g.dataset.seq ?? -1), [...g.querySelectorAll('.state.active')].map(e => e.dataset.path).sort()];";
