//! The light subpaths of one pass, kept for the eye walks of every pixel of a tile
//! (docs/algorithm.md §6): what `--light-paths`, `--joins` and `vcm` join and merge
//! with. Each subpath keeps its vertices, its path-record entries and its running
//! sums; the joinable vertices (surface vertices after the origin that do not scatter
//! by a delta lobe) are listed for choosing joins at random, and, for merging, put in
//! a hash grid of cells twice the merging radius wide.

use glam::Vec3A;

use super::mis::PathVertex;
use super::vertex::Vertex;

/// How the bidirectional estimators sample (`--light-paths`, `--joins`, and `vcm`'s
/// merging radius): the paper's estimator is one light subpath per pixel sample,
/// every vertex of it joined to every eye vertex, no merging.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimator {
    /// Light subpaths traced per pixel sample (> 0).
    pub light_paths: f32,
    /// Joins per eye vertex, each with a light vertex chosen uniformly among the
    /// pass's joinable ones; None joins every vertex of one light subpath.
    pub joins: Option<u32>,
    /// The merging radius of the first pass, in scene units (None: `vcm` picks
    /// [`default_radius`]); read only by `vcm`.
    pub merge_radius: Option<f32>,
    /// How fast the radius shrinks: pass i merges within r₀·(i + 1)^((α − 1)/2)
    /// (the VCM paper's schedule; α = 1 keeps it fixed).
    pub merge_alpha: f32,
}

impl Default for Estimator {
    fn default() -> Self {
        Estimator {
            light_paths: 1.0,
            joins: None,
            merge_radius: None,
            merge_alpha: 0.75,
        }
    }
}

impl Estimator {
    /// Whether the estimator is the paper's own (one light subpath per eye walk, all
    /// joins), which `bdpt::sample` runs one sample at a time without a pool.
    pub fn is_paper(&self) -> bool {
        self.light_paths == 1.0 && self.joins.is_none()
    }

    /// The radius pass `index` merges within, from `r0` at the first.
    pub fn radius(&self, r0: f32, index: u32) -> f32 {
        r0 * ((index as f64 + 1.0).powf((self.merge_alpha as f64 - 1.0) / 2.0)) as f32
    }
}

/// The default merging radius: 0.3% of the radius of the scene's bounding sphere,
/// SmallVCM's choice (`--merge-radius` sets another).
pub fn default_radius(scene_radius: f32) -> f32 {
    0.003 * scene_radius
}

/// One pass's light subpaths, for the pixels of one tile.
#[derive(Default)]
pub struct LightPool {
    /// Every subpath's vertices, one subpath after another.
    pub vertices: Vec<Vertex>,
    /// Their path-record entries, each subpath's reversed (origin last), at the same
    /// offsets (`WalkEntries`' order).
    pub entries: Vec<PathVertex>,
    /// Each subpath's running sums (origin first), at the same offsets.
    pub sums: Vec<f64>,
    /// Each subpath's first vertex and vertex count.
    pub paths: Vec<(u32, u32)>,
    /// The subpath each vertex belongs to.
    pub path_of: Vec<u32>,
    /// The joinable vertices (`is_joinable`), by index into `vertices`.
    pub joinable: Vec<u32>,
    /// How many subpaths were traced (some leave no vertex).
    pub traced: u32,
    pub grid: HashGrid,
}

/// Whether the light walk's vertex `j` can be the light end of a join with s ≥ 2 or
/// be merged: a surface point after the origin that scatters diffusely or glossily.
#[inline]
pub fn is_joinable(v: &Vertex, j: usize) -> bool {
    j >= 1 && v.bsdf.is_some_and(|b| !b.is_delta()) && !v.at_infinity
}

impl LightPool {
    pub fn clear(&mut self) {
        self.vertices.clear();
        self.entries.clear();
        self.sums.clear();
        self.paths.clear();
        self.path_of.clear();
        self.joinable.clear();
        self.traced = 0;
        self.grid.clear();
    }

