//! Neighbour search (section 3.2.7): a cell linked list with cells at least one search
//! radius wide, periodic in x (and in y for lattices), so that images of fluid particles and
//! solids across the cell edges (figure 3.5) are found through the minimum-image shift.
//! Lists are Verlet lists: the search radius is the kernel support plus a skin, and they are
//! rebuilt only when some particle has moved more than half the skin.

use crate::particles::Particles;
use rayon::prelude::*;

mod grid;
pub use grid::{GridLayout, PointGrid};

/// Periodic lengths and the minimum-image convention.
#[derive(Debug, Clone, Copy)]
pub struct Domain {
    pub lx: f64,
    pub ly: f64,
    pub periodic_y: bool,
}

impl Domain {
    /// Minimum-image separation.
    #[inline(always)]
    pub fn delta(&self, mut dx: f64, mut dy: f64) -> (f64, f64) {
        let hx = 0.5 * self.lx;
        if dx > hx {
            dx -= self.lx;
        } else if dx < -hx {
            dx += self.lx;
        }
        if self.periodic_y {
            let hy = 0.5 * self.ly;
            if dy > hy {
                dy -= self.ly;
            } else if dy < -hy {
                dy += self.ly;
            }
        }
        (dx, dy)
    }
}

/// Compressed neighbour lists: the neighbours of particle i are `list[start[i]..start[i+1]]`,
/// in a fixed order (cells in a fixed sweep, particles by index within a cell).
#[derive(Debug, Clone, Default)]
pub struct NeighborList {
    pub start: Vec<u32>,
    pub list: Vec<u32>,
    pub radius: f64,
    x_ref: Vec<f64>,
    y_ref: Vec<f64>,
    pub builds: u64,
}

impl NeighborList {
    #[inline(always)]
    pub fn of(&self, i: usize) -> &[u32] {
        &self.list[self.start[i] as usize..self.start[i + 1] as usize]
    }

    /// The neighbours of i that are fluid particles (a prefix of the sorted list).
    #[inline(always)]
    pub fn fluid_of(&self, i: usize, n_fluid: usize) -> &[u32] {
        let l = self.of(i);
        &l[..l.partition_point(|&j| (j as usize) < n_fluid)]
    }

    pub fn pairs(&self) -> usize {
        self.list.len()
    }

    /// True when some particle has moved more than half the skin since the last build.
    pub fn stale(&self, p: &Particles, domain: &Domain, skin: f64) -> bool {
        if self.x_ref.len() != p.len() {
            return true;
        }
        let lim2 = (0.5 * skin) * (0.5 * skin);
        (0..p.len()).any(|i| {
            let (dx, dy) = domain.delta(p.x[i] - self.x_ref[i], p.y[i] - self.y_ref[i]);
            dx * dx + dy * dy > lim2
        })
    }

    /// Positions of the particles at the last build (what [`NeighborList::stale`] compares to).
    pub fn reference_positions(&self) -> (&[f64], &[f64]) {
        (&self.x_ref, &self.y_ref)
    }

    /// Rebuilds the lists of a restored state exactly as its last build made them: from the
    /// positions at that build and without reordering (the stored order is the order that
    /// build produced). Fails if the stored order is not that build's order.
    pub fn restore(
        &mut self,
        p: &mut Particles,
        domain: &Domain,
        radius: f64,
        x_ref: &[f64],
        y_ref: &[f64],
        builds: u64,
    ) -> Result<(), String> {
        if x_ref.len() != p.len() || y_ref.len() != p.len() {
            return Err(format!(
                "{} reference positions for {} particles",
                x_ref.len(),
                p.len()
            ));
        }
        let now = (
            std::mem::replace(&mut p.x, x_ref.to_vec()),
            std::mem::replace(&mut p.y, y_ref.to_vec()),
        );
        let perm = self.rebuild(p, domain, radius);
        if perm.iter().enumerate().any(|(i, &j)| j as usize != i) {
            return Err(
                "the stored particle order is not the order of the last neighbour build".into(),
            );
        }
        (p.x, p.y) = now;
        self.builds = builds;
        Ok(())
    }

