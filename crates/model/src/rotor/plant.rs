//! What the simulated gearbox has and the detector's model does not: the
//! static transmission error e12 of eq. (27) from per-tooth errors of both gears, bearing
//! stiffness scatter, and slow speed and load fluctuation. All seeded.
//!
//! Tooth errors: each tooth's position error is a once-per-revolution runout term
//! (eccentricity: amplitude `runout`, random phase) plus a random single-pitch deviation;
//! each tooth also has a profile form deviation, a bump sin(π·s) over its contact
//! (s = 0 at entry, 1 at exit) of random amplitude. A pair's geometric error is the sum
//! for its two teeth; the loaded transmission error is the stiffness-weighted mean over
//! the pairs in contact. Runout of the driving gear gives the sidebands at f1 that the
//! paper's measured healthy spectrum shows (Figure 26).
//!
//! Teeth that differ: each tooth's mesh stiffness is a few % off (`tooth_stiffness_
//! scatter`; a pair's stiffness moves by the mean of its two teeth's), and each tooth
//! has a second profile bump whose amplitude grows in proportion to the load
//! (`load_profile_error`, given at the operating load): so the healthy response changes
//! with load, and every tooth looks a little like a cracked one. Both are drawn from a
//! stream of their own, so that a plant without them is the same as before they existed.

use super::spec::PlantSpec;
use crate::gear::MeshStiffness;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal, Uniform};

/// Per-tooth deviations given one by one instead of drawn: what the detector's model
/// uses to compute how one tooth's error shows at the sensor (its response kernels,
/// `gearwatch_detect::predict`). Per gear (driving first), one value per tooth: the
/// position error (m), the profile bump amplitude (m) and the relative mesh-stiffness
/// deviation (a pair's stiffness moves by the mean of its two teeth's, as in
/// [`Plant::new`]). An empty vector means no deviation on that gear. Also the bearings'
/// stiffness multipliers [x, y] (driving shaft first; empty: nominal), the transfer
/// path's part the detector identifies with the teeth.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ToothDeviations {
    pub position: [Vec<f64>; 2],
    pub profile: [Vec<f64>; 2],
    pub stiffness: [Vec<f64>; 2],
    pub bearing_scale: Vec<[f64; 2]>,
}

/// The deviations of one simulated gearbox, drawn once from a seed.
#[derive(Debug, Clone)]
pub struct Plant {
    /// Per pair over the hunting cycle (pair n mod lcm(N1, N2) meshes tooth n mod N1 with
    /// tooth n mod N2): the two teeth's position errors (m) summed, and their profile
    /// bump amplitudes (m) summed. The stepping loop reads two numbers per pair instead of four.
    pair_pitch: Vec<f64>,
    pair_profile: Vec<f64>,
    /// Per pair: its stiffness factor (1 + the mean of its teeth's relative scatter);
    /// the geometric profile bumps alone and the load-dependent ones at the reference
    /// load, from which `pair_profile` is made for the load in use.
    pair_stiffness: Vec<f64>,
    pair_profile_geometric: Vec<f64>,
    pair_profile_load: Vec<f64>,
    reference_load_nm: f64,
    /// 1 / (number of pairs in the hunting cycle).
    inv_hunt: f64,
    /// Bearing stiffness multipliers [x, y] per bearing, driving shaft first.
    pub bearing_scale: Vec<[f64; 2]>,
    speed_amp: f64,
    speed_hz: f64,
    load_amp: f64,
    load_hz: f64,
}

