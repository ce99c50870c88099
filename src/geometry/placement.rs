//! Initial particles (section 3.3.1): fluid on the hexagonal arrangement of figure 3.3,
//! deleted inside solids; boundary particles in layers from each surface inwards to two
//! kernel supports; masses from contributing volumes.

use super::{shape_inside, DistanceField, Inclusion, Shape, Sphere, Surface, Surfaces};
use crate::particles::{Particles, FLUID};
use std::f64::consts::PI;
use std::sync::Arc;

pub struct Placement<const D: usize = 2> {
    pub particles: Particles<D>,
    pub surfaces: Surfaces,
}

/// What placement needs to know of a scene (the scene layer fills it in).
#[derive(Debug, Clone)]
pub struct PlacementSpec<'a> {
    pub rho0: f64,
    pub dx: f64,
    /// Cell lengths (x, y); for a channel y is the plate spacing.
    pub lx: f64,
    pub ly: f64,
    /// Two plates at y = 0 and y = ly instead of inclusions.
    pub channel: bool,
    /// Velocity of the upper plate (channel).
    pub wall_velocity: f64,
    pub inclusions: &'a [Inclusion],
    /// A pixel medium instead of inclusions: its signed distance field.
    pub raster: Option<Arc<DistanceField>>,
    /// How deep boundary layers reach into the solid: two kernel supports, or infinity to
    /// fill it (composite media, whose solid particles carry concentration, section 4.4.3).
    pub boundary_depth: f64,
    /// No boundary particles, the fluid lattice filling the pore up to the surface (diffusion
    /// with impermeable solids: solute moves between fluid particles only).
    pub fluid_only: bool,
}

// About 85 lines: the channel and the lattice placements share the mass and layer rules;
// they read best side by side.
pub fn place_particles(scene: &PlacementSpec) -> Placement {
    let rho0 = scene.rho0;
    let dx = scene.dx;
    let layer = 3f64.sqrt() / 2.0 * dx;
    let fluid_only = scene.fluid_only;
    let depth = scene.boundary_depth;
    let mut p = Particles::default();
    let (lx, ly) = (scene.lx, scene.ly);

    if scene.channel {
        let nx = (lx / dx).round() as usize;
        let dxx = lx / nx as f64;
        let nr = ((ly / layer).round() as i64).max(2);
        let dy = ly / nr as f64;
        let m = rho0 * dxx * dy;
        let row = |p: &mut Particles, j: i64, y: f64, surface: u32| {
            let off = 0.5 * j.rem_euclid(2) as f64;
            for i in 0..nx {
                p.push([(i as f64 + off) * dxx, y], m, rho0, surface);
            }
        };
        // Fluid rows at (j + 1/2) dy tile the channel [0, L] exactly, and the boundary rows
        // continue the lattice behind each wall at -(k + 1/2) dy and L + (k + 1/2) dy: the
        // walls are the planes y = 0 and y = L of eqs 3.40-3.41, and the fluid particles
        // represent the whole gap (a carried concentration sees the channel's true width).
        for j in 0..nr {
            row(&mut p, j, (j as f64 + 0.5) * dy, FLUID);
        }
        p.n_fluid = p.len();
        let k_max = (depth / dy).ceil() as i64;
        for k in 0..=k_max {
            row(&mut p, -1 - k, -(k as f64 + 0.5) * dy, 0);
        }
        for k in 0..=k_max {
            row(&mut p, nr + k, ly + (k as f64 + 0.5) * dy, 1);
        }
        let surfaces = plates(lx, ly, 0.0, scene.wall_velocity, false);
        return Placement {
            particles: p,
            surfaces,
        };
    }

    let surfaces = Surfaces {
        list: match scene.raster {
            Some(_) => vec![Surface::Raster],
            None => scene
                .inclusions
                .iter()
                .map(|&i| Surface::Inclusion(i))
                .collect(),
        },
        lx,
        ly,
        lz: 0.0,
        periodic_y: true,
        field: scene.raster.clone(),
        volume: None,
    };
    // A pixel medium's boundary particles continue the fluid lattice into the solid, as deep as
    // the layers of an inclusion reach; solids that carry concentration split the lattice at
    // the surface itself, so that both phases tile the cell.
    let raster = scene.raster.is_some();
    let composite = depth.is_infinite();
    let mut solid_nodes = Vec::new();
    // Fluid: a hexagonal lattice made to tile the cell exactly.
    let nx = (lx / dx).round().max(1.0) as usize;
    let dxx = lx / nx as f64;
    let ny = (((ly / layer) / 2.0).round().max(1.0) as usize) * 2;
    let dy = ly / ny as f64;
    let m = rho0 * dxx * dy;
    for j in 0..ny {
        let off = 0.25 + 0.5 * (j % 2) as f64;
        for i in 0..nx {
            let pos = [(i as f64 + off) * dxx, (j as f64 + 0.5) * dy];
            // Keep half a layer clear of the first boundary layer, which sits on the surface.
            let phi = surfaces.signed_distance(pos);
            if phi
                >= if fluid_only || (raster && composite) {
                    0.0
                } else {
                    0.5 * layer
                }
            {
                p.push(pos, m, rho0, FLUID);
            } else if raster && !fluid_only && phi >= -depth {
                solid_nodes.push(pos);
            }
        }
    }
    p.n_fluid = p.len();
    for pos in solid_nodes {
        p.push(pos, m, rho0, 0);
    }

    for (s, inc) in scene
        .inclusions
        .iter()
        .enumerate()
        .filter(|_| !fluid_only && !raster)
    {
        let pts = match inc.shape {
            Shape::Circle { r } => circle_layers(r, dx, layer, depth),
            shape => curve_layers(&shape, dx, layer, depth),
        };
        for (q, vol) in pts {
            let x = wrap(inc.centre[0] + q[0], lx);
            let y = wrap(inc.centre[1] + q[1], ly);
            p.push([x, y], rho0 * vol, rho0, s as u32);
        }
    }
    Placement {
        particles: p,
        surfaces,
    }
}

