//! The detector offline: the in-process simulator (plant deviations, noise) feeding the
//! same [`Monitor`] the daemon uses, frame by frame, at full speed. This is how
//! `gearctl evaluate` measures detection delay, depth estimates and false alarms.
//!
//! A crack case: learn the baseline once on the healthy plant, then for each case start
//! the plant afresh with the learnt baseline loaded, run healthy until the onset, switch
//! to the cracked stiffness table, and run on. Alarms before the onset are false alarms.

use super::baseline::{Baseline, Template};
use super::baselines::serves;
use super::monitor::Monitor;
use super::predicted::prediction_for;
use super::reference::Reference;
use super::reference::reference_for;
use super::score::Score;
use super::sequential::{RateReport, revolutions_per_year};
use super::settings::DetectorConfig;
use super::state::FrameIn;
use super::state::{Event, State, StateChange};
use gearwatch_model::gear::{CrackSpec, MeshStiffness};
use gearwatch_model::rotor::Gearbox;
use gearwatch_model::rotor::sim::{Block, SimError, SimOptions, Simulator, noise_sigma_for_snr};
use std::sync::Arc;

/// Samples per frame, as the daemon's default.
pub const FRAME: usize = 1024;

/// One offline run of the plant and the monitor.
#[derive(Debug, Clone, Default)]
pub struct Run {
    /// Simulated seconds in all.
    pub seconds: f64,
    /// Crack switched in at this time (s), if any.
    pub onset_s: Option<f64>,
    pub crack: Option<CrackSpec>,
    pub snr_db: Option<f64>,
    pub seed: u64,
    /// Operating-point steps: (time s, speed rpm, load N·m), in time order.
    pub changes: Vec<(f64, f64, f64)>,
    /// Crack growth after the onset: (time s, crack), in time order; each replaces the
    /// stiffness table from its time on (the report's crack-growth timeline).
    pub growth: Vec<(f64, CrackSpec)>,
    /// Probe banks at these run lengths to a false alarm (revolutions): their crossings
    /// before the onset are counted ([`Outcome::probes`]).
    pub probe_arls: Vec<f64>,
    /// Frames lost on the way, as a stalled reader loses them: (first sequence, count).
    /// The plant runs on; the monitor sees a sequence gap.
    pub lost_frames: Vec<(u64, u64)>,
    /// What the monitor does at an operating point the given baseline does not serve.
    pub unseen: Unseen,
}

/// What an offline monitor does at an operating point its baseline does not serve.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Unseen {
    /// Learns a baseline there first (NOT_OK meanwhile).
    #[default]
    Learn,
    /// Judges with the template the model predicts there from the baseline, after a
    /// few cycles' calibration (`crate::predicted`), as the daemon does.
    Predict,
    /// The same calibration without the model: a zero template, so the judged template
    /// is the first cycles' slot means alone (what a model-free judge can do at once).
    CyclesOnly,
}

/// A probe bank's count over a run: crossings in judged revolutions before the onset.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ProbeCount {
    /// The run length to a false alarm its thresholds were solved for.
    pub arl: f64,
    pub alarms: u64,
    pub revolutions: u64,
}

/// What happened.
#[derive(Debug, Clone, Default)]
pub struct Outcome {
    pub changes: Vec<StateChange>,
    /// Driven-gear revolutions from onset to the first ALERT (or DANGER) line.
    pub alert_delay_revolutions: Option<f64>,
    pub danger_delay_revolutions: Option<f64>,
    /// Alarms (ALERT/DANGER raised) before the onset, or in a healthy run.
    pub false_alarms: usize,
    /// Median of the depth estimates over the last 20 judged revolutions (mm).
    pub estimated_depth_mm: Option<f64>,
    pub depth_range_mm: Option<[f64; 2]>,
    /// The cracked tooth's loss of mesh stiffness (%) and its range, of the same
    /// revolution as the depth's median.
    pub stiffness_loss_pct: Option<f64>,
    pub stiffness_loss_range_pct: Option<[f64; 2]>,
    pub simulated_s: f64,
    pub revolutions: u64,
    /// Largest z-scores of the decision statistics ([`Method::statistics`]: for the
    /// model peak power fast, slow, matched filter fast, slow; unused places 0) seen
    /// while judging, before the onset (the null's extremes) and after it (how far the
    /// crack got): how close a missed case came to the setpoint, and how much margin the
    /// null leaves.
    pub peak_z_before: [f64; 5],
    pub peak_z_after: [f64; 5],
    /// The same z of every revolution judged before the onset (or in a healthy run), in
    /// order: the null's sample for an extreme-value fit.
    pub healthy_z: Vec<[f64; 5]>,
    /// The sequential decision's rates (configured, implied), when one decided.
    pub rate: Option<RateReport>,
    /// The crack's mean per-revolution shift of the matched output at its lag (null
    /// σ) from the onset to the end, split-half estimated (`cusum::Sequential`).
    pub shift_sigma: Option<f64>,
    /// Lorden's lower bound on the mean delay at the configured rate for that shift:
    /// ln(ARL) / KL, KL = shift² / (2 · long-run variance factor) per revolution.
    pub bound_revolutions: Option<f64>,
    /// The probes' counts ([`Run::probe_arls`]).
    pub probes: Vec<ProbeCount>,
}

