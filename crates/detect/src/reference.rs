//! The detector's own model of the gearbox at one operating point: the ideal, healthy
//! geared rotor (same physics library, no plant deviations, no crack) and a crack-depth
//! sweep of the same model for severity estimates: at the assumed crack geometry for the
//! point estimate, and over a family of other geometries ([`RANGE_GEOMETRIES`]) for the
//! range, since the depth a given vibration means depends on where and how the crack
//! runs, which the vibration alone does not tell.
//!
//! The ideal healthy response is periodic in the mesh: its steady state is a Fourier
//! series in the mesh phase φ = z1·θ1 with harmonics below the output Nyquist frequency,
//! fitted by least squares to a simulated stretch. It is then exact at any shaft angle,
//! which is what aligning by the header's angles needs.

use super::indicators::{MatchedFilter, OrderFilter, power};
use super::resample::AngleResampler;
pub use super::resample::{BAND_FRACTION, bins_for};
use super::settings::DetectorConfig;
use super::severity::{Shape, Sweeps, invert, invert_linear, rising};
use super::tooth_gain::{CrackInteraction, Cracks, Runs};
use gearwatch_model::gear::CrackSpec;
use gearwatch_model::gear::crack::{DEFAULT_DIRECTION_DEG, DEFAULT_POSITION_DEG};
use gearwatch_model::rotor::Gearbox;
use gearwatch_model::rotor::sim::{Block, SimError, SimOptions, Simulator};
use nalgebra::{DMatrix, DVector};
use std::sync::Arc;

/// Work buffers of [`Reference::healthy_quadratic`], kept by its caller so that a
/// frame allocates nothing: the mesh phasor per sample and its current power.
#[derive(Debug, Clone, Default)]
pub struct PhasorWork {
    zr: Vec<f64>,
    zi: Vec<f64>,
    kr: Vec<f64>,
    ki: Vec<f64>,
}

/// True where the detector's vector paths run ([`crate::resample::vector_paths`]).
#[cfg(target_arch = "x86_64")]
fn vector() -> bool {
    crate::resample::vector_paths()
}

/// Samples between exact phasors in [`Reference::healthy_quadratic`].
const ANCHOR: usize = 64;

/// Healthy reference and severity curve at one operating point.
#[derive(Debug, Clone)]
pub struct Reference {
    /// Operating point it was built for (rpm, N·m).
    pub speed_rpm: f64,
    pub load_nm: f64,
    /// Teeth of the driving and driven gear.
    pub teeth: [u32; 2],
    /// Monitored channel index.
    pub channel: usize,
    /// Output sample rate the reference was built for (Hz).
    pub sample_rate_hz: f64,
    /// Points per driven-gear revolution in the angle domain.
    pub bins: usize,
    /// Fourier coefficients (a_k, b_k), k = 0..=H, of the healthy response in mesh phase.
    coeffs: Vec<(f64, f64)>,
    /// RMS error of the Fourier fit on the simulated stretch (m/s²).
    pub fit_rms: f64,
    /// RMS of the healthy response (m/s²).
    pub healthy_rms: f64,
    /// Model crack sweep: (depth m, order-filtered residual power per revolution (m/s²)²).
    pub severity: Vec<(f64, f64)>,
    /// The crack's order-filtered residual over one revolution at the sweep depth nearest
    /// 1 mm: the matched filter's shape (its cracked tooth at bin 0).
    pub signature: Vec<f64>,
    /// Model crack sweep in matched-filter terms: (depth m, ⟨residual, signature⟩/‖signature‖
    /// (m/s²)) at the crack's own lag. A projection on one shape: unlike the power, it
    /// does not rest on subtracting the null's mean power, which is ten times a small
    /// crack's and moves with every detail of the template.
    pub severity_matched: Vec<(f64, f64)>,
    /// The assumed geometry's matched sweep as (loss of the cracked tooth's mesh
    /// stiffness, 0-1; matched amplitude m/s²), the same points as `severity_matched`.
    pub severity_loss: Vec<(f64, f64)>,
    /// The deepest swept crack's order-filtered residual at the assumed geometry (its
    /// cracked tooth at bin 0): the second shape a deep crack is read on, where the
    /// amplitude on `signature` saturates ([`crate::severity`]).
    pub deep_signature: Vec<f64>,
    /// The assumed geometry's sweep on `deep_signature`: (depth m, amplitude), rising.
    pub severity_deep: Vec<(f64, f64)>,
    /// The same points as (loss 0-1, amplitude on `deep_signature`).
    pub severity_deep_loss: Vec<(f64, f64)>,
    /// The largest loss the assumed sweep reached (past where its amplitude stops
    /// rising too): a signature past the sweep's end takes between its end and this.
    pub loss_limit: f64,
    /// The model's depth limit (m) at the sweep's direction and position: the tooth is
    /// broken beyond it. A signature past the sweep's end lies between the end and this.
    pub depth_limit: f64,
    /// The same matched sweep (projected on the same signature) for each geometry of
    /// [`RANGE_GEOMETRIES`]: the depth range spans them all.
    pub family: Vec<GeometrySweep>,
    /// How the driven teeth's own errors change the signature crack's amplitude, and
    /// the kernels that identify them from a learnt template ([`crate::tooth_gain`]).
    /// None where the model could not simulate it.
    pub interaction: Option<CrackInteraction>,
}

