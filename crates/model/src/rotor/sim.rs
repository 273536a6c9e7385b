//! The stepping simulator: geared rotor + mesh stiffness table + plant deviations +
//! decimation + noise, producing output samples forever.
//!
//! Time: internal step g is at t = g·dt. The run starts at t = −settle (static deflection,
//! at rest) so that the start-up transient is gone by t = 0, where the first output
//! sample is taken and the pinion angle is 0 (the cracked tooth entering mesh): runs with
//! the same settings line up sample by sample. Output sample k is at t = k / f_out; the
//! decimator's delay (30 output periods) is accounted for by emitting it that much later,
//! stamped with its own time and the shaft angles at that time.
//!
//! Step: R = 1/(dt·f_out) steps per output sample, even, from the speed
//! ([`super::timestep`]) unless fixed by the options or the configuration. A speed change
//! that calls for another R switches at the integrator's next output-grid instant (which
//! is where [`Simulator::run`] always stops): the step counter is renumbered g → g·R'/R,
//! so t = g·dt stays exact, and the decimator resamples its first stage's history.
//!
//! Angles: θ1 is the driving gear's rotation (rad, unwrapped, in its direction of
//! rotation), θ2 = θ1·N1/N2 the driven gear's in its own direction. θ1 = 0 when pinion
//! tooth 0 and driven tooth 0 (the one that carries a crack) enter contact.

use super::eigenbasis::Eigenbasis;
use super::integrator::Integrator;
pub use super::limits::{SNR_RANGE_DB, SimError, check_snr};
use super::limits::{check_operating, noise_source};
use super::linalg::EigenError;
use super::model::RotorModel;
use super::plant::{Plant, ToothDeviations};
use super::reduce::ReducedModel;
use super::spec::Damping;
use super::spec::Gearbox;
use super::step::StepInput;
use crate::gear::{CrackSpec, GearPair, MeshStiffness};
use crate::signal::decimate::Decimator;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use std::sync::Arc;

/// What to simulate.
#[derive(Debug, Clone, PartialEq)]
pub struct SimOptions {
    /// Driving shaft speed (rpm).
    pub speed_rpm: f64,
    /// Load torque on the driving shaft (N·m).
    pub load_nm: f64,
    /// Apply the configured plant deviations.
    pub plant: bool,
    /// Instead of the configured plant: exactly these tooth deviations and nothing else
    /// (ignored when `plant` is set).
    pub tooth_deviations: Option<Arc<ToothDeviations>>,
    /// Crack on the driven gear.
    pub crack: Option<CrackSpec>,
    /// Measurement noise σ per channel (m/s²), or none.
    pub noise_sigma: Option<Vec<f64>>,
    /// Seed of the measurement noise.
    pub seed: u64,
    /// Overrides of `[simulation]`: time step (s) and mode cut-off (Hz, 0 = full model).
    pub time_step: Option<f64>,
    pub mode_cutoff_hz: Option<f64>,
    /// Driving-gear angle at the first output sample (rad); 0 = the cracked tooth
    /// entering mesh. A speed change continues from the angle reached.
    pub start_angle: f64,
}

impl SimOptions {
    /// The gearbox's nominal operating point, ideal gearbox, healthy, no noise.
    pub fn nominal(gb: &Gearbox) -> Self {
        Self {
            speed_rpm: gb.speed_rpm,
            load_nm: gb.load_nm,
            plant: false,
            tooth_deviations: None,
            crack: None,
            noise_sigma: None,
            seed: 1,
            time_step: None,
            mode_cutoff_hz: None,
            start_angle: 0.0,
        }
    }
}

/// Steps whose inputs are computed together, ahead of the integrator.
const INPUT_BATCH: usize = 64;

/// A block of output samples.
#[derive(Debug, Clone, Default)]
pub struct Block {
    /// Sample times (s).
    pub time: Vec<f64>,
    /// Driving and driven gear angles (rad, unwrapped).
    pub angle: [Vec<f64>; 2],
    /// One vector per channel (m/s²).
    pub channels: Vec<Vec<f64>>,
}

impl Block {
    fn clear(&mut self, nch: usize) {
        self.time.clear();
        self.angle[0].clear();
        self.angle[1].clear();
        self.channels.resize(nch, Vec::new());
        self.channels.iter_mut().for_each(Vec::clear);
    }
}

