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

/// Replays the queries through a fresh Embree scene of the same geometry (robust
/// build, no hit filter: an alpha test would only slow it) on `threads` threads.
#[cfg(feature = "embree")]
pub fn raw_embree_rate(
    geometry: &crate::scene::Geometry,
    closest: &[(Ray, f32)],
    any: &[(Ray, f32)],
    threads: usize,
) -> Result<RawRate, String> {
    use super::embree::{Device, EmbreeOptions, EmbreeScene};
    let device = Device::new().map_err(|e| e.to_string())?;
    let scene = EmbreeScene::build(device, geometry, EmbreeOptions::default())
        .map_err(|e| e.to_string())?;
    let rate = |rays: &[(Ray, f32)], any: bool| {
        if rays.is_empty() {
            0.0
        } else {
            super::bench::measure(rays, threads, &|c| scene.raw_loop(c, any))
        }
    };
    let (rc, ra) = (rate(closest, false), rate(any, true));
    let seconds = closest.len() as f64 / rc.max(1e-9) + any.len() as f64 / ra.max(1e-9);
    Ok(RawRate {
        closest: rc,
        any: ra,
        mixed: (closest.len() + any.len()) as f64 / seconds.max(1e-12),
    })
}

#[cfg(not(feature = "embree"))]
pub fn raw_embree_rate(
    _geometry: &crate::scene::Geometry,
    _closest: &[(Ray, f32)],
    _any: &[(Ray, f32)],
    _threads: usize,
) -> Result<RawRate, String> {
    Err("--raw-embree: this build has no Embree backend (rebuild with --features embree)".into())
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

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
        let _ = rec.occluded(&Ray::new(Vec3::ZERO, Vec3::X), 1.0);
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
