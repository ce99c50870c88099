use poresph::{load_scene, Simulation};
fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let steps: u64 = args[0].parse().unwrap();
    let o: Vec<String> = args[1..].to_vec();
    let mut sim = Simulation::new(load_scene("square-lattice", &o).unwrap());
    for _ in 0..steps { sim.step(f64::INFINITY, false).unwrap(); }
    let p = &sim.particles; let dx = sim.scene.dx;
    let mut hist = vec![0usize; 12];
    let mut dmin = f64::INFINITY;
    let mut vol_near = 0.0; let mut n_near = 0;
    for i in 0..p.n_fluid {
        let d = sim.surfaces.signed_distance([p.x[i], p.y[i]]) / dx;
        dmin = dmin.min(d);
        let k = ((d / 0.25) as usize).min(11);
        hist[k] += 1;
        if d < 1.0 { vol_near += p.mass[i] / p.rho[i]; n_near += 1; }
    }
    println!("steps {} v {:.5e} dmin {:.3} hist(0.25dx bins) {:?} near-wall n {} mean V/dx2 {:.4}", steps, sim.darcy_velocity()[0], dmin, hist, n_near, vol_near / n_near as f64 / (dx*dx));
}