/// The running simulation.
pub struct Simulator {
    pair: Arc<GearPair>,
    table: Arc<MeshStiffness>,
    plant: Option<Plant>,
    integ: Integrator,
    dec: Decimator,
    ratio: i64,
    /// Steps per output sample fixed by the options or the configuration (else chosen
    /// from the speed).
    fixed_ratio: Option<i64>,
    f_out: f64,
    /// Mesh teeth of the driving gear (mesh frequency = teeth·speed).
    mesh_teeth: f64,
    /// Harmonics of the healthy stiffness variation, for the step rule.
    harmonics: Vec<faer::c64>,
    /// Output index completed by the last step, not yet collected.
    ready: Option<i64>,
    delay: i64,
    step: i64,
    dt: f64,
    /// 1/(2·dt), for the central difference of e12.
    inv_2dt: f64,
    omega: f64,
    /// Half the pinion rotation of one step, Ω·dt/2: the stiffness is averaged over it.
    half_window: f64,
    teeth: [u32; 2],
    acc: Vec<f64>,
    out: Vec<f64>,
    /// Raw step inputs (ė12 left 0) of steps r0, r0 + 1, … with the fluctuation phasors
    /// each used, computed [`INPUT_BATCH`] at a time ahead of the integrator: they do not
    /// depend on its state, and in a loop of their own the CPU overlaps one step's lookup
    /// latency with the next's. Always holds the current step − 1 to + 1 (ė12 is a central
    /// difference, second order like the integrator).
    inputs: Vec<(StepInput, [[f64; 2]; 2])>,
    r0: i64,
    noise: Option<(ChaCha8Rng, Vec<Normal<f64>>)>,
    /// Channel names, in output order.
    pub channel_names: Vec<String>,
    /// Index of the configured measurement channel.
    pub measurement: usize,
    /// Highest frequency kept by the modal reduction (Hz).
    pub highest_mode_hz: f64,
    /// Generalized coordinates integrated per step.
    pub states: usize,
    slices: usize,
    load_nm: f64,
    theta0: f64,
    red: ReducedModel,
    load_scale: f64,
    base_load: f64,
    /// (from time, θ0, ω) of the operating points the delayed output still needs.
    segments: Vec<(f64, f64, f64)>,
    /// Rotation per step of the speed and load fluctuation phasors.
    osc_step: [[f64; 2]; 2],
}

impl Simulator {
    /// Builds the model and settles it (static start at t = −settle, integrated to 0).
    pub fn new(gb: &Gearbox, opts: &SimOptions) -> Result<Self, SimError> {
        let mut sim = Self::prepare(gb, opts)?;
        sim.settle();
        Ok(sim)
    }