/// A crack geometry the depth range allows for: direction ν and initial position ψ
/// (degrees), and how the crack runs across the face.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RangeGeometry {
    pub direction_deg: f64,
    pub position_deg: f64,
    /// Crack width as a fraction of the face width (1: through the whole width).
    pub width_fraction: f64,
    /// Depth on the far face as a fraction of the depth on the near face, for a crack
    /// through the whole width (1: uniform; eq. 23). A narrower crack ends at 0 (eq. 22).
    pub end_fraction: f64,
}

impl RangeGeometry {
    const fn uniform(direction_deg: f64, position_deg: f64) -> Self {
        Self {
            direction_deg,
            position_deg,
            width_fraction: 1.0,
            end_fraction: 1.0,
        }
    }

    /// The crack of depth `q` (m) of this geometry on a face of width `face` (m).
    pub fn crack(&self, q: f64, face: f64) -> CrackSpec {
        let through = self.width_fraction >= 1.0;
        CrackSpec {
            depth: q,
            direction: self.direction_deg.to_radians(),
            position: self.position_deg.to_radians(),
            width: (!through).then_some(self.width_fraction * face),
            end_depth: through.then_some(self.end_fraction * q),
        }
    }
}

/// The geometries, besides the assumed ν 45°, ψ 35° uniform crack, over which the depth
/// range is taken: the corners of the directions 30–80° and positions 25–65° the detector
/// claims to cover, and at the assumed direction and position a crack across half the
/// face and one through the whole face whose depth falls to 0 at the far face (Tables
/// 5–6). Narrower cracks, and width cracks at other directions, are outside the range's
/// promise.
pub const RANGE_GEOMETRIES: [RangeGeometry; 6] = [
    RangeGeometry::uniform(30.0, 25.0),
    RangeGeometry::uniform(30.0, 65.0),
    RangeGeometry::uniform(80.0, 25.0),
    RangeGeometry::uniform(80.0, 65.0),
    RangeGeometry {
        direction_deg: DEFAULT_DIRECTION_DEG,
        position_deg: DEFAULT_POSITION_DEG,
        width_fraction: 0.5,
        end_fraction: 0.0,
    },
    RangeGeometry {
        direction_deg: DEFAULT_DIRECTION_DEG,
        position_deg: DEFAULT_POSITION_DEG,
        width_fraction: 1.0,
        end_fraction: 0.0,
    },
];

/// One geometry's matched severity sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct GeometrySweep {
    pub geometry: RangeGeometry,
    /// (depth m, matched amplitude m/s²), rising; ends where the amplitude stops rising.
    pub curve: Vec<(f64, f64)>,
    /// The same points as (loss of the cracked tooth's mesh stiffness 0-1, amplitude).
    pub loss: Vec<(f64, f64)>,
    /// The same cracks on the reference's deep signature: (depth m, amplitude) and
    /// (loss, amplitude), rising ([`crate::severity`]).
    pub deep: Vec<(f64, f64)>,
    pub deep_loss: Vec<(f64, f64)>,
    /// The largest loss of the sweep (its deepest point, just short of the depth limit).
    pub loss_limit: f64,
    /// The model's depth limit (m) at this direction and position.
    pub depth_limit: f64,
}

impl GeometrySweep {
    /// Its sweeps, in depth or in stiffness loss.
    fn sweeps(&self, shape: Shape) -> Sweeps<'_> {
        match shape {
            Shape::Depth => Sweeps {
                near: &self.curve,
                deep: &self.deep,
                limit: self.depth_limit,
            },
            Shape::Loss => Sweeps {
                near: &self.loss,
                deep: &self.deep_loss,
                limit: self.loss_limit,
            },
        }
    }
}

/// A sweep's cracked revolutions (depth m, filtered residual, loss 0-1) as the monitor
/// measures them on matched filter `m` (the largest correlation over all lags, over the
/// signature's norm): (depth, amplitude) up to where it stops rising, and the same
/// points as (loss, amplitude).
type SweepPoints = (Vec<(f64, f64)>, Vec<(f64, f64)>);
fn sweep_on(m: &mut MatchedFilter, revs: &[(f64, Vec<f64>, f64)]) -> SweepPoints {
    let amp: Vec<f64> = revs.iter().map(|(_, r, _)| m.peak(r)).collect();
    let curve = rising(revs.iter().zip(&amp).map(|(c, a)| (c.0, *a)));
    let loss = revs[..curve.len()]
        .iter()
        .zip(&amp)
        .map(|(c, a)| (c.2, *a))
        .collect();
    (curve, loss)
}

/// Builds the reference a monitor wants for `point` (rpm, N·m), with the severity sweep
/// of `dc`, on the ideal healthy model of `gb`. About three seconds of work (seven
/// geometries' sweeps, on the AMD EPYC of docs/detector.md): the daemons run it on a
/// worker thread.
///
/// A detector watching many machines of one design asks for the same reference once
/// per machine: the last [`CACHED_REFERENCES`] built in this process are kept and
/// shared, and a second asker of a reference being built waits for it instead of
/// building it again (a failed build is not kept: the next asker tries again).
pub fn reference_for(
    gb: &Gearbox,
    dc: &DetectorConfig,
    point: (f64, f64),
    channel: usize,
) -> Result<Arc<Reference>, SimError> {
    let depths: Vec<f64> = dc.severity_depths_mm.iter().map(|d| d * 1e-3).collect();
    let slot = cache_slot(RefKey {
        gb: format!("{gb:?}"),
        depths: depths.clone(),
        point,
        channel,
    });
    let mut held = slot.lock().unwrap_or_else(|e| e.into_inner());
    if let Some(r) = held.as_ref() {
        return Ok(Arc::clone(r));
    }
    let r = Arc::new(Reference::build(gb, point.0, point.1, channel, &depths)?);
    tracing::debug!(?point, fit_rms = r.fit_rms, severity = ?r.severity, "reference built");
    *held = Some(Arc::clone(&r));
    Ok(r)
}

