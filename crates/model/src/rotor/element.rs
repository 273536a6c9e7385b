//! Element matrices: the 12×12 Timoshenko shaft element (Nelson 1980; Friswell et al.
//! 2010 §5.4) and the rigid gear disk.
//!
//! Node DOF order is [x, y, z, θx, θy, θz]; an element's 12 DOFs are node i then node j.
//! Bending in the xz plane uses (x_i, θy_i, x_j, θy_j) with dx/dz = +θy; the yz plane
//! uses (y_i, θx_i, y_j, θx_j) with dy/dz = −θx, i.e. the same 4×4 blocks conjugated by
//! T = diag(1, −1, 1, −1). The gyroscopic matrix multiplies the spin Ω of the shaft and is
//! skew-symmetric: G[xz, yz] = 2·R·T and G[yz, xz] = −2·T·R with R the rotary-inertia
//! block, which for a disk reduces to G[θx, θy] = +I_p, G[θy, θx] = −I_p (eq. 26).

/// A 12×12 element matrix, row-major.
pub type Mat12 = [[f64; 12]; 12];

/// Local indices of the xz-plane bending DOFs (x_i, θy_i, x_j, θy_j).
const XZ: [usize; 4] = [0, 4, 6, 10];
/// Local indices of the yz-plane bending DOFs (y_i, θx_i, y_j, θx_j).
const YZ: [usize; 4] = [1, 3, 7, 9];
/// Sign conjugation between the planes.
const T: [f64; 4] = [1.0, -1.0, 1.0, -1.0];

/// Material of a shaft.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShaftMaterial {
    /// Young's modulus (Pa).
    pub youngs_modulus: f64,
    /// Poisson's ratio.
    pub poisson: f64,
    /// Density (kg/m³).
    pub density: f64,
}

/// The three matrices of one shaft element.
#[derive(Debug, Clone)]
pub struct ShaftElement {
    pub stiffness: Mat12,
    pub mass: Mat12,
    /// Gyroscopic matrix per unit spin (multiply by Ω in rad/s).
    pub gyroscopic: Mat12,
}

/// Cowper's shear coefficient for a solid circular section.
pub fn shear_coefficient(poisson: f64) -> f64 {
    6.0 * (1.0 + poisson) / (7.0 + 6.0 * poisson)
}

