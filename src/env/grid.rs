//! A uniform spatial grid over [0, L]² (counting sort, rebuilt per slot without
//! allocation), so neighbour queries cost O(local density) instead of O(N).

/// Points bucketed into square cells; item ids are indices into the caller's arrays.
#[derive(Debug, Clone)]
pub struct SpatialGrid {
    cell_m: f64,
    n: usize,
    /// `[n·n + 1]` start offsets into `items`.
    start: Vec<u32>,
    /// Item ids sorted by cell.
    items: Vec<u32>,
    /// Scratch: the cell of each inserted item.
    cell_of: Vec<u32>,
}

impl SpatialGrid {
    /// A grid over [0, area_m]² with cells of about `cell_m` (at most 256×256 cells),
    /// with room for `capacity` items.
    pub fn new(area_m: f64, cell_m: f64, capacity: usize) -> Self {
        let n = ((area_m / cell_m.max(1e-9)).ceil() as usize).clamp(1, 256);
        SpatialGrid {
            cell_m: area_m / n as f64,
            n,
            start: vec![0; n * n + 1],
            items: Vec::with_capacity(capacity),
            cell_of: Vec::with_capacity(capacity),
        }
    }

    fn cell_index(&self, v: f64) -> usize {
        ((v / self.cell_m) as isize).clamp(0, self.n as isize - 1) as usize
    }

    /// Rebuilds from positions `xs, ys`, keeping items `i` with `keep(i)`.
    pub fn rebuild(&mut self, xs: &[f64], ys: &[f64], keep: impl Fn(usize) -> bool) {
        self.start.iter_mut().for_each(|s| *s = 0);
        self.cell_of.clear();
        for i in 0..xs.len() {
            let c = if keep(i) {
                let c = self.cell_index(ys[i]) * self.n + self.cell_index(xs[i]);
                self.start[c + 1] += 1;
                c as u32
            } else {
                u32::MAX
            };
            self.cell_of.push(c);
        }
        for c in 0..self.n * self.n {
            self.start[c + 1] += self.start[c];
        }
        // Now start[c] is the first index of cell c, start[c + 1] its end.
        let cells = self.n * self.n;
        let total = self.start[cells] as usize;
        self.items.clear();
        self.items.resize(total, 0);
        // Forward fill with start[c] as cursor: cells keep ascending ids, and
        // afterwards start[c] is the end of cell c, so shift by one.
        for i in 0..xs.len() {
            let c = self.cell_of[i];
            if c != u32::MAX {
                let c = c as usize;
                self.items[self.start[c] as usize] = i as u32;
                self.start[c] += 1;
            }
        }
        for c in (1..=cells).rev() {
            self.start[c] = self.start[c - 1];
        }
        self.start[0] = 0;
    }

    /// Calls `f(i)` for every kept item in the cells overlapping the square of
    /// half-side `r` around (x, y) (a superset of the disk; callers check distance).
    #[inline]
    pub fn for_each_near(&self, x: f64, y: f64, r: f64, mut f: impl FnMut(usize)) {
        let (x0, x1) = (self.cell_index(x - r), self.cell_index(x + r));
        let (y0, y1) = (self.cell_index(y - r), self.cell_index(y + r));
        for cy in y0..=y1 {
            let row = cy * self.n;
            let (a, b) = (
                self.start[row + x0] as usize,
                self.start[row + x1 + 1] as usize,
            );
            for &i in &self.items[a..b] {
                f(i as usize);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_exactly_the_points_in_range() {
        let xs: Vec<f64> = (0..200).map(|i| (i * 37 % 101) as f64 * 2.4).collect();
        let ys: Vec<f64> = (0..200).map(|i| (i * 53 % 97) as f64 * 2.5).collect();
        let mut g = SpatialGrid::new(250.0, 25.0, 200);
        g.rebuild(&xs, &ys, |i| i % 3 != 0);
        for &(x, y) in &[(0.0, 0.0), (125.0, 125.0), (250.0, 10.0), (60.0, 240.0)] {
            let mut got = Vec::new();
            g.for_each_near(x, y, 25.0, |i| {
                let (dx, dy): (f64, f64) = (xs[i] - x, ys[i] - y);
                if dx * dx + dy * dy <= 625.0 {
                    got.push(i)
                }
            });
            got.sort();
            let want: Vec<usize> = (0..200)
                .filter(|&i| i % 3 != 0)
                .filter(|&i| (xs[i] - x).powi(2) + (ys[i] - y).powi(2) <= 625.0)
                .collect();
            assert_eq!(got, want);
        }
    }
}
