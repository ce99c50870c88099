//! Media given as pixels: one periodic unit cell of solid and pore, its connected parts, the
//! signed distance to the solid surface (exact Euclidean distance transform with periodic
//! wrap, Felzenszwalb & Huttenlocher 2012), and the critical throat of the percolating pore
//! space. Pixel (i, j) covers [i, i+1) x [j, j+1) pixels with j counted from the bottom: y up.

use std::collections::VecDeque;
use std::sync::Arc;

/// A binary periodic medium.
#[derive(Debug, Clone, PartialEq)]
pub struct Raster {
    pub nx: usize,
    pub ny: usize,
    /// `solid[j * nx + i]`, row j = 0 at y = 0 (the bottom row of the picture).
    pub solid: Vec<bool>,
    /// Side of a pixel, m.
    pub pixel: f64,
}

/// Connected parts of one phase, with periodic wrap.
#[derive(Debug, Clone)]
pub struct Components<const D: usize = 2> {
    /// Part of each pixel, or `u32::MAX` for pixels of the other phase.
    pub label: Vec<u32>,
    /// Pixels in each part.
    pub size: Vec<usize>,
    /// Whether each part connects to its own periodic image along each axis (it spans the
    /// medium in that direction: percolates).
    pub wraps: Vec<[bool; D]>,
}

/// The face neighbours of a cell in the plane and in space.
pub(crate) const FACES_2D: [[i64; 2]; 4] = [[1, 0], [-1, 0], [0, 1], [0, -1]];
pub(crate) const FACES_3D: [[i64; 3]; 6] = [
    [1, 0, 0],
    [-1, 0, 0],
    [0, 1, 0],
    [0, -1, 0],
    [0, 0, 1],
    [0, 0, -1],
];

/// Connected parts of the cells `member` accepts in a periodic grid of `dims` (axis 0
/// fastest), cells joined by the `steps` given, with the periodic wrap: a part met again
/// through another image of the cell spans it along that axis.
pub fn grid_components<const D: usize>(
    dims: [usize; D],
    member: impl Fn(usize) -> bool,
    steps: &[[i64; D]],
) -> Components<D> {
    let n: usize = dims.iter().product();
    let mut label = vec![u32::MAX; n];
    let mut offset = vec![[0i32; D]; n];
    let (mut size, mut wraps) = (Vec::new(), Vec::new());
    let mut queue = VecDeque::new();
    for start in 0..n {
        if label[start] != u32::MAX || !member(start) {
            continue;
        }
        let id = size.len() as u32;
        let (mut count, mut wrap) = (0usize, [false; D]);
        label[start] = id;
        queue.push_back(start);
        while let Some(k) = queue.pop_front() {
            count += 1;
            let at = cell_at(dims, k);
            let o = offset[k];
            for step in steps {
                let mut next = at;
                let mut no = o;
                for a in 0..D {
                    let (len, v) = (dims[a] as i64, at[a] as i64 + step[a]);
                    next[a] = v.rem_euclid(len) as usize;
                    no[a] += v.div_euclid(len) as i32;
                }
                let m = cell_index(dims, next);
                if !member(m) {
                    continue;
                }
                if label[m] == u32::MAX {
                    label[m] = id;
                    offset[m] = no;
                    queue.push_back(m);
                } else {
                    for a in 0..D {
                        wrap[a] |= offset[m][a] != no[a];
                    }
                }
            }
        }
        size.push(count);
        wraps.push(wrap);
    }
    Components { label, size, wraps }
}

impl Raster {
    /// From a picture's rows, row 0 at the top, as images store them.
    pub fn from_top_rows(
        nx: usize,
        ny: usize,
        pixel: f64,
        solid_at: impl Fn(usize, usize) -> bool,
    ) -> Self {
        let mut solid = vec![false; nx * ny];
        for j in 0..ny {
            for i in 0..nx {
                solid[j * nx + i] = solid_at(i, ny - 1 - j);
            }
        }
        Raster {
            nx,
            ny,
            solid,
            pixel,
        }
    }

    /// Rows top first (for writing a picture).
    pub fn top_row(&self, row: usize) -> &[bool] {
        let j = self.ny - 1 - row;
        &self.solid[j * self.nx..(j + 1) * self.nx]
    }

    pub fn porosity(&self) -> f64 {
        self.solid.iter().filter(|s| !**s).count() as f64 / self.solid.len().max(1) as f64
    }

    /// The sample reflected in x and in y: twice as wide and high, periodic whatever the sample's
    /// edges were.
    pub fn mirrored(&self) -> Raster {
        let (nx, ny) = (2 * self.nx, 2 * self.ny);
        let mut solid = vec![false; nx * ny];
        for j in 0..ny {
            let sj = if j < self.ny { j } else { ny - 1 - j };
            for i in 0..nx {
                let si = if i < self.nx { i } else { nx - 1 - i };
                solid[j * nx + i] = self.solid[sj * self.nx + si];
            }
        }
        Raster {
            nx,
            ny,
            solid,
            pixel: self.pixel,
        }
    }

    /// Connected parts of the solid (`solid = true`, 8-connected) or of the pore (4-connected:
    /// two pore pixels touching at a corner between two solid pixels are not open to each other).
    pub fn components(&self, solid: bool) -> Components {
        self.components_of(|k| self.solid[k] == solid, solid)
    }

    /// Connected parts of the pixels `member` accepts (8- or 4-connected, with the periodic
    /// wrap).
    pub fn components_of(&self, member: impl Fn(usize) -> bool, eight: bool) -> Components {
        let steps: &[[i64; 2]] = if eight {
            &[
                [1, 0],
                [-1, 0],
                [0, 1],
                [0, -1],
                [1, 1],
                [1, -1],
                [-1, 1],
                [-1, -1],
            ]
        } else {
            &[[1, 0], [-1, 0], [0, 1], [0, -1]]
        };
        grid_components([self.nx, self.ny], member, steps)
    }

