//! The learnt template of a baseline: the repeatable part of the model residual per
//! revolution of the hunting cycle, as a quadratic in the revolution's speed deviation
//! (its own file so that the baseline and the calibration of a predicted one can both
//! use it without importing each other).

/// The repeatable part of the model residual: per hunting-cycle slot, a quadratic in
/// the revolution's relative speed deviation δ (the plant's transmission-error response
/// moves with speed near resonances: a ±0.3 % speed fluctuation changes it by several
/// m/s², far more than a small crack's signature).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Template {
    /// `[slot][term][bin]`, terms 1, u, u² with u = δ / scale.
    pub coef: Vec<[Vec<f64>; 3]>,
    pub scale: f64,
}

impl Template {
    /// Least squares per slot and bin from (slot, δ, revolution) samples; a small ridge
    /// keeps it defined when the speed never varied.
    pub(super) fn fit(h: usize, bins: usize, data: &[(usize, f64, Vec<f64>)]) -> Self {
        let n = data.len().max(1) as f64;
        let mean_d = data.iter().map(|d| d.1).sum::<f64>() / n;
        let var = data.iter().map(|d| (d.1 - mean_d).powi(2)).sum::<f64>() / n;
        let scale = var.sqrt().max(1e-6);
        let mut coef = Vec::with_capacity(h);
        for slot in 0..h {
            let rows: Vec<(&Vec<f64>, [f64; 3])> = data
                .iter()
                .filter(|d| d.0 == slot)
                .map(|d| {
                    let u = d.1 / scale;
                    (&d.2, [1.0, u, u * u])
                })
                .collect();
            let mut a = nalgebra::Matrix3::<f64>::zeros();
            for (_, x) in &rows {
                for i in 0..3 {
                    for j in 0..3 {
                        a[(i, j)] += x[i] * x[j];
                    }
                }
            }
            let ridge = 1e-3 * rows.len().max(1) as f64;
            a[(1, 1)] += ridge;
            a[(2, 2)] += ridge;
            a[(0, 0)] += 1e-12;
            let inv = a.try_inverse().unwrap_or_else(nalgebra::Matrix3::zeros);
            let mut c: [Vec<f64>; 3] = [vec![0.0; bins], vec![0.0; bins], vec![0.0; bins]];
            for (r, x) in &rows {
                // weights w_t = inv · x: coefficient t gets w_t · r.
                let w = inv * nalgebra::Vector3::new(x[0], x[1], x[2]);
                for t in 0..3 {
                    for (cj, rj) in c[t].iter_mut().zip(r.iter()) {
                        *cj += w[t] * rj;
                    }
                }
            }
            coef.push(c);
        }
        Self { coef, scale }
    }

    /// A template predicting 0 everywhere (`h` slots of `bins`).
    pub fn zero(h: usize, bins: usize) -> Self {
        Self {
            coef: (0..h)
                .map(|_| [vec![0.0; bins], vec![0.0; bins], vec![0.0; bins]])
                .collect(),
            scale: 1.0,
        }
    }

    /// The repeatable residual of `slot` at speed deviation `delta`, into `out`.
    pub fn predict(&self, slot: usize, delta: f64, out: &mut Vec<f64>) {
        let u = delta / self.scale;
        let [c0, c1, c2] = &self.coef[slot];
        out.clear();
        out.extend((0..c0.len()).map(|j| c0[j] + u * (c1[j] + u * c2[j])));
    }
}