impl Plant {
    /// Draws the deviations for gears of `teeth` and `bearings` bearings. The plant
    /// starts at `load_nm` ([`Plant::set_load`]).
    pub fn new(cfg: &PlantSpec, teeth: [u32; 2], bearings: usize, load_nm: f64) -> Self {
        let reference_load_nm = cfg.load_profile_reference_nm;
        let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
        let normal = |rng: &mut ChaCha8Rng| -> f64 { StandardNormal.sample(rng) };
        // cannot fail: 0 < 2π is a valid, finite range.
        let phase = Uniform::new(0.0, std::f64::consts::TAU).expect("valid range");
        let mut pitch = [vec![], vec![]];
        let mut profile = [vec![], vec![]];
        for g in 0..2 {
            let n = teeth[g] as usize;
            let ph = phase.sample(&mut rng);
            for j in 0..n {
                let run = cfg.runout[g] * (std::f64::consts::TAU * j as f64 / n as f64 + ph).sin();
                pitch[g].push(run + cfg.pitch_error[g] * normal(&mut rng));
                profile[g].push(cfg.profile_error[g] * normal(&mut rng));
            }
        }
        let bearing_scale = (0..bearings)
            .map(|_| {
                let s = cfg.bearing_scatter;
                [
                    (1.0 + s * normal(&mut rng)).max(0.5),
                    (1.0 + s * normal(&mut rng)).max(0.5),
                ]
            })
            .collect();
        let (n1, n2) = (pitch[0].len(), pitch[1].len());
        let hunt = lcm(n1.max(1), n2.max(1));
        let pair_pitch = (0..hunt)
            .map(|h| pitch[0][h % n1] + pitch[1][h % n2])
            .collect();
        let pair_profile: Vec<f64> = (0..hunt)
            .map(|h| profile[0][h % n1] + profile[1][h % n2])
            .collect();
        // Teeth that differ, from their own stream.
        let mut rng2 = ChaCha8Rng::seed_from_u64(cfg.seed ^ 0x7465_6574_6864_6966);
        let mut stiff = [vec![], vec![]];
        let mut loaded = [vec![], vec![]];
        for g in 0..2 {
            for _ in 0..teeth[g] {
                stiff[g].push(cfg.tooth_stiffness_scatter * normal(&mut rng2));
                loaded[g].push(cfg.load_profile_error[g] * normal(&mut rng2));
            }
        }
        let pair_stiffness = (0..hunt)
            .map(|h| (1.0 + 0.5 * (stiff[0][h % n1] + stiff[1][h % n2])).max(0.5))
            .collect();
        let pair_profile_load = (0..hunt)
            .map(|h| loaded[0][h % n1] + loaded[1][h % n2])
            .collect();
        let mut plant = Self {
            inv_hunt: 1.0 / hunt as f64,
            pair_pitch,
            pair_profile_geometric: pair_profile.clone(),
            pair_profile,
            pair_stiffness,
            pair_profile_load,
            reference_load_nm: if reference_load_nm > 0.0 {
                reference_load_nm
            } else {
                1.0
            },
            bearing_scale,
            speed_amp: cfg.speed_fluctuation,
            speed_hz: cfg.speed_fluctuation_hz,
            load_amp: cfg.load_fluctuation,
            load_hz: cfg.load_fluctuation_hz,
        };
        plant.set_load(load_nm);
        plant
    }

    /// A plant with exactly the deviations `d` on gears of `teeth` teeth and
    /// nothing else: no speed or load fluctuation, no load-dependent bumps. Values
    /// missing from a gear's vectors count as 0, missing bearings as nominal.
    pub fn from_teeth(d: &ToothDeviations, teeth: [u32; 2], bearings: usize) -> Self {
        let (n1, n2) = (teeth[0].max(1) as usize, teeth[1].max(1) as usize);
        let hunt = lcm(n1, n2);
        let at = |v: &[f64], j: usize| v.get(j).copied().unwrap_or(0.0);
        let pair = |v: &[Vec<f64>; 2], h: usize| at(&v[0], h % n1) + at(&v[1], h % n2);
        let pair_profile: Vec<f64> = (0..hunt).map(|h| pair(&d.profile, h)).collect();
        Self {
            pair_pitch: (0..hunt).map(|h| pair(&d.position, h)).collect(),
            pair_profile_geometric: pair_profile.clone(),
            pair_profile,
            pair_stiffness: (0..hunt)
                .map(|h| (1.0 + 0.5 * pair(&d.stiffness, h)).max(0.5))
                .collect(),
            pair_profile_load: vec![0.0; hunt],
            reference_load_nm: 1.0,
            inv_hunt: 1.0 / hunt as f64,
            bearing_scale: (0..bearings)
                .map(|b| d.bearing_scale.get(b).copied().unwrap_or([1.0, 1.0]))
                .collect(),
            speed_amp: 0.0,
            speed_hz: 0.0,
            load_amp: 0.0,
            load_hz: 0.0,
        }
    }