    /// Appends one subpath with its entries (reversed) and sums.
    pub fn push(&mut self, walk: &[Vertex], entries: &[PathVertex], sums: &[f64]) {
        let start = self.vertices.len() as u32;
        let index = self.paths.len() as u32;
        self.paths.push((start, walk.len() as u32));
        for (j, v) in walk.iter().enumerate() {
            if is_joinable(v, j) {
                self.joinable.push(start + j as u32);
            }
            self.path_of.push(index);
        }
        self.vertices.extend_from_slice(walk);
        self.entries.extend_from_slice(entries);
        self.sums.extend_from_slice(sums);
        self.traced += 1;
    }

    /// Appends `other`'s subpaths after this pool's, in order.
    pub fn append(&mut self, other: &LightPool) {
        let (v0, p0) = (self.vertices.len() as u32, self.paths.len() as u32);
        self.vertices.extend_from_slice(&other.vertices);
        self.entries.extend_from_slice(&other.entries);
        self.sums.extend_from_slice(&other.sums);
        self.paths
            .extend(other.paths.iter().map(|&(start, len)| (start + v0, len)));
        self.path_of.extend(other.path_of.iter().map(|p| p + p0));
        self.joinable.extend(other.joinable.iter().map(|i| i + v0));
        self.traced += other.traced;
    }

    /// Hashes the joinable vertices for merging within `radius`.
    pub fn build_grid(&mut self, radius: f32) {
        let vertices = &self.vertices;
        self.grid
            .build(radius, &self.joinable, |i| vertices[i as usize].p);
    }

    /// Subpath `p`'s vertices, entries and sums.
    pub fn path(&self, p: usize) -> (&[Vertex], &[PathVertex], &[f64]) {
        let (start, len) = self.paths[p];
        let r = start as usize..(start + len) as usize;
        (
            &self.vertices[r.clone()],
            &self.entries[r.clone()],
            &self.sums[r],
        )
    }

    /// The subpath of vertex `i` and the vertex's index in it.
    pub fn locate(&self, i: u32) -> (usize, usize) {
        let p = self.path_of[i as usize] as usize;
        (p, (i - self.paths[p].0) as usize)
    }

    /// The memory its buffers hold.
    pub fn bytes(&self) -> usize {
        self.vertices.capacity() * std::mem::size_of::<Vertex>()
            + self.entries.capacity() * std::mem::size_of::<PathVertex>()
            + self.sums.capacity() * 8
            + self.paths.capacity() * 8
            + (self.path_of.capacity() + self.joinable.capacity()) * 4
            + self.grid.bytes()
    }
}

/// The joinable vertices hashed by cell (SmallVCM's hash grid): cells of side 2r, so
/// that the points within r of a query lie in the 2×2×2 cells nearest it.
#[derive(Default)]
pub struct HashGrid {
    radius: f32,
    inv_cell: f32,
    lo: Vec3A,
    /// Cell hash → start of its run in `items` (`starts[h]..starts[h + 1]`).
    starts: Vec<u32>,
    items: Vec<u32>,
}

impl HashGrid {
    pub fn clear(&mut self) {
        self.starts.clear();
        self.items.clear();
    }

    pub fn bytes(&self) -> usize {
        (self.starts.capacity() + self.items.capacity()) * 4
    }

    /// Hashes `points` (with their ids) for queries within `radius`.
    pub fn build(&mut self, radius: f32, ids: &[u32], point: impl Fn(u32) -> Vec3A) {
        self.clear();
        self.radius = radius;
        if ids.is_empty() || radius <= 0.0 || !radius.is_finite() {
            return;
        }
        self.inv_cell = 1.0 / (2.0 * radius);
        self.lo = ids
            .iter()
            .map(|&i| point(i))
            .fold(Vec3A::splat(f32::INFINITY), Vec3A::min);
        let size = ids.len().next_power_of_two();
        self.starts.resize(size + 1, 0);
        let cells: Vec<u32> = ids
            .iter()
            .map(|&i| self.hash(self.cell(point(i))))
            .collect();
        for &h in &cells {
            self.starts[h as usize + 1] += 1;
        }
        for h in 0..size {
            self.starts[h + 1] += self.starts[h];
        }
        let mut fill = self.starts.clone();
        self.items.resize(ids.len(), 0);
        for (&i, &h) in ids.iter().zip(&cells) {
            let at = &mut fill[h as usize];
            self.items[*at as usize] = i;
            *at += 1;
        }
    }