/// What an offline run is made of: the simulated gearbox (its plant deviations
/// included), the detector's settings, and the machine name its records carry.
#[derive(Debug, Clone)]
pub struct Setup {
    pub gearbox: Gearbox,
    pub detector: DetectorConfig,
    pub machine: String,
}

/// Runs the plant through a monitor. `baseline`: a learnt baseline to load (skips
/// learning); `on_frame` sees the monitor, each frame it was given, the simulator's
/// block behind it (every channel, the exact angle of every sample) and the frame's
/// events (live views, recordings of the run).
pub fn run(
    setup: &Setup,
    run: &Run,
    baseline: Option<&Baseline>,
    mut on_frame: impl FnMut(&Monitor, &FrameIn, &Block, &[Event]),
) -> Result<(Outcome, Monitor), SimError> {
    let (gb, dc) = (&setup.gearbox, setup.detector.clone());
    let mut opts = SimOptions::nominal(gb);
    opts.plant = true;
    opts.seed = run.seed;
    if let Some(snr) = run.snr_db {
        opts.noise_sigma = Some(noise_sigma_for_snr(gb, &opts, snr, 0.5)?);
    }
    let mut sim = Simulator::new(gb, &opts)?;
    let cracked = match &run.crack {
        Some(c) => Some(Arc::new(MeshStiffness::build(
            sim.pair(),
            Some(c),
            sim.slices(),
        )?)),
        None => None,
    };
    let mut growth = Vec::with_capacity(run.growth.len());
    for (at, c) in &run.growth {
        growth.push((
            *at,
            Arc::new(MeshStiffness::build(sim.pair(), Some(c), sim.slices())?),
        ));
    }
    let mut growth = growth.into_iter().peekable();
    let fs = sim.sample_rate();
    let ch = sim.measurement;
    let teeth = gb.teeth();
    let method = dc.method;
    let mut mon = Monitor::new(&setup.machine, dc.clone());
    mon.keep_summaries();
    mon.set_probes(&run.probe_arls);
    // Probe counts of judges replaced by a new operating point, and the last seen.
    let mut probes_done = vec![ProbeCount::default(); run.probe_arls.len()];
    let mut probes_seen = probes_done.clone();
    let mut reference: Option<Arc<Reference>> = None;
    let mut out = Outcome::default();
    let mut score = Score::new(fs);
    score.set_onset_s(run.onset_s.filter(|_| run.crack.is_some()));
    let mut block = Block::default();
    let frames = (run.seconds * fs / FRAME as f64).ceil() as u64;
    let mut events = Vec::new();
    let mut estimates: Vec<Estimate> = Vec::new();
    let mut switched = false;
    let mut changes = run.changes.iter().peekable();
    for seq in 0..frames {
        let t = seq as f64 * FRAME as f64 / fs;
        while let Some(&&(at, speed, load)) = changes.peek()
            && t >= at
        {
            changes.next();
            sim.retarget(speed, load)?;
            if let Some(snr) = run.snr_db {
                let mut o = opts.clone();
                (o.speed_rpm, o.load_nm) = (speed, load);
                sim.set_noise(
                    Some(&noise_sigma_for_snr(gb, &o, snr, 0.5)?),
                    run.seed ^ seq,
                )?;
            }
        }
        if let (Some(on), Some(c), false) = (run.onset_s, &cracked, switched)
            && t >= on
        {
            sim.set_table(Arc::clone(c));
            switched = true;
            mon.mark_onset();
        }
        while switched && growth.peek().is_some_and(|g| t >= g.0) {
            if let Some((_, table)) = growth.next() {
                sim.set_table(table);
            }
        }
        sim.run(FRAME, &mut block);
        let (speed, load) = sim.operating_at(block.time[0] + 0.5 * FRAME as f64 / fs);
        let x: Vec<f32> = block.channels[ch].iter().map(|v| *v as f32).collect();
        let f = FrameIn {
            sequence: seq,
            first_sample: seq * FRAME as u64,
            sample_rate_hz: fs,
            speed_rpm: speed,
            load_nm: load,
            angle_driving_rad: block.angle[0][0],
            angle_driven_rad: block.angle[1][0],
            hunting_known: true,
            samples: &x,
        };
        events.clear();
        if run
            .lost_frames
            .iter()
            .any(|&(first, n)| (first..first + n).contains(&seq))
        {
            continue;
        }
        mon.push_frame(&f, t, &mut events);
        mon.drain_summaries(|s| {
            if !switched && s.state != State::NotOk {
                out.healthy_z.push(method.decision_z(&s.indicators));
            }
        });
        if let Some(wanted) = mon.wanted_reference() {
            // At the baseline's own point if it serves this one, as the daemon does
            // (`detect::baselines`).
            let point = match baseline {
                Some(b) if serves(b, wanted.0, wanted.1, b.bins, &dc) => (b.speed_rpm, b.load_nm),
                _ => wanted,
            };
            let r = match &reference {
                Some(r) if (r.speed_rpm, r.load_nm) == point => Arc::clone(r),
                _ => reference_for(gb, &dc, point, ch)?,
            };
            reference = Some(Arc::clone(&r));
            let prediction = match baseline {
                Some(b)
                    if run.unseen != Unseen::Learn
                        && !serves(b, wanted.0, wanted.1, b.bins, &dc)
                        && method.is_model() =>
                {
                    let p = prediction_for(gb, b, point, ch, r.bins)?;
                    match run.unseen {
                        Unseen::CyclesOnly => p.map(|mut p| {
                            p.template = Template::zero(r.hunting_revolutions(), r.bins);
                            p
                        }),
                        _ => p,
                    }
                }
                _ => None,
            };
            match prediction {
                Some(p) => mon.set_reference_predicted(r, p),
                None => mon.set_reference(r, baseline.cloned()),
            };
        }
        let st = mon.status();
        if st.baseline_ready && st.state != State::NotOk {
            let peak = if switched {
                &mut out.peak_z_after
            } else {
                &mut out.peak_z_before
            };
            for (m, z) in peak.iter_mut().zip(method.decision_z(&st.indicators)) {
                if z.is_finite() {
                    *m = m.max(z);
                }
            }
        }
        if switched
            && st.baseline_ready
            && let (Some(q), Some(r)) = (
                st.indicators.estimated_depth_mm,
                st.indicators.depth_range_mm,
            )
        {
            estimates.push((
                q,
                r,
                st.indicators.stiffness_loss_pct,
                st.indicators.stiffness_loss_range_pct,
            ));
        }
        for e in &events {
            if let Event::Change(c) = e {
                score.observe(c, speed / 60.0 * teeth[0] as f64 / teeth[1] as f64);
                out.changes.push((**c).clone());
            }
        }
        if !switched && let Some(seq) = mon.sequential() {
            for ((done, seen), p) in probes_done
                .iter_mut()
                .zip(&mut probes_seen)
                .zip(seq.probes())
            {
                if p.revolutions < seen.revolutions {
                    // A new judge (operating point): bank the old one's counts.
                    done.alarms += seen.alarms;
                    done.revolutions += seen.revolutions;
                }
                *seen = ProbeCount {
                    arl: p.arl,
                    alarms: p.alarms,
                    revolutions: p.revolutions,
                };
            }
        }
        on_frame(&mon, &f, &block, &events);
    }
    out.probes = probes_done
        .iter()
        .zip(&probes_seen)
        .zip(&run.probe_arls)
        .map(|((d, s), &arl)| ProbeCount {
            arl,
            alarms: d.alarms + s.alarms,
            revolutions: d.revolutions + s.revolutions,
        })
        .collect();
    out.rate = mon.rate_report();
    if switched && let Some(seq) = mon.sequential() {
        out.shift_sigma = seq.mean_shift();
        let null = mon.baseline().and_then(|b| b.null);
        if let (Some(m), Some(null), Some(rate)) = (out.shift_sigma, null, out.rate) {
            let speed = mon.status().reference_speed_rpm.unwrap_or(gb.speed_rpm);
            let arl = revolutions_per_year(speed, teeth) / rate.false_alarms_per_year;
            let kl = m * m / (2.0 * null.long_run);
            out.bound_revolutions = (m > 0.0).then(|| arl.ln() / kl);
        }
    }
    let from = estimates.len().saturating_sub(20);
    let tail = &mut estimates[from..];
    if !tail.is_empty() {
        tail.sort_by(|a, b| a.0.total_cmp(&b.0));
        let m = tail[tail.len() / 2];
        out.estimated_depth_mm = Some(m.0);
        out.depth_range_mm = Some(m.1);
        (out.stiffness_loss_pct, out.stiffness_loss_range_pct) = (m.2, m.3);
    }
    out.alert_delay_revolutions = score.alert_delay_revolutions();
    out.danger_delay_revolutions = score.danger_delay_revolutions();
    out.false_alarms = score.false_alarms;
    out.simulated_s = frames as f64 * FRAME as f64 / fs;
    out.revolutions = mon.status().revolutions;
    Ok((out, mon))
}

