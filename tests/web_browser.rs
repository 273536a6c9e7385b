//! The live view in a real browser (Debian's Chromium, headless, driven over WebDriver by
//! chromedriver; `.ci/run` installs both): a simulator and a detector (with the
//! committed baseline fixture, and the simulator at its noise) under a test prefix, `gearwatch-web` reading them. The
//! overview lists the machine; an injected crack turns it ALERT (or DANGER) on the page,
//! and the time from the detector's alarm line to the page showing it is printed; the
//! machine page's trend draws points. Screenshots of both pages are saved for a person
//! to look at (the path is printed).

mod common;

use base64::Engine;
use common::procs::{free_port, gearctl_px, prefix, sim, web};
use common::recorded::detector_with_fixture;
use gearwatch::daemon::process::ChildGuard;
use serde_json::{Value, json};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const CHROMIUM: &str = "/usr/bin/chromium";
const CHROMEDRIVER: &str = "/usr/bin/chromedriver";

/// A WebDriver session (W3C protocol over chromedriver's HTTP), closed when dropped.
struct Browser {
    base: String,
    session: String,
    _driver: ChildGuard,
    _profile: PathBuf,
}

impl Browser {
    fn start() -> Self {
        for p in [CHROMIUM, CHROMEDRIVER] {
            assert!(
                Path::new(p).exists(),
                "{p} is missing: install Debian's chromium and chromium-driver (.ci/run does)"
            );
        }
        let port = free_port();
        let driver = ChildGuard::new(
            Command::new(CHROMEDRIVER)
                .arg(format!("--port={port}"))
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()
                .expect("start chromedriver"),
            "chromedriver",
        );
        let base = format!("http://127.0.0.1:{port}");
        let t0 = Instant::now();
        while ureq::get(&format!("{base}/status")).call().is_err() {
            assert!(
                t0.elapsed() < Duration::from_secs(20),
                "chromedriver did not answer"
            );
            std::thread::sleep(Duration::from_millis(100));
        }
        let profile = std::env::temp_dir().join(format!("gearwatch-chromium-{port}"));
        // Headless, and nothing that reaches for the network (this machine has none).
        let caps = json!({"capabilities": {"alwaysMatch": {
        "browserName": "chrome",
        "goog:chromeOptions": {"binary": CHROMIUM, "args": [
            "--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic",
            "--no-first-run", "--disable-background-networking",
            "--disable-component-update", "--disable-sync", "--window-size=1280,900",
            format!("--user-data-dir={}", profile.display()),
        ]}}}});
        let v: Value = ureq::post(&format!("{base}/session"))
            .send_json(caps)
            .expect("a WebDriver session")
            .into_json()
            .unwrap();
        let session = v["value"]["sessionId"]
            .as_str()
            .unwrap_or_else(|| panic!("no session id: {v}"))
            .to_string();
        Browser {
            base,
            session,
            _driver: driver,
            _profile: profile,
        }
    }

    fn url(&self, path: &str) -> String {
        format!("{}/session/{}{path}", self.base, self.session)
    }

    fn go(&self, to: &str) {
        ureq::post(&self.url("/url"))
            .send_json(json!({ "url": to }))
            .expect("navigate");
    }

    /// Runs `script` (a function body) in the page; its return value.
    fn js(&self, script: &str) -> Value {
        let v: Value = ureq::post(&self.url("/execute/sync"))
            .send_json(json!({"script": script, "args": []}))
            .expect("execute a script")
            .into_json()
            .unwrap();
        v["value"].clone()
    }

