//! The simulated machine and its control logic, without ports: the state in force,
//! requests checked and turned into changes, changes prepared on a [`Worker`] and
//! switched in at a frame boundary, SIGHUP reloads, and the frames themselves. Tested
//! in-process (`tests.rs`), no iceoryx2 needed.

use super::settings::SimSettings;
use crate::worker::{Worker, WorkerError, take_finished};
use crate::{DaemonError, error_chain};
use gearwatch_config::{Config, Which};
use gearwatch_ipc::control::{ControlReply, ControlRequest, kind};
use gearwatch_ipc::{
    FLAG_ANGLES_FROM_KEY_PHASORS, FLAG_ONE_KEY_PHASOR, FORMAT_VERSION, FrameHeader,
};
use gearwatch_model::gear::{CrackSpec, MeshStiffness};
use gearwatch_model::rotor::limits::check_operating;
use gearwatch_model::rotor::sim::{Block, SimOptions, Simulator, check_snr, noise_sigma_for_snr};
use gearwatch_model::rotor::{Gearbox, SimError};
use gearwatch_model::signal::key_phasor::KeyPhasor;
use std::collections::VecDeque;
use std::sync::Arc;
use std::time::Instant;

/// The simulated machine's state in force (what status replies report).
#[derive(Debug, Clone, PartialEq)]
pub struct MachineState {
    pub crack: Option<CrackSpec>,
    /// +1 per crack change (0 = healthy at start).
    pub crack_id: u64,
    /// Sample from which the crack state applies.
    pub since: u64,
    /// Noise SNR (dB), `None` = no noise.
    pub snr: Option<f64>,
    pub speed_rpm: f64,
    pub load_nm: f64,
}

/// A change of the simulated machine, as requested.
#[derive(Debug, Clone, PartialEq)]
pub enum Change {
    Crack(Option<CrackSpec>),
    Operating { speed: f64, load: f64 },
    Noise(Option<f64>),
}

/// A change made ready off the publishing thread.
#[derive(Debug)]
pub struct Prepared {
    pub change: Change,
    /// The stiffness table of a crack change.
    pub table: Option<MeshStiffness>,
    /// New noise σ per channel (`Some(None)` = noise off), when the change needs one.
    pub sigma: Option<Option<Vec<f64>>>,
}

/// What became of a control request.
#[derive(Debug)]
pub enum Requested {
    /// Answered at once (a status query, or a rejection: nothing changed).
    Reply(Box<ControlReply>),
    /// A change is being prepared; its reply comes from [`SimCore::poll`].
    Started,
}

/// The machine and its control logic, without ports.
pub struct SimCore {
    pub(super) settings: SimSettings,
    cfg: Config,
    gearbox: Gearbox,
    opts: SimOptions,
    pub(super) sim: Simulator,
    state: MachineState,
    /// The change being prepared, and whether a requester waits for its reply.
    worker: Option<Worker<Prepared, SimError>>,
    requested: bool,
    /// Changes from a reload, prepared one after the other.
    queued: VecDeque<Change>,
    block: Block,
    /// The key phasors' samples of the latest frame (driving, driven), with
    /// `settings.key_phasors`.
    keys: [Vec<f32>; 2],
    seq: u64,
    start: Instant,
    face_width: f64,
}

/// The two shafts' key phasors of `--key-phasors` (driving, driven): keys at 0.3 and
/// 5.1 rad of each shaft, 5 V, a 0.05 rad edge.
const KEYS: [KeyPhasor; 2] = [KeyPhasor::at(0.3), KeyPhasor::at(5.1)];

impl SimCore {
    /// Loads the config, builds and settles the model, sets the noise.
    pub fn new(settings: SimSettings) -> Result<Self, DaemonError> {
        if !(1..=65536).contains(&settings.frame_samples) {
            return Err(DaemonError::Invalid(format!(
                "--frame-samples {}: must be 1..=65536",
                settings.frame_samples
            )));
        }
        if let Some(snr) = settings.noise_snr_db
            && check_snr(snr).is_err()
        {
            let (lo, hi) = gearwatch_model::rotor::sim::SNR_RANGE_DB;
            return Err(DaemonError::Invalid(format!(
                "--noise-snr-db {snr}: must lie in {lo}..={hi} dB"
            )));
        }
        let cfg = Config::load(settings.config.as_deref())?;
        let gearbox = cfg.gearbox();
        let mut opts = SimOptions::nominal(&gearbox);
        opts.plant = !settings.ideal;
        opts.seed = settings.seed;
        let mut sim = Simulator::new(&gearbox, &opts)?;
        let snr = (!settings.no_noise)
            .then(|| settings.noise_snr_db.unwrap_or(cfg.simulation.noise_snr_db));
        if let Some(snr) = snr {
            let sigma = noise_sigma_for_snr(&gearbox, &opts, snr, 0.5)?;
            sim.set_noise(Some(&sigma), settings.seed)?;
        }
        let state = MachineState {
            crack: None,
            crack_id: 0,
            since: 0,
            snr,
            speed_rpm: opts.speed_rpm,
            load_nm: opts.load_nm,
        };
        Ok(Self {
            face_width: cfg.gear_geometry(Which::Driven).face_width,
            settings,
            cfg,
            gearbox,
            opts,
            sim,
            state,
            worker: None,
            requested: false,
            queued: VecDeque::new(),
            block: Block::default(),
            keys: [Vec::new(), Vec::new()],
            seq: 0,
            start: Instant::now(),
        })
    }