    /// Builds without settling (the caller runs [`Simulator::settle`], e.g. to time it).
    pub fn prepare(gb: &Gearbox, opts: &SimOptions) -> Result<Self, SimError> {
        check_operating(opts.speed_rpm, opts.load_nm)?;
        let [g1, g2] = &gb.gears;
        let pair = Arc::new(GearPair::with_grid(
            g1,
            g2,
            gb.stiffness.method,
            gb.stiffness.contact_grid_nodes,
        )?);
        let slices = gb.stiffness.width_slices;
        let healthy = MeshStiffness::build(&pair, None, slices)?;
        let k_mean = healthy.healthy_mean();
        let table = Arc::new(match &opts.crack {
            Some(c) => MeshStiffness::build(&pair, Some(c), slices)?,
            None => healthy.clone(),
        });
        // The model's load vector is built for a base torque; a load change scales it.
        let base_load = if opts.load_nm > 0.0 {
            opts.load_nm
        } else {
            1.0
        };
        let plant = if opts.plant {
            Some(Plant::new(
                &gb.plant,
                gb.teeth(),
                gb.bearings(),
                opts.load_nm,
            ))
        } else {
            opts.tooth_deviations
                .as_ref()
                .map(|d| Plant::from_teeth(d, gb.teeth(), gb.bearings()))
        };
        let model = RotorModel::new(gb, base_load, plant.as_ref().map(|p| &p.bearing_scale));
        let damp: Damping = gb.damping;
        let cutoff = opts.mode_cutoff_hz.unwrap_or(gb.simulation.mode_cutoff);
        let red = ReducedModel::new(&model, k_mean, (cutoff > 0.0).then_some(cutoff), damp)?;
        let omega = opts.speed_rpm * std::f64::consts::TAU / 60.0;
        let f_out = gb.simulation.output_rate;
        let mesh_teeth = f64::from(g1.teeth);
        let fixed = opts.time_step.unwrap_or(gb.simulation.time_step);
        let fixed_ratio = if fixed > 0.0 {
            let ratio_f = 1.0 / (fixed * f_out);
            if !ratio_f.is_finite() || (ratio_f - ratio_f.round()).abs() > 1e-6 || ratio_f < 2.0 {
                return Err(SimError::Invalid(format!(
                    "time step {fixed} s does not divide the output period 1/{f_out} s"
                )));
            }
            Some(ratio_f.round() as i64)
        } else {
            None
        };
        // The stiffness variation's harmonics, for the step rule (speed-independent).
        let harmonics = super::timestep::stiffness_harmonics(&healthy_period(&healthy));
        // One eigenbasis per operating point, for the step rule and the step.
        let basis = Eigenbasis::new(&red, omega);
        let ratio = match fixed_ratio {
            Some(r) => r,
            None => step_rule(&red, &basis, omega, mesh_teeth, f_out, &harmonics),
        };
        // Exactly 1/(ratio·f_out): a config value rounded to a few digits (1/130 000 s)
        // must not make the output clock drift.
        let dt = 1.0 / (ratio as f64 * f_out);
        let integ = Integrator::from_basis(&red, basis, omega, dt)?;
        let highest_mode_hz = red.highest_hz;
        let nch = model.channels.len();
        let dec = Decimator::new(ratio as usize, nch).map_err(SimError::Invalid)?;
        let delay = dec.delay_steps();
        let noise = match &opts.noise_sigma {
            Some(s) => Some(noise_source(s, nch, opts.seed)?),
            None => None,
        };
        let names: Vec<String> = model.channels.iter().map(|c| c.name.clone()).collect();
        let measurement = names
            .iter()
            .position(|n| *n == gb.simulation.measurement_channel)
            .ok_or_else(|| {
                SimError::Invalid(format!(
                    "measurement channel {:?}: not a channel; the channels are {}",
                    gb.simulation.measurement_channel,
                    names.join(", ")
                ))
            })?;
        let settle_steps = (gb.simulation.settle / dt).round() as i64 + delay;
        let mut sim = Self {
            pair,
            table,
            plant,
            states: integ.states(),
            integ,
            dec,
            ratio,
            fixed_ratio,
            f_out,
            mesh_teeth,
            harmonics,
            ready: None,
            delay,
            step: -settle_steps,
            dt,
            inv_2dt: 0.5 / dt,
            omega,
            half_window: 0.5 * omega * dt,
            teeth: [g1.teeth, g2.teeth],
            acc: vec![0.0; nch],
            out: vec![0.0; nch],
            inputs: Vec::with_capacity(2 * INPUT_BATCH + 4),
            r0: 0,
            noise,
            channel_names: names,
            measurement,
            highest_mode_hz,
            slices,
            load_nm: opts.load_nm,
            theta0: opts.start_angle,
            red,
            load_scale: opts.load_nm / base_load,
            base_load,
            segments: vec![(f64::NEG_INFINITY, opts.start_angle, omega)],
            osc_step: [[1.0, 0.0]; 2],
        };
        let [ws, wl] = sim.plant.as_ref().map_or([0.0; 2], Plant::fluctuation_w);
        sim.osc_step = [
            [(ws * dt).cos(), (ws * dt).sin()],
            [(wl * dt).cos(), (wl * dt).sin()],
        ];
        sim.refresh_inputs();
        let start = sim.current_input();
        sim.integ.start_static(StepInput {
            e_dot: 0.0,
            ..start
        });
        Ok(sim)
    }

    /// Recomputes the current and the next step's inputs (after a change of operating
    /// point), keeping the previous step's (ė12 at the change takes the old e12 as its
    /// past; at the start there is none, and the current one stands in).
    fn refresh_inputs(&mut self) {
        let g = self.step;
        let t = g as f64 * self.dt;
        let now = self.phasors_at(t);
        let cur = (self.input_with(g, now[0][0], now[1][1]), now);
        let prev = self.entry(g - 1).unwrap_or(cur);
        let next_ph = self.phasors_at(t + self.dt);
        let next = (
            self.input_with(g + 1, next_ph[0][0], next_ph[1][1]),
            next_ph,
        );
        self.inputs.clear();
        self.inputs.extend([prev, cur, next]);
        self.r0 = g - 1;
    }

