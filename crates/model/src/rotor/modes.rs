//! Modal analysis of the coupled system at a given speed: the eigenvalues of the
//! undamped gyroscopic state matrix [[0, I], [−M⁻¹K, −Ω·M⁻¹G]] with the mean mesh
//! stiffness in K. Frequencies are |Im λ| / 2π of the eigenvalues with Im λ > 0; the
//! rigid rolling mode (λ ≈ 0) is excluded.

use super::linalg::EigenError;
use faer::Mat;
use faer::prelude::*;

/// Frequencies below this are taken as the rigid-body mode (Hz).
const RIGID_HZ: f64 = 1.0;

/// Natural frequencies (Hz, ascending) of M·ü + Ω·G·u̇ + K·u = 0.
pub fn natural_frequencies(
    m: &Mat<f64>,
    k: &Mat<f64>,
    g: &Mat<f64>,
    omega: f64,
) -> Result<Vec<f64>, EigenError> {
    let n = m.nrows();
    let lu = m.partial_piv_lu();
    let mk = lu.solve(k);
    let mg = lu.solve(g);
    let s = Mat::from_fn(2 * n, 2 * n, |i, j| match (i < n, j < n) {
        (true, true) => 0.0,
        (true, false) => f64::from(i == j - n),
        (false, true) => -mk[(i - n, j)],
        (false, false) => -omega * mg[(i - n, j - n)],
    });
    let ev = s.eigenvalues().map_err(|e| EigenError(format!("{e:?}")))?;
    let mut f: Vec<f64> = ev
        .iter()
        .filter(|l| l.im > 0.0)
        .map(|l| l.im / (2.0 * std::f64::consts::PI))
        .filter(|&f| f > RIGID_HZ)
        .collect();
    f.sort_by(f64::total_cmp);
    Ok(f)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two rigid gears in torsion coupled by the mesh: ω = sqrt(k / M_eq) with
    /// M_eq = I1·I2 / (I1·r_b2² + I2·r_b1²) (reference sheet: 3414.6 Hz at 3.58e8 N/m).
    #[test]
    fn two_rigid_gears_oscillate_at_sqrt_k_over_m_eq() {
        let (i1, i2) = (4069.31e-6, 7892.28e-6);
        let rb = [
            0.055 * 20f64.to_radians().cos(),
            0.075 * 20f64.to_radians().cos(),
        ];
        let k = 3.58e8;
        let m = Mat::from_fn(2, 2, |i, j| if i == j { [i1, i2][i] } else { 0.0 });
        let kk = Mat::from_fn(2, 2, |i, j| k * rb[i] * rb[j]);
        let g = Mat::<f64>::zeros(2, 2);
        let f = natural_frequencies(&m, &kk, &g, 100.0).unwrap();
        let meq = i1 * i2 / (i1 * rb[1] * rb[1] + i2 * rb[0] * rb[0]);
        let expect = (k / meq).sqrt() / (2.0 * std::f64::consts::PI);
        assert_eq!(f.len(), 1, "rigid rolling excluded: {f:?}");
        assert!((f[0] / expect - 1.0).abs() < 1e-7, "{} vs {expect}", f[0]);
        assert!((f[0] - 3414.6).abs() < 0.5, "{}", f[0]);
    }

    /// A symmetric rotor disk on isotropic supports: gyroscopics split the tilt mode into
    /// backward and forward whirl around the non-rotating frequency.
    #[test]
    fn gyroscopic_split_of_a_disk_tilt_mode() {
        let (id, ip, kt) = (1.0, 2.0, 1e6);
        let m = Mat::from_fn(2, 2, |i, j| if i == j { id } else { 0.0 });
        let k = Mat::from_fn(2, 2, |i, j| if i == j { kt } else { 0.0 });
        let g = Mat::from_fn(2, 2, |i, j| match (i, j) {
            (0, 1) => ip,
            (1, 0) => -ip,
            _ => 0.0,
        });
        let om = 300.0;
        let f = natural_frequencies(&m, &k, &g, om).unwrap();
        // Closed form: ω = sqrt(k/Id + (ΩIp/2Id)²) ∓ ΩIp/(2Id).
        let a = om * ip / (2.0 * id);
        let w = (kt / id + a * a).sqrt();
        let tp = 2.0 * std::f64::consts::PI;
        assert!(
            (f[0] - (w - a) / tp).abs() < 1e-6 && (f[1] - (w + a) / tp).abs() < 1e-6,
            "{f:?}"
        );
    }
}