    /// The state in force.
    pub fn state(&self) -> &MachineState {
        &self.state
    }

    /// The configuration in force.
    pub fn config(&self) -> &Config {
        &self.cfg
    }

    /// The simulator.
    pub fn simulator(&self) -> &Simulator {
        &self.sim
    }

    /// Frames produced so far.
    pub fn frames(&self) -> u64 {
        self.seq
    }

    /// True while a change is being prepared.
    pub fn busy(&self) -> bool {
        self.worker.is_some()
    }

    /// Takes one control request: a status query or a rejection is answered at once;
    /// a valid change starts its preparation.
    pub fn request(&mut self, r: &ControlRequest) -> Requested {
        if r.kind == kind::STATUS {
            let mut reply = self.status();
            reply.ok = 1;
            return Requested::Reply(Box::new(reply));
        }
        let refused = |core: &Self, msg: &str| {
            let mut reply = core.status();
            reply.set_error(msg);
            Requested::Reply(Box::new(reply))
        };
        let change = match self.check(r) {
            Ok(c) => c,
            Err(e) => return refused(self, &e),
        };
        if self.busy() {
            return refused(self, "busy: a change is still being prepared; retry");
        }
        match self.start_preparing(change) {
            Ok(()) => {
                self.requested = true;
                Requested::Started
            }
            Err(e) => refused(self, &format!("cannot start preparing the change: {e}")),
        }
    }

    /// Checks a request and turns it into a change; the error names the field.
    pub fn check(&self, r: &ControlRequest) -> Result<Change, String> {
        match r.kind {
            kind::SET_CRACK => {
                let c = r.crack();
                c.validate(&self.sim.pair().gear)
                    .map_err(|e| e.to_string())?;
                Ok(Change::Crack(Some(c)))
            }
            kind::CLEAR_CRACK => Ok(Change::Crack(None)),
            kind::SET_SPEED | kind::SET_LOAD => {
                let (speed, load) = self.sim.nominal_operating();
                let (speed, load) = if r.kind == kind::SET_SPEED {
                    (r.value, load)
                } else {
                    (speed, r.value)
                };
                check_operating(speed, load).map_err(|e| e.to_string())?;
                Ok(Change::Operating { speed, load })
            }
            kind::SET_NOISE if r.value.is_nan() => Ok(Change::Noise(None)),
            kind::SET_NOISE => {
                check_snr(r.value).map_err(|e| format!("{e} (NaN = no noise)"))?;
                Ok(Change::Noise(Some(r.value)))
            }
            k => Err(format!(
                "kind = {k}: unknown request (0 status, 1 set crack, 2 clear crack, 3 set speed, 4 set load, 5 set noise)"
            )),
        }
    }

    /// Starts preparing `change` on a worker: a stiffness table for a crack, the noise
    /// σ for an SNR at the (new) operating point.
    fn start_preparing(&mut self, change: Change) -> Result<(), std::io::Error> {
        let (pair, slices) = (Arc::clone(self.sim.pair()), self.sim.slices());
        let (gb, mut o) = (self.gearbox.clone(), self.opts.clone());
        (o.speed_rpm, o.load_nm) = (self.state.speed_rpm, self.state.load_nm);
        let snr = self.state.snr;
        tracing::info!(change = ?change, "preparing");
        let worker = Worker::spawn("sim-prepare", move || {
            let sigma_at = |o: &SimOptions, snr: Option<f64>| {
                snr.map(|s| noise_sigma_for_snr(&gb, o, s, 0.5)).transpose()
            };
            let (table, sigma) = match &change {
                Change::Crack(c) => (Some(MeshStiffness::build(&pair, c.as_ref(), slices)?), None),
                Change::Operating { speed, load } => {
                    (o.speed_rpm, o.load_nm) = (*speed, *load);
                    (None, snr.map(|_| sigma_at(&o, snr)).transpose()?)
                }
                Change::Noise(n) => (None, Some(sigma_at(&o, *n)?)),
            };
            Ok(Prepared {
                change,
                table,
                sigma,
            })
        })?;
        self.worker = Some(worker);
        Ok(())
    }