    /// Signed distance to the solid surface at every pixel centre, m (positive in the pore):
    /// the distance to the nearest pixel of the other phase, less half a pixel, which is exact
    /// for a surface along the grid and within half a pixel elsewhere (`phi[j * nx + i]`).
    pub fn pixel_distance(&self) -> Vec<f64> {
        cell_distance([self.nx, self.ny], &self.solid, self.pixel)
    }

    /// The ridges of the solid: the pixels where the distance to the pore (-`phi`, `phi` from
    /// [`Raster::pixel_distance`]) is a local maximum along its own gradient (the medial axis,
    /// where the solid is thinnest across), each with the solid's thickness there (twice that
    /// distance, m), thinnest first. A one-pixel wall is a ridge one pixel thick; a disk's only
    /// ridge is its centre.
    pub fn solid_ridges(&self, phi: &[f64]) -> Vec<(f64, usize)> {
        let (nx, ny) = (self.nx as i64, self.ny as i64);
        let at = |i: i64, j: i64| -phi[(j.rem_euclid(ny) * nx + i.rem_euclid(nx)) as usize];
        let mut out = vec![];
        for j in 0..ny {
            for i in 0..nx {
                let k = (j * nx + i) as usize;
                if !self.solid[k] {
                    continue;
                }
                let d = at(i, j);
                let g = [
                    0.5 * (at(i + 1, j) - at(i - 1, j)),
                    0.5 * (at(i, j + 1) - at(i, j - 1)),
                ];
                let norm = g[0].hypot(g[1]);
                let (ridge, flat) = if norm < 1e-9 * self.pixel {
                    (true, false)
                } else {
                    let s = [(g[0] / norm).round() as i64, (g[1] / norm).round() as i64];
                    let (a, b) = (at(i + s[0], j + s[1]), at(i - s[0], j - s[1]));
                    let tie = 1e-9 * self.pixel;
                    (d >= a && d >= b, (d - a).abs() < tie || (d - b).abs() < tie)
                };
                if ridge {
                    // a ridge two pixels wide (an even thickness) is a pixel thicker than
                    // either pixel's distance says
                    out.push((2.0 * d + if flat { self.pixel } else { 0.0 }, k));
                }
            }
        }
        out.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        out
    }

    /// The signed distance the particles are placed by and the wall model reads. The distance
    /// to the nearest pixel centre bends at every step of a staircase, and its gradient (the
    /// wall normal of eq 3.40) turns by up to 27 degrees between steps of a rasterised circle:
    /// binomial passes (a Gaussian of about a pixel) take the steps out (17 degrees left, where
    /// the picture itself holds no finer shape); a distance that varies linearly passes
    /// unchanged.
    pub fn signed_distance(&self) -> DistanceField {
        smoothed_distance([self.nx, self.ny], &self.solid, self.pixel)
    }

    /// The critical throat widths of the pore space along x and y: the widest opening the best
    /// path across the medium must pass (twice the largest t for which the pore at distance >=
    /// t from the solid still spans the cell), m; None along an axis the pore space does not
    /// span at all. `phi` is [`Raster::pixel_distance`] (unsmoothed: smoothing lowers the
    /// ridges a throat is read from).
    pub fn critical_throats(&self, phi: &[f64]) -> [Option<f64>; 2] {
        grid_critical_throats([self.nx, self.ny], &self.solid, phi, &FACES_2D, self.pixel)
    }
}

/// The critical throats of a periodic grid medium along each axis: twice the largest distance
/// t for which the pore cells at distance >= t from the solid (`phi`, unsmoothed) still span
/// the cell along that axis, joined by `steps` (the pore's connectivity), m; None along an axis
/// the pore does not span at all. A cell centre is half a cell in from the pore's edge at the
/// narrowest.
///
/// One sweep for all axes: the pore cells join a union-find in falling `phi` (ties together),
/// each part carrying every cell's periodic image relative to its root, so an edge inside a
/// part that lands on another image of its far cell is a wrap (Newman & Ziff 2001); the level
/// at which an axis first wraps is the throat along it, the same level a bisection over the
/// distinct values of `phi` finds (the unit tests hold them equal).
pub fn grid_critical_throats<const D: usize>(
    dims: [usize; D],
    solid: &[bool],
    phi: &[f64],
    steps: &[[i64; D]],
    cell: f64,
) -> [Option<f64>; D] {
    let n = solid.len();
    let mut order: Vec<usize> = (0..n).filter(|&k| !solid[k]).collect();
    // falling phi; the index breaks ties so the sweep is deterministic
    order.sort_by(|&a, &b| phi[b].total_cmp(&phi[a]).then(a.cmp(&b)));
    let smallest_positive = order
        .iter()
        .rev()
        .map(|&k| phi[k])
        .find(|v| *v > 0.0)
        .unwrap_or(0.5 * cell);
    let mut parts = ImageUnionFind::<D>::new(n);
    let mut level: [Option<f64>; D] = [None; D];
    let mut wrapped = [false; D];
    let mut i = 0;
    while i < order.len() && level.iter().any(Option::is_none) {
        let v = phi[order[i]];
        let tie_end = order[i..]
            .iter()
            .position(|&k| phi[k] != v)
            .map_or(order.len(), |p| i + p);
        for &k in &order[i..tie_end] {
            parts.activate(k);
            let at = cell_at(dims, k);
            for step in steps {
                let mut next = at;
                let mut shift = [0i32; D];
                for a in 0..D {
                    let (len, x) = (dims[a] as i64, at[a] as i64 + step[a]);
                    next[a] = x.rem_euclid(len) as usize;
                    shift[a] = x.div_euclid(len) as i32;
                }
                let m = cell_index(dims, next);
                if parts.is_active(m) {
                    let w = parts.join(k, m, shift);
                    for a in 0..D {
                        wrapped[a] |= w[a];
                    }
                }
            }
        }
        for a in 0..D {
            if wrapped[a] && level[a].is_none() {
                // a level at or below zero is a pore cell on the wall: the narrowest the
                // cells can read (as the bisection over positive values returned)
                level[a] = Some(if v > 0.0 { v } else { smallest_positive });
            }
        }
        i = tie_end;
    }
    level.map(|t| t.map(|t| 2.0 * t.max(0.5 * cell)))
}

