//! Sample streams. Every number is a pure function of (seed, pixel, sample index,
//! dimension), never of thread or schedule, so the same seed gives the same image for
//! any thread count.

use glam::Vec2;

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum SamplerKind {
    /// Jittered strata per pixel, as the paper; each dimension pair is padded with its
    /// own random permutation of the strata (pbrt's stratified sampler).
    Stratified,
    /// Owen-scrambled Sobol (Burley 2020), a per-pixel scramble.
    Sobol,
}

impl SamplerKind {
    pub fn name(self) -> &'static str {
        match self {
            SamplerKind::Stratified => "stratified",
            SamplerKind::Sobol => "sobol",
        }
    }
}

#[inline]
pub fn hash32(mut x: u32) -> u32 {
    // lowbias32 (Wellons): good avalanche, cheap.
    x ^= x >> 16;
    x = x.wrapping_mul(0x7feb352d);
    x ^= x >> 15;
    x = x.wrapping_mul(0x846ca68b);
    x ^= x >> 16;
    x
}

/// Hashes a pair: SplitMix64's finaliser over the 64-bit concatenation, which is a
/// bijection, so distinct pairs never share a stream. (A Boost-style `a ^ (b + …)`
/// combine lets (seed + 1, pixel) alias (seed, pixel + 64), which made different seeds
/// render permutations of the same sample streams.)
#[inline]
pub fn hash_combine(a: u32, b: u32) -> u32 {
    let mut z = ((a as u64) << 32 | b as u64).wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    ((z ^ (z >> 31)) >> 32) as u32
}

#[inline]
fn to_unit(x: u32) -> f32 {
    // 24 high bits: exactly representable and strictly below 1.
    (x >> 8) as f32 * (1.0 / (1u32 << 24) as f32)
}

/// Kensler's hashed permutation: element `i` of a random permutation of `0..n`, with no
/// table (Correlated Multi-Jittered Sampling, 2013). Inline for the power-of-two strata
/// counts (1, 4, 16: every dimension of most renders), whose call cost as much as the
/// permutation.
#[inline]
fn permute(i: u32, n: u32, p: u32) -> u32 {
    if n <= 1 {
        return 0;
    }
    if n.is_power_of_two() {
        // xor, multiply by an odd number, xor: each a bijection of 0..2^k, and the last
        // xor alone makes every element's image uniform over the strata.
        let mask = n - 1;
        return (((i ^ p) & mask).wrapping_mul(p >> 8 | 1) ^ (p >> 20)) & mask;
    }
    permute_cycle_walking(i, n, p)
}

/// `permute` for other strata counts: Kensler's hash over the next power of two,
/// repeated until it lands below `n`.
#[inline(never)]
fn permute_cycle_walking(mut i: u32, n: u32, p: u32) -> u32 {
    let mut w = n - 1;
    w |= w >> 1;
    w |= w >> 2;
    w |= w >> 4;
    w |= w >> 8;
    w |= w >> 16;
    loop {
        i ^= p;
        i = i.wrapping_mul(0xe170893d);
        i ^= p >> 16;
        i ^= (i & w) >> 4;
        i ^= p >> 8;
        i = i.wrapping_mul(0x0929eb3f);
        i ^= p >> 23;
        i ^= (i & w) >> 1;
        i = i.wrapping_mul(1 | p >> 27);
        i = i.wrapping_mul(0x6935fa69);
        i ^= (i & w) >> 11;
        i = i.wrapping_mul(0x74dcb303);
        i ^= (i & w) >> 2;
        i = i.wrapping_mul(0x9e501cc3);
        i ^= (i & w) >> 2;
        i = i.wrapping_mul(0xc860a3df);
        i &= w;
        i ^= i >> 5;
        if i < n {
            break;
        }
    }
    (i + p) % n
}

/// The sample stream of one pixel sample.
#[derive(Clone, Debug)]
pub struct Sampler {
    kind: SamplerKind,
    seed: u32,
    pixel: u32,
    index: u32,
    dim: u32,
    /// Strata per side for the stratified sampler (group size `side²`).
    side: u32,
    /// The sample's stratum slot within its group, `index % side²`, and the
    /// reciprocal that divides by `side` (`div_side`), once per sample and render.
    slot: u32,
    side_recip: u32,
    /// Hashes of (seed, pixel, index) and (seed, pixel, group), computed once per sample.
    sample_key: u32,
    group_key: u32,
    pixel_key: u32,
}

