//! `/metrics` in the Prometheus text format (prometheus-client): per machine its state,
//! decision statistics and severity, the frames its detector processed and lost, the
//! frame-to-decision latency as a histogram of the detector's status answers, whether
//! it is reachable; per process the server's resident memory, CPU time and uptime.
//! Values are set as records arrive, so a scrape only encodes (no lock held on the
//! store while it does).

use gearwatch_detect::State;
use gearwatch_fleet::MachineKey;
use gearwatch_fleet::records::TrendJson;
use prometheus_client::encoding::EncodeLabelSet;
use prometheus_client::metrics::counter::Counter;
use prometheus_client::metrics::family::Family;
use prometheus_client::metrics::gauge::Gauge;
use prometheus_client::metrics::histogram::{Histogram, exponential_buckets};
use prometheus_client::registry::Registry;
use std::sync::atomic::AtomicU64;
use std::time::Instant;

/// A machine's labels.
#[derive(Clone, Debug, Hash, PartialEq, Eq, EncodeLabelSet)]
pub struct MachineLabels {
    pub site: String,
    pub host: String,
    pub machine: String,
}

/// A machine's state labels: one series per state, 1 for the current one.
#[derive(Clone, Debug, Hash, PartialEq, Eq, EncodeLabelSet)]
pub struct StateLabels {
    pub site: String,
    pub host: String,
    pub machine: String,
    pub state: String,
}

/// A machine's decision statistics, by name.
#[derive(Clone, Debug, Hash, PartialEq, Eq, EncodeLabelSet)]
pub struct StatisticLabels {
    pub site: String,
    pub host: String,
    pub machine: String,
    pub statistic: String,
}

type G = Gauge<f64, AtomicU64>;

/// What a local detector's status answer gives the metrics.
#[derive(Debug, Clone, Copy, Default)]
pub struct DetectorFigures {
    pub frames_processed: u64,
    pub frames_lost: u64,
    pub baseline_ready: bool,
    pub baseline_learnt_unix_s: Option<f64>,
    pub frame_to_decision_us: f64,
}

/// The server's metrics.
pub struct Metrics {
    registry: Registry,
    state: Family<StateLabels, G>,
    statistic: Family<StatisticLabels, G>,
    depth: Family<MachineLabels, G>,
    speed: Family<MachineLabels, G>,
    reachable: Family<MachineLabels, G>,
    detector_up: Family<MachineLabels, G>,
    revolutions: Family<MachineLabels, Counter>,
    frames_processed: Family<MachineLabels, G>,
    frames_lost: Family<MachineLabels, G>,
    baseline_ready: Family<MachineLabels, G>,
    baseline_age: Family<MachineLabels, G>,
    latency: Family<MachineLabels, Histogram>,
    rss: G,
    cpu: G,
    uptime: G,
    clients: G,
    buckets: G,
    started: Instant,
}

fn labels(k: &MachineKey) -> MachineLabels {
    MachineLabels {
        site: k.site.clone(),
        host: k.host.clone(),
        machine: k.machine.clone(),
    }
}

const STATES: [State; 4] = [State::Ok, State::Alert, State::Danger, State::NotOk];

/// Frame-to-decision buckets: 10 µs to about 80 ms.
fn latency_histogram() -> Histogram {
    Histogram::new(exponential_buckets(10e-6, 2.0, 14))
}

impl Default for Metrics {
    fn default() -> Self {
        let mut r = Registry::with_prefix("gearwatch");
        let m = Metrics {
            registry: Registry::default(),
            state: Family::default(),
            statistic: Family::default(),
            depth: Family::default(),
            speed: Family::default(),
            reachable: Family::default(),
            detector_up: Family::default(),
            revolutions: Family::default(),
            frames_processed: Family::default(),
            frames_lost: Family::default(),
            baseline_ready: Family::default(),
            baseline_age: Family::default(),
            latency: Family::new_with_constructor(latency_histogram),
            rss: G::default(),
            cpu: G::default(),
            uptime: G::default(),
            clients: G::default(),
            buckets: G::default(),
            started: Instant::now(),
        };
        r.register(
            "machine_state",
            "1 for the machine's current detector state (OK, ALERT, DANGER, NOT_OK)",
            m.state.clone(),
        );
        r.register(
            "decision_statistic",
            "The detector's decision statistics of the latest judged revolution: sequential (over its ALERT threshold, ALERT at 1), z_* (distance from the baseline in sigma)",
            m.statistic.clone(),
        );
        r.register(
            "estimated_depth_mm",
            "Equivalent uniform crack depth estimate, mm (NaN: none)",
            m.depth.clone(),
        );
        r.register("speed_rpm", "Driving shaft speed, rpm", m.speed.clone());
        r.register(
            "machine_reachable",
            "1 while the machine's daemons (or its bridge) can be reached",
            m.reachable.clone(),
        );
        r.register(
            "detector_up",
            "1 while a detector answers for the machine",
            m.detector_up.clone(),
        );
        r.register(
            "revolutions_judged",
            "Trend records received (one per judged revolution)",
            m.revolutions.clone(),
        );
        r.register(
            "frames_processed",
            "Frames the machine's detector processed (its counter, this host's machines)",
            m.frames_processed.clone(),
        );
        r.register(
            "frames_lost",
            "Frames missing from the sequence before the detector read them (this host's machines)",
            m.frames_lost.clone(),
        );
        r.register(
            "baseline_ready",
            "1 while the detector judges with a baseline (this host's machines)",
            m.baseline_ready.clone(),
        );
        r.register(
            "baseline_age_seconds",
            "Seconds since the baseline the detector judges with was learnt (NaN: unknown, or learning; this host's machines)",
            m.baseline_age.clone(),
        );
        r.register(
            "frame_to_decision_seconds",
            "Age of the latest frame when its processing ended, sampled once per status answer (this host's machines)",
            m.latency.clone(),
        );
        r.register(
            "web_resident_memory_bytes",
            "This server's resident memory",
            m.rss.clone(),
        );
        r.register(
            "web_cpu_seconds",
            "CPU time this server has used (user + system)",
            m.cpu.clone(),
        );
        r.register(
            "web_uptime_seconds",
            "Seconds since this server started",
            m.uptime.clone(),
        );
        r.register(
            "web_event_streams",
            "Server-Sent Events streams open",
            m.clients.clone(),
        );
        r.register(
            "web_trend_buckets",
            "Trend buckets held over all machines",
            m.buckets.clone(),
        );
        Metrics { registry: r, ..m }
    }
}