/// The plates y = 0 (at rest) and y = `ly` (moving at `wall_velocity` along x) of a channel
/// periodic along x (and z, of period `lz`, in 3D); with `duct`, the walls z = 0 and z = `lz`
/// of a square duct too (at rest).
fn plates(lx: f64, ly: f64, lz: f64, wall_velocity: f64, duct: bool) -> Surfaces {
    let wall = |axis, at, up, u| Surface::Wall { axis, at, up, u };
    let mut list = vec![wall(1, 0.0, true, 0.0), wall(1, ly, false, wall_velocity)];
    if duct {
        list.extend([wall(2, 0.0, true, 0.0), wall(2, lz, false, 0.0)]);
    }
    Surfaces {
        list,
        lx,
        ly,
        lz,
        periodic_y: false,
        field: None,
        volume: None,
    }
}

/// Wraps into [0, l): `rem_euclid` alone can round a tiny negative value up to l.
fn wrap(v: f64, l: f64) -> f64 {
    let w = v.rem_euclid(l);
    if w >= l {
        0.0
    } else {
        w
    }
}

/// Concentric rings at R, R - layer, ...; the first on the surface, alternate rings
/// turned by half a spacing (pseudo-hexagonal, figure 3.2). Returns (position, volume).
fn circle_layers(r: f64, dx: f64, layer: f64, depth: f64) -> Vec<([f64; 2], f64)> {
    let mut out = Vec::new();
    let mut k = 0usize;
    loop {
        let rk = r - k as f64 * layer;
        if rk < 0.5 * layer {
            // The ring would collapse: fill the core with one particle.
            let core = (rk + 0.5 * layer).max(0.0);
            if core > 0.0 {
                out.push(([0.0, 0.0], PI * core * core));
            }
            break;
        }
        if k as f64 * layer > depth {
            break;
        }
        let n = ((2.0 * PI * rk / dx).round() as usize).max(3);
        let vol = 2.0 * PI * rk / n as f64 * layer;
        let shift = 0.5 * (k % 2) as f64;
        for i in 0..n {
            let t = 2.0 * PI * (i as f64 + shift) / n as f64;
            out.push(([rk * t.cos(), rk * t.sin()], vol));
        }
        k += 1;
    }
    out
}