/// Stratified groups have this many strata per side unless the render takes fewer
/// samples per pixel.
pub const MAX_STRATA_SIDE: u32 = 4;

impl Sampler {
    /// `spp_hint` sizes the strata: groups of `side²` consecutive samples cover the
    /// pixel's strata once each.
    pub fn new(kind: SamplerKind, seed: u32, spp_hint: u32) -> Sampler {
        let mut side = 1;
        while side < MAX_STRATA_SIDE && (side + 1) * (side + 1) <= spp_hint.max(1) {
            side += 1;
        }
        Sampler {
            kind,
            seed,
            pixel: 0,
            index: 0,
            dim: 0,
            side,
            slot: 0,
            side_recip: (1 << 16) / side + 1,
            sample_key: 0,
            group_key: 0,
            pixel_key: 0,
        }
    }

    /// Starts sample `index` of pixel `pixel` (a linear pixel id).
    #[inline]
    pub fn start(&mut self, pixel: u32, index: u32) {
        self.pixel = pixel;
        self.index = index;
        self.dim = 0;
        self.slot = index % (self.side * self.side);
        self.pixel_key = hash_combine(self.seed, pixel);
        self.sample_key = hash_combine(self.pixel_key, index);
        self.group_key = hash_combine(self.pixel_key ^ 0x5bd1e995, index / (self.side * self.side));
    }

    /// Skips to a fixed dimension, so that each bounce uses the same dimensions
    /// whatever happened before it.
    #[inline]
    pub fn set_dimension(&mut self, dim: u32) {
        self.dim = dim;
    }

    /// `x / side` for a stratum `x < side²` by a multiply: exact for x below
    /// 2¹⁶ / side², far more than the 16 strata there are.
    #[inline]
    fn div_side(&self, x: u32) -> u32 {
        (x * self.side_recip) >> 16
    }

    #[inline]
    fn random(&self, dim: u32) -> f32 {
        to_unit(hash_combine(self.sample_key, dim))
    }

    #[inline(never)]
    fn sobol_1d(&self, dim: u32) -> f32 {
        self.sobol(dim)
    }

    #[inline(never)]
    fn sobol_2d(&self, dim: u32) -> Vec2 {
        Vec2::new(self.sobol(dim), self.sobol(dim + 1))
    }

    #[inline]
    fn sobol(&self, dim: u32) -> f32 {
        // The Sobol tables cover 2^16 samples and 256 dimensions; beyond those, fresh
        // scrambles decorrelate the blocks (as the crate documents).
        let block = (self.index >> 16) ^ ((dim / 256) << 16);
        let seed = if block == 0 {
            self.pixel_key
        } else {
            hash_combine(self.pixel_key, block)
        };
        sobol_burley::sample(self.index & 0xffff, dim % 256, seed)
    }

    /// Inlined into every caller (a call cost a fifth of a draw: the saved registers
    /// the Sobol branch's call needs); that branch stays out of line.
    #[inline(always)]
    pub fn next_1d(&mut self) -> f32 {
        let d = self.dim;
        self.dim += 1;
        match self.kind {
            SamplerKind::Sobol => self.sobol_1d(d),
            SamplerKind::Stratified => {
                let n = self.side * self.side;
                let stratum = permute(self.slot, n, hash_combine(self.group_key, d));
                ((stratum as f32 + self.random(d)) / n as f32).min(1.0 - f32::EPSILON / 2.0)
            }
        }
    }