    /// The stored raw input of step `g`, if held.
    fn entry(&self, g: i64) -> Option<(StepInput, [[f64; 2]; 2])> {
        let i = usize::try_from(g - self.r0).ok()?;
        self.inputs.get(i).copied()
    }

    /// Appends the raw inputs of the next [`INPUT_BATCH`] steps (phasors rotated by one
    /// step each, re-anchored exactly every 4096 steps), first dropping those more than
    /// one step behind `self.step`.
    fn extend_inputs(&mut self) {
        let keep_from = (self.step - 1 - self.r0).max(0) as usize;
        if keep_from > 0 {
            self.inputs.drain(..keep_from.min(self.inputs.len()));
            self.r0 += keep_from as i64;
        }
        // cannot fail: `refresh_inputs` leaves three entries and nothing empties the
        // buffer; the fallback only avoids a panic path.
        let (_, mut osc) = self
            .inputs
            .last()
            .copied()
            .unwrap_or((StepInput::default(), [[1.0, 0.0]; 2]));
        let first = self.r0 + self.inputs.len() as i64;
        for h in first..first + INPUT_BATCH as i64 {
            if h % 4096 == 0 {
                osc = self.phasors_at(h as f64 * self.dt);
            } else {
                for (o, r) in osc.iter_mut().zip(&self.osc_step) {
                    *o = [o[0] * r[0] - o[1] * r[1], o[1] * r[0] + o[0] * r[1]];
                }
            }
            let input = self.input_with(h, osc[0][0], osc[1][1]);
            self.inputs.push((input, osc));
        }
    }

    /// The current step's input, with ė12 by central difference.
    #[inline]
    fn current_input(&self) -> StepInput {
        let i = (self.step - self.r0) as usize;
        let (prev, cur, next) = (self.inputs[i - 1].0, self.inputs[i].0, self.inputs[i + 1].0);
        StepInput {
            e_dot: (next.e - prev.e) * self.inv_2dt,
            ..cur
        }
    }

    /// [cos, sin] of the speed and load fluctuation phases at time `t` (libm; the
    /// stepping loop rotates them instead and re-anchors here).
    fn phasors_at(&self, t: f64) -> [[f64; 2]; 2] {
        let [ws, wl] = self.plant.as_ref().map_or([0.0; 2], Plant::fluctuation_w);
        [
            [(ws * t).cos(), (ws * t).sin()],
            [(wl * t).cos(), (wl * t).sin()],
        ]
    }

    /// The step input at step `g` (ė12 left 0: the stepping loop fills it) given
    /// cos(ω_speed·t) and sin(ω_load·t) of the plant's slow fluctuations (the stepping
    /// loop keeps those by rotation, not libm calls).
    #[inline]
    fn input_with(&self, g: i64, cos_speed: f64, sin_load: f64) -> StepInput {
        let t = g as f64 * self.dt;
        match &self.plant {
            Some(p) => {
                let th = self.theta0 + p.angle_with(self.omega, t, cos_speed);
                let (e, k) = p.transmission_error(&self.table, th, self.half_window);
                StepInput {
                    k,
                    e,
                    e_dot: 0.0,
                    load: self.load_scale * (1.0 + p.load_with(sin_load)) - 1.0,
                }
            }
            None => StepInput {
                k: self
                    .table
                    .at_window(self.theta0 + self.omega * t, self.half_window),
                e: 0.0,
                e_dot: 0.0,
                load: self.load_scale - 1.0,
            },
        }
    }

    /// Integrates up to the first output sample (t = 0).
    pub fn settle(&mut self) {
        while self.step < self.delay {
            self.advance();
        }
    }

    /// Seconds simulated per internal step.
    pub fn time_step(&self) -> f64 {
        self.dt
    }

    /// Output sample rate (Hz).
    pub fn sample_rate(&self) -> f64 {
        self.f_out
    }

    /// The builds the integrator's step and the decimator run (calibrated, or forced by
    /// `GEARWATCH_KERNEL`): logged by the simulator daemon, printed by the benches.
    pub fn kernels(&self) -> [crate::simd::Kernel; 2] {
        [self.integ.kernel(), self.dec.kernel()]
    }

    /// Current simulation time of the integrator (s).
    pub fn time(&self) -> f64 {
        self.step as f64 * self.dt
    }

    /// Number of channels.
    pub fn channels(&self) -> usize {
        self.acc.len()
    }

