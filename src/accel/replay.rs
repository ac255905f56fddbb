//! The ceiling a renderer's ray rate is measured against (`halfway bench
//! --raw-embree`): a ray-query wrapper that records the queries a render makes, and
//! (with Embree) the rate at which raw `rtcIntersect1`/`rtcOccluded1` calls answer the
//! same queries in the same order on the same threads, with no shading at all.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use super::{Hit, Ray, RayQuery};

/// Recorded queries of one kind: the ray and its t_max.
pub type Queries = Vec<(Ray, f32)>;

/// Records up to `cap` queries of each kind, as (ray, t_max), then passes the rest
/// through unrecorded. Recording locks: use it for a recording render, not a timed one.
pub struct RecordingQuery<'a> {
    inner: &'a dyn RayQuery,
    cap: usize,
    closest: Mutex<Queries>,
    any: Mutex<Queries>,
    counts: [AtomicUsize; 2],
}

impl<'a> RecordingQuery<'a> {
    pub fn new(inner: &'a dyn RayQuery, cap: usize) -> Self {
        RecordingQuery {
            inner,
            cap,
            closest: Mutex::new(Vec::new()),
            any: Mutex::new(Vec::new()),
            counts: [AtomicUsize::new(0), AtomicUsize::new(0)],
        }
    }

    fn record(&self, kind: usize, ray: &Ray, t_max: f32) {
        if self.counts[kind].fetch_add(1, Ordering::Relaxed) < self.cap {
            let list = if kind == 0 { &self.closest } else { &self.any };
            if let Ok(mut v) = list.lock() {
                v.push((*ray, t_max));
            }
        }
    }

    /// Whether both kinds reached the cap (or the render made no query of a kind).
    pub fn full(&self) -> bool {
        self.counts
            .iter()
            .all(|c| c.load(Ordering::Relaxed) >= self.cap)
    }

    /// The recorded closest-hit and any-hit queries.
    pub fn into_queries(self) -> (Queries, Queries) {
        let take = |m: Mutex<Queries>| m.into_inner().unwrap_or_default();
        (take(self.closest), take(self.any))
    }
}

impl RayQuery for RecordingQuery<'_> {
    fn intersect(&self, ray: &Ray, t_max: f32) -> Option<Hit> {
        self.record(0, ray, t_max);
        self.inner.intersect(ray, t_max)
    }
    fn occluded(&self, ray: &Ray, t_max: f32) -> bool {
        self.record(1, ray, t_max);
        self.inner.occluded(ray, t_max)
    }
    fn backend_name(&self) -> &'static str {
        self.inner.backend_name()
    }
}

/// How fast raw Embree answers recorded queries, in rays per second: closest-hit,
/// any-hit, and their mix in the recorded proportions (total rays over total time).
#[derive(Clone, Copy, Debug)]
pub struct RawRate {
    pub closest: f64,
    pub any: f64,
    pub mixed: f64,
}

/// Raw Embree on the scene's geometry: a fresh Embree scene (robust build, no hit
/// filter: an alpha test would only slow it) that answers recorded queries with nothing
/// but `rtcIntersect1`/`rtcOccluded1` calls. Built once per bench, so that the rate can
/// be measured right after each timed render (`RawReplay::rate`).
#[cfg(feature = "embree")]
pub struct RawReplay {
    scene: super::embree::EmbreeScene,
}

#[cfg(feature = "embree")]
impl RawReplay {
    pub fn new(geometry: &crate::scene::Geometry) -> Result<RawReplay, String> {
        use super::embree::{Device, EmbreeOptions, EmbreeScene};
        let device = Device::new().map_err(|e| e.to_string())?;
        let scene = EmbreeScene::build(device, geometry, EmbreeOptions::default())
            .map_err(|e| e.to_string())?;
        Ok(RawReplay { scene })
    }

    /// Replays the queries in their order on `threads` threads.
    pub fn rate(&self, closest: &[(Ray, f32)], any: &[(Ray, f32)], threads: usize) -> RawRate {
        let rate = |rays: &[(Ray, f32)], any: bool| {
            if rays.is_empty() {
                0.0
            } else {
                super::bench::measure(rays, threads, &|c| self.scene.raw_loop(c, any))
            }
        };
        let (rc, ra) = (rate(closest, false), rate(any, true));
        RawRate::of_mix(rc, closest.len(), ra, any.len())
    }
}

/// Without Embree there is nothing to replay on: `new` says so, and no value exists.
#[cfg(not(feature = "embree"))]
pub struct RawReplay {
    never: std::convert::Infallible,
}

#[cfg(not(feature = "embree"))]
impl RawReplay {
    pub fn new(_geometry: &crate::scene::Geometry) -> Result<RawReplay, String> {
        Err(
            "--raw-embree: this build has no Embree backend (rebuild with --features embree)"
                .into(),
        )
    }

    pub fn rate(&self, _closest: &[(Ray, f32)], _any: &[(Ray, f32)], _threads: usize) -> RawRate {
        match self.never {}
    }
}

impl RawRate {
    /// Closest-hit and any-hit rates over `nc` and `na` queries, and their mix: total
    /// rays over total time.
    pub fn of_mix(closest: f64, nc: usize, any: f64, na: usize) -> RawRate {
        let seconds = nc as f64 / closest.max(1e-9) + na as f64 / any.max(1e-9);
        RawRate {
            closest,
            any,
            mixed: (nc + na) as f64 / seconds.max(1e-12),
        }
    }

    /// The rate of the same replay measured several times: each kind's queries over
    /// their total time (the harmonic mean of the rates, the replays being equal).
    pub fn over_replays(rates: &[RawRate], nc: usize, na: usize) -> RawRate {
        let harmonic = |f: fn(&RawRate) -> f64| {
            let n = rates.len() as f64;
            n / rates
                .iter()
                .map(|r| 1.0 / f(r).max(1e-9))
                .sum::<f64>()
                .max(1e-300)
        };
        if rates.is_empty() {
            return RawRate {
                closest: 0.0,
                any: 0.0,
                mixed: 0.0,
            };
        }
        let closest = if nc == 0 {
            0.0
        } else {
            harmonic(|r| r.closest)
        };
        let any = if na == 0 { 0.0 } else { harmonic(|r| r.any) };
        RawRate::of_mix(closest, nc, any, na)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn records_up_to_the_cap_and_answers_as_the_backend() {
        let g = crate::accel::bench::bumpy_sphere(2000);
        let bvh = crate::accel::bvh::Bvh::build(&g);
        let rec = RecordingQuery::new(&bvh, 100);
        let rays = crate::accel::bench::random_rays(1.3, 150);
        for (i, (r, len)) in rays.iter().enumerate() {
            assert_eq!(
                rec.intersect(r, *len).map(|h| h.t),
                bvh.intersect(r, *len).map(|h| h.t)
            );
            if i < 50 {
                assert_eq!(rec.occluded(r, *len), bvh.occluded(r, *len));
            }
        }
        assert!(!rec.full(), "only 50 any-hit queries were made");
        let _ = rec.occluded(&Ray::new(glam::Vec3A::ZERO, glam::Vec3A::X), 1.0);
        let (closest, any) = rec.into_queries();
        assert_eq!((closest.len(), any.len()), (100, 51));
        for (k, (r, len)) in closest.iter().enumerate() {
            assert_eq!(
                (r.origin, r.dir, *len),
                (rays[k].0.origin, rays[k].0.dir, rays[k].1)
            );
        }
    }
}
