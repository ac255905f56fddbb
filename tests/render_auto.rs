//! `--integrator auto` (docs/algorithm.md §7): what it chooses where the answer is not
//! in doubt. A spotlight shining straight onto a diffuse floor is path tracing's
//! (bdpt is 0.17× as efficient there at equal time, BENCHMARKS.md); a room lit only
//! through the light its ceiling throws back is bdpt's (2.2–4.4× path tracing). The
//! estimates rate the right choice 10× and more above the wrong one on both, so the
//! timing noise of a shared machine cannot turn them. That every choice renders
//! without bias is `render_consistency`'s (`sample_counts_are_unbiased_on_the_cornell_box`,
//! fixed masks per region and auto's own choice against the paper's estimator).
//!
//! Every render here uses the built-in BVH: the default build only.
#![cfg(not(feature = "embree"))]

mod common;

use halfway::accel::Backend;
use halfway::integrator::auto;
use halfway::integrator::{IntegratorKind, Weights};
use halfway::render::{AutoSummary, RenderSettings};

fn choose(path: &str, size: u32) -> AutoSummary {
    let scene = common::load(path);
    let settings = RenderSettings {
        spp: Some(12),
        integrator: IntegratorKind::Auto,
        weights: Weights::Power,
        seed: 5,
        ..Default::default()
    };
    let r = common::render_scene(&scene, size, size, &settings, Backend::Bvh);
    let a = r.auto.expect("auto reports its choice");
    eprintln!(
        "{path}: auto: {}",
        halfway::render::auto_line(&a, r.elapsed.as_secs_f64())
    );
    assert!(a.probes >= 1 && a.probe_walks >= 1);
    assert_eq!(
        a.regions.iter().sum::<u32>(),
        size.div_ceil(auto::REGION).pow(2)
    );
    a
}

#[test]
fn a_spotlight_on_a_floor_is_path_traced() {
    let a = choose("scenes/spot/spot.gltf", 96);
    assert_eq!(a.kernel, "pt", "{a:?}");
    assert!(a.over_uniform[1] > 2.0, "{a:?}");
}

#[test]
fn an_indirectly_lit_room_joins() {
    let a = choose("scenes/room-indirect/room-indirect.gltf", 96);
    let joining: u32 = (0..auto::MASKS)
        .filter(|&m| m as u8 & auto::JOINS != 0)
        .map(|m| a.regions[m])
        .sum();
    assert_eq!(joining, a.regions.iter().sum::<u32>(), "{a:?}");
    assert!(a.over_uniform[0] > 2.0, "{a:?}");
}