    /// The gear pair (for building new stiffness tables off the stepping thread).
    pub fn pair(&self) -> &Arc<GearPair> {
        &self.pair
    }

    /// Width slices used for new tables.
    pub fn slices(&self) -> usize {
        self.slices
    }

    /// Speed (rpm) and load (N·m) at time `t` as a tachometer and a torque meter would
    /// report them (nominal, or with the plant's slow fluctuation).
    pub fn operating_at(&self, t: f64) -> (f64, f64) {
        let rpm = self.omega * 60.0 / std::f64::consts::TAU;
        match &self.plant {
            Some(p) => (rpm * p.speed_factor(t), self.load_nm * (1.0 + p.load(t))),
            None => (rpm, self.load_nm),
        }
    }

    /// Pinion angle at integrator time `t` (s).
    fn angle_at(&self, omega: f64, t: f64) -> f64 {
        self.theta0 + self.plant.as_ref().map_or(omega * t, |p| p.angle(omega, t))
    }

    /// Changes the operating point between steps: a new integrator for the new spin
    /// (gyroscopic term; the effective matrix is refactored once), the generalized state
    /// carried over, the shaft angle continuous, the load vector rescaled. Speed and load
    /// step; what follows is the structure's own transient.
    pub fn retarget(&mut self, speed_rpm: f64, load_nm: f64) -> Result<(), SimError> {
        check_operating(speed_rpm, load_nm)?;
        let omega = speed_rpm * std::f64::consts::TAU / 60.0;
        let basis = Eigenbasis::new(&self.red, omega);
        let ratio = match self.fixed_ratio {
            Some(r) => r,
            None => step_rule(
                &self.red,
                &basis,
                omega,
                self.mesh_teeth,
                self.f_out,
                &self.harmonics,
            ),
        };
        // Only on the output grid (where `run` and `settle` stop) do both step grids meet.
        let retime = ratio != self.ratio && self.step.rem_euclid(self.ratio) == 0;
        let dt = if retime {
            1.0 / (ratio as f64 * self.f_out)
        } else {
            self.dt
        };
        let mut integ = Integrator::from_basis(&self.red, basis, omega, dt)?;
        if retime {
            self.dec.retime(ratio as usize).map_err(SimError::Invalid)?;
            self.step = self.step / self.ratio * ratio;
            self.ratio = ratio;
            self.dt = dt;
            self.inv_2dt = 0.5 / dt;
            self.delay = self.dec.delay_steps();
            let [ws, wl] = self.plant.as_ref().map_or([0.0; 2], Plant::fluctuation_w);
            self.osc_step = [
                [(ws * dt).cos(), (ws * dt).sin()],
                [(wl * dt).cos(), (wl * dt).sin()],
            ];
        }
        let t = self.step as f64 * self.dt;
        let now = self.angle_at(self.omega, t);
        self.theta0 = 0.0;
        self.theta0 = now - self.angle_at(omega, t);
        self.segments.push((t, self.theta0, omega));
        self.omega = omega;
        self.half_window = 0.5 * omega * self.dt;
        self.load_scale = load_nm / self.base_load;
        self.load_nm = load_nm;
        if let Some(p) = &mut self.plant {
            p.set_load(load_nm);
        }
        self.refresh_inputs();
        if retime {
            // The previous step on the new grid (the stored one lies on the old).
            let ph = self.phasors_at(t - self.dt);
            self.inputs[0] = (self.input_with(self.step - 1, ph[0][0], ph[1][1]), ph);
        }
        let input = self.current_input();
        integ.set_state(&self.integ.displacement(), &self.integ.velocity(), input);
        self.integ = integ;
        Ok(())
    }

    /// Replaces the measurement noise (σ per channel, m/s²; None = noise-free). A σ
    /// that is not a finite number ≥ 0 is refused and the noise in force is kept.
    pub fn set_noise(&mut self, sigma: Option<&[f64]>, seed: u64) -> Result<(), SimError> {
        self.noise = match sigma {
            Some(s) => Some(noise_source(s, self.acc.len(), seed)?),
            None => None,
        };
        Ok(())
    }

    /// The stiffness table in use.
    pub fn table(&self) -> &Arc<MeshStiffness> {
        &self.table
    }

    /// Nominal speed (rpm) and load (N·m), without the plant's fluctuation.
    pub fn nominal_operating(&self) -> (f64, f64) {
        (self.omega * 60.0 / std::f64::consts::TAU, self.load_nm)
    }