    /// The load in use (N·m): the load-dependent profile bumps scale with it.
    pub fn set_load(&mut self, load_nm: f64) {
        let f = load_nm / self.reference_load_nm;
        for ((p, g), l) in self
            .pair_profile
            .iter_mut()
            .zip(&self.pair_profile_geometric)
            .zip(&self.pair_profile_load)
        {
            *p = g + f * l;
        }
    }

    /// Loaded static transmission error (m) at pinion angle `theta`, and the mesh
    /// stiffness (N/m) there, from one pass over the pairs in contact.
    /// `half_window` as in [`MeshStiffness::for_each_pair`].
    #[inline]
    pub fn transmission_error(
        &self,
        table: &MeshStiffness,
        theta: f64,
        half_window: f64,
    ) -> (f64, f64) {
        let hunt = self.pair_pitch.len() as i64;
        let inv_hunt = self.inv_hunt;
        let span = table.contact_span();
        let inv_span = 1.0 / span;
        let (mut ke, mut k) = (0.0, 0.0);
        // Pairs come as n, n − 1, n − 2: the hunting index is reduced once and then
        // stepped down with wrap-around (integer division was the plant's largest cost).
        let mut idx: Option<usize> = None;
        table.for_each_pair(theta, half_window, |n, local, kp| {
            let h = match idx {
                None => {
                    // n mod hunt by a float reciprocal (exact after one correction for
                    // |n| < 2⁵²): an i64 division costs tens of cycles on this path.
                    let mut r = n - (n as f64 * inv_hunt) as i64 * hunt;
                    if r < 0 {
                        r += hunt;
                    } else if r >= hunt {
                        r -= hunt;
                    }
                    r as usize
                }
                Some(0) => hunt as usize - 1,
                Some(h) => h - 1,
            };
            idx = Some(h);
            let e = self.pair_pitch[h] + self.pair_profile[h] * bump(local * inv_span);
            let kp = kp * self.pair_stiffness[h];
            ke += kp * e;
            k += kp;
        });
        (if k > 0.0 { ke / k } else { 0.0 }, k)
    }

    /// Pinion angle at time t for nominal speed `omega` (rad/s) with the slow speed
    /// fluctuation Ω(t) = Ω·(1 + a·sin 2πft), integrated in closed form.
    #[inline]
    pub fn angle(&self, omega: f64, t: f64) -> f64 {
        self.angle_with(omega, t, (self.speed_hz * std::f64::consts::TAU * t).cos())
    }

    /// [`Plant::angle`] given cos(2πf_speed·t) (the stepping loop keeps it by rotation).
    #[inline]
    pub fn angle_with(&self, omega: f64, t: f64, cos_wt: f64) -> f64 {
        if self.speed_amp == 0.0 || self.speed_hz == 0.0 {
            return omega * t;
        }
        let w = std::f64::consts::TAU * self.speed_hz;
        omega * (t + self.speed_amp / w * (1.0 - cos_wt))
    }

    /// Angular frequencies (rad/s) of the speed and the load fluctuation.
    pub fn fluctuation_w(&self) -> [f64; 2] {
        [
            std::f64::consts::TAU * self.speed_hz,
            std::f64::consts::TAU * self.load_hz,
        ]
    }

    /// [`Plant::load`] given sin(2πf_load·t).
    #[inline]
    pub fn load_with(&self, sin_wt: f64) -> f64 {
        self.load_amp * sin_wt
    }

    /// Instantaneous speed factor Ω(t)/Ω.
    pub fn speed_factor(&self, t: f64) -> f64 {
        1.0 + self.speed_amp * (std::f64::consts::TAU * self.speed_hz * t).sin()
    }

    /// Relative load change δ(t).
    #[inline]
    pub fn load(&self, t: f64) -> f64 {
        self.load_amp * (std::f64::consts::TAU * self.load_hz * t).sin()
    }
}

/// Least common multiple.
fn lcm(a: usize, b: usize) -> usize {
    let (mut x, mut y) = (a, b);
    while y != 0 {
        (x, y) = (y, x % y);
    }
    a / x * b
}

