//! One uniform grid of points for every search by distance: the neighbour lists, the nodes of
//! a frozen flow, and the carriers of a remap, in D = 2 or 3 dimensions. Periodic in x, and
//! along the other axes where the domain is; a bounded axis is clamped to the grid's rows.
//! Members of a cell are listed in index order and cells are visited in a fixed order, so
//! every sum over a search is deterministic.

use super::Domain;

/// Where the cells lie: `n` cells of `width` per axis, from `lo`.
#[derive(Debug, Clone, Copy)]
pub struct GridLayout<const D: usize = 2> {
    pub n: [usize; D],
    pub width: [f64; D],
    pub lo: [f64; D],
    pub periodic: [bool; D],
}

impl<const D: usize> GridLayout<D> {
    /// Cells at least `min_width` wide over the domain's period [0, l) along each axis.
    pub fn over_domain(d: &Domain<D>, min_width: f64) -> Self {
        let n: [usize; D] =
            std::array::from_fn(|a| ((d.length[a] / min_width).floor() as usize).max(1));
        GridLayout {
            n,
            width: std::array::from_fn(|a| d.length[a] / n[a] as f64),
            lo: [0.0; D],
            periodic: d.periodic,
        }
    }

    /// Cells at least `min_width` wide over the period along each periodic axis, and over
    /// the points' own extent along a bounded one (walls lie outside [0, l)).
    pub fn over_points(pos: [&[f64]; D], d: &Domain<D>, min_width: f64) -> Self {
        let mut layout = Self::over_domain(d, min_width);
        for a in 0..D {
            if d.periodic[a] {
                continue;
            }
            let lo = pos[a].iter().cloned().fold(f64::INFINITY, f64::min);
            let hi = pos[a].iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            let n = (((hi - lo) / min_width).floor() as usize).max(1);
            layout.n[a] = n;
            layout.lo[a] = lo;
            // the topmost point falls in the last row, not past it
            layout.width[a] = (hi - lo) / n as f64 * (1.0 + 1e-12);
        }
        layout
    }

    /// The (unwrapped) cell coordinates of a point.
    #[inline]
    fn coords(&self, p: [f64; D]) -> [i64; D] {
        std::array::from_fn(|a| ((p[a] - self.lo[a]) / self.width[a]).floor() as i64)
    }

    /// The cell a point is filed under (x fastest, then y, then z).
    #[inline]
    pub fn cell_of(&self, p: [f64; D]) -> u32 {
        let c = self.coords(p);
        let mut index = 0;
        for a in (0..D).rev() {
            let n = self.n[a] as i64;
            let ca = if self.periodic[a] {
                c[a].rem_euclid(n)
            } else {
                c[a].clamp(0, n - 1)
            };
            index = index * self.n[a] + ca as usize;
        }
        index as u32
    }

    fn cells(&self) -> usize {
        self.n.iter().product()
    }
}

/// Points filed by cell (a counting sort): cell c holds `items[start[c]..start[c + 1]]`.
#[derive(Debug, Clone)]
pub struct PointGrid<const D: usize = 2> {
    pub layout: GridLayout<D>,
    start: Vec<u32>,
    items: Vec<u32>,
}

impl<const D: usize> PointGrid<D> {
    /// Files the points (pos[0][i], pos[1][i], ...) under `layout`.
    pub fn new(layout: GridLayout<D>, pos: [&[f64]; D]) -> Self {
        let nc = layout.cells();
        let cells: Vec<u32> = (0..pos[0].len())
            .map(|i| layout.cell_of(std::array::from_fn(|a| pos[a][i])))
            .collect();
        let mut start = vec![0u32; nc + 1];
        for &c in &cells {
            start[c as usize + 1] += 1;
        }
        for c in 0..nc {
            start[c + 1] += start[c];
        }
        let mut fill = start.clone();
        let mut items = vec![0u32; cells.len()];
        for (i, &c) in cells.iter().enumerate() {
            items[fill[c as usize] as usize] = i as u32;
            fill[c as usize] += 1;
        }
        PointGrid {
            layout,
            start,
            items,
        }
    }

