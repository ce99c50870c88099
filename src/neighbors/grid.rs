//! One uniform grid of points for every search by distance: the neighbour lists, the nodes of
//! a frozen flow, and the carriers of a remap. Periodic in x, and in y when the domain is;
//! a bounded y is clamped to the grid's rows. Members of a cell are listed in index order and
//! cells are visited in a fixed order, so every sum over a search is deterministic.

use super::Domain;

/// Where the cells lie: `n` cells of `width` per direction, rows from `y0`.
#[derive(Debug, Clone, Copy)]
pub struct GridLayout {
    pub n: [usize; 2],
    pub width: [f64; 2],
    pub y0: f64,
    pub periodic_y: bool,
}

impl GridLayout {
    /// Cells at least `min_width` wide over the domain's period [0, lx) x [0, ly).
    pub fn over_domain(d: &Domain, min_width: f64) -> Self {
        let n = [
            ((d.lx / min_width).floor() as usize).max(1),
            ((d.ly / min_width).floor() as usize).max(1),
        ];
        GridLayout {
            n,
            width: [d.lx / n[0] as f64, d.ly / n[1] as f64],
            y0: 0.0,
            periodic_y: d.periodic_y,
        }
    }

    /// Cells at least `min_width` wide over the period in x, and in y over the period when it
    /// is periodic, else over the points' own extent (walls lie outside [0, ly)).
    pub fn over_points(y: &[f64], d: &Domain, min_width: f64) -> Self {
        let mut layout = Self::over_domain(d, min_width);
        if !d.periodic_y {
            let lo = y.iter().cloned().fold(f64::INFINITY, f64::min);
            let hi = y.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            let n = (((hi - lo) / min_width).floor() as usize).max(1);
            layout.n[1] = n;
            layout.y0 = lo;
            // the topmost point falls in the last row, not past it
            layout.width[1] = (hi - lo) / n as f64 * (1.0 + 1e-12);
        }
        layout
    }

    /// The (unwrapped) cell coordinates of a point.
    #[inline]
    fn coords(&self, x: f64, y: f64) -> [i64; 2] {
        [
            (x / self.width[0]).floor() as i64,
            ((y - self.y0) / self.width[1]).floor() as i64,
        ]
    }

    /// The cell a point is filed under.
    #[inline]
    pub fn cell_of(&self, x: f64, y: f64) -> u32 {
        let [cx, cy] = self.coords(x, y);
        let cx = cx.rem_euclid(self.n[0] as i64) as usize;
        let cy = if self.periodic_y {
            cy.rem_euclid(self.n[1] as i64) as usize
        } else {
            cy.clamp(0, self.n[1] as i64 - 1) as usize
        };
        (cy * self.n[0] + cx) as u32
    }
}

/// Points filed by cell (a counting sort): cell c holds `items[start[c]..start[c + 1]]`.
#[derive(Debug, Clone)]
pub struct PointGrid {
    pub layout: GridLayout,
    start: Vec<u32>,
    items: Vec<u32>,
}

impl PointGrid {
    /// Files the points (x[i], y[i]) under `layout`.
    pub fn new(layout: GridLayout, x: &[f64], y: &[f64]) -> Self {
        let nc = layout.n[0] * layout.n[1];
        let cells: Vec<u32> = x
            .iter()
            .zip(y)
            .map(|(&x, &y)| layout.cell_of(x, y))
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
    /// (px, py), each cell once (rows first, then columns, from the lowest offset), even when
    /// the reach spans a whole period.
    #[inline]
    pub fn for_each_near(&self, px: f64, py: f64, reach: [usize; 2], mut f: impl FnMut(usize)) {
        let l = &self.layout;
        let [ci, cj] = l.coords(px, py);
        let (nx, ny) = (l.n[0] as i64, l.n[1] as i64);
        let (rx, ry) = (reach[0] as i64, reach[1] as i64);
        // rows j0, j0 + 1, ... (count of them), wrapped when periodic
        let (j0, rows) = if l.periodic_y {
            (cj - ry, (2 * ry + 1).min(ny))
        } else {
            let (lo, hi) = ((cj - ry).max(0), (cj + ry).min(ny - 1));
            (lo, (hi - lo + 1).max(0))
        };
        for oj in 0..rows {
            let j = if l.periodic_y {
                (j0 + oj).rem_euclid(ny)
            } else {
                j0 + oj
            };
            for oi in 0..(2 * rx + 1).min(nx) {
                let i = (ci - rx + oi).rem_euclid(nx);
                let c = (j * nx + i) as usize;
                for &k in &self.items[self.start[c] as usize..self.start[c + 1] as usize] {
                    f(k as usize);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every point within the reach is visited exactly once, on small periodic and bounded
    /// grids too (where the reach spans the period).
    #[test]
    fn searches_visit_each_point_within_reach_once() {
        for (lx, ly, periodic_y) in [(1.0, 1.0, true), (0.25, 0.25, true), (1.0, 0.3, false)] {
            let d = Domain { lx, ly, periodic_y };
            let (mut x, mut y) = (vec![], vec![]);
            for k in 0..200 {
                x.push((k as f64 * 0.618034).fract() * lx);
                y.push((k as f64 * 0.414214).fract() * ly);
            }
            let grid = PointGrid::new(GridLayout::over_domain(&d, 0.1), &x, &y);
            for q in 0..20 {
                let (px, py) = ((q as f64 * 0.3).fract() * lx, (q as f64 * 0.7).fract() * ly);
                let mut seen = vec![0; x.len()];
                grid.for_each_near(px, py, [1, 1], |k| seen[k] += 1);
                for k in 0..x.len() {
                    assert!(seen[k] <= 1, "point {k} visited {} times", seen[k]);
                    let (dx, dy) = d.delta(x[k] - px, y[k] - py);
                    if dx.abs() < 0.1 && dy.abs() < 0.1 {
                        assert_eq!(seen[k], 1, "point {k} near ({px}, {py}) not visited");
                    }
                }
            }
        }
    }
}
