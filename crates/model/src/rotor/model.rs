//! Assembly of the two-shaft geared rotor (the paper's section 3, Table 2): Timoshenko
//! shaft elements, gear disks, bearings, the mesh coupling vector of eq. (27), load
//! torques, the rigid rolling mode, and the measurement channels.
//!
//! Global DOFs: shaft 1's nodes, then shaft 2's, 6 per node [x, y, z, θx, θy, θz]. Both
//! shafts share one frame; gear 2 sits at +x of gear 1 (α12 = 0). The mesh deflection is
//! p12 = Vᵀu − e12 with V = [−sin ψ, cos ψ, 0, 0, 0, σ·r_b1 | sin ψ, −cos ψ, 0, 0, 0, σ·r_b2]
//! over the two gear nodes (reference sheet), so the mesh stiffness matrix is k12·V·Vᵀ.
//! Rigid rolling θz2 = −(r_b1/r_b2)·θz1 gives p12 = 0: that free mode is [`RotorModel::rigid`].
//! The load torques are in balance, T2 = T1·r_b2/r_b1 with the signs of eq. (26).
//! The gyroscopic matrix is per unit spin of shaft 1; shaft 2 turns the other way at
//! Ω·N1/N2, which is folded into it.

use super::element::{ShaftElement, ShaftMaterial, disk};
use super::spec::{Gearbox, Rotation, ShaftLayout};
use faer::Mat;

/// One measurement channel: acceleration of a DOF.
#[derive(Debug, Clone, PartialEq)]
pub struct Channel {
    /// Name, e.g. `driving_node13_x`.
    pub name: String,
    /// Global DOF index.
    pub dof: usize,
}

/// The assembled linear model (constant parts; the mesh stiffness is added by callers).
#[derive(Debug, Clone)]
pub struct RotorModel {
    /// Number of DOFs.
    pub ndof: usize,
    /// Mass matrix (shafts + disks).
    pub mass: Mat<f64>,
    /// Stiffness of shafts and bearings (no mesh).
    pub stiffness: Mat<f64>,
    /// Gyroscopic matrix per rad/s of shaft 1 (shaft 2's opposite spin folded in).
    pub gyroscopic: Mat<f64>,
    /// Mesh coupling vector V (dense, `ndof` long).
    pub mesh: Vec<f64>,
    /// Load torques as a force vector (N·m on the gears' θz).
    pub load: Vec<f64>,
    /// The rigid rolling mode (θz of shaft 1 = 1, of shaft 2 = −r_b1/r_b2).
    pub rigid: Vec<f64>,
    /// Acceleration channels (x, y at each bearing node).
    pub channels: Vec<Channel>,
    /// Base DOF of each gear's node.
    pub gear_dof: [usize; 2],
    /// Base radii (m).
    pub base_radius: [f64; 2],
    /// Equivalent mass of the mesh, I1·I2 / (I1·r_b2² + I2·r_b1²) (kg).
    pub mesh_mass: f64,
    /// Nodes per shaft.
    pub nodes: [usize; 2],
}

/// Relative stiffness multipliers per bearing (x and y), in channel order: the plant's
/// bearing scatter. `None` everywhere means nominal.
pub type BearingScale = Vec<[f64; 2]>;

fn node_positions(s: &ShaftLayout) -> Vec<(f64, f64)> {
    // (element length, diameter) per element, metres.
    s.segments
        .iter()
        .flat_map(|seg| {
            let l = seg.length / seg.elements as f64;
            std::iter::repeat_n((l, seg.diameter), seg.elements)
        })
        .collect()
}