/// A union-find over grid cells in a periodic grid, each cell's offset the periodic image it
/// sits in relative to its part's root.
struct ImageUnionFind<const D: usize> {
    parent: Vec<u32>,
    /// image of a cell relative to its parent
    image: Vec<[i32; D]>,
    size: Vec<u32>,
}

const INACTIVE: u32 = u32::MAX;

impl<const D: usize> ImageUnionFind<D> {
    fn new(n: usize) -> Self {
        ImageUnionFind {
            parent: vec![INACTIVE; n],
            image: vec![[0; D]; n],
            size: vec![1; n],
        }
    }

    fn activate(&mut self, k: usize) {
        self.parent[k] = k as u32;
    }

    fn is_active(&self, k: usize) -> bool {
        self.parent[k] != INACTIVE
    }

    /// The root of `k` and the image `k` sits in relative to it, compressing the path.
    fn find(&mut self, k: usize) -> (usize, [i32; D]) {
        let mut root = k;
        let mut image = [0i32; D];
        while self.parent[root] as usize != root {
            for a in 0..D {
                image[a] += self.image[root][a];
            }
            root = self.parent[root] as usize;
        }
        // second pass: point the path at the root with its images relative to it
        let (mut c, mut rest) = (k, image);
        while c != root {
            let next = self.parent[c] as usize;
            let own = self.image[c];
            self.parent[c] = root as u32;
            self.image[c] = rest;
            for a in 0..D {
                rest[a] -= own[a];
            }
            c = next;
        }
        (root, image)
    }

    /// Joins `k` to its neighbour `m`, met in the image `shift` from `k`'s; returns along which
    /// axes the edge closes a loop that winds around the periodic cell.
    fn join(&mut self, k: usize, m: usize, shift: [i32; D]) -> [bool; D] {
        let (rk, ik) = self.find(k);
        let (rm, im) = self.find(m);
        // where m's part must sit relative to k's root for the edge to hold
        let want: [i32; D] = std::array::from_fn(|a| ik[a] + shift[a] - im[a]);
        if rk == rm {
            return want.map(|w| w != 0);
        }
        let (big, small, offset) = if self.size[rk] >= self.size[rm] {
            (rk, rm, want)
        } else {
            (rm, rk, want.map(|w| -w))
        };
        self.parent[small] = big as u32;
        self.image[small] = offset;
        self.size[big] += self.size[small];
        [false; D]
    }
}

/// Passes of [`binomial_pass`] over the signed distance (variance 1/2 pixel^2 each).
const SMOOTHING_PASSES: usize = 2;

/// The index of a grid cell `at` (axis 0 fastest) in a grid of `dims`.
#[inline(always)]
fn cell_index<const D: usize>(dims: [usize; D], at: [usize; D]) -> usize {
    let mut k = 0;
    for a in (0..D).rev() {
        k = k * dims[a] + at[a];
    }
    k
}

/// The grid cell of index `k` (axis 0 fastest).
#[inline(always)]
fn cell_at<const D: usize>(dims: [usize; D], mut k: usize) -> [usize; D] {
    std::array::from_fn(|a| {
        let i = k % dims[a];
        k /= dims[a];
        i
    })
}

/// Signed distance to the surface at every cell centre of a periodic binary grid (pixels or
/// voxels, axis 0 fastest), m, positive in the pore: the distance to the nearest cell of the
/// other phase less half a cell, exact for a surface along the grid and within half a cell
/// elsewhere.
pub fn cell_distance<const D: usize>(dims: [usize; D], solid: &[bool], cell: f64) -> Vec<f64> {
    let to_solid = squared_distance_to(dims, solid, true);
    let to_pore = squared_distance_to(dims, solid, false);
    (0..solid.len())
        .map(|k| {
            let d = if solid[k] {
                -(to_pore[k].sqrt() - 0.5)
            } else {
                to_solid[k].sqrt() - 0.5
            };
            d * cell
        })
        .collect()
}

/// [`cell_distance`] with the staircase taken out by [`SMOOTHING_PASSES`] binomial passes (see
/// [`Raster::signed_distance`]), as the field particles are placed by and walls read.
pub fn smoothed_distance<const D: usize>(
    dims: [usize; D],
    solid: &[bool],
    cell: f64,
) -> DistanceField<D> {
    let mut phi = cell_distance(dims, solid, cell);
    for _ in 0..SMOOTHING_PASSES {
        phi = binomial_pass(&phi, dims);
    }
    DistanceField::new(dims, cell, phi)
}

/// One pass of the periodic [1 2 1] / 4 filter along each axis in turn.
fn binomial_pass<const D: usize>(f: &[f64], dims: [usize; D]) -> Vec<f64> {
    let mut g = f.to_vec();
    for a in 0..D {
        let n = dims[a];
        let stride: usize = dims[..a].iter().product();
        let src = g.clone();
        for (k, out) in g.iter_mut().enumerate() {
            let i = (k / stride) % n;
            let base = k - i * stride;
            let at = |i: usize| src[base + (i % n) * stride];
            *out = 0.25 * (at(i + n - 1) + 2.0 * at(i) + at(i + 1));
        }
    }
    g
}

/// Squared distance (in cells^2) from every cell centre to the nearest cell centre whose phase
/// is `solid`, periodic along every axis; infinity if the phase is absent.
fn squared_distance_to<const D: usize>(dims: [usize; D], phase: &[bool], solid: bool) -> Vec<f64> {
    let seeds: Vec<bool> = phase.iter().map(|&s| s == solid).collect();
    seed_transform(dims, &seeds, false).0
}