    /// At a frame boundary: switches in a prepared change (the reply for its requester,
    /// if one waits) and starts the next queued one.
    pub fn poll(&mut self) -> Option<ControlReply> {
        let mut answer = None;
        if let Some(result) = take_finished(&mut self.worker) {
            let at = self.seq * self.settings.frame_samples as u64;
            let mut reply = ControlReply::default();
            match self.finish(result, at) {
                Ok(()) => {
                    reply.ok = 1;
                }
                Err(e) => {
                    tracing::error!("change not applied: {e}");
                    reply.set_error(&e);
                }
            }
            self.fill_status(&mut reply);
            if reply.ok == 1 {
                reply.applies_from_sample = at;
            }
            if std::mem::take(&mut self.requested) {
                answer = Some(reply);
            }
        }
        if !self.busy()
            && let Some(c) = self.queued.pop_front()
            && let Err(e) = self.start_preparing(c)
        {
            tracing::error!("cannot start preparing a reloaded change: {e}");
        }
        answer
    }

    /// Applies a finished preparation at sample `at`. A failed or panicked worker, or a
    /// change the simulator refuses, leaves the machine as it was.
    pub fn finish(
        &mut self,
        result: Result<Prepared, WorkerError<SimError>>,
        at: u64,
    ) -> Result<(), String> {
        let p = result.map_err(|e| format!("preparing the change failed: {}", error_chain(&e)))?;
        // Check what can fail before changing anything.
        if let Change::Operating { speed, load } = p.change {
            check_operating(speed, load).map_err(|e| e.to_string())?;
        }
        let table = match (&p.change, p.table) {
            (Change::Crack(_), Some(t)) => Some(t),
            (Change::Crack(_), None) => return Err("prepared crack change has no table".into()),
            _ => None,
        };
        if let Some(Some(s)) = &p.sigma
            && let Some(bad) = s.iter().find(|v| !(v.is_finite() && **v >= 0.0))
        {
            return Err(format!(
                "prepared noise sigma {bad} m/s² is not a finite number >= 0"
            ));
        }
        match p.change {
            Change::Crack(c) => {
                if let Some(t) = table {
                    self.sim.set_table(Arc::new(t));
                }
                self.state.crack = c;
                self.state.crack_id += 1;
                self.state.since = at;
                tracing::info!(crack_depth_mm = ?c.map(|c| c.depth * 1e3), state_id = self.state.crack_id, from_sample = at, "crack state changed");
            }
            Change::Operating { speed, load } => {
                self.sim.retarget(speed, load).map_err(|e| e.to_string())?;
                (self.state.speed_rpm, self.state.load_nm) = (speed, load);
                tracing::info!(
                    speed_rpm = speed,
                    load_nm = load,
                    from_sample = at,
                    "operating point changed"
                );
            }
            Change::Noise(n) => {
                self.state.snr = n;
                tracing::info!(noise_snr_db = ?n, from_sample = at, "noise changed");
            }
        }
        if let Some(sigma) = p.sigma {
            // cannot fail: every σ was checked finite and >= 0 above.
            self.sim
                .set_noise(sigma.as_deref(), self.settings.seed ^ at)
                .map_err(|e| e.to_string())?;
        }
        Ok(())
    }

    /// SIGHUP: reloads the config file. A file that does not load (or names values the
    /// simulator refuses) changes nothing; otherwise the runtime-changeable values that
    /// differ are queued as changes (returned), and other changed sections are logged as
    /// needing a restart.
    pub fn reload(&mut self) -> Result<Vec<Change>, DaemonError> {
        let new = Config::load(self.settings.config.as_deref())?;
        let changes = self.changes_from(&new);
        for c in &changes {
            if let Change::Operating { speed, load } = c {
                check_operating(*speed, *load)?;
            }
        }
        let mut rest_old = self.cfg.clone();
        rest_old.operating = new.operating.clone();
        rest_old.simulation.noise_snr_db = new.simulation.noise_snr_db;
        rest_old.detector = new.detector.clone();
        if rest_old != new {
            tracing::warn!(
                "SIGHUP: other changed values (model, plant, machine) need a restart; not applied"
            );
        }
        if changes.is_empty() {
            tracing::info!("SIGHUP: no runtime-changeable value changed");
        }
        self.queued.extend(changes.iter().cloned());
        self.cfg = new;
        Ok(changes)
    }