impl RotorModel {
    /// Assembles the model of `gb` under load torque `load_nm` on the driving shaft;
    /// `bearing_scale` (one entry per bearing, driving shaft first) scales each
    /// bearing's radial stiffness.
    pub fn new(gb: &Gearbox, load_nm: f64, bearing_scale: Option<&BearingScale>) -> Self {
        let mat: ShaftMaterial = gb.material;
        let shafts = [&gb.shafts[0], &gb.shafts[1]];
        let elems: Vec<Vec<(f64, f64)>> = shafts.iter().map(|s| node_positions(s)).collect();
        let nodes = [elems[0].len() + 1, elems[1].len() + 1];
        let ndof = 6 * (nodes[0] + nodes[1]);
        let mut m = Mat::<f64>::zeros(ndof, ndof);
        let mut k = Mat::<f64>::zeros(ndof, ndof);
        let mut g = Mat::<f64>::zeros(ndof, ndof);
        let [g1, g2] = &gb.gears;
        let spin = [1.0, -(g1.teeth as f64) / g2.teeth as f64];
        for (si, es) in elems.iter().enumerate() {
            let base = if si == 0 { 0 } else { 6 * nodes[0] };
            for (ei, &(l, d)) in es.iter().enumerate() {
                let el = ShaftElement::new(&mat, d, l);
                let o = base + 6 * ei;
                for r in 0..12 {
                    for c in 0..12 {
                        m[(o + r, o + c)] += el.mass[r][c];
                        k[(o + r, o + c)] += el.stiffness[r][c];
                        g[(o + r, o + c)] += spin[si] * el.gyroscopic[r][c];
                    }
                }
            }
        }
        let gear_dof = [
            6 * (shafts[0].gear_node - 1),
            6 * (nodes[0] + shafts[1].gear_node - 1),
        ];
        for (i, body) in gb.bodies.iter().enumerate() {
            let (dm, dg) = disk(body.mass, body.inertia_xy, body.inertia_z);
            let o = gear_dof[i];
            for r in 0..6 {
                for c in 0..6 {
                    m[(o + r, o + c)] += dm[r][c];
                    g[(o + r, o + c)] += spin[i] * dg[r][c];
                }
            }
        }
        let b = &gb.bearings;
        let kb = [b.k_xx, b.k_yy, b.k_zz, b.k_theta_x, b.k_theta_y, 0.0];
        let mut channels = Vec::new();
        let mut bi = 0;
        for (si, (name, s)) in [("driving", shafts[0]), ("driven", shafts[1])]
            .into_iter()
            .enumerate()
        {
            let base = if si == 0 { 0 } else { 6 * nodes[0] };
            for &n in &s.bearing_nodes {
                let o = base + 6 * (n - 1);
                let scale = bearing_scale
                    .and_then(|v| v.get(bi))
                    .copied()
                    .unwrap_or([1.0, 1.0]);
                for (d, kv) in kb.iter().enumerate() {
                    let f = if d < 2 { scale[d] } else { 1.0 };
                    k[(o + d, o + d)] += kv * f;
                }
                channels.push(Channel {
                    name: format!("{name}_node{n}_x"),
                    dof: o,
                });
                channels.push(Channel {
                    name: format!("{name}_node{n}_y"),
                    dof: o + 1,
                });
                bi += 1;
            }
        }
        let alpha = g1.pressure_angle;
        let (psi, sigma) = match gb.rotation {
            Rotation::Counterclockwise => (-alpha, 1.0),
            Rotation::Clockwise => (alpha - std::f64::consts::PI, -1.0),
        };
        let rb = [g1.base_radius(), g2.base_radius()];
        let mut v = vec![0.0; ndof];
        let (s, c) = psi.sin_cos();
        v[gear_dof[0]] = -s;
        v[gear_dof[0] + 1] = c;
        v[gear_dof[0] + 5] = sigma * rb[0];
        v[gear_dof[1]] = s;
        v[gear_dof[1] + 1] = -c;
        v[gear_dof[1] + 5] = sigma * rb[1];
        let t1 = load_nm;
        let mut load = vec![0.0; ndof];
        load[gear_dof[0] + 5] = sigma * t1;
        load[gear_dof[1] + 5] = sigma * t1 * rb[1] / rb[0];
        let mut rigid = vec![0.0; ndof];
        for n in 0..nodes[0] {
            rigid[6 * n + 5] = 1.0;
        }
        for n in 0..nodes[1] {
            rigid[6 * (nodes[0] + n) + 5] = -rb[0] / rb[1];
        }
        let (i1, i2) = (gb.bodies[0].inertia_z, gb.bodies[1].inertia_z);
        let mesh_mass = i1 * i2 / (i1 * rb[1] * rb[1] + i2 * rb[0] * rb[0]);
        Self {
            ndof,
            mass: m,
            stiffness: k,
            gyroscopic: g,
            mesh: v,
            load,
            rigid,
            channels,
            gear_dof,
            base_radius: rb,
            mesh_mass,
            nodes,
        }
    }

    /// Index of a channel by name.
    pub fn channel(&self, name: &str) -> Option<usize> {
        self.channels.iter().position(|c| c.name == name)
    }

    /// Stiffness with a mesh stiffness `k_mesh` added: K0 + k·V·Vᵀ.
    pub fn stiffness_with_mesh(&self, k_mesh: f64) -> Mat<f64> {
        let mut k = self.stiffness.clone();
        let v = &self.mesh;
        let nz: Vec<usize> = (0..self.ndof).filter(|&i| v[i] != 0.0).collect();
        for &i in &nz {
            for &j in &nz {
                k[(i, j)] += k_mesh * v[i] * v[j];
            }
        }
        k
    }

    /// Mesh deflection p12 = Vᵀu (without transmission error).
    pub fn mesh_deflection(&self, u: &[f64]) -> f64 {
        self.mesh.iter().zip(u).map(|(a, b)| a * b).sum()
    }
}