/// The nearest cell (index) among `seeds` to every cell centre of a periodic grid; None
/// without seeds.
fn nearest_seed<const D: usize>(dims: [usize; D], seeds: &[bool]) -> Option<Vec<usize>> {
    if !seeds.iter().any(|s| *s) {
        return None;
    }
    seed_transform(dims, seeds, true).1
}

/// The squared distance (cells^2) from every cell centre to the nearest of the `seeds`,
/// periodic along every axis (infinity without seeds), and with `feature` that seed's index:
/// one 1D transform along each axis in turn, the feature carried along (exact: the squared
/// distances are integers).
fn seed_transform<const D: usize>(
    dims: [usize; D],
    seeds: &[bool],
    feature: bool,
) -> (Vec<f64>, Option<Vec<usize>>) {
    let mut g: Vec<f64> = seeds
        .iter()
        .map(|&s| if s { 0.0 } else { f64::INFINITY })
        .collect();
    let mut from: Option<Vec<usize>> = feature.then(|| (0..g.len()).collect());
    let longest = dims.iter().copied().max().unwrap_or(0);
    let (mut line, mut out) = (vec![0.0; longest], vec![0.0; longest]);
    let (mut site, mut carried) = (vec![0usize; longest], vec![0usize; longest]);
    for a in (0..D).rev() {
        let n = dims[a];
        let stride: usize = dims[..a].iter().product();
        for k in 0..g.len() {
            if !(k / stride).is_multiple_of(n) {
                continue;
            }
            for i in 0..n {
                line[i] = g[k + i * stride];
            }
            match from.as_mut() {
                Some(from) => {
                    for i in 0..n {
                        carried[i] = from[k + i * stride];
                    }
                    periodic_dt_nearest(&line[..n], &mut out[..n], Some(&mut site[..n]));
                    for i in 0..n {
                        from[k + i * stride] = carried[site[i]];
                    }
                }
                None => periodic_dt(&line[..n], &mut out[..n]),
            }
            for i in 0..n {
                g[k + i * stride] = out[i];
            }
        }
    }
    (g, from)
}

/// Signed distance at every cell centre to a sub-cell contour of the phases, m, positive in
/// the pore. The pore indicator blurred by [`CONTOUR_PASSES`] binomial passes crosses one half
/// on a smooth surface through the staircase; its crossings between neighbouring cells of
/// different phase, each with the blurred indicator's gradient as its normal and moved back by
/// the blur's curvature shift, are the surface's samples, and a cell's distance is the one
/// along the normal of the nearest sample (found by the feature transform to the cells holding
/// samples, then among their neighbours): within 0.06 cell of an inclined plane,
/// and free of the half-cell bias of [`cell_distance`] on inclined and curved walls. One pass:
/// two keep curved walls a little closer but erode walls two cells thick (docs/measurements.md,
/// "Volumes: the sub-voxel contour").
pub fn contour_distance<const D: usize>(dims: [usize; D], solid: &[bool], cell: f64) -> Vec<f64> {
    let mut s: Vec<f64> = solid.iter().map(|&v| if v { 0.0 } else { 1.0 }).collect();
    for _ in 0..CONTOUR_PASSES {
        s = binomial_pass(&s, dims);
    }
    let neighbour = |k: usize, a: usize, up: bool| -> usize {
        let mut at = cell_at(dims, k);
        let n = dims[a];
        at[a] = if up {
            (at[a] + 1) % n
        } else {
            (at[a] + n - 1) % n
        };
        cell_index(dims, at)
    };
    let gradient = |k: usize| -> [f64; D] {
        std::array::from_fn(|a| 0.5 * (s[neighbour(k, a, true)] - s[neighbour(k, a, false)]))
    };
    let unit = |g: [f64; D]| -> Option<[f64; D]> {
        let len = g.iter().map(|v| v * v).sum::<f64>().sqrt();
        (len > 0.0).then(|| g.map(|v| v / len))
    };
    // the divergence of the unit normal, the sum of the principal curvatures (per cell)
    // the divergence of the unit normal, the sum of the principal curvatures (per cell); a
    // neighbour whose normal faces the other way is on another sheet of the surface (the far
    // face of a thin wall) and counts as this cell's own
    let curvature = |k: usize| -> f64 {
        let Some(own) = unit(gradient(k)) else {
            return 0.0;
        };
        let sheet = |c: usize| {
            unit(gradient(c))
                .filter(|n| (0..D).map(|b| n[b] * own[b]).sum::<f64>() > 0.0)
                .unwrap_or(own)
        };
        (0..D)
            .map(|a| 0.5 * (sheet(neighbour(k, a, true))[a] - sheet(neighbour(k, a, false))[a]))
            .sum()
    };
    // samples (position in cells, unit normal), filed under the cell nearer to each: first
    // collected with their owner, then sorted by it (owner k's samples at start[k]..start[k+1])
    let mut found: Vec<(usize, [f64; D], [f64; D])> = Vec::new();
    for k in 0..s.len() {
        let at = cell_at(dims, k);
        for a in 0..D {
            // the binary phases say where a wall is (so no wall is blurred away); the blurred
            // indicator, where it crosses one half between the two centres, says where
            // exactly, and a wall too thin for the blur to cross sits on the cells' face
            let j = neighbour(k, a, true);
            if solid[k] == solid[j] {
                continue;
            }
            let (sk, sj) = (s[k] - 0.5, s[j] - 0.5);
            let crossing = sk * sj < 0.0;
            let t = if crossing { sk / (sk - sj) } else { 0.5 };
            let (gk, gj) = (gradient(k), gradient(j));
            let towards_pore = if solid[k] { 1.0 } else { -1.0 };
            let normal = unit(std::array::from_fn(|b| (1.0 - t) * gk[b] + t * gj[b]))
                .filter(|n| n[a] * towards_pore > 0.0)
                .unwrap_or_else(|| {
                    std::array::from_fn(|b| if b == a { towards_pore } else { 0.0 })
                });
            // the blur moves a curved contour along its normal by the variance times half the
            // curvature (the heat equation as mean-curvature flow): moved back
            let kappa = if crossing {
                (1.0 - t) * curvature(k) + t * curvature(j)
            } else {
                0.0
            };
            let back = 0.5 * CONTOUR_VARIANCE * kappa;
            let mut x: [f64; D] = std::array::from_fn(|b| at[b] as f64 + 0.5);
            x[a] += t;
            for b in 0..D {
                x[b] += back * normal[b];
            }
            let owner = if t <= 0.5 { k } else { j };
            found.push((owner, x, normal));
        }
    }
    found.sort_by_key(|f| f.0);
    let mut start = vec![0usize; s.len() + 1];
    for f in &found {
        start[f.0 + 1] += 1;
    }
    for k in 0..s.len() {
        start[k + 1] += start[k];
    }
    let seeds: Vec<bool> = (0..s.len()).map(|k| start[k + 1] > start[k]).collect();
    let Some(nearest) = nearest_seed(dims, &seeds) else {
        // one phase only: no wall anywhere
        return solid
            .iter()
            .map(|&v| if v { f64::NEG_INFINITY } else { f64::INFINITY })
            .collect();
    };
    let block: Vec<[i64; D]> = (0..3usize.pow(D as u32))
        .map(|c| std::array::from_fn(|a| (c / 3usize.pow(a as u32) % 3) as i64 - 1))
        .collect();
    use rayon::prelude::*;
    (0..s.len())
        .into_par_iter()
        .map(|k| {
            let p: [f64; D] = cell_at(dims, k).map(|v| v as f64 + 0.5);
            let q = cell_at(dims, nearest[k]);
            let (mut best, mut phi) = (f64::INFINITY, 0.0);
            for step in &block {
                let at: [usize; D] = std::array::from_fn(|a| {
                    (q[a] as i64 + step[a]).rem_euclid(dims[a] as i64) as usize
                });
                let owner = cell_index(dims, at);
                for (_, x, n) in &found[start[owner]..start[owner + 1]] {
                    let rel: [f64; D] = std::array::from_fn(|a| {
                        let len = dims[a] as f64;
                        let r = p[a] - x[a];
                        r - (r / len).round() * len
                    });
                    let d2: f64 = rel.iter().map(|v| v * v).sum();
                    if d2 < best {
                        best = d2;
                        phi = (0..D).map(|a| rel[a] * n[a]).sum();
                    }
                }
            }
            phi * cell
        })
        .collect()
}