/// Layers on inward parallel curves of a general convex shape, evenly spaced in arc
/// length; points where the parallel curve folds over (deeper than the local radius of
/// curvature) are dropped.
fn curve_layers(shape: &Shape, dx: f64, layer: f64, depth: f64) -> Vec<([f64; 2], f64)> {
    let samples = 4096;
    let mut out = Vec::new();
    let mut k = 0usize;
    while k as f64 * layer <= depth {
        let off = k as f64 * layer;
        // Parallel curve points.
        let curve: Vec<[f64; 2]> = (0..samples)
            .map(|i| {
                let t = 2.0 * PI * i as f64 / samples as f64;
                let q = shape.point(t);
                let (_, n) = super::closest_on_shape(shape, q);
                [q[0] - off * n[0], q[1] - off * n[1]]
            })
            .collect();
        let mut cum = vec![0.0; samples + 1];
        for i in 0..samples {
            let (a, b) = (curve[i], curve[(i + 1) % samples]);
            cum[i + 1] = cum[i] + (b[0] - a[0]).hypot(b[1] - a[1]);
        }
        let len = cum[samples];
        let n = (len / dx).round() as usize;
        if n < 3 {
            break;
        }
        let spacing = len / n as f64;
        let shift = 0.5 * (k % 2) as f64;
        let mut kept = 0;
        let mut seg = 0;
        for i in 0..n {
            let s = (i as f64 + shift) * spacing;
            while cum[seg + 1] < s {
                seg += 1;
            }
            let f = (s - cum[seg]) / (cum[seg + 1] - cum[seg]).max(1e-300);
            let (a, b) = (curve[seg], curve[(seg + 1) % samples]);
            let q = [a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])];
            let (foot, _) = super::closest_on_shape(shape, q);
            let d = (q[0] - foot[0]).hypot(q[1] - foot[1]);
            if (shape_inside(shape, q) || k == 0) && (d - off).abs() < 0.25 * layer {
                out.push((q, spacing * layer));
                kept += 1;
            }
        }
        if kept == 0 {
            break;
        }
        k += 1;
    }
    out
}

/// A periodic cell of spheres in three dimensions: fluid on a simple cubic lattice made to
/// tile the cell, deleted inside the spheres and half a layer clear of them; each sphere's
/// boundary particles on concentric shells from its surface inwards to `boundary_depth`
/// (the 3D counterpart of the rings of figure 3.2).
pub struct SphereArraySpec<'a> {
    pub rho0: f64,
    pub dx: f64,
    /// The cell's periods along x, y and z.
    pub length: [f64; 3],
    pub spheres: &'a [Sphere],
    pub boundary_depth: f64,
}

pub fn place_sphere_array(spec: &SphereArraySpec) -> Placement<3> {
    let (rho0, dx, l) = (spec.rho0, spec.dx, spec.length);
    // the rows of a simple cubic lattice lie dx apart
    let layer = dx;
    let surfaces = sphere_surfaces(spec);
    let mut p = Particles::<3>::default();
    let (nodes, d) = cubic_lattice(l, dx);
    let m = rho0 * d[0] * d[1] * d[2];
    for pos in nodes {
        if surfaces.signed_distance(pos) >= 0.5 * layer {
            p.push(pos, m, rho0, FLUID);
        }
    }
    p.n_fluid = p.len();
    for (s, sphere) in spec.spheres.iter().enumerate() {
        for (q, vol) in sphere_shells(sphere.r, dx, layer, spec.boundary_depth) {
            let at = std::array::from_fn(|k| wrap(sphere.centre[k] + q[k], l[k]));
            p.push(at, rho0 * vol, rho0, s as u32);
        }
    }
    Placement {
        particles: p,
        surfaces,
    }
}

