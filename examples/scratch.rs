use gearwatch::gear::*;
fn g(teeth: u32) -> GearGeometry {
    GearGeometry { teeth, module: 2e-3, pressure_angle: 20f64.to_radians(), addendum_coef: 1.0, clearance_coef: 0.25, face_width: 20e-3, bore_radius: 16e-3, youngs_modulus: 206e9, poisson: 0.3 }
}
fn main() {
    let pair = GearPair::new(&g(55), &g(75), Method::Improved).unwrap();
    println!("eps {}", pair.contact_ratio);
    let h = MeshStiffness::build(&pair, None, 40).unwrap();
    let km = h.window_mean();
    println!("healthy {:e} {:e}", km, h.healthy_mean());
    println!("q1max {}", crack::q1_max(&pair.gear, 45f64.to_radians(), 35f64.to_radians())*1e3);
    println!("limit {}", crack::depth_limit(&pair.gear, 45f64.to_radians(), 35f64.to_radians())*1e3);
    let d = |q: f64, nu: f64, psi: f64, w: Option<f64>, e: Option<f64>| {
        let spec = CrackSpec { depth: q*1e-3, direction: nu.to_radians(), position: psi.to_radians(), width: w.map(|x| x*1e-3), end_depth: e.map(|x| x*1e-3) };
        let t = MeshStiffness::build(&pair, Some(&spec), 40).unwrap();
        (t.window_mean()/km - 1.0)*100.0
    };
    for (q, p) in [(1.28, -1.98), (2.57, -7.12), (3.85, -17.39)] { println!("depth {q}: {:.2} paper {p}", d(q, 45.0, 35.0, None, None)); }
    for (w, e, p) in [(5.0, 0.0, -1.34), (10.0, 0.0, -2.57), (20.0, 0.0, -5.05), (20.0, 3.0, -9.80)] { println!("width {w} {e}: {:.2} paper {p}", d(3.0, 45.0, 35.0, Some(w), Some(e))); }
    for (psi, p) in [(25.0, -10.66), (45.0, -8.88), (65.0, -6.90)] { println!("psi {psi}: {:.2} paper {p}", d(3.0, 45.0, psi, None, None)); }
    for (nu, p) in [(0.0, -0.06), (30.0, -4.91), (60.0, -15.49), (70.0, -18.90), (80.0, -21.27), (90.0, -20.13)] { println!("nu {nu}: {:.2} paper {p}", d(3.0, nu, 35.0, None, None)); }
}