    #[inline]
    fn cell(&self, p: Vec3A) -> [i32; 3] {
        let c = (p - self.lo) * self.inv_cell;
        [c.x.floor() as i32, c.y.floor() as i32, c.z.floor() as i32]
    }

    #[inline]
    fn hash(&self, c: [i32; 3]) -> u32 {
        let h = (c[0] as u32).wrapping_mul(73856093)
            ^ (c[1] as u32).wrapping_mul(19349663)
            ^ (c[2] as u32).wrapping_mul(83492791);
        h & (self.starts.len() as u32 - 2)
    }

    /// Calls `f` with the id of every point within the radius of `p` (tested by the
    /// caller's `point`), once each.
    pub fn query(&self, p: Vec3A, point: impl Fn(u32) -> Vec3A, mut f: impl FnMut(u32)) {
        if self.items.is_empty() {
            return;
        }
        let c = (p - self.lo) * self.inv_cell;
        let base = [c.x.floor(), c.y.floor(), c.z.floor()];
        // The nearer neighbour along each axis: the point's r-ball lies in these 8.
        let step = |k: usize| {
            if c[k] - base[k] < 0.5 {
                -1
            } else {
                1
            }
        };
        let cell0 = [base[0] as i32, base[1] as i32, base[2] as i32];
        let steps = [step(0), step(1), step(2)];
        let r2 = self.radius * self.radius;
        let mut seen = [u32::MAX; 8];
        for corner in 0..8 {
            let cell = [
                cell0[0] + if corner & 1 != 0 { steps[0] } else { 0 },
                cell0[1] + if corner & 2 != 0 { steps[1] } else { 0 },
                cell0[2] + if corner & 4 != 0 { steps[2] } else { 0 },
            ];
            let h = self.hash(cell);
            // Distinct cells can share a hash: visit each bucket once.
            if seen[..corner].contains(&h) {
                continue;
            }
            seen[corner] = h;
            let run = self.starts[h as usize] as usize..self.starts[h as usize + 1] as usize;
            for &i in &self.items[run] {
                if (point(i) - p).length_squared() <= r2 {
                    f(i);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The grid finds exactly the points a brute-force search finds, each once, at
    /// radii from a hundredth to a third of the cloud.
    #[test]
    fn grid_queries_match_brute_force() {
        let mut state = 0x9e3779b9u32;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 17;
            state ^= state << 5;
            state as f32 / u32::MAX as f32
        };
        let points: Vec<Vec3A> = (0..3000)
            .map(|_| Vec3A::new(next(), next() * 0.5, next() * 2.0) * 3.0 - 1.0)
            .collect();
        let ids: Vec<u32> = (0..points.len() as u32).filter(|i| i % 7 != 3).collect();
        let mut grid = HashGrid::default();
        for radius in [0.03, 0.1, 0.4, 1.0] {
            grid.build(radius, &ids, |i| points[i as usize]);
            for q in 0..300 {
                let p = Vec3A::new(next(), next(), next()) * 3.5 - 1.2;
                let mut found = Vec::new();
                grid.query(p, |i| points[i as usize], |i| found.push(i));
                let mut want: Vec<u32> = ids
                    .iter()
                    .copied()
                    .filter(|&i| (points[i as usize] - p).length_squared() <= radius * radius)
                    .collect();
                found.sort();
                want.sort();
                assert_eq!(found, want, "radius {radius}, query {q}");
            }
        }
    }

    #[test]
    fn the_radius_shrinks_on_the_schedule() {
        let e = Estimator::default();
        assert_eq!(e.radius(2.0, 0), 2.0);
        let r = e.radius(2.0, 15);
        assert!((r - 2.0 * 16f32.powf(-0.125)).abs() < 1e-6);
        let fixed = Estimator {
            merge_alpha: 1.0,
            ..e
        };
        assert_eq!(fixed.radius(2.0, 1000), 2.0);
    }
}