    /// Polls `script` until it returns something other than null/false.
    fn wait(&self, what: &str, script: &str, within: Duration) -> Value {
        let t0 = Instant::now();
        loop {
            let v = self.js(script);
            if !(v.is_null() || v == Value::Bool(false)) {
                return v;
            }
            if t0.elapsed() >= within {
                let page = self.js(
                    "return {conn: document.querySelector('#conn')?.textContent, \
                     main: document.querySelector('#main')?.innerHTML.slice(0, 1500), \
                     hash: location.href, seen: window.gw && window.gw.seen, \
                     errors: window.gw && window.gw.errors}",
                );
                panic!("{what}: not within {within:?}; the page: {page:#}");
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    fn window(&self, width: u32, height: u32) {
        ureq::post(&self.url("/window/rect"))
            .send_json(json!({"width": width, "height": height}))
            .expect("resize the window");
    }

    fn screenshot(&self, path: &Path) {
        let v: Value = ureq::get(&self.url("/screenshot"))
            .call()
            .expect("a screenshot")
            .into_json()
            .unwrap();
        let png = base64::engine::general_purpose::STANDARD
            .decode(v["value"].as_str().unwrap())
            .unwrap();
        std::fs::write(path, png).unwrap();
    }
}

impl Drop for Browser {
    fn drop(&mut self) {
        let _ = ureq::delete(&format!("{}/session/{}", self.base, self.session)).call();
        let _ = std::fs::remove_dir_all(&self._profile);
    }
}

fn alarm_lines(log: &Path) -> Vec<Value> {
    std::fs::read_to_string(log)
        .unwrap_or_default()
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect()
}

#[test]
#[ignore = "slow tier: cargo test --release -- --ignored"]
fn the_page_shows_an_injected_crack_and_draws_the_trend() {
    let px = prefix();
    let dir = std::env::temp_dir().join(format!("gearwatch-web-{px}"));
    std::fs::create_dir_all(&dir).unwrap();
    let (_det, log) = detector_with_fixture(&px, &dir);
    // The fixture was learnt at 26 dB (noise seed 11); the simulator's default is 20 dB,
    // which that baseline rightly judges as a changed machine.
    let _sim = sim(
        &px,
        &[
            "--machine",
            "m1",
            "--pace",
            "2",
            "--noise-snr-db",
            "26",
            "--seed",
            "11",
        ],
    );
    let port = free_port();
    let listen = format!("127.0.0.1:{port}");
    let w = web(&px, &["--listen", &listen]);
    let page = format!("http://{listen}/");

    // The server sees the machine judging (the stored baseline: no learning).
    let t0 = Instant::now();
    let id = loop {
        let ms: Value = ureq::get(&format!("{page}api/machines"))
            .call()
            .ok()
            .and_then(|r| r.into_json().ok())
            .unwrap_or(Value::Null);
        if let Some(m) = ms.as_array().and_then(|a| {
            a.iter()
                .find(|m| m["machine"] == "m1" && m["state"] == "OK")
        }) {
            break m["id"].as_str().unwrap().to_string();
        }
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "m1 not OK on the server: {ms}\n{}",
            w.log()
        );
        std::thread::sleep(Duration::from_millis(200));
    };

    let b = Browser::start();
    b.go(&page);
    let row = format!("document.querySelector('tr.machine[data-id=\"{id}\"]')");
    b.wait(
        "the overview lists m1 as OK",
        &format!("const r = {row}; return r && r.dataset.state === 'OK'"),
        Duration::from_secs(20),
    );
    let shots = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("web-screenshots");
    std::fs::create_dir_all(&shots).unwrap();

    let out = gearctl_px(&px, &["inject", "--machine", "m1", "--depth-mm", "3.2"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let raised = b.wait(
        "the page shows m1 ALERT or DANGER",
        &format!("const r = {row}; const s = window.gw.seen['{id}'] || {{}}; \
                  return r && (r.dataset.state === 'ALERT' || r.dataset.state === 'DANGER') && (s.ALERT || s.DANGER)"),
        Duration::from_secs(60),
    );
    let seen_ms = raised.as_f64().unwrap();
    let alarm = alarm_lines(&log)
        .into_iter()
        .find(|l| l["event"] == "state_change" && (l["state"] == "ALERT" || l["state"] == "DANGER"))
        .expect("the detector's alarm line");
    let t_alarm = humantime::parse_rfc3339_weak(alarm["time"].as_str().unwrap()).unwrap();
    let alarm_ms = t_alarm
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_secs_f64()
        * 1e3;
    println!(
        "detector's {} line to the overview showing it: {:.0} ms (target under 1000 ms)",
        alarm["state"].as_str().unwrap(),
        seen_ms - alarm_ms
    );
    b.screenshot(&shots.join("overview.png"));
    // On a phone's width the overview needs no sideways scrolling.
    b.window(390, 844);
    let fits = b.wait(
        "the overview fits a phone's width",
        "return document.documentElement.clientWidth <= 400 && [document.documentElement.scrollWidth, document.documentElement.clientWidth]",
        Duration::from_secs(5),
    );
    assert!(
        fits[0].as_u64().unwrap() <= fits[1].as_u64().unwrap() + 1,
        "page width against the window's: {fits}"
    );
    b.screenshot(&shots.join("overview-phone.png"));
    b.window(1280, 900);

    b.go(&format!("{page}#/m/{id}"));
    let n = b.wait(
        "the machine page draws trend points",
        "return window.gw.page === 'machine' && window.gw.trendPoints > 5 && window.gw.trendPoints",
        Duration::from_secs(30),
    );
    b.wait(
        "the machine page's header shows the alarm",
        "const h = document.querySelector('#head'); return h && /ALERT|DANGER/.test(h.textContent)",
        Duration::from_secs(10),
    );
    b.wait(
        "the alarm list holds the alarm",
        "return document.querySelectorAll('#alarms tr').length > 0 && /ALERT|DANGER/.test(document.querySelector('#alarms').textContent)",
        Duration::from_secs(10),
    );
    // New points keep arriving on the open page.
    std::thread::sleep(Duration::from_secs(3));
    let later = b.js("return window.gw.trendPoints").as_u64().unwrap();
    assert!(
        later > n.as_u64().unwrap(),
        "the trend grows while the page is open: {n} then {later}"
    );
    b.screenshot(&shots.join("machine.png"));
    println!("screenshots: {}", shots.display());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
#[ignore = "slow tier: cargo test --release -- --ignored"]
fn the_overview_of_a_thousand_machines_renders_and_keeps_up() {
    let px = prefix();
    let _load = common::procs::gearctl_child(
        &px,
        &[
            "fleet-load",
            "--machines",
            "1000",
            "--rate-hz",
            "1",
            "--alarm-machines",
            "20",
            "--burst-every-s",
            "5",
            "--burst-len",
            "10",
        ],
    );
    let port = free_port();
    let listen = format!("127.0.0.1:{port}");
    let w = web(&px, &["--listen", &listen]);
    let page = format!("http://{listen}/");
    let t0 = Instant::now();
    loop {
        let n = ureq::get(&format!("{page}api/machines"))
            .call()
            .ok()
            .and_then(|r| r.into_json::<Value>().ok())
            .and_then(|v| v.as_array().map(|a| a.len()))
            .unwrap_or(0);
        if n >= 1000 {
            break;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "{n} of 1000 machines listed\n{}",
            w.log()
        );
        std::thread::sleep(Duration::from_millis(200));
    }
    let b = Browser::start();
    b.go(&page);
    let first = b.wait(
        "the overview renders 1000 machines",
        "const f = window.gw.firstRender; return f && f.machines >= 1000 && document.querySelectorAll('tr.machine').length >= 1000 && f.ms",
        Duration::from_secs(30),
    );
    let e0 = b.js("return window.gw.events").as_u64().unwrap();
    // The filter answers while events arrive.
    let filter_ms = b.js(
        "const t = performance.now(); const f = document.querySelector('#filter'); f.value = 'load0999'; \
         f.dispatchEvent(new Event('input')); \
         const shown = [...document.querySelectorAll('tr.machine')].filter(r => !r.hidden).length; \
         return [performance.now() - t, shown]",
    );
    assert_eq!(
        filter_ms[1], 1,
        "the filter leaves one machine: {filter_ms}"
    );
    std::thread::sleep(Duration::from_secs(10));
    let (events, drops) = (
        b.js("return window.gw.events").as_u64().unwrap() - e0,
        b.js("return window.gw.drops").as_u64().unwrap(),
    );
    assert!(events > 0, "alarm bursts reach the page");
    assert_eq!(drops, 0, "the page's event stream never broke");
    println!(
        "1000 machines: first render {:.0} ms after navigation (target under 1000 ms); filter {:.1} ms; \
         {events} machine events in 10 s (20 machines x 10 alarms every 5 s offered), stream never broken",
        first.as_f64().unwrap(),
        filter_ms[0].as_f64().unwrap()
    );
    let shots = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("web-screenshots");
    std::fs::create_dir_all(&shots).unwrap();
    b.js("const f = document.querySelector('#filter'); f.value = ''; f.dispatchEvent(new Event('input')); return 0");
    b.screenshot(&shots.join("overview-1000.png"));
}