/// One judged revolution's severity: the depth (mm), its range, the stiffness loss (%), its range.
type Estimate = (f64, [f64; 2], Option<f64>, Option<[f64; 2]>);

/// Simulated seconds a monitor needs from a cold start at the setup's operating point
/// until it judges: both learning stages (the template rounded up to whole hunting
/// cycles) and 10 revolutions to spare. The model-free judges learn for as many
/// revolutions; a TSA judge then fills its slow average as well.
pub fn learning_seconds(setup: &Setup) -> f64 {
    let (gb, dc) = (&setup.gearbox, &setup.detector);
    let [z1, z2] = gb.teeth();
    let f2 = gb.speed_rpm / 60.0 * z1 as f64 / z2 as f64;
    let (mut a, mut b) = (z1, z2);
    while b != 0 {
        (a, b) = (b, a % b);
    }
    let hunting = (z1 / a) as f64;
    // A TSA judge decides once its slow whole-cycle average is full too (up to two
    // hunting cycles past the slow length).
    let fill = if dc.method.is_tsa() {
        dc.slow_average_revolutions as f64 + 2.0 * hunting
    } else {
        0.0
    };
    let revs = (dc.template_revolutions as f64 / hunting).ceil() * hunting
        + dc.stats_revolutions as f64
        + 10.0
        + fill;
    revs / f2
}