    /// The runtime-changeable values of `new` that differ from the old config and from
    /// the state in force.
    fn changes_from(&self, new: &Config) -> Vec<Change> {
        let (old, s) = (&self.cfg, &self.state);
        let mut out = Vec::new();
        let (speed, load) = (new.operating.speed_rpm, new.operating.load_torque_nm);
        if (speed, load) != (old.operating.speed_rpm, old.operating.load_torque_nm)
            && (speed, load) != (s.speed_rpm, s.load_nm)
        {
            tracing::info!(
                "SIGHUP: operating point {} rpm, {} N·m -> {speed} rpm, {load} N·m",
                s.speed_rpm,
                s.load_nm
            );
            out.push(Change::Operating { speed, load });
        }
        let snr = new.simulation.noise_snr_db;
        let from_flags = self.settings.no_noise || self.settings.noise_snr_db.is_some();
        if !from_flags && snr != old.simulation.noise_snr_db {
            tracing::info!("SIGHUP: noise {:?} dB -> {snr} dB", s.snr);
            out.push(Change::Noise(Some(snr)));
        }
        out
    }

    /// Runs the model for one frame; returns its header (send time unstamped) and block.
    pub fn next_frame(&mut self) -> (FrameHeader, &Block, &[Vec<f32>]) {
        let n = self.settings.frame_samples;
        self.sim.run(n, &mut self.block);
        let fs = self.sim.sample_rate();
        let (speed, load) = self
            .sim
            .operating_at(self.block.time[0] + 0.5 * n as f64 / fs);
        let mut header = FrameHeader {
            version: FORMAT_VERSION,
            channels: self.sim.channels() as u32,
            samples: n as u32,
            measurement_channel: self.sim.measurement as u32,
            sequence: self.seq,
            first_sample: self.seq * n as u64,
            sample_rate_hz: fs,
            send_time_ns: 0,
            speed_rpm: speed,
            load_nm: load,
            angle_driving_rad: self.block.angle[0][0],
            angle_driven_rad: self.block.angle[1][0],
            crack_state_id: self.state.crack_id,
            crack_since_sample: self.state.since,
            ..Default::default()
        };
        self.seq += 1;
        if !self.settings.key_phasors {
            return (header, &self.block, &[]);
        }
        let nch = header.channels;
        for (k, (key, angle)) in self.keys.iter_mut().zip(&self.block.angle).enumerate() {
            key.clear();
            key.extend(angle.iter().map(|a| KEYS[k].volts_at(*a) as f32));
        }
        header.channels = nch + 2;
        header.flags = FLAG_ANGLES_FROM_KEY_PHASORS;
        header.tach_channel_driving = nch;
        header.tach_channel_driven = nch + 1;
        header.tach_threshold = KEYS[0].threshold();
        header.tach_angle_driving_rad = KEYS[0].crossing_rad();
        header.tach_angle_driven_rad = KEYS[1].crossing_rad();
        // Not measured: the detector must take the angles from the keys.
        (header.angle_driving_rad, header.angle_driven_rad) = (f64::NAN, f64::NAN);
        if self.settings.one_key_phasor {
            // The driven shaft's key alone, in the one channel after the model's.
            header.channels = nch + 1;
            header.flags |= FLAG_ONE_KEY_PHASOR;
            header.tach_channel_driving = 0;
            header.tach_channel_driven = nch;
            header.tach_angle_driving_rad = 0.0;
            return (header, &self.block, &self.keys[1..]);
        }
        (header, &self.block, &self.keys)
    }

    /// Channels of a frame's payload: the model's, and the two key phasors with
    /// `--key-phasors`.
    pub fn payload_channels(&self) -> usize {
        self.sim.channels()
            + match (self.settings.key_phasors, self.settings.one_key_phasor) {
                (false, _) => 0,
                (true, true) => 1,
                (true, false) => 2,
            }
    }

    /// A status reply (`ok` left 0: the caller decides).
    pub fn status(&self) -> ControlReply {
        let mut r = ControlReply::default();
        self.fill_status(&mut r);
        r
    }

    fn fill_status(&self, r: &mut ControlReply) {
        let (s, sim) = (&self.state, &self.sim);
        r.set_crack(s.crack.as_ref(), self.face_width);
        let (speed, load) = sim.operating_at(sim.time());
        r.speed_rpm = speed;
        r.load_nm = load;
        r.noise_snr_db = s.snr.unwrap_or(f64::NAN);
        r.frames_published = self.seq;
        r.uptime_s = self.start.elapsed().as_secs_f64();
        r.pace_achieved = self.simulated_s() / r.uptime_s.max(1e-9);
        r.crack_state_id = s.crack_id;
        r.applies_from_sample = s.since;
        r.sample_rate_hz = sim.sample_rate();
        r.samples_per_frame = self.settings.frame_samples as u64;
    }

    /// Simulated seconds published.
    pub fn simulated_s(&self) -> f64 {
        self.seq as f64 * self.settings.frame_samples as f64 / self.sim.sample_rate()
    }
}