    #[inline(always)]
    pub fn next_2d(&mut self) -> Vec2 {
        let d = self.dim;
        self.dim += 2;
        match self.kind {
            SamplerKind::Sobol => self.sobol_2d(d),
            SamplerKind::Stratified => {
                let n = self.side * self.side;
                let stratum = permute(self.slot, n, hash_combine(self.group_key ^ 0x68e31da4, d));
                let sy = self.div_side(stratum);
                let sx = stratum - sy * self.side;
                let j = Vec2::new(self.random(d), self.random(d + 1));
                let one = 1.0 - f32::EPSILON / 2.0;
                ((Vec2::new(sx as f32, sy as f32) + j) / self.side as f32).min(Vec2::splat(one))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn permutation_is_a_bijection() {
        for n in [1u32, 2, 3, 9, 16, 17] {
            for p in [0u32, 1, 12345, 0xdeadbeef] {
                let mut seen = vec![false; n as usize];
                for i in 0..n {
                    let j = permute(i, n, p) as usize;
                    assert!(!seen[j]);
                    seen[j] = true;
                }
            }
        }
    }

    #[test]
    fn strata_divide_exactly() {
        for spp in 1..=MAX_STRATA_SIDE * MAX_STRATA_SIDE {
            let s = Sampler::new(SamplerKind::Stratified, 0, spp);
            for x in 0..s.side * s.side {
                assert_eq!(s.div_side(x), x / s.side, "side {} stratum {x}", s.side);
            }
        }
    }

    #[test]
    fn stratified_group_covers_every_stratum_once() {
        let mut s = Sampler::new(SamplerKind::Stratified, 7, 16);
        let mut cells = [0; 16];
        for i in 0..16 {
            s.start(42, i);
            let u = s.next_2d();
            cells[(u.x * 4.0) as usize + 4 * (u.y * 4.0) as usize] += 1;
        }
        assert_eq!(cells, [1; 16]);
    }

    #[test]
    fn streams_are_uniform_chi_square() {
        use crate::stats::chi_square_test;
        for kind in [SamplerKind::Stratified, SamplerKind::Sobol] {
            let mut s = Sampler::new(kind, 3, 16);
            let mut hist = vec![0.0; 64];
            let n = 100_000u32;
            for i in 0..n {
                // Several pixels and a deep dimension, to cover the fallbacks too.
                s.start(i % 97, i / 97);
                s.set_dimension(300);
                let u = s.next_2d();
                assert!(u.x < 1.0 && u.y < 1.0 && u.x >= 0.0 && u.y >= 0.0);
                hist[(u.x * 8.0) as usize + 8 * (u.y * 8.0) as usize] += 1.0;
            }
            let p = chi_square_test(&hist, &vec![n as f64 / 64.0; 64], 5.0);
            assert!(p > 1e-3, "{kind:?}: p = {p}");
        }
    }

    #[test]
    fn different_seeds_give_independent_streams() {
        // The same dimension of the same sample under two seeds, over many pixels:
        // the correlation must be what independence allows (|r| < 4/√n).
        let n = 20_000;
        let mut a = Sampler::new(SamplerKind::Stratified, 1, 1);
        let mut b = Sampler::new(SamplerKind::Stratified, 2, 1);
        let (mut sa, mut sb, mut sab, mut saa, mut sbb) = (0.0f64, 0.0, 0.0, 0.0, 0.0);
        for p in 0..n {
            a.start(p, 0);
            b.start(p, 0);
            let (x, y) = (a.next_1d() as f64, b.next_1d() as f64);
            sa += x;
            sb += y;
            sab += x * y;
            saa += x * x;
            sbb += y * y;
        }
        let nf = n as f64;
        let cov = sab / nf - sa * sb / (nf * nf);
        let r = cov / ((saa / nf - (sa / nf).powi(2)) * (sbb / nf - (sb / nf).powi(2))).sqrt();
        assert!(r.abs() < 4.0 / nf.sqrt(), "correlation {r} between seeds");
        // Nor is one seed's stream another seed's at a shifted pixel.
        let mut hits = 0;
        for p in 0..n - 64 {
            a.start(p + 64, 0);
            b.start(p, 0);
            hits += (a.next_1d() == b.next_1d()) as u32;
        }
        assert!(hits < 10, "{hits} streams shared between seed 1 and seed 2");
    }

    #[test]
    fn same_inputs_same_numbers() {
        let mut a = Sampler::new(SamplerKind::Sobol, 9, 4);
        let mut b = a.clone();
        a.start(5, 3);
        b.start(5, 3);
        assert_eq!(a.next_2d(), b.next_2d());
    }
}