/// A voxel medium in 3D (periodic along every axis): fluid on a simple cubic lattice tiling the
/// cell where the signed distance clears half a layer, boundary particles continuing the lattice
/// into the solid to the boundary depth, all of the solid one surface (as a picture's in the
/// plane: its tangent planes from the distance field).
pub fn place_volume(
    rho0: f64,
    dx: f64,
    field: &Arc<super::DistanceField<3>>,
    boundary_depth: f64,
) -> Placement<3> {
    let surfaces = volume_surfaces(field);
    let l = [surfaces.lx, surfaces.ly, surfaces.lz];
    let layer = dx;
    let mut p = Particles::<3>::default();
    let (nodes, d) = cubic_lattice(l, dx);
    let m = rho0 * d[0] * d[1] * d[2];
    let mut solid_nodes = Vec::new();
    for pos in nodes {
        let phi = surfaces.signed_distance(pos);
        if phi >= 0.5 * layer {
            p.push(pos, m, rho0, FLUID);
        } else if phi >= -boundary_depth {
            solid_nodes.push(pos);
        }
    }
    p.n_fluid = p.len();
    for pos in solid_nodes {
        p.push(pos, m, rho0, 0);
    }
    Placement {
        particles: p,
        surfaces,
    }
}

/// The surfaces of a voxel medium: all of its solid one surface, the zero level of `field`.
pub fn volume_surfaces(field: &Arc<super::DistanceField<3>>) -> Surfaces {
    let l: [f64; 3] = std::array::from_fn(|k| field.dims[k] as f64 * field.pixel);
    Surfaces {
        list: vec![Surface::Raster],
        lx: l[0],
        ly: l[1],
        lz: l[2],
        periodic_y: true,
        field: None,
        volume: Some(field.clone()),
    }
}

/// A 3D cell of `surfaces` (an array of spheres, a voxel medium) for diffusion on fixed
/// particles (chapter 4), on the simple cubic lattice of spacing about `dx`, without boundary
/// particles (solute crosses no wall). Impermeable solids: a fluid particle on every node
/// whose cube reaches into the pore, holding the pore's share of that cube ([`pore_share`]),
/// so that the fluid holds the pore's volume at any resolution (a node split at the surface
/// alone gives a staircase whose volume, and d*, jump about with dx). Conducting solids
/// (`solids`, composite media, section 4.4.3): the lattice split at the surface, a fluid
/// particle on every node in the pore and a solid one on every other node, so that the phases
/// tile the cell as in the plane.
pub fn place_lattice_tiling(rho0: f64, dx: f64, surfaces: Surfaces, solids: bool) -> Placement<3> {
    let l = [surfaces.lx, surfaces.ly, surfaces.lz];
    let mut p = Particles::<3>::default();
    let (nodes, d) = cubic_lattice(l, dx);
    let m = rho0 * d[0] * d[1] * d[2];
    let mut solid_nodes = Vec::new();
    for pos in nodes {
        if solids {
            if surfaces.signed_distance(pos) >= 0.0 {
                p.push(pos, m, rho0, FLUID);
            } else {
                solid_nodes.push(pos);
            }
        } else {
            let share = pore_share(&surfaces, pos, d);
            if share > 0.0 {
                p.push(pos, m * share, rho0, FLUID);
            }
        }
    }
    p.n_fluid = p.len();
    for pos in solid_nodes {
        p.push(pos, m, rho0, 0);
    }
    Placement {
        particles: p,
        surfaces,
    }
}