impl Metrics {
    /// A machine's state (and whether its detector answers and it is reachable).
    pub fn state(&self, k: &MachineKey, s: State, detector: bool, reachable: bool) {
        self.state_only(k, s);
        let l = labels(k);
        self.detector_up
            .get_or_create(&l)
            .set(f64::from(u8::from(detector)));
        self.reachable(k, reachable);
    }

    /// The state series alone.
    pub fn state_only(&self, k: &MachineKey, s: State) {
        for x in STATES {
            let l = StateLabels {
                site: k.site.clone(),
                host: k.host.clone(),
                machine: k.machine.clone(),
                state: x.as_str().into(),
            };
            self.state
                .get_or_create(&l)
                .set(f64::from(u8::from(x == s)));
        }
    }

    pub fn reachable(&self, k: &MachineKey, up: bool) {
        self.reachable
            .get_or_create(&labels(k))
            .set(f64::from(u8::from(up)));
    }

    /// One trend record's statistics.
    pub fn trend(&self, k: &MachineKey, r: &TrendJson) {
        let l = labels(k);
        self.revolutions.get_or_create(&l).inc();
        self.speed.get_or_create(&l).set(r.speed_rpm);
        self.depth
            .get_or_create(&l)
            .set(r.estimated_depth_mm.unwrap_or(f64::NAN));
        for (name, v) in [
            ("sequential", r.sequential),
            ("z_matched_fast", r.z_matched_fast),
            ("z_matched_slow", r.z_matched_slow),
            ("z_fast", r.z_fast),
            ("z_slow", r.z_slow),
            ("residual_rms", r.residual_rms),
            ("residual_kurtosis", r.residual_kurtosis),
        ] {
            let sl = StatisticLabels {
                site: k.site.clone(),
                host: k.host.clone(),
                machine: k.machine.clone(),
                statistic: name.into(),
            };
            self.statistic.get_or_create(&sl).set(v);
        }
    }

    /// A local detector's status answer: its counters, when its baseline was learnt and
    /// the latest frame-to-decision age.
    pub fn detector(&self, k: &MachineKey, d: &DetectorFigures) {
        let DetectorFigures {
            frames_processed,
            frames_lost,
            baseline_ready,
            baseline_learnt_unix_s,
            frame_to_decision_us,
        } = *d;
        let l = labels(k);
        let now = gearwatch_fleet::records::unix_ns() as f64 * 1e-9;
        self.baseline_age
            .get_or_create(&l)
            .set(baseline_learnt_unix_s.map_or(f64::NAN, |t| (now - t).max(0.0)));
        self.frames_processed
            .get_or_create(&l)
            .set(frames_processed as f64);
        self.frames_lost.get_or_create(&l).set(frames_lost as f64);
        self.baseline_ready
            .get_or_create(&l)
            .set(f64::from(u8::from(baseline_ready)));
        if frame_to_decision_us.is_finite() {
            self.latency
                .get_or_create(&l)
                .observe(frame_to_decision_us * 1e-6);
        }
    }

    /// The text exposition (`/metrics`), with the process figures read now.
    pub fn encode(&self, clients: usize, buckets: usize) -> String {
        let (rss, cpu) = process_figures();
        self.rss.set(rss);
        self.cpu.set(cpu);
        self.uptime.set(self.started.elapsed().as_secs_f64());
        self.clients.set(clients as f64);
        self.buckets.set(buckets as f64);
        let mut out = String::new();
        if prometheus_client::encoding::text::encode(&mut out, &self.registry).is_err() {
            out.push_str("# encoding failed\n");
        }
        out
    }
}

/// This process's resident memory (bytes) and CPU time (s), from /proc.
pub fn process_figures() -> (f64, f64) {
    let me = std::process::id();
    let rss = gearwatch_daemon::process::rss_kib(me).map_or(f64::NAN, |k| k as f64 * 1024.0);
    (
        rss,
        gearwatch_daemon::process::cpu_seconds(me).unwrap_or(f64::NAN),
    )
}