    /// Switches to another mesh stiffness table (a new crack state) from the next step.
    pub fn set_table(&mut self, table: Arc<MeshStiffness>) {
        self.table = table;
        // Steps after the current one take the new table; their phasors stay.
        let i = (self.step + 1 - self.r0) as usize;
        self.inputs.truncate(i + 1);
        if let Some(&(_, ph)) = self.inputs.get(i) {
            self.inputs[i] = (self.input_with(self.step + 1, ph[0][0], ph[1][1]), ph);
        }
    }

    #[inline]
    fn advance(&mut self) {
        self.step += 1;
        if self.step + 1 >= self.r0 + self.inputs.len() as i64 {
            self.extend_inputs();
        }
        let input = self.current_input();
        self.integ.step(input, &mut self.acc);
        self.ready = self.dec.push(self.step, &self.acc);
    }

    /// Runs until `n` more output samples are produced, appending them to `block`
    /// (cleared first).
    pub fn run(&mut self, n: usize, block: &mut Block) {
        let nch = self.acc.len();
        block.clear(nch);
        let ratio_teeth = self.teeth[0] as f64 / self.teeth[1] as f64;
        while block.time.len() < n {
            // The output the last step completed (settle leaves sample 0 here).
            let Some(k) = self.ready.take().filter(|k| *k >= 0) else {
                self.advance();
                continue;
            };
            {
                let nch = self.out.len();
                self.out.copy_from_slice(&self.dec.output()[..nch]);
                if let Some((rng, dists)) = &mut self.noise {
                    for (o, d) in self.out.iter_mut().zip(dists.iter()) {
                        *o += d.sample(rng);
                    }
                }
                let t = k as f64 / self.f_out;
                // The output lags the integrator by the filter delay: before a recent
                // retarget its angle follows the old speed.
                while self.segments.len() > 1 && self.segments[1].0 <= t {
                    self.segments.remove(0);
                }
                let (from, th0, w) = self.segments[0];
                let th = if from <= t {
                    th0 + self.plant.as_ref().map_or(w * t, |p| p.angle(w, t))
                } else {
                    self.angle_at(self.omega, t)
                };
                block.time.push(t);
                block.angle[0].push(th);
                block.angle[1].push(th * ratio_teeth);
                for (c, v) in block.channels.iter_mut().zip(&self.out) {
                    c.push(*v);
                }
            }
        }
    }
}

/// k(θ) at 4096 equal angles over one mesh period of the healthy gear.
fn healthy_period(table: &MeshStiffness) -> Vec<f64> {
    let t = table.mesh_period();
    (0..4096).map(|i| table.at(t * i as f64 / 4096.0)).collect()
}

/// Steps per output sample from [`super::timestep::choose`] at spin `omega` (rad/s),
/// or the fallback (logged) when there is no eigenbasis or the balance fails.
fn step_rule(
    red: &ReducedModel,
    basis: &Result<Eigenbasis, EigenError>,
    omega: f64,
    teeth: f64,
    f_out: f64,
    harmonics: &[faer::c64],
) -> i64 {
    let f_mesh = omega * teeth / std::f64::consts::TAU;
    let choice = basis
        .as_ref()
        .map_err(Clone::clone)
        .and_then(|b| super::timestep::choose(red, b, f_mesh, f_out, harmonics));
    match choice {
        Ok(c) => c.steps as i64,
        Err(e) => {
            let r = super::timestep::FALLBACK_STEPS;
            tracing::warn!("time step rule unavailable ({e}); {r} steps per output sample");
            r as i64
        }
    }
}

/// Noise σ per channel for an SNR in dB relative to the noise-free healthy RMS of each
/// channel under `opts` (crack and noise ignored), from `seconds` of simulation.
pub fn noise_sigma_for_snr(
    gb: &Gearbox,
    opts: &SimOptions,
    snr_db: f64,
    seconds: f64,
) -> Result<Vec<f64>, SimError> {
    check_snr(snr_db)?;
    let mut o = opts.clone();
    o.crack = None;
    o.noise_sigma = None;
    let mut sim = Simulator::new(gb, &o)?;
    let mut b = Block::default();
    let n = (seconds * sim.sample_rate()).round().max(16.0) as usize;
    sim.run(n, &mut b);
    Ok(b.channels
        .iter()
        .map(|c| crate::signal::stats::rms(c) / 10f64.powf(snr_db / 20.0))
        .collect())
}