/// Passes of [`binomial_pass`] over the pore indicator for [`contour_distance`], and their
/// variance along each axis, cell^2 (1/2 each).
const CONTOUR_PASSES: usize = 1;
const CONTOUR_VARIANCE: f64 = 0.5 * CONTOUR_PASSES as f64;

/// 1D squared distance transform, d(p) = min_q (p - q)^2 + f(q), on a periodic line: the
/// lower envelope of parabolas over three periods, read off the middle one.
fn periodic_dt(f: &[f64], d: &mut [f64]) {
    periodic_dt_nearest(f, d, None);
}

/// [`periodic_dt`], with the site (index on the line) each distance comes from in `nearest`.
fn periodic_dt_nearest(f: &[f64], d: &mut [f64], mut nearest: Option<&mut [usize]>) {
    let n = f.len();
    let sites: Vec<(f64, f64)> = (0..3 * n)
        .filter(|&q| f[q % n].is_finite())
        .map(|q| (q as f64, f[q % n]))
        .collect();
    if sites.is_empty() {
        d.fill(f64::INFINITY);
        return;
    }
    // lower envelope: parabola vertices v and the boundaries z between them
    let mut v: Vec<(f64, f64)> = Vec::with_capacity(sites.len());
    let mut z: Vec<f64> = Vec::with_capacity(sites.len() + 1);
    for &(q, fq) in &sites {
        loop {
            let Some(&(p, fp)) = v.last() else {
                v.push((q, fq));
                z.push(f64::NEG_INFINITY);
                break;
            };
            let s = ((fq + q * q) - (fp + p * p)) / (2.0 * (q - p));
            if s <= *z.last().unwrap() {
                v.pop();
                z.pop();
                continue;
            }
            v.push((q, fq));
            z.push(s);
            break;
        }
    }
    let mut k = 0;
    for (i, out) in d.iter_mut().enumerate() {
        let p = (i + n) as f64;
        while k + 1 < v.len() && z[k + 1] < p {
            k += 1;
        }
        let (q, fq) = v[k];
        *out = (p - q) * (p - q) + fq;
        if let Some(nearest) = nearest.as_deref_mut() {
            nearest[i] = q as usize % n;
        }
    }
}

/// A signed distance sampled at pixel (voxel) centres, with its gradient, interpolated
/// bilinearly (trilinearly) with periodic wrap: sub-cell values for particles finer or coarser
/// than the pixels.
#[derive(Debug, Clone)]
pub struct DistanceField<const D: usize = 2> {
    /// Cells along each axis.
    pub dims: [usize; D],
    /// Side of a cell, m.
    pub pixel: f64,
    /// Signed distance at cell centres, m, positive in the pore; axis 0 fastest
    /// (`phi[j * nx + i]` in the plane).
    pub phi: Vec<f64>,
    grad: Vec<[f64; D]>,
}

impl<const D: usize> DistanceField<D> {
    pub fn new(dims: [usize; D], pixel: f64, phi: Vec<f64>) -> Self {
        let grad = (0..phi.len())
            .map(|k| {
                let at = cell_at(dims, k);
                std::array::from_fn(|a| {
                    let n = dims[a];
                    let mut up = at;
                    up[a] = (at[a] + 1) % n;
                    let mut down = at;
                    down[a] = (at[a] + n - 1) % n;
                    (phi[cell_index(dims, up)] - phi[cell_index(dims, down)]) / (2.0 * pixel)
                })
            })
            .collect();
        DistanceField {
            dims,
            pixel,
            phi,
            grad,
        }
    }