/// The profile form deviation's shape over a contact, s = 0 at entry to 1 at exit:
/// sin(πs) = cos(πx/2) with x = 2s − 1, as its Taylor series in u = x² to degree 4, less
/// u times the series' value at u = 1 so that it is exactly 0 at both ends (within 3e-5
/// of the sine; no libm call or division in the stepping loop).
#[inline]
pub fn bump(s: f64) -> f64 {
    let x = 2.0 * s - 1.0;
    let u = x * x;
    // cos(πx/2) = Σ (−1)^j (π/2)^{2j} u^j / (2j)!
    const C1: f64 = -1.233_700_550_136_169_8; // −(π/2)²/2
    const C2: f64 = 0.253_669_507_901_048; // (π/2)⁴/24
    const C3: f64 = -0.020_863_480_763_352_96; // −(π/2)⁶/720
    const C4: f64 = 0.000_919_260_274_839_426_4; // (π/2)⁸/40320
    const END: f64 = 1.0 + C1 + C2 + C3 + C4;
    1.0 + u * (C1 - END + u * (C2 + u * (C3 + u * C4)))
}

#[cfg(test)]
mod tests {
    #[test]
    fn bump_is_a_sine_bump() {
        for i in 0..=100 {
            let s = i as f64 / 100.0;
            assert!((super::bump(s) - (std::f64::consts::PI * s).sin()).abs() < 3e-5);
        }
        assert_eq!(super::bump(0.0), 0.0);
        assert_eq!(super::bump(1.0), 0.0);
        assert_eq!(super::bump(0.5), 1.0);
    }

    fn spec(scatter: f64, load_profile: f64) -> super::PlantSpec {
        super::PlantSpec {
            seed: 7,
            runout: [6e-6, 2e-6],
            pitch_error: [1.5e-6; 2],
            profile_error: [1e-6; 2],
            bearing_scatter: 0.03,
            speed_fluctuation: 0.003,
            speed_fluctuation_hz: 0.5,
            load_fluctuation: 0.02,
            load_fluctuation_hz: 0.3,
            tooth_stiffness_scatter: scatter,
            load_profile_error: [load_profile; 2],
            load_profile_reference_nm: 50.0,
        }
    }

    /// Teeth that differ come from a stream of their own: a plant with them has the
    /// same pitch errors, geometric profiles and bearings as one without. Each pair's
    /// stiffness factor has mean 1 and σ = scatter/√2 (the mean of two independent
    /// teeth; 55 and 75 teeth, 825 pairs: within 25 %), and the load-dependent bumps
    /// scale linearly with the load, zero at no load.
    #[test]
    fn teeth_that_differ_leave_the_rest_of_the_plant_alone() {
        let a = super::Plant::new(&spec(0.0, 0.0), [55, 75], 4, 50.0);
        let mut b = super::Plant::new(&spec(0.02, 1e-6), [55, 75], 4, 50.0);
        assert_eq!(a.pair_pitch, b.pair_pitch);
        assert_eq!(a.pair_profile_geometric, b.pair_profile_geometric);
        assert_eq!(a.bearing_scale, b.bearing_scale);
        assert!(a.pair_stiffness.iter().all(|k| *k == 1.0));
        let n = b.pair_stiffness.len() as f64;
        let mean = b.pair_stiffness.iter().sum::<f64>() / n;
        let sd = (b
            .pair_stiffness
            .iter()
            .map(|k| (k - mean).powi(2))
            .sum::<f64>()
            / n)
            .sqrt();
        assert!((mean - 1.0).abs() < 0.005, "{mean}");
        assert!((sd / (0.02 / 2f64.sqrt()) - 1.0).abs() < 0.25, "{sd}");
        b.set_load(100.0);
        let twice: Vec<f64> = b.pair_profile.clone();
        b.set_load(0.0);
        assert_eq!(b.pair_profile, b.pair_profile_geometric);
        for ((t, g), l) in twice
            .iter()
            .zip(&b.pair_profile_geometric)
            .zip(&b.pair_profile_load)
        {
            assert!((t - (g + 2.0 * l)).abs() < 1e-18);
        }
        assert!(b.pair_profile_load.iter().any(|l| l.abs() > 1e-7));
    }
}