    /// Calls `f(k)` for every point k in the cells within `reach` cells of the one holding
    /// `p`, each cell once (the last axis outermost, x innermost, each from the lowest offset),
    /// even when the reach spans a whole period.
    #[inline]
    pub fn for_each_near(&self, p: [f64; D], reach: [usize; D], mut f: impl FnMut(usize)) {
        let l = &self.layout;
        let c = l.coords(p);
        // along each axis: the first cell and the count, wrapped when periodic
        let mut first = [0i64; D];
        let mut count = [0i64; D];
        for a in 0..D {
            let (n, r) = (l.n[a] as i64, reach[a] as i64);
            (first[a], count[a]) = if l.periodic[a] {
                (c[a] - r, (2 * r + 1).min(n))
            } else {
                let (lo, hi) = ((c[a] - r).max(0), (c[a] + r).min(n - 1));
                (lo, (hi - lo + 1).max(0))
            };
        }
        if count.contains(&0) {
            return;
        }
        // an odometer over the offsets, x fastest
        let mut offset = [0i64; D];
        loop {
            let mut cell = 0usize;
            for a in (0..D).rev() {
                let k = first[a] + offset[a];
                let k = if l.periodic[a] {
                    k.rem_euclid(l.n[a] as i64)
                } else {
                    k
                };
                cell = cell * l.n[a] + k as usize;
            }
            for &k in &self.items[self.start[cell] as usize..self.start[cell + 1] as usize] {
                f(k as usize);
            }
            let mut a = 0;
            loop {
                offset[a] += 1;
                if offset[a] < count[a] {
                    break;
                }
                offset[a] = 0;
                a += 1;
                if a == D {
                    return;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Visits from `queries` points: each point within `reach` cells once at most, and every
    /// point within one cell width along every axis visited.
    fn check_visits<const D: usize>(d: &Domain<D>, points: &[[f64; D]], queries: &[[f64; D]]) {
        let pos: [Vec<f64>; D] = std::array::from_fn(|a| points.iter().map(|p| p[a]).collect());
        let grid = PointGrid::new(
            GridLayout::over_domain(d, 0.1),
            std::array::from_fn(|a| pos[a].as_slice()),
        );
        for &q in queries {
            let mut seen = vec![0; points.len()];
            grid.for_each_near(q, [1; D], |k| seen[k] += 1);
            for (k, p) in points.iter().enumerate() {
                assert!(seen[k] <= 1, "point {k} visited {} times", seen[k]);
                let r = d.minimum_image(std::array::from_fn(|a| p[a] - q[a]));
                if r.iter().all(|c| c.abs() < 0.1) {
                    assert_eq!(seen[k], 1, "point {k} near {q:?} not visited");
                }
            }
        }
    }

    /// Every point within the reach is visited exactly once, on small periodic and bounded
    /// grids too (where the reach spans the period), in two and three dimensions.
    #[test]
    fn searches_visit_each_point_within_reach_once() {
        let golden = |k: usize, g: f64| (k as f64 * g).fract();
        for (lx, ly, periodic_y) in [(1.0, 1.0, true), (0.25, 0.25, true), (1.0, 0.3, false)] {
            let d = Domain::plane(lx, ly, periodic_y);
            let points: Vec<[f64; 2]> = (0..200)
                .map(|k| [golden(k, 0.618034) * lx, golden(k, 0.414214) * ly])
                .collect();
            let queries: Vec<[f64; 2]> = (0..20)
                .map(|q| [golden(q, 0.3) * lx, golden(q, 0.7) * ly])
                .collect();
            check_visits(&d, &points, &queries);
        }
        for (l, periodic) in [
            ([0.5, 0.4, 0.3], [true, true, true]),
            ([0.25, 0.5, 0.25], [true, true, true]),
            ([0.5, 0.3, 0.4], [true, false, true]),
        ] {
            let d = Domain {
                length: l,
                periodic,
            };
            let points: Vec<[f64; 3]> = (0..400)
                .map(|k| {
                    [
                        golden(k, 0.618034) * l[0],
                        golden(k, 0.414214) * l[1],
                        golden(k, 0.732051) * l[2],
                    ]
                })
                .collect();
            let queries: Vec<[f64; 3]> = (0..30)
                .map(|q| {
                    [
                        golden(q, 0.3) * l[0],
                        golden(q, 0.7) * l[1],
                        golden(q, 0.9) * l[2],
                    ]
                })
                .collect();
            check_visits(&d, &points, &queries);
        }
    }
}