    pub fn shared(self) -> Arc<Self> {
        Arc::new(self)
    }

    /// The 2^D cell centres around `p` with their multilinear weights (the first 2^D entries).
    #[inline]
    fn corners(&self, p: [f64; D]) -> ([usize; 8], [f64; 8]) {
        let mut lo = [0usize; D];
        let mut t = [0.0; D];
        for a in 0..D {
            let u = p[a] / self.pixel - 0.5;
            let f = u.floor();
            t[a] = u - f;
            lo[a] = (f as i64).rem_euclid(self.dims[a] as i64) as usize;
        }
        let (mut k, mut w) = ([0usize; 8], [0.0; 8]);
        for c in 0..1 << D {
            let mut at = lo;
            let mut weight = 1.0;
            for a in 0..D {
                if c >> a & 1 == 1 {
                    at[a] = (lo[a] + 1) % self.dims[a];
                    weight *= t[a];
                } else {
                    weight *= 1.0 - t[a];
                }
            }
            k[c] = cell_index(self.dims, at);
            w[c] = weight;
        }
        (k, w)
    }

    /// Signed distance at `p` (any periodic image), m.
    #[inline]
    pub fn distance(&self, p: [f64; D]) -> f64 {
        let (k, w) = self.corners(p);
        (0..1 << D).map(|c| w[c] * self.phi[k[c]]).sum()
    }

    /// Signed distance and the unit normal (towards the pore) at `p`.
    #[inline]
    pub fn sample(&self, p: [f64; D]) -> (f64, [f64; D]) {
        let (k, w) = self.corners(p);
        let (mut d, mut g) = (0.0, [0.0; D]);
        for c in 0..1 << D {
            d += w[c] * self.phi[k[c]];
            for a in 0..D {
                g[a] += w[c] * self.grad[k[c]][a];
            }
        }
        let gn = if D == 2 {
            g[0].hypot(g[1])
        } else {
            g.iter().map(|v| v * v).sum::<f64>().sqrt()
        };
        let n = if gn > 0.0 {
            std::array::from_fn(|a| g[a] / gn)
        } else {
            std::array::from_fn(|a| if a == 0 { 1.0 } else { 0.0 })
        };
        (d, n)
    }
}

/// Periodic disks dropped at random (uniform centres, equal radii), each whole, until the pore
/// share falls to `porosity` (the last disk takes it a little below): overlapping grains, the usual model of a consolidated medium. Deterministic in
/// `seed` (a small PCG generator, so the pictures do not change with a crate's version).
pub fn random_disks(size: usize, porosity: f64, radius_px: f64, seed: u64) -> Raster {
    let mut rng = Pcg::new(seed);
    let n = size * size;
    let mut solid = vec![false; n];
    let mut pore = n;
    let target = (porosity * n as f64).round() as usize;
    let r2 = radius_px * radius_px;
    let reach = radius_px.ceil() as i64 + 1;
    let mut guard = 0;
    while pore > target && guard < 1_000_000 {
        guard += 1;
        let (cx, cy) = (rng.next_f64() * size as f64, rng.next_f64() * size as f64);
        for dj in -reach..=reach {
            for di in -reach..=reach {
                let (px, py) = ((cx.floor() as i64 + di), (cy.floor() as i64 + dj));
                let (x, y) = (px as f64 + 0.5 - cx, py as f64 + 0.5 - cy);
                if x * x + y * y >= r2 {
                    continue;
                }
                let k = (py.rem_euclid(size as i64) as usize) * size
                    + px.rem_euclid(size as i64) as usize;
                // (every disk whole: stopping inside one left a one-pixel arc of solid)
                if !solid[k] {
                    solid[k] = true;
                    pore -= 1;
                }
            }
        }
    }
    Raster {
        nx: size,
        ny: size,
        solid,
        pixel: 1.0,
    }
}

/// The report's arrays of circles rasterised (a pixel is solid when its centre is inside):
/// one circle per cell (square) or two (staggered, the second at the cell's middle), sized for
/// `porosity` of the continuous geometry. For checks of the pixel path against the exact one.
pub fn circle_array(size: usize, porosity: f64, staggered: bool) -> Raster {
    let n = size as f64;
    let per_cell = if staggered { 2.0 } else { 1.0 };
    let r = ((1.0 - porosity) * n * n / (per_cell * std::f64::consts::PI)).sqrt();
    let centres: &[[f64; 2]] = if staggered {
        &[[0.0, 0.0], [0.5, 0.5]]
    } else {
        &[[0.5, 0.5]]
    };
    let mut solid = vec![false; size * size];
    for j in 0..size {
        for i in 0..size {
            let (x, y) = (i as f64 + 0.5, j as f64 + 0.5);
            solid[j * size + i] = centres.iter().any(|c| {
                let (mut dx, mut dy) = (x - c[0] * n, y - c[1] * n);
                dx -= (dx / n).round() * n;
                dy -= (dy / n).round() * n;
                dx * dx + dy * dy < r * r
            });
        }
    }
    Raster {
        nx: size,
        ny: size,
        solid,
        pixel: 1.0,
    }
}