/// References kept by [`reference_for`].
pub const CACHED_REFERENCES: usize = 8;

/// What a reference is built from.
#[derive(Debug, Clone, PartialEq)]
struct RefKey {
    /// The gearbox, written out in full (Debug prints every number so that it reads
    /// back exactly, so equal texts are equal gearboxes).
    gb: String,
    depths: Vec<f64>,
    point: (f64, f64),
    channel: usize,
}

type RefSlot = Arc<std::sync::Mutex<Option<Arc<Reference>>>>;

/// The slot of `key` (new and empty if none), most recently used last.
fn cache_slot(key: RefKey) -> RefSlot {
    static CACHE: std::sync::Mutex<Vec<(RefKey, RefSlot)>> = std::sync::Mutex::new(Vec::new());
    let mut c = CACHE.lock().unwrap_or_else(|e| e.into_inner());
    let slot = match c.iter().position(|(k, _)| *k == key) {
        Some(i) => c.remove(i).1,
        None => RefSlot::default(),
    };
    c.push((key, Arc::clone(&slot)));
    if c.len() > CACHED_REFERENCES {
        c.remove(0);
    }
    slot
}

/// Orders removed from residual revolutions before the power indicators: 0 and 1 (shaft),
/// the mesh harmonics, and everything above `max_order`.
pub fn order_filter(bins: usize, teeth_driven: u32, max_order: usize) -> OrderFilter {
    OrderFilter::new(bins, teeth_driven as usize, 1, 0).with_max_order(max_order)
}