impl ShaftElement {
    /// A solid cylindrical element of diameter `d` and length `l` (m).
    pub fn new(mat: &ShaftMaterial, d: f64, l: f64) -> Self {
        let e = mat.youngs_modulus;
        let g = e / (2.0 * (1.0 + mat.poisson));
        let rho = mat.density;
        let a = std::f64::consts::PI * d * d / 4.0;
        let i = std::f64::consts::PI * d.powi(4) / 64.0;
        let j = 2.0 * i;
        let kappa = shear_coefficient(mat.poisson);
        let phi = 12.0 * e * i / (kappa * g * a * l * l);

        let kb = {
            let c = e * i / (l.powi(3) * (1.0 + phi));
            let l2 = l * l;
            [
                [12.0, 6.0 * l, -12.0, 6.0 * l],
                [6.0 * l, (4.0 + phi) * l2, -6.0 * l, (2.0 - phi) * l2],
                [-12.0, -6.0 * l, 12.0, -6.0 * l],
                [6.0 * l, (2.0 - phi) * l2, -6.0 * l, (4.0 + phi) * l2],
            ]
            .map(|r| r.map(|v| v * c))
        };
        let mt = {
            let c = rho * a * l / (840.0 * (1.0 + phi).powi(2));
            let p2 = phi * phi;
            let aa = 312.0 + 588.0 * phi + 280.0 * p2;
            let b = (44.0 + 77.0 * phi + 35.0 * p2) * l;
            let cc = 108.0 + 252.0 * phi + 140.0 * p2;
            let dd = (26.0 + 63.0 * phi + 35.0 * p2) * l;
            let ee = (8.0 + 14.0 * phi + 7.0 * p2) * l * l;
            let f = (6.0 + 14.0 * phi + 7.0 * p2) * l * l;
            [
                [aa, b, cc, -dd],
                [b, ee, dd, -f],
                [cc, dd, aa, -b],
                [-dd, -f, -b, ee],
            ]
            .map(|r| r.map(|v| v * c))
        };
        let mr = {
            let c = rho * i / (30.0 * l * (1.0 + phi).powi(2));
            let h = (3.0 - 15.0 * phi) * l;
            let ii = (4.0 + 5.0 * phi + 10.0 * phi * phi) * l * l;
            let jj = (1.0 + 5.0 * phi - 5.0 * phi * phi) * l * l;
            [
                [36.0, h, -36.0, h],
                [h, ii, -h, -jj],
                [-36.0, -h, 36.0, -h],
                [h, -jj, -h, ii],
            ]
            .map(|r| r.map(|v| v * c))
        };

        let mut k = [[0.0; 12]; 12];
        let mut m = [[0.0; 12]; 12];
        let mut gy = [[0.0; 12]; 12];
        for r in 0..4 {
            for c in 0..4 {
                k[XZ[r]][XZ[c]] = kb[r][c];
                k[YZ[r]][YZ[c]] = T[r] * kb[r][c] * T[c];
                let mm = mt[r][c] + mr[r][c];
                m[XZ[r]][XZ[c]] = mm;
                m[YZ[r]][YZ[c]] = T[r] * mm * T[c];
                gy[XZ[r]][YZ[c]] = 2.0 * mr[r][c] * T[c];
                gy[YZ[r]][XZ[c]] = -2.0 * T[r] * mr[r][c];
            }
        }
        // Axial (z) and torsion (θz): two-node rods.
        let (ka, kt) = (e * a / l, g * j / l);
        let (ma, mtor) = (rho * a * l / 6.0, rho * j * l / 6.0);
        for (dof, kk, mm) in [(2usize, ka, ma), (5usize, kt, mtor)] {
            let (p, q) = (dof, dof + 6);
            k[p][p] += kk;
            k[q][q] += kk;
            k[p][q] -= kk;
            k[q][p] -= kk;
            m[p][p] += 2.0 * mm;
            m[q][q] += 2.0 * mm;
            m[p][q] += mm;
            m[q][p] += mm;
        }
        Self {
            stiffness: k,
            mass: m,
            gyroscopic: gy,
        }
    }
}

/// A rigid disk (gear body) at a node: mass and gyroscopic matrices over the node's 6
/// DOFs; `gyroscopic` is per unit spin.
pub fn disk(mass: f64, diametral: f64, polar: f64) -> ([[f64; 6]; 6], [[f64; 6]; 6]) {
    let mut m = [[0.0; 6]; 6];
    for (i, v) in [mass, mass, mass, diametral, diametral, polar]
        .into_iter()
        .enumerate()
    {
        m[i][i] = v;
    }
    let mut g = [[0.0; 6]; 6];
    g[3][4] = polar;
    g[4][3] = -polar;
    (m, g)
}

#[cfg(test)]
mod tests {
    use super::*;

    const STEEL: ShaftMaterial = ShaftMaterial {
        youngs_modulus: 210e9,
        poisson: 0.3,
        density: 7850.0,
    };

    /// Dense solve for small systems (Gaussian elimination with partial pivoting).
    fn solve(mut a: Vec<Vec<f64>>, mut b: Vec<f64>) -> Vec<f64> {
        let n = b.len();
        for c in 0..n {
            let p = (c..n)
                .max_by(|&i, &j| a[i][c].abs().total_cmp(&a[j][c].abs()))
                .unwrap();
            a.swap(c, p);
            b.swap(c, p);
            for r in c + 1..n {
                let f = a[r][c] / a[c][c];
                for k in c..n {
                    a[r][k] -= f * a[c][k];
                }
                b[r] -= f * b[c];
            }
        }
        let mut x = vec![0.0; n];
        for r in (0..n).rev() {
            x[r] = (b[r] - (r + 1..n).map(|k| a[r][k] * x[k]).sum::<f64>()) / a[r][r];
        }
        x
    }