/// One ellipse per square cell (section 3.4.2.3) rasterised: semi-axes a = aspect b, major
/// axis at `angle` radians from +x, sized for `porosity` of the continuous geometry.
pub fn ellipse_array(size: usize, porosity: f64, aspect: f64, angle: f64) -> Raster {
    let n = size as f64;
    let b = ((1.0 - porosity) * n * n / (std::f64::consts::PI * aspect)).sqrt();
    let a = aspect * b;
    let (sn, cs) = angle.sin_cos();
    let mut solid = vec![false; size * size];
    for j in 0..size {
        for i in 0..size {
            let (mut dx, mut dy) = (i as f64 + 0.5 - 0.5 * n, j as f64 + 0.5 - 0.5 * n);
            dx -= (dx / n).round() * n;
            dy -= (dy / n).round() * n;
            let (u, v) = (cs * dx + sn * dy, -sn * dx + cs * dy);
            solid[j * size + i] = (u / a).powi(2) + (v / b).powi(2) < 1.0;
        }
    }
    Raster {
        nx: size,
        ny: size,
        solid,
        pixel: 1.0,
    }
}

/// PCG-XSH-RR 64/32 (O'Neill 2014).
pub(crate) struct Pcg(u64);

impl Pcg {
    pub(crate) fn new(seed: u64) -> Self {
        let mut p = Pcg(seed.wrapping_add(0x853c_49e6_748f_ea9b));
        p.next_u32();
        p
    }
    fn next_u32(&mut self) -> u32 {
        let old = self.0;
        self.0 = old
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        let xorshifted = (((old >> 18) ^ old) >> 27) as u32;
        xorshifted.rotate_right((old >> 59) as u32)
    }
    pub(crate) fn next_f64(&mut self) -> f64 {
        let hi = (self.next_u32() as u64) << 21;
        let lo = (self.next_u32() >> 11) as u64;
        ((hi | lo) as f64) / (1u64 << 53) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A disk of radius r (pixels) centred in an n x n cell.
    fn disk(n: usize, r: f64) -> Raster {
        let c = n as f64 / 2.0;
        Raster::from_top_rows(n, n, 1.0 / n as f64, |i, j| {
            let (x, y) = (i as f64 + 0.5 - c, j as f64 + 0.5 - c);
            x * x + y * y < r * r
        })
    }

    #[test]
    fn distance_transform_equals_brute_force_with_wrap() {
        let r = random_disks(37, 0.6, 4.0, 3);
        let d = squared_distance_to([r.nx, r.ny], &r.solid, true);
        for k in 0..r.solid.len() {
            let (i, j) = ((k % 37) as i64, (k / 37) as i64);
            let mut best = f64::INFINITY;
            for m in 0..r.solid.len() {
                if r.solid[m] {
                    let (a, b) = ((m % 37) as i64, (m / 37) as i64);
                    let dx = (i - a).rem_euclid(37).min((a - i).rem_euclid(37));
                    let dy = (j - b).rem_euclid(37).min((b - j).rem_euclid(37));
                    best = best.min((dx * dx + dy * dy) as f64);
                }
            }
            assert_eq!(d[k], best, "pixel {k}");
        }
    }

    #[test]
    fn signed_distance_of_a_rasterised_disk_is_within_half_a_pixel() {
        let (n, r) = (128, 40.0);
        let f = disk(n, r).signed_distance();
        let c = n as f64 / 2.0;
        let mut worst: f64 = 0.0;
        for k in 0..n * n {
            let (x, y) = ((k % n) as f64 + 0.5 - c, (k / n) as f64 + 0.5 - c);
            let exact = x.hypot(y) - r;
            // near the surface (where the wall model reads it)
            if exact.abs() < 10.0 {
                worst = worst.max((f.phi[k] * n as f64 - exact).abs());
            }
        }
        assert!(worst < 0.5, "worst error {worst} pixels");
        // between pixel centres too: the normal points away from the centre
        let (d, nrm) = f.sample([0.5 + 45.3 / n as f64, 0.5 + 3.7 / n as f64]);
        let exact = 45.3f64.hypot(3.7) - r;
        assert!((d * n as f64 - exact).abs() < 0.5, "{d}");
        let ang = nrm[1].atan2(nrm[0]) - 3.7f64.atan2(45.3);
        eprintln!("normal off by {ang} rad");
        // the normal all round, within a few pixels of the surface
        let mut worst_angle: f64 = 0.0;
        for k in 0..720 {
            let t = k as f64 * std::f64::consts::PI / 360.0;
            for d in [1.0, 3.0, 6.0] {
                let p = [
                    0.5 + (r + d) * t.cos() / n as f64,
                    0.5 + (r + d) * t.sin() / n as f64,
                ];
                let (_, nrm) = f.sample(p);
                let a = (nrm[1].atan2(nrm[0]) - t + std::f64::consts::PI)
                    .rem_euclid(2.0 * std::f64::consts::PI)
                    - std::f64::consts::PI;
                worst_angle = worst_angle.max(a.abs());
            }
        }
        eprintln!("normal off by up to {worst_angle} rad, worst distance error {worst}");
    }

    #[test]
    fn a_one_pixel_wall_is_the_thinnest_ridge_and_a_disk_has_none_thin() {
        let mut r = disk(64, 12.0);
        let thickest_disk = r.solid_ridges(&r.pixel_distance());
        let px = r.pixel;
        // the disk alone: no ridge thinner than most of its diameter
        assert!(
            thickest_disk[0].0 > 16.0 * px,
            "thinnest ridge of a disk of diameter 24 px: {} px",
            thickest_disk[0].0 / px
        );
        // a one-pixel wall across the pore at row 50, columns 5..20
        for i in 5..20 {
            r.solid[50 * 64 + i] = true;
        }
        let ridges = r.solid_ridges(&r.pixel_distance());
        let (t, k) = ridges[0];
        assert!((t - px).abs() < 1e-12, "{} px", t / px);
        assert!(k / 64 == 50 && (5..20).contains(&(k % 64)), "at {k}");
        assert_eq!(ridges.iter().filter(|r| r.0 < 2.5 * px).count(), 15);
        // two pixels thick: both rows are the ridge, 2 px thick
        for i in 5..20 {
            r.solid[51 * 64 + i] = true;
        }
        let ridges = r.solid_ridges(&r.pixel_distance());
        assert!(
            (ridges[0].0 - 2.0 * px).abs() < 1e-12,
            "{} px",
            ridges[0].0 / px
        );
    }

    #[test]
    fn components_wrap_and_isolated_pores() {
        // a solid wall across y (a row of solid) stops the pore spanning y, not x
        let wall = Raster::from_top_rows(20, 20, 1.0, |_, j| j == 5);
        let c = wall.components(false);
        assert_eq!(c.size.len(), 1);
        assert_eq!(c.wraps[0], [true, false]);
        // a closed box of pore inside solid: a part that spans nothing
        let boxed = Raster::from_top_rows(20, 20, 1.0, |i, j| {
            !(3..8).contains(&i) || !(3..8).contains(&j) || (i + j) % 50 == 0
        });
        let c = boxed.components(false);
        assert_eq!(c.size, vec![25]);
        assert_eq!(c.wraps[0], [false, false]);
        // the solid around it spans both ways
        let s = boxed.components(true);
        assert_eq!(s.size.len(), 1);
        assert_eq!(s.wraps[0], [true, true]);
    }

    #[test]
    fn critical_throat_of_a_square_array_is_the_gap() {
        // disk radius 40 in a 128 cell: gap 48 pixels
        let r = disk(128, 40.0);
        let f = r.pixel_distance();
        let t = r.critical_throats(&f)[0].unwrap() * 128.0;
        assert!((t - 48.0).abs() <= 1.0, "throat {t} pixels");
        // a wall across y: spans x only
        let wall = Raster::from_top_rows(20, 20, 1.0, |_, j| j < 4);
        let f = wall.pixel_distance();
        let [tx, ty] = wall.critical_throats(&f);
        assert!((tx.unwrap() - 16.0).abs() <= 1.0);
        assert!(ty.is_none());
    }

    /// The throat by definition: bisection over the distinct values of `phi` for the largest
    /// level whose pore still spans, each level labelled afresh.
    fn throat_by_bisection<const D: usize>(
        dims: [usize; D],
        solid: &[bool],
        phi: &[f64],
        axis: usize,
        steps: &[[i64; D]],
    ) -> Option<f64> {
        let spans = |t: f64| {
            let c = grid_components(dims, |k| !solid[k] && phi[k] >= t, steps);
            c.wraps.iter().any(|w| w[axis])
        };
        if !spans(f64::NEG_INFINITY) {
            return None;
        }
        let mut values: Vec<f64> = phi.iter().copied().filter(|v| *v > 0.0).collect();
        values.sort_by(f64::total_cmp);
        values.dedup();
        let (mut lo, mut hi) = (0usize, values.len());
        while hi - lo > 1 {
            let mid = (lo + hi) / 2;
            if spans(values[mid]) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        Some(2.0 * values.get(lo).copied().unwrap_or(0.5).max(0.5))
    }

    /// Random media: white noise blurred and cut at a level, periodic.
    fn random_medium<const D: usize>(dims: [usize; D], seed: u64, cut: f64) -> Vec<bool> {
        let n: usize = dims.iter().product();
        let mut state = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let mut noise: Vec<f64> = (0..n)
            .map(|_| {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (state >> 11) as f64 / (1u64 << 53) as f64
            })
            .collect();
        for _ in 0..3 {
            noise = binomial_pass(&noise, dims);
        }
        let mut sorted = noise.clone();
        sorted.sort_by(f64::total_cmp);
        let level = sorted[(cut * n as f64) as usize];
        noise.iter().map(|v| *v < level).collect()
    }

    #[test]
    fn the_one_sweep_throats_are_the_bisections() {
        let (faces2, faces3) = (FACES_2D, FACES_3D);
        let mut spanning = 0;
        for seed in 0..12u64 {
            for cut in [0.3, 0.45, 0.6] {
                let dims = [40, 28];
                let solid = random_medium(dims, seed, cut);
                let phi = cell_distance(dims, &solid, 1.0);
                let fast = grid_critical_throats(dims, &solid, &phi, &faces2, 1.0);
                for (axis, t) in fast.iter().enumerate() {
                    assert_eq!(*t, throat_by_bisection(dims, &solid, &phi, axis, &faces2));
                    spanning += t.is_some() as usize;
                }
                let dims = [14, 12, 10];
                let solid = random_medium(dims, seed + 100, cut);
                let phi = cell_distance(dims, &solid, 1.0);
                let fast = grid_critical_throats(dims, &solid, &phi, &faces3, 1.0);
                for (axis, t) in fast.iter().enumerate() {
                    assert_eq!(*t, throat_by_bisection(dims, &solid, &phi, axis, &faces3));
                    spanning += t.is_some() as usize;
                }
            }
        }
        // both outcomes met: media that span and media that do not
        assert!(spanning > 20 && spanning < 12 * 3 * 5, "{spanning}");
    }

    #[test]
    fn mirroring_makes_a_cut_sample_periodic() {
        let r = Raster::from_top_rows(4, 3, 1.0, |i, j| i == 0 && j == 0);
        let m = r.mirrored();
        assert_eq!((m.nx, m.ny), (8, 6));
        // the top-left solid pixel reflects about the sample's edges
        let solid: Vec<(usize, usize)> = (0..48)
            .filter(|&k| m.solid[k])
            .map(|k| (k % 8, k / 8))
            .collect();
        // (the sample's top row is row j = 2 from the bottom; its reflection is row 3)
        assert_eq!(solid, vec![(0, 2), (7, 2), (0, 3), (7, 3)]);
    }

    #[test]
    fn random_disks_reach_their_porosity_and_repeat_with_the_seed() {
        let a = random_disks(200, 0.6, 12.0, 7);
        assert!((a.porosity() - 0.6).abs() < 1e-3);
        assert_eq!(a, random_disks(200, 0.6, 12.0, 7));
        assert_ne!(a, random_disks(200, 0.6, 12.0, 8));
    }
}