impl Reference {
    /// Builds the reference: a healthy fit, the depth sweep at the assumed geometry (ν, ψ
    /// at the `gearctl tvms` defaults) and at each of [`RANGE_GEOMETRIES`]. Takes about
    /// three seconds; run it off any latency-critical thread.
    pub fn build(
        gb: &Gearbox,
        speed_rpm: f64,
        load_nm: f64,
        channel: usize,
        depths_m: &[f64],
    ) -> Result<Self, SimError> {
        let teeth = gb.teeth();
        let mut opts = SimOptions::nominal(gb);
        opts.speed_rpm = speed_rpm;
        opts.load_nm = load_nm;
        let mut sim = Simulator::new(gb, &opts)?;
        let fs = sim.sample_rate();
        let channel = channel.min(sim.channels() - 1);
        let f2 = speed_rpm / 60.0 * teeth[0] as f64 / teeth[1] as f64;
        // Three driven revolutions: the fit, and two whole revolutions for each sweep.
        let n = (3.2 * fs / f2).ceil() as usize;
        let mut block = Block::default();
        sim.run(n, &mut block);
        let f_mesh = speed_rpm / 60.0 * teeth[0] as f64;
        // Harmonics below Nyquist. What the anti-alias filter lets through from above
        // comes back aliased, not synchronous with the shafts: the order filter of the
        // indicators removes that band (above BAND_FRACTION·fs).
        let h = ((0.5 * fs / f_mesh).floor() as usize).max(1);
        let z1 = teeth[0] as f64;
        let x = &block.channels[channel];
        // Least squares on [1, cos kφ, sin kφ].
        let cols = 2 * h + 1;
        let mut a = DMatrix::<f64>::zeros(n, cols);
        for (i, th) in block.angle[0].iter().enumerate() {
            let phi = z1 * th;
            a[(i, 0)] = 1.0;
            for k in 1..=h {
                a[(i, 2 * k - 1)] = (k as f64 * phi).cos();
                a[(i, 2 * k)] = (k as f64 * phi).sin();
            }
        }
        let b = DVector::from_column_slice(x);
        let at = a.transpose();
        let sol = (&at * &a)
            .cholesky()
            .ok_or_else(|| SimError::Invalid("healthy fit is singular".into()))?
            .solve(&(&at * &b));
        let mut coeffs = vec![(sol[0], 0.0)];
        coeffs.extend((1..=h).map(|k| (sol[2 * k - 1], sol[2 * k])));
        let mut reference = Self {
            speed_rpm,
            load_nm,
            teeth,
            channel,
            sample_rate_hz: fs,
            bins: bins_for(speed_rpm, teeth, fs),
            coeffs,
            fit_rms: 0.0,
            healthy_rms: gearwatch_model::signal::stats::rms(x),
            severity: Vec::new(),
            signature: Vec::new(),
            severity_matched: Vec::new(),
            severity_loss: Vec::new(),
            deep_signature: Vec::new(),
            severity_deep: Vec::new(),
            severity_deep_loss: Vec::new(),
            loss_limit: 1.0,
            family: Vec::new(),
            interaction: None,
            depth_limit: gearwatch_model::gear::crack::depth_limit(
                &sim.pair().gear,
                DEFAULT_DIRECTION_DEG.to_radians(),
                DEFAULT_POSITION_DEG.to_radians(),
            ),
        };
        let fit_err: Vec<f64> = x
            .iter()
            .zip(&block.angle[0])
            .map(|(v, th)| v - reference.healthy(*th))
            .collect();
        reference.fit_rms = (power(&fit_err)).sqrt();
        let mut revs = Vec::with_capacity(depths_m.len());
        let mut signature_crack = None;
        for &q in depths_m {
            opts.crack = Some(CrackSpec::uniform(
                q,
                DEFAULT_DIRECTION_DEG.to_radians(),
                DEFAULT_POSITION_DEG.to_radians(),
            ));
            let (p, rev, loss) = reference.cracked_residual(gb, &opts, n, &block)?;
            reference.severity.push((q, p));
            let near = |d: f64| (d - 1e-3).abs();
            if reference.signature.is_empty() || depths_m.iter().all(|&d| near(q) <= near(d)) {
                reference.signature = rev.clone();
                signature_crack = opts.crack;
            }
            revs.push((q, rev, loss));
        }
        // Amplitudes as the monitor measures them: the largest correlation with the
        // signature over all lags, divided by the signature's norm.
        let mut matched = MatchedFilter::new(&reference.signature);
        (reference.severity_matched, reference.severity_loss) = sweep_on(&mut matched, &revs);
        reference.loss_limit = revs.iter().map(|s| s.2).fold(0.0, f64::max);
        // The deep signature: the deepest swept crack's own response.
        if let Some((_, rev, _)) = revs.last() {
            reference.deep_signature = rev.clone();
        }
        let mut deep = MatchedFilter::new(&reference.deep_signature);
        (reference.severity_deep, reference.severity_deep_loss) = sweep_on(&mut deep, &revs);
        if let (Some(near), Some(deepest)) = (signature_crack, opts.crack) {
            let residual = |a: &Block, b: &Block| reference.residual_power(a, b).1;
            let runs = Runs {
                gb,
                opts: &opts,
                samples: n,
                healthy: &block,
                channel,
                residual: &residual,
            };
            let cracks = Cracks {
                cracks: [near, deepest],
                signature: &reference.signature,
                deep_signature: &reference.deep_signature,
            };
            reference.interaction = match CrackInteraction::build(&runs, &cracks) {
                Ok(i) => Some(i),
                Err(e) => {
                    tracing::warn!(error = %e, "no tooth-error correction of the severity at this point");
                    None
                }
            };
        }
        let tooth = sim.pair().gear.clone();
        let face = tooth.geom.face_width;
        for g in RANGE_GEOMETRIES {
            let (nu, psi) = (g.direction_deg.to_radians(), g.position_deg.to_radians());
            let limit = gearwatch_model::gear::crack::depth_limit(&tooth, nu, psi);
            // The sweep's depths up to this geometry's limit, and a last point just short
            // of the limit when the sweep stops well before it, so that the range's ends
            // come from the model rather than from the gap up to the limit.
            let mut depths: Vec<f64> = depths_m.iter().copied().filter(|&q| q < limit).collect();
            let last = 0.97 * limit;
            if depths.last().is_some_and(|&q| q < 0.95 * last) {
                depths.push(last);
            }
            let mut cracked = Vec::with_capacity(depths.len());
            for q in depths {
                let crack = g.crack(q, face);
                if crack.validate(&tooth).is_err() {
                    break; // beyond this geometry's depth limit
                }
                opts.crack = Some(crack);
                let (_, rev, loss) = reference.cracked_residual(gb, &opts, n, &block)?;
                cracked.push((q, rev, loss));
            }
            let (curve, loss) = sweep_on(&mut matched, &cracked);
            let (deep, deep_loss) = sweep_on(&mut deep, &cracked);
            reference.family.push(GeometrySweep {
                geometry: g,
                curve,
                loss,
                deep,
                deep_loss,
                loss_limit: cracked.iter().map(|c| c.2).fold(0.0, f64::max),
                depth_limit: limit,
            });
        }
        Ok(reference)
    }

    /// Healthy response at driving-gear angle `theta1` (rad).
    pub fn healthy(&self, theta1: f64) -> f64 {
        let phi = self.teeth[0] as f64 * theta1;
        let mut v = self.coeffs[0].0;
        for (k, (a, b)) in self.coeffs.iter().enumerate().skip(1) {
            let p = k as f64 * phi;
            v += a * p.cos() + b * p.sin();
        }
        v
    }

    /// The healthy response at the `n` driving-gear angles θ(t) = a0 + b·t + c·t²,
    /// t = i/fs, into `out` (cleared first): [`Reference::healthy`] sample by sample,
    /// with the mesh phasor advanced by rotation (the phase increment itself rotates by
    /// a constant for a quadratic angle) and the harmonics by powers of it, so that a
    /// frame costs two sine/cosine pairs per [`ANCHOR`] samples instead of two per
    /// harmonic per sample. Re-anchoring bounds the rounding drift to ~1e-14.
    #[allow(clippy::too_many_arguments)]
    pub fn healthy_quadratic(
        &self,
        a0: f64,
        b: f64,
        c: f64,
        fs: f64,
        n: usize,
        out: &mut Vec<f64>,
        work: &mut PhasorWork,
    ) {
        #[cfg(target_arch = "x86_64")]
        if vector() {
            // SAFETY: `vector()` is true only when the CPU has AVX2 and FMA.
            unsafe { self.healthy_quadratic_avx2(a0, b, c, fs, n, out, work) };
            return;
        }
        self.healthy_quadratic_body(a0, b, c, fs, n, out, work);
    }