    /// Static tip deflection of a cantilever of `n` elements under a tip force in `dir`.
    fn cantilever_tip(n: usize, d: f64, len: f64, dir: usize) -> (f64, f64) {
        let le = len / n as f64;
        let el = ShaftElement::new(&STEEL, d, le);
        let ndof = 6 * (n + 1);
        let mut k = vec![vec![0.0; ndof]; ndof];
        for e in 0..n {
            for r in 0..12 {
                for c in 0..12 {
                    k[6 * e + r][6 * e + c] += el.stiffness[r][c];
                }
            }
        }
        // Clamp node 0.
        let free: Vec<usize> = (6..ndof).collect();
        let kr: Vec<Vec<f64>> = free
            .iter()
            .map(|&r| free.iter().map(|&c| k[r][c]).collect())
            .collect();
        let mut f = vec![0.0; free.len()];
        f[6 * n - 6 + dir] = 1000.0;
        let u = solve(kr, f);
        (
            u[6 * n - 6 + dir],
            u[6 * n - 6 + if dir == 0 { 4 } else { 3 }],
        )
    }

    #[test]
    fn timoshenko_cantilever_tip_deflection_matches_closed_form() {
        let (d, len, p): (f64, f64, f64) = (0.035, 0.1, 1000.0);
        let e = STEEL.youngs_modulus;
        let g = e / 2.6;
        let a = std::f64::consts::PI * d * d / 4.0;
        let i = std::f64::consts::PI * d.powi(4) / 64.0;
        let bending = p * len.powi(3) / (3.0 * e * i);
        let shear = p * len / (shear_coefficient(0.3) * g * a);
        let exact = bending + shear;
        let slope = p * len * len / (2.0 * e * i);
        for n in [1, 3, 7] {
            let (dx, ty) = cantilever_tip(n, d, len, 0);
            assert!((dx / exact - 1.0).abs() < 1e-9, "n={n}: {dx} vs {exact}");
            assert!((ty / slope - 1.0).abs() < 1e-9, "xz slope is +θy");
            let (dy, tx) = cantilever_tip(n, d, len, 1);
            assert!((dy / exact - 1.0).abs() < 1e-9);
            assert!((tx / -slope - 1.0).abs() < 1e-9, "yz slope is −θx");
        }
        // Shear matters for these short, thick elements.
        assert!(shear / bending > 0.05);
    }

    #[test]
    fn mass_matrix_carries_the_element_mass_and_gyroscopic_is_skew() {
        let (d, l) = (0.03, 0.01);
        let el = ShaftElement::new(&STEEL, d, l);
        let mass = STEEL.density * std::f64::consts::PI * d * d / 4.0 * l;
        // Rigid translation in x: u = 1 at x_i and x_j.
        let rigid = |m: &Mat12, dof: usize| {
            m[dof][dof] + m[dof][dof + 6] + m[dof + 6][dof] + m[dof + 6][dof + 6]
        };
        for dof in [0, 1, 2] {
            assert!(
                (rigid(&el.mass, dof) / mass - 1.0).abs() < 1e-12,
                "dof {dof}"
            );
        }
        for r in 0..12 {
            for c in 0..12 {
                assert!((el.gyroscopic[r][c] + el.gyroscopic[c][r]).abs() < 1e-18);
                assert!((el.mass[r][c] - el.mass[c][r]).abs() < 1e-18);
                assert!((el.stiffness[r][c] - el.stiffness[c][r]).abs() < 1e-3);
            }
        }
        // The shaft's gyroscopic sign agrees with the disk's: for rigid tilts a (about x,
        // θx = 1, y = −z) and b (about y, θy = 1, x = z), aᵀ·G·b is the polar inertia.
        let mut a = [0.0; 12];
        let mut b = [0.0; 12];
        a[3] = 1.0;
        a[9] = 1.0;
        a[7] = -l;
        b[4] = 1.0;
        b[10] = 1.0;
        b[6] = l;
        let agb: f64 = (0..12)
            .flat_map(|r| (0..12).map(move |c| (r, c)))
            .map(|(r, c)| a[r] * el.gyroscopic[r][c] * b[c])
            .sum();
        let polar = STEEL.density * 2.0 * std::f64::consts::PI * d.powi(4) / 64.0 * l;
        assert!((agb / polar - 1.0).abs() < 1e-9, "{agb} vs {polar}");
    }
}
