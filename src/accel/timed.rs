//! A ray-query wrapper that measures where the time goes (`halfway render
//! --time-rays`): each query is timed on its own thread and summed in thread-local
//! counters, so threads never contend; the render loop collects them per row.

use std::cell::Cell;
use std::time::Instant;

use super::{Hit, Ray, RayQuery};

thread_local! {
    /// Nanoseconds spent in closest-hit and in any-hit queries on this thread.
    static SPENT_NS: Cell<[u64; 2]> = const { Cell::new([0, 0]) };
}

fn add(kind: usize, since: Instant) {
    let ns = since.elapsed().as_nanos() as u64;
    SPENT_NS.with(|c| {
        let mut v = c.get();
        v[kind] += ns;
        c.set(v);
    });
}

/// Takes (and resets) this thread's `[closest-hit, any-hit]` nanoseconds.
pub fn take_thread_time() -> [u64; 2] {
    SPENT_NS.with(|c| c.replace([0, 0]))
}

/// What timing one query costs by itself (two clock reads), in nanoseconds: the
/// measured times include it once per query, and reports subtract it.
pub fn timer_overhead_ns() -> f64 {
    let n = 200_000;
    let start = Instant::now();
    let mut sink = 0u128;
    for _ in 0..n {
        let t = Instant::now();
        sink = sink.wrapping_add(t.elapsed().as_nanos());
    }
    std::hint::black_box(sink);
    start.elapsed().as_nanos() as f64 / n as f64
}

pub struct TimedQuery<'a>(pub &'a dyn RayQuery);

impl RayQuery for TimedQuery<'_> {
    fn intersect(&self, ray: &Ray, t_max: f32) -> Option<Hit> {
        let t = Instant::now();
        let h = self.0.intersect(ray, t_max);
        add(0, t);
        h
    }
    fn occluded(&self, ray: &Ray, t_max: f32) -> bool {
        let t = Instant::now();
        let o = self.0.occluded(ray, t_max);
        add(1, t);
        o
    }
    fn backend_name(&self) -> &'static str {
        self.0.backend_name()
    }
}