    /// The same code compiled for AVX2 (four samples per instruction in the harmonic
    /// passes; no contraction into FMA, so the same bits as the baseline build).
    ///
    /// # Safety
    /// The CPU must have AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    #[allow(clippy::too_many_arguments)]
    unsafe fn healthy_quadratic_avx2(
        &self,
        a0: f64,
        b: f64,
        c: f64,
        fs: f64,
        n: usize,
        out: &mut Vec<f64>,
        work: &mut PhasorWork,
    ) {
        self.healthy_quadratic_body(a0, b, c, fs, n, out, work);
    }

    /// The mesh phasor per sample first (a rotation re-anchored every [`ANCHOR`]
    /// samples, four anchors' blocks side by side), then one pass over the frame per harmonic: its power of the
    /// phasor and its term, independent across samples, so they vectorise (the
    /// harmonic-inside-sample order made each sample a chain of dependent products).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn healthy_quadratic_body(
        &self,
        a0: f64,
        b: f64,
        c: f64,
        fs: f64,
        n: usize,
        out: &mut Vec<f64>,
        w: &mut PhasorWork,
    ) {
        let z1 = self.teeth[0] as f64;
        let dt = 1.0 / fs;
        let q = {
            let (s, co) = (2.0 * z1 * c * dt * dt).sin_cos();
            (co, s)
        };
        let mul = |a: (f64, f64), b: (f64, f64)| (a.0 * b.0 - a.1 * b.1, a.0 * b.1 + a.1 * b.0);
        // The phasor and its step at sample i, from sines (an anchor).
        let anchor = |i: usize| {
            let t = i as f64 * dt;
            let (s, co) = (z1 * (a0 + b * t + c * t * t)).sin_cos();
            // φ(i+1) − φ(i)
            let (s1, co1) = (z1 * (b * dt + c * dt * dt * (2 * i + 1) as f64)).sin_cos();
            ((co, s), (co1, s1))
        };
        w.zr.clear();
        w.zr.resize(n, 0.0);
        w.zi.clear();
        w.zi.resize(n, 0.0);
        // Each anchor's block is its own chain of products (two dependent complex
        // products per sample), so four blocks go side by side: four independent chains
        // in flight instead of one, the same products in the same order per block.
        const LANES: usize = 4;
        let whole = n / (ANCHOR * LANES) * (ANCHOR * LANES);
        for g in (0..whole).step_by(ANCHOR * LANES) {
            let (mut z, mut r) = ([(1.0, 0.0); LANES], [(1.0, 0.0); LANES]);
            for l in 0..LANES {
                (z[l], r[l]) = anchor(g + l * ANCHOR);
            }
            let (zr, zi) = (
                &mut w.zr[g..g + ANCHOR * LANES],
                &mut w.zi[g..g + ANCHOR * LANES],
            );
            for s in 0..ANCHOR {
                for l in 0..LANES {
                    zr[l * ANCHOR + s] = z[l].0;
                    zi[l * ANCHOR + s] = z[l].1;
                    z[l] = mul(z[l], r[l]);
                    r[l] = mul(r[l], q);
                }
            }
        }
        let (mut z, mut r) = ((1.0, 0.0), (1.0, 0.0));
        for i in whole..n {
            if i % ANCHOR == 0 {
                (z, r) = anchor(i);
            }
            w.zr[i] = z.0;
            w.zi[i] = z.1;
            z = mul(z, r);
            r = mul(r, q);
        }
        out.clear();
        out.resize(n, self.coeffs[0].0);
        w.kr.clear();
        w.kr.extend_from_slice(&w.zr);
        w.ki.clear();
        w.ki.extend_from_slice(&w.zi);
        for (k, &(a, bk)) in self.coeffs.iter().enumerate().skip(1) {
            if k > 1 {
                // z^k = z^(k-1) · z, sample by sample.
                for (((x, y), u), v) in w.kr.iter_mut().zip(w.ki.iter_mut()).zip(&w.zr).zip(&w.zi) {
                    let (p, q) = (*x, *y);
                    *x = p * u - q * v;
                    *y = p * v + q * u;
                }
            }
            for ((o, x), y) in out.iter_mut().zip(&w.kr).zip(&w.ki) {
                *o += a * x + bk * y;
            }
        }
    }

    /// The model run of `n` samples with `opts.crack`, against the healthy run `healthy`
    /// of the same options: [`Reference::residual_power`] of the two, and the crack's
    /// loss of mesh stiffness ([`MeshStiffness::pair_loss`]).
    ///
    /// [`MeshStiffness::pair_loss`]: gearwatch_model::gear::MeshStiffness::pair_loss
    fn cracked_residual(
        &self,
        gb: &Gearbox,
        opts: &SimOptions,
        n: usize,
        healthy: &Block,
    ) -> Result<(f64, Vec<f64>, f64), SimError> {
        // Kept for the other channels' references of this point (`sim_runs`).
        let cracked = crate::sim_runs::run(gb, opts, n)?;
        let (p, rev) = self.residual_power(&cracked.block, healthy);
        Ok((p, rev, cracked.pair_loss))
    }

    /// The loss of the cracked tooth's mesh stiffness (0-1) whose matched amplitude is
    /// `a` at the assumed geometry (linear between the sweep's points and, below the
    /// first, in proportion to the amplitude: a small crack's signature is linear in
    /// the stiffness it takes); None beyond the sweep's end.
    pub fn loss_for_matched(&self, a: f64) -> Option<f64> {
        invert_linear(&self.severity_loss, a.max(0.0))
    }

    /// The assumed geometry's sweeps, in depth or in stiffness loss.
    fn assumed(&self, shape: Shape) -> Sweeps<'_> {
        match shape {
            Shape::Depth => Sweeps {
                near: &self.severity_matched,
                deep: &self.severity_deep,
                limit: self.depth_limit,
            },
            Shape::Loss => Sweeps {
                near: &self.severity_loss,
                deep: &self.severity_deep_loss,
                limit: self.loss_limit,
            },
        }
    }

    /// The range over the assumed geometry and the family.
    /// A member of the family that cannot give even the low end of the measured
    /// amplitude's interval at any depth up to its limit is left out: it cannot explain
    /// the measurement (a crack across half the face takes at most 9 % of the tooth's
    /// stiffness at the paper gear's defaults, which would otherwise floor every deep
    /// crack's loss range there).
    fn span(&self, shape: Shape, a: f64, sd: f64, deep: Option<f64>) -> [f64; 2] {
        let low = deep.map(|d| d - 2.0 * sd);
        self.family
            .iter()
            .map(|g| g.sweeps(shape))
            .filter(|s| s.reaches(a - 2.0 * sd, low))
            .map(|s| s.range(shape, a, sd, deep))
            .fold(self.assumed(shape).range(shape, a, sd, deep), |r, d| {
                [r[0].min(d[0]), r[1].max(d[1])]
            })
    }

    /// The depth (m) the assumed geometry gives matched amplitude `a` (on the
    /// signature) and, past that sweep's end, `deep` (on the deep signature, when
    /// measured): always a value, past every sweep its deepest point (a lower bound).
    pub fn depth_estimate(&self, a: f64, deep: Option<f64>) -> f64 {
        self.assumed(Shape::Depth).point(Shape::Depth, a, deep)
    }

    /// [`Reference::depth_estimate`] as the loss of the cracked tooth's mesh stiffness.
    pub fn loss_estimate(&self, a: f64, deep: Option<f64>) -> f64 {
        self.assumed(Shape::Loss).point(Shape::Loss, a, deep)
    }

    /// True when amplitude `a` lies past the end of some geometry's sweep on the
    /// signature (the assumed one's or the family's), where the deep signature's
    /// amplitude is what tells depths apart.
    pub fn past_a_near_sweep(&self, a: f64) -> bool {
        let past = |c: &[(f64, f64)]| c.last().is_some_and(|s| a > s.1);
        past(&self.severity_matched) || self.family.iter().any(|g| past(&g.curve))
    }

    /// The stiffness losses (0-1) consistent with amplitude `a` ± 2·`sd` over the
    /// assumed geometry and the family, as [`Reference::depth_range`] does for depths:
    /// past a geometry's sweep, from the sweep's end up to the largest loss it reached
    /// (the loss near its depth limit, for the family).
    pub fn loss_range(&self, a: f64, sd: f64) -> [f64; 2] {
        self.span(Shape::Loss, a, sd, None)
    }

    /// [`Reference::loss_range`] read past each sweep's end on the deep signature's
    /// amplitude `deep` ([`crate::severity`]).
    pub fn loss_range_with(&self, a: f64, sd: f64, deep: Option<f64>) -> [f64; 2] {
        self.span(Shape::Loss, a, sd, deep)
    }

    /// The depth range (m) consistent with a measured matched amplitude `a` whose noise
    /// has standard deviation `sd`: every depth that some geometry of the family (the
    /// assumed one and [`RANGE_GEOMETRIES`]) maps into `a ± 2·sd`. Past a geometry's
    /// sweep its depths run from the sweep's end to its depth limit.
    pub fn depth_range(&self, a: f64, sd: f64) -> [f64; 2] {
        self.span(Shape::Depth, a, sd, None)
    }

    /// [`Reference::depth_range`] read past each sweep's end on the deep signature's
    /// amplitude `deep` (the same noise `sd` taken for it; [`crate::severity`]).
    pub fn depth_range_with(&self, a: f64, sd: f64, deep: Option<f64>) -> [f64; 2] {
        self.span(Shape::Depth, a, sd, deep)
    }

    /// A simulated run's order-filtered residual against another over one revolution
    /// (the mean of its whole revolutions), as the severity sweeps make them: what a
    /// crack's response is compared with the signature on.
    pub fn residual_revolution(&self, cracked: &Block, healthy: &Block) -> Vec<f64> {
        self.residual_power(cracked, healthy).1
    }

    /// Mean order-filtered power per revolution of (cracked − healthy), the two runs
    /// lined up sample by sample, as the monitor computes it from a synchronous average;
    /// and the mean filtered revolution itself.
    pub(crate) fn residual_power(&self, cracked: &Block, healthy: &Block) -> (f64, Vec<f64>) {
        let r: Vec<f64> = cracked.channels[self.channel]
            .iter()
            .zip(&healthy.channels[self.channel])
            .map(|(c, h)| c - h)
            .collect();
        let block = cracked;
        let mut rs = AngleResampler::new(self.bins, 1);
        let mut filter = order_filter(self.bins, self.teeth[1], self.max_order());
        let mut out = Vec::new();
        let mut acc = Vec::new();
        let mut mean = vec![0.0; self.bins];
        rs.push(&block.angle[1], &[&r], |rev| {
            filter.apply(&rev.signals[0], &mut out);
            acc.push(power(&out));
            mean.iter_mut().zip(&out).for_each(|(m, v)| *m += v);
        });
        let n = acc.len().max(1) as f64;
        mean.iter_mut().for_each(|m| *m /= n);
        (acc.iter().sum::<f64>() / n, mean)
    }

    /// Depth (m) whose model residual power is `p`, interpolating the sweep in
    /// (depth, √power); below the first point √power is taken proportional to depth².
    /// None when `p` is beyond the sweep's last point.
    pub fn depth_for(&self, p: f64) -> Option<f64> {
        let pts: Vec<(f64, f64)> = self.severity.iter().map(|(q, e)| (*q, e.sqrt())).collect();
        invert(&pts, p.max(0.0).sqrt())
    }

    /// Depth (m) whose model matched-filter amplitude is `a` (same interpolation as
    /// [`Reference::depth_for`]; the amplitude, like √power, grows about as depth²
    /// for small cracks). None beyond the sweep's last point.
    pub fn depth_for_matched(&self, a: f64) -> Option<f64> {
        invert(&self.severity_matched, a.max(0.0))
    }

    /// Driven-gear revolutions per hunting cycle: z1 / gcd(z1, z2).
    pub fn hunting_revolutions(&self) -> usize {
        let (mut a, mut b) = (self.teeth[0], self.teeth[1]);
        while b != 0 {
            (a, b) = (b, a % b);
        }
        (self.teeth[0] / a) as usize
    }

    /// Highest order the indicators use: BAND_FRACTION·fs over the driven-gear rate.
    pub fn max_order(&self) -> usize {
        (BAND_FRACTION * self.sample_rate_hz / self.driven_hz()).floor() as usize
    }

    /// Driven-gear rotation frequency (Hz).
    pub fn driven_hz(&self) -> f64 {
        self.speed_rpm / 60.0 * self.teeth[0] as f64 / self.teeth[1] as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The cache hands the same slot to every asker of one reference (so one build
    /// serves them all), another slot to another operating point, and forgets the least
    /// recently used beyond its size.
    #[test]
    fn one_slot_per_reference_and_the_oldest_forgotten() {
        let key = |rpm: f64| RefKey {
            gb: "a gearbox".into(),
            depths: vec![1e-3],
            // Points no other test asks for, so a parallel test does not share them.
            point: (rpm, 12.345),
            channel: 0,
        };
        let a = cache_slot(key(1001.0));
        assert!(Arc::ptr_eq(&a, &cache_slot(key(1001.0))));
        assert!(!Arc::ptr_eq(&a, &cache_slot(key(1002.0))));
        *a.lock().unwrap() = Some(Arc::new(fixture(vec![(1.0, 0.0)])));
        for i in 0..CACHED_REFERENCES {
            cache_slot(key(2000.0 + i as f64));
        }
        let again = cache_slot(key(1001.0));
        assert!(!Arc::ptr_eq(&a, &again), "kept beyond the cache's size");
        assert!(again.lock().unwrap().is_none());
    }

    /// A reference at 1000 rpm, 50 N·m with healthy coefficients `coeffs` and no sweeps.
    fn fixture(coeffs: Vec<(f64, f64)>) -> Reference {
        Reference {
            speed_rpm: 1000.0,
            load_nm: 50.0,
            teeth: [55, 75],
            channel: 0,
            sample_rate_hz: 10_000.0,
            bins: 1024,
            coeffs,
            fit_rms: 0.0,
            healthy_rms: 1.0,
            severity: Vec::new(),
            signature: Vec::new(),
            severity_matched: Vec::new(),
            severity_loss: Vec::new(),
            deep_signature: Vec::new(),
            severity_deep: Vec::new(),
            severity_deep_loss: Vec::new(),
            loss_limit: 1.0,
            depth_limit: f64::INFINITY,
            family: Vec::new(),
            interaction: None,
        }
    }

    /// The rotated phasors of `healthy_quadratic` against `healthy` evaluated sample by
    /// sample with libm, over a frame with a speed change inside it. Both take the 5th
    /// harmonic's phase, about 3.4e4 rad here, which f64 holds to ~4e-12 rad: they agree
    /// within 5e-11 of the coefficients' scale (~3); a wrong recurrence is off by O(1).
    #[test]
    fn healthy_along_a_quadratic_angle_matches_pointwise() {
        let r = fixture(vec![
            (0.3, 0.0),
            (2.0, -1.0),
            (0.5, 0.25),
            (-0.1, 0.7),
            (0.05, 0.02),
            (0.3, -0.2),
        ]);
        let (a0, b, c, fs) = (123.456, 104.72, 3.5, 10_000.0);
        let mut out = Vec::new();
        r.healthy_quadratic(a0, b, c, fs, 1500, &mut out, &mut PhasorWork::default());
        assert_eq!(out.len(), 1500);
        // The AVX2 build gives the same bits as the baseline one.
        let mut base = Vec::new();
        r.healthy_quadratic_body(a0, b, c, fs, 1500, &mut base, &mut PhasorWork::default());
        assert!(
            out.iter()
                .zip(&base)
                .all(|(x, y)| x.to_bits() == y.to_bits())
        );
        let worst = out
            .iter()
            .enumerate()
            .map(|(i, v)| {
                let t = i as f64 / fs;
                (v - r.healthy(a0 + b * t + c * t * t)).abs()
            })
            .fold(0.0, f64::max);
        assert!(worst < 5e-11, "worst {worst:e}");
    }

    /// The depth range spans every geometry of the family: the most responsive one
    /// gives its lower end, the least responsive its upper end; past a geometry's sweep
    /// its depths run from the sweep's end to its depth limit; the noise widens both ends.
    #[test]
    fn depth_range_spans_the_geometries() {
        let sweep = |curve: Vec<(f64, f64)>, depth_limit: f64| GeometrySweep {
            geometry: RangeGeometry::uniform(45.0, 35.0),
            curve,
            loss: Vec::new(),
            deep: Vec::new(),
            deep_loss: Vec::new(),
            loss_limit: 1.0,
            depth_limit,
        };
        let r = Reference {
            severity_matched: vec![(1e-3, 10.0), (2e-3, 40.0)],
            depth_limit: 4e-3,
            family: vec![
                // weak: a quarter of the amplitude at 1 mm
                sweep(vec![(1e-3, 2.5), (2e-3, 10.0), (3e-3, 20.0)], 5e-3),
                // strong, and ending early
                sweep(vec![(1e-3, 40.0)], 1.5e-3),
            ],
            ..fixture(vec![(0.0, 0.0)])
        };
        let check = |a: f64, sd: f64, want: [f64; 2]| {
            let got = r.depth_range(a, sd);
            assert!(
                (got[0] - want[0]).abs() < 1e-12 && (got[1] - want[1]).abs() < 1e-12,
                "a {a}, sd {sd}: {got:?}, want {want:?}"
            );
        };
        // 10: 1 mm assumed, 2 mm weak, 0.5 mm strong (∝ depth² below its first point).
        check(10.0, 0.0, [0.5e-3, 2e-3]);
        // 30: within the strong sweep's first point, 1 mm · √(30/40).
        check(30.0, 0.0, [1e-3 * (30.0f64 / 40.0).sqrt(), 5e-3]);
        // 50: beyond every sweep: at least the strong one's end (1 mm), up to the weak
        // one's limit (5 mm).
        check(50.0, 0.0, [1e-3, 5e-3]);
        // Noise: 10 ± 2·2.5 spans 5..15.
        check(10.0, 2.5, [1e-3 * (5.0f64 / 40.0).sqrt(), 2.5e-3]);
        // Nothing measured: from 0 up to what the noise could hide at the weakest.
        check(0.0, 1.25, [0.0, 1e-3]);
    }

    /// The stiffness-loss range spans the family as the depth range does, and past a
    /// sweep's end runs up to the largest loss that sweep reached; two geometries whose depths differ
    /// twofold for one amplitude but take the same stiffness give one loss.
    #[test]
    fn loss_range_spans_the_geometries() {
        let sweep = |loss: Vec<(f64, f64)>| GeometrySweep {
            geometry: RangeGeometry::uniform(30.0, 25.0),
            curve: Vec::new(),
            loss,
            deep: Vec::new(),
            deep_loss: Vec::new(),
            loss_limit: 0.6,
            depth_limit: 5e-3,
        };
        let r = Reference {
            severity_loss: vec![(0.1, 10.0), (0.3, 40.0)],
            family: vec![
                sweep(vec![(0.1, 10.0), (0.3, 40.0)]),
                sweep(vec![(0.2, 10.0)]),
            ],
            ..fixture(vec![(0.0, 0.0)])
        };
        assert_eq!(r.loss_for_matched(10.0), Some(0.1));
        assert_eq!(r.loss_for_matched(5.0), Some(0.05));
        assert_eq!(r.loss_for_matched(25.0), Some(0.2));
        assert_eq!(r.loss_for_matched(50.0), None);
        // 10 ± 0: 0.1 from the first two, the third's end 0.2.
        assert_eq!(r.loss_range(10.0, 0.0), [0.1, 0.2]);
        // 12 ± 0: 0.1 + 0.2·2/30 from the first two, the third beyond its end: from its
        // end (0.2) up to the largest loss its sweep reached (0.6).
        let [lo, hi] = r.loss_range(12.0, 0.0);
        assert!(
            (lo - (0.1 + 0.2 * 2.0 / 30.0)).abs() < 1e-12 && hi == 0.6,
            "{lo} {hi}"
        );
        // 5 ± 0: 0.05 and the third's 0.1 (linear below its first point).
        assert_eq!(r.loss_range(5.0, 0.0), [0.05, 0.1]);
        // Noise widens it: 5 ± 2·2.5 = 0..10.
        assert_eq!(r.loss_range(5.0, 2.5), [0.0, 0.2]);
    }
}