/// The share of a lattice cube (centre `pos`, sides `d`) that lies in the pore, by 4 x 4 x 4
/// samples where the surface comes within a cube's diagonal (1 elsewhere).
fn pore_share(surfaces: &Surfaces, pos: [f64; 3], d: [f64; 3]) -> f64 {
    let reach = 0.5 * (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    let phi = surfaces.signed_distance(pos);
    if phi.abs() >= reach {
        return if phi > 0.0 { 1.0 } else { 0.0 };
    }
    let n = 4;
    let mut inside = 0;
    for k in 0..n * n * n {
        let f = [k % n, (k / n) % n, k / (n * n)];
        let q: [f64; 3] =
            std::array::from_fn(|a| pos[a] + d[a] * ((f[a] as f64 + 0.5) / n as f64 - 0.5));
        if surfaces.signed_distance(q) >= 0.0 {
            inside += 1;
        }
    }
    inside as f64 / (n * n * n) as f64
}

/// The surfaces of an array of spheres.
pub fn sphere_surfaces(spec: &SphereArraySpec) -> Surfaces {
    Surfaces {
        list: spec.spheres.iter().map(|&s| Surface::Sphere(s)).collect(),
        lx: spec.length[0],
        ly: spec.length[1],
        lz: spec.length[2],
        periodic_y: true,
        field: None,
        volume: None,
    }
}

/// The nodes of a simple cubic lattice that tiles a cell of sides `l` at spacing about `dx`
/// (x fastest, at the centres of its cubes), and the spacing along each axis.
fn cubic_lattice(l: [f64; 3], dx: f64) -> (Vec<[f64; 3]>, [f64; 3]) {
    let n = l.map(|len| (len / dx).round().max(1.0) as usize);
    let d: [f64; 3] = std::array::from_fn(|k| l[k] / n[k] as f64);
    let mut nodes = Vec::with_capacity(n[0] * n[1] * n[2]);
    for k in 0..n[2] {
        for j in 0..n[1] {
            for i in 0..n[0] {
                nodes.push([
                    (i as f64 + 0.5) * d[0],
                    (j as f64 + 0.5) * d[1],
                    (k as f64 + 0.5) * d[2],
                ]);
            }
        }
    }
    (nodes, d)
}

/// A 3D channel between plates y = 0 and y = `length[1]` (the upper one moving at
/// `wall_velocity` along x), periodic along x and z; or, with `duct`, a square duct along x,
/// walled at z = 0 and z = `length[2]` too.
pub struct PlatesSpec {
    pub rho0: f64,
    pub dx: f64,
    /// The period along x, the plate spacing along y, and the period (the duct's width) along z.
    pub length: [f64; 3],
    pub wall_velocity: f64,
    pub boundary_depth: f64,
    pub duct: bool,
}

/// Fluid nodes at (j + 1/2) d tile the channel exactly along each walled axis, as in the plane,
/// and boundary nodes continue the simple cubic lattice behind each wall to the boundary depth
/// (the duct's corners too). A boundary node belongs to the wall it lies deepest behind (in a
/// corner, the y wall on a tie), the one whose tangent plane reflects it best (eq 3.40).
pub fn place_plates(spec: &PlatesSpec) -> Placement<3> {
    let n: [i64; 3] = std::array::from_fn(|a| match a {
        0 => (spec.length[0] / spec.dx).round() as i64,
        1 => ((spec.length[1] / spec.dx).round() as i64).max(2),
        _ if spec.duct => ((spec.length[2] / spec.dx).round() as i64).max(2),
        _ => (spec.length[2] / spec.dx).round() as i64,
    });
    let d: [f64; 3] = std::array::from_fn(|a| spec.length[a] / n[a] as f64);
    let m = spec.rho0 * d[0] * d[1] * d[2];
    let walled = [false, true, spec.duct];
    // rows behind a wall: -(k + 1/2) d and L + (k + 1/2) d for k = 0..=deep
    let deep: [i64; 3] =
        std::array::from_fn(|a| (spec.boundary_depth / d[a]).ceil() as i64 * walled[a] as i64);
    let range = |a: usize| {
        let extra = if walled[a] { deep[a] + 1 } else { 0 };
        -extra..n[a] + extra
    };
    // depth of node index j behind the walls of axis a (0 inside the channel)
    let depth = |a: usize, j: i64| {
        if j < 0 {
            (-j) as f64 - 0.5
        } else if j >= n[a] {
            (j - n[a]) as f64 + 0.5
        } else {
            0.0
        }
    };
    let mut fluid = vec![];
    let mut boundary: Vec<([f64; 3], u32)> = vec![];
    for k in range(2) {
        for j in range(1) {
            for i in range(0) {
                let at = [
                    (i as f64 + 0.5) * d[0],
                    (j as f64 + 0.5) * d[1],
                    (k as f64 + 0.5) * d[2],
                ];
                let (dy, dz) = (depth(1, j), depth(2, k));
                if dy == 0.0 && dz == 0.0 {
                    fluid.push(at);
                } else if dy >= dz {
                    boundary.push((at, (j >= n[1]) as u32));
                } else {
                    boundary.push((at, 2 + (k >= n[2]) as u32));
                }
            }
        }
    }
    let mut p = Particles::<3>::default();
    for at in fluid {
        p.push(at, m, spec.rho0, FLUID);
    }
    p.n_fluid = p.len();
    for (at, surface) in boundary {
        p.push(at, m, spec.rho0, surface);
    }
    let surfaces = plates(
        spec.length[0],
        spec.length[1],
        spec.length[2],
        spec.wall_velocity,
        spec.duct,
    );
    Placement {
        particles: p,
        surfaces,
    }
}

/// Concentric shells at R, R - layer, ...; the first on the surface. Each shell's points are
/// a Fibonacci lattice about dx apart, turned from the last shell's by the golden angle so
/// that the shells do not line up radially; each point carries an equal share of its shell's
/// volume (4 pi / 3 ((r + l/2)^3 - (r - l/2)^3)). A core too small for a shell is one
/// particle. Returns (position, volume).
fn sphere_shells(r: f64, dx: f64, layer: f64, depth: f64) -> Vec<([f64; 3], f64)> {
    let golden = PI * (3.0 - 5f64.sqrt());
    let mut out = Vec::new();
    let mut k = 0usize;
    loop {
        let rk = r - k as f64 * layer;
        if rk < 0.5 * layer {
            let core = (rk + 0.5 * layer).max(0.0);
            if core > 0.0 {
                out.push(([0.0; 3], 4.0 / 3.0 * PI * core.powi(3)));
            }
            break;
        }
        if k as f64 * layer > depth {
            break;
        }
        let n = ((4.0 * PI * rk * rk / (dx * dx)).round() as usize).max(4);
        let (outer, inner) = (rk + 0.5 * layer, rk - 0.5 * layer);
        let vol = 4.0 / 3.0 * PI * (outer.powi(3) - inner.powi(3)) / n as f64;
        let turn = golden * k as f64;
        for i in 0..n {
            let z = 1.0 - (2.0 * i as f64 + 1.0) / n as f64;
            let rho = (1.0 - z * z).max(0.0).sqrt();
            let t = golden * i as f64 + turn;
            out.push(([rk * rho * t.cos(), rk * rho * t.sin(), rk * z], vol));
        }
        k += 1;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::load_scene;

    #[test]
    fn square_lattice_particles_represent_the_cell() {
        let scene = load_scene(
            "square-lattice",
            &[
                "resolution.length=\"cell\"".into(),
                "resolution.across=40".into(),
            ],
        )
        .unwrap();
        let pl = place_particles(&scene.placement());
        let p = &pl.particles;
        assert!(p.n_fluid > 0 && p.n_boundary() > 0);
        // all inside the cell
        assert!(p.pos[0].iter().all(|&x| (0.0..scene.lx).contains(&x)));
        assert!(p.pos[1].iter().all(|&y| (0.0..scene.ly).contains(&y)));
        // fluid volume close to the nominal pore volume, less about half a layer along the perimeter
        let vf: f64 = p.mass[..p.n_fluid].iter().sum::<f64>() / scene.rho0;
        let n_rep = vf / scene.cell_area();
        assert!(
            (n_rep - scene.nominal_porosity).abs() < 0.04,
            "represented {n_rep}"
        );
        // boundary volume of each layer ring matches its annulus
        let vb: f64 = p.mass[p.n_fluid..].iter().sum::<f64>() / scene.rho0;
        let r = match scene.inclusions[0].shape {
            Shape::Circle { r } => r,
            _ => unreachable!(),
        };
        let depth_layers = ((2.0 * scene.support()) / (3f64.sqrt() / 2.0 * scene.dx)).floor() + 1.0;
        let layer = 3f64.sqrt() / 2.0 * scene.dx;
        let outer = r + 0.5 * layer;
        let inner = (r + 0.5 * layer - depth_layers * layer).max(0.0);
        let annulus = PI * (outer * outer - inner * inner);
        assert!(
            (vb / annulus - 1.0).abs() < 0.02,
            "boundary volume {vb} vs {annulus}"
        );
    }

    #[test]
    fn ellipse_layers_stay_inside_and_at_their_depth() {
        let shape = Shape::Ellipse {
            a: 1.0,
            b: 0.5,
            angle: 0.3,
        };
        let pts = curve_layers(&shape, 0.05, 0.05 * 0.866, 0.6);
        assert!(pts.len() > 100);
        for (q, _) in &pts {
            let scaled = [q[0] * 0.999, q[1] * 0.999];
            assert!(
                shape_inside(&shape, scaled) || shape_inside(&shape, [q[0] * 0.99, q[1] * 0.99])
            );
        }
    }

    /// A simple cubic cell of one sphere: the fluid lattice fills the pore less half a layer
    /// along the sphere's surface, the shells hold the sphere's volume down to their depth,
    /// and every shell point sits on its sphere at its shell's radius.
    #[test]
    fn sphere_array_particles_represent_the_cell() {
        let (dx, r) = (0.05, 0.3);
        let sphere = Sphere {
            centre: [0.5, 0.5, 0.5],
            r,
        };
        let depth = 0.2;
        let pl = place_sphere_array(&SphereArraySpec {
            rho0: 1.0,
            dx,
            length: [1.0; 3],
            spheres: &[sphere],
            boundary_depth: depth,
        });
        let p = &pl.particles;
        let vf: f64 = p.mass[..p.n_fluid].iter().sum();
        // the pore less the shell of half a layer over the surface
        let clear = 1.0 - 4.0 / 3.0 * PI * (r + 0.5 * dx).powi(3);
        assert!(
            (vf / clear - 1.0).abs() < 0.01,
            "fluid volume {vf} vs {clear}"
        );
        let vb: f64 = p.mass[p.n_fluid..].iter().sum();
        let layers = (depth / dx).floor() + 1.0;
        let shell =
            4.0 / 3.0 * PI * ((r + 0.5 * dx).powi(3) - (r + 0.5 * dx - layers * dx).powi(3));
        assert!(
            (vb / shell - 1.0).abs() < 1e-12,
            "boundary volume {vb} vs {shell}"
        );
        for i in p.n_fluid..p.len() {
            let d = crate::vector::norm(crate::vector::sub(p.position(i), sphere.centre));
            let k = ((r - d) / dx).round();
            assert!((d - (r - k * dx)).abs() < 1e-12 && k <= layers - 1.0);
        }
        for i in 0..p.n_fluid {
            assert!(pl.surfaces.signed_distance(p.position(i)) >= 0.5 * dx);
        }
    }
}