/// Learns a model baseline on the healthy plant (the first run of an evaluation with
/// `method = "model"`; the classic judge keeps no baseline to load).
pub fn learn_baseline(setup: &Setup, snr_db: Option<f64>, seed: u64) -> Result<Baseline, SimError> {
    learn_baseline_with(setup, snr_db, seed, None)
}

/// Learns a model baseline with `crack` (if any) present from the first revolution, as
/// a gear already cracked when the detector starts learning (the two-load check's
/// evaluation, `evaluate::cross_load`).
pub fn learn_baseline_with(
    setup: &Setup,
    snr_db: Option<f64>,
    seed: u64,
    crack: Option<CrackSpec>,
) -> Result<Baseline, SimError> {
    // `learning_seconds` is an estimate: the revolutions learning takes besides its two
    // counts depend on the tooth counts (the template waits for every hunting-cycle
    // slot). Short of it, the same run is simulated again, half as long again.
    let mut seconds = learning_seconds(setup);
    for attempt in 0..3 {
        let (_, mon) = run(
            setup,
            &Run {
                seconds,
                onset_s: crack.as_ref().map(|_| 0.0),
                crack,
                snr_db,
                seed,
                ..Run::default()
            },
            None,
            |_, _, _, _| {},
        )?;
        if let Some(b) = mon.baseline() {
            return Ok(b.clone());
        }
        if attempt == 2 {
            let st = mon.status();
            return Err(SimError::Invalid(format!(
                "baseline not complete after {seconds:.1} s ({} revolutions): {}",
                st.revolutions, st.reason
            )));
        }
        seconds *= 1.5;
    }
    unreachable!("the last attempt returns")
}
