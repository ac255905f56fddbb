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
    /// For tests of `auto`: render this choice after the probes instead of the
    /// estimated one.
    pub auto_fixed: Option<FixedChoice>,
}

/// A choice for `auto` to render regardless of its estimates: region r gets
/// `masks[r % 4]` (`integrator::auto`'s bits), at `light_paths` subpaths per pixel
/// sample (one of `auto::RATIOS`), always in pooled passes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FixedChoice {
    pub masks: [u8; 4],
    pub light_paths: f32,
}

impl Default for Estimator {
    fn default() -> Self {
        Estimator {
            light_paths: 1.0,
            joins: None,
            merge_radius: None,
            merge_alpha: 0.75,
            auto_fixed: None,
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

/// The default merging radius: the footprint of a pixel where the image centre meets
/// the scene (what one pixel's samples spread over; a smaller radius only adds noise
/// the film cannot resolve), or without a hit there 0.3% of the radius of the scene's
/// bounding sphere, SmallVCM's choice. `--merge-radius` sets another.
pub fn default_radius(ctx: &super::RenderContext) -> f32 {
    let cam = ctx.camera;
    let centre = glam::Vec2::new(cam.width as f32 / 2.0, cam.height as f32 / 2.0);
    let (a, b) = (
        cam.generate_ray(centre),
        cam.generate_ray(centre + glam::Vec2::X),
    );
    let fallback = 0.003 * ctx.lights.disk.radius;
    match ctx.accel.intersect(&a, f32::INFINITY) {
        Some(hit) if hit.t.is_finite() => {
            let footprint = ((b.origin + b.dir * hit.t) - (a.origin + a.dir * hit.t)).length();
            if footprint > 0.0 && footprint.is_finite() {
                footprint
            } else {
                fallback
            }
        }
        _ => fallback,
    }
}

/// Light subpaths as one task traced them: their vertices one subpath after another,
/// their path-record entries (each subpath's reversed, origin last, at the same
/// offsets: `WalkEntries`' order) and running sums (origin first).
#[derive(Default)]
pub struct LightPart {
    vertices: Vec<Vertex>,
    entries: Vec<PathVertex>,
    sums: Vec<f64>,
    /// Each subpath's first vertex and vertex count.
    paths: Vec<(u32, u32)>,
    /// The subpath each vertex belongs to.
    path_of: Vec<u32>,
    /// The joinable vertices (`is_joinable`).
    joinable: Vec<u32>,
    /// Running sums per vertex: 1, or 3 when they are kept split by count
    /// (`mis::fill_light_sums_split`).
    sum_stride: usize,
}

impl LightPart {
    /// Empties it, keeping its memory for the next pass, for subpaths with
    /// `sum_stride` running sums per vertex.
    pub fn clear(&mut self, sum_stride: usize) {
        self.sum_stride = sum_stride;
        self.vertices.clear();
        self.entries.clear();
        self.sums.clear();
        self.paths.clear();
        self.path_of.clear();
        self.joinable.clear();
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
        debug_assert_eq!(sums.len(), walk.len() * self.sum_stride);
        self.vertices.extend_from_slice(walk);
        self.entries.extend_from_slice(entries);
        self.sums.extend_from_slice(sums);
    }

    fn bytes(&self) -> usize {
        self.vertices.capacity() * std::mem::size_of::<Vertex>()
            + self.entries.capacity() * std::mem::size_of::<PathVertex>()
            + self.sums.capacity() * 8
            + self.paths.capacity() * 8
            + (self.path_of.capacity() + self.joinable.capacity()) * 4
    }
}

/// A subpath of a pool: its part and its index there.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PathRef {
    part: u32,
    path: u32,
}

/// One pass's light subpaths, for the pixels of one tile: the parts its tasks traced,
/// kept where they were made (copying them into one list cost a tenth of a pass),
/// and indexed across them.
#[derive(Default)]
pub struct LightPool {
    parts: Vec<LightPart>,
    /// Each part's first vertex and first subpath in the pool's numbering.
    vertex_base: Vec<u32>,
    path_base: Vec<u32>,
    /// The joinable vertices, numbered across the parts.
    pub joinable: Vec<u32>,
    pub grid: HashGrid,
}

/// Whether the light walk's vertex `j` can be the light end of a join with s ≥ 2 or
/// be merged: a surface point after the origin that scatters diffusely or glossily.
#[inline]
pub fn is_joinable(v: &Vertex, j: usize) -> bool {
    j >= 1 && v.bsdf.is_some_and(|b| !b.is_delta()) && !v.at_infinity
}

impl LightPool {
    /// A pool of `parts`, in order, with `grid`'s memory for `build_grid`.
    pub fn new(parts: Vec<LightPart>, grid: HashGrid) -> LightPool {
        let (mut vertex_base, mut path_base, mut joinable) = (Vec::new(), Vec::new(), Vec::new());
        let (mut v0, mut p0) = (0u32, 0u32);
        for part in &parts {
            vertex_base.push(v0);
            path_base.push(p0);
            joinable.extend(part.joinable.iter().map(|i| i + v0));
            v0 += part.vertices.len() as u32;
            p0 += part.paths.len() as u32;
        }
        vertex_base.push(v0);
        path_base.push(p0);
        LightPool {
            parts,
            vertex_base,
            path_base,
            joinable,
            grid,
        }
    }

    /// Its parts and grid, for the next pass to reuse.
    pub fn into_parts(self) -> (Vec<LightPart>, HashGrid) {
        (self.parts, self.grid)
    }

    /// The subpaths traced, those that left no vertex included.
    pub fn path_count(&self) -> usize {
        self.path_base.last().copied().unwrap_or(0) as usize
    }

    /// Subpath `p` of the pool's numbering.
    pub fn nth_path(&self, p: usize) -> PathRef {
        let part = self.path_base.partition_point(|&b| b as usize <= p) - 1;
        PathRef {
            part: part as u32,
            path: p as u32 - self.path_base[part],
        }
    }

    /// The vertex of the pool's numbering `i`.
    #[inline]
    pub fn vertex(&self, i: u32) -> &Vertex {
        let part = self.vertex_base.partition_point(|&b| b <= i) - 1;
        &self.parts[part].vertices[(i - self.vertex_base[part]) as usize]
    }

    /// Hashes the joinable vertices for merging within `radius`.
    pub fn build_grid(&mut self, radius: f32) {
        let mut grid = std::mem::take(&mut self.grid);
        grid.build(radius, &self.joinable, |i| self.vertex(i).p);
        self.grid = grid;
    }

    /// A subpath's vertices, entries and sums.
    pub fn path(&self, r: PathRef) -> (&[Vertex], &[PathVertex], &[f64]) {
        let part = &self.parts[r.part as usize];
        let (start, len) = part.paths[r.path as usize];
        let range = start as usize..(start + len) as usize;
        let k = part.sum_stride;
        (
            &part.vertices[range.clone()],
            &part.entries[range.clone()],
            &part.sums[range.start * k..range.end * k],
        )
    }

    /// The subpath of vertex `i` (the pool's numbering) and the vertex's index in it.
    pub fn locate(&self, i: u32) -> (PathRef, usize) {
        let p = self.vertex_base.partition_point(|&b| b <= i) - 1;
        let part = &self.parts[p];
        let local = i - self.vertex_base[p];
        let path = part.path_of[local as usize];
        (
            PathRef {
                part: p as u32,
                path,
            },
            (local - part.paths[path as usize].0) as usize,
        )
    }

    /// The memory its buffers hold.
    pub fn bytes(&self) -> usize {
        self.parts.iter().map(LightPart::bytes).sum::<usize>()
            + (self.vertex_base.capacity() + self.path_base.capacity() + self.joinable.capacity())
                * 4
            + self.grid.bytes()
    }

    /// The vertex count of subpath `r`.
    pub fn len_of(&self, r: PathRef) -> usize {
        self.parts[r.part as usize].paths[r.path as usize].1 as usize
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
    /// Each point's id and position, by cell.
    items: Vec<(u32, Vec3A)>,
}

impl HashGrid {
    pub fn clear(&mut self) {
        self.starts.clear();
        self.items.clear();
    }

    pub fn bytes(&self) -> usize {
        self.starts.capacity() * 4 + self.items.capacity() * std::mem::size_of::<(u32, Vec3A)>()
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
        self.items.resize(ids.len(), (0, Vec3A::ZERO));
        for (&i, &h) in ids.iter().zip(&cells) {
            let at = &mut fill[h as usize];
            self.items[*at as usize] = (i, point(i));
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

    /// Calls `f` with the id of every point within the radius of `p`, once each.
    pub fn query(&self, p: Vec3A, mut f: impl FnMut(u32)) {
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
            for &(i, q) in &self.items[run] {
                if (q - p).length_squared() <= r2 {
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
                grid.query(p, |i| found.push(i));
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