    /// Sorts the particles into cell order (fluid first) and builds the lists. Returns the
    /// permutation applied (new index i holds old index perm[i]) so callers can reorder
    /// their own per-particle arrays.
    pub fn rebuild(&mut self, p: &mut Particles, domain: &Domain, radius: f64) -> Vec<u32> {
        self.rebuild_with(p, domain, radius, false)
    }

    /// [`NeighborList::rebuild`], or with `fluid_only` the fluid-fluid pairs alone (boundary
    /// particles get empty lists): what carriers in a frozen flow need, at a fraction of the
    /// cost. The fluid lists are the same as the fluid prefixes of the full ones.
    pub fn rebuild_with(
        &mut self,
        p: &mut Particles,
        domain: &Domain,
        radius: f64,
        fluid_only: bool,
    ) -> Vec<u32> {
        let layout = GridLayout::over_points(&p.y, domain, radius);
        let cells: Vec<u32> = (0..p.len())
            .map(|i| layout.cell_of(p.x[i], p.y[i]))
            .collect();
        let n_fluid = p.n_fluid;
        let mut perm: Vec<u32> = (0..p.len() as u32).collect();
        perm.sort_by_key(|&i| ((i as usize >= n_fluid) as u32, cells[i as usize]));
        p.permute(&perm);

        let listed = if fluid_only { n_fluid } else { p.len() };
        let grid = PointGrid::new(layout, &p.x[..listed], &p.y[..listed]);
        let r2 = radius * radius;
        let (x, y) = (&p.x, &p.y);
        let lists: Vec<Vec<u32>> = (0..p.len())
            .into_par_iter()
            .with_min_len(256)
            .map(|i| {
                if i >= listed {
                    return vec![];
                }
                let mut out = Vec::with_capacity(160);
                grid.for_each_near(x[i], y[i], [1, 1], |j| {
                    if j != i {
                        let (dx, dy) = domain.delta(x[i] - x[j], y[i] - y[j]);
                        if dx * dx + dy * dy < r2 {
                            out.push(j as u32);
                        }
                    }
                });
                // Index order puts fluid neighbours first (fluid particles come first), and
                // keeps memory access ascending.
                out.sort_unstable();
                out
            })
            .collect();
        self.start.clear();
        self.start.reserve(p.len() + 1);
        self.start.push(0);
        self.list.clear();
        for l in &lists {
            self.list.extend_from_slice(l);
            self.start.push(self.list.len() as u32);
        }
        self.radius = radius;
        self.x_ref = p.x.clone();
        self.y_ref = p.y.clone();
        self.builds += 1;
        perm
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lists_match_brute_force_with_periodic_images() {
        let mut p = Particles::default();
        let mut s = 12345u64;
        let mut rnd = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s % 1_000_000) as f64 / 1e6
        };
        for _ in 0..500 {
            let (x, y) = (rnd(), rnd() * 0.8);
            p.push(x, y, 1.0, 1.0, crate::particles::FLUID);
        }
        p.n_fluid = p.len();
        let d = Domain {
            lx: 1.0,
            ly: 0.8,
            periodic_y: true,
        };
        let mut nl = NeighborList::default();
        nl.rebuild(&mut p, &d, 0.2);
        for i in 0..p.len() {
            let mut brute: Vec<u32> = (0..p.len() as u32)
                .filter(|&j| {
                    let (dx, dy) = d.delta(p.x[i] - p.x[j as usize], p.y[i] - p.y[j as usize]);
                    j as usize != i && dx * dx + dy * dy < 0.04
                })
                .collect();
            let mut got = nl.of(i).to_vec();
            brute.sort();
            got.sort();
            assert_eq!(brute, got, "particle {i}");
        }
    }
}
