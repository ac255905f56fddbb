//! Textured emitters are sampled in proportion to their radiance (piecewise constant
//! over a grid of sub-triangles, `lights::GRID`): the points `Lights::sample` draws
//! follow `Lights::pdf_pos` (chi-square on a grid twice as fine), and that density
//! integrates to one. The integrators' agreement on a scene lit by a textured emitter
//! is in `render_consistency.rs`.

mod common;

use glam::Vec2;
use halfway::lights::{Lights, GRID};
use halfway::sampling::TriangleGrid;
use halfway::stats::chi_square_test;

#[test]
fn textured_emitter_samples_follow_their_pdf() {
    let scene = common::cornell_with_textured_light();
    let lights = Lights::build(&scene);
    let g = &scene.geometry;
    let light_prims: Vec<u32> = (0..g.triangle_count() as u32)
        .filter(|&p| lights.is_emitter(p))
        .collect();
    assert_eq!(light_prims.len(), 2);
    let fine = TriangleGrid { n: 2 * GRID.n };
    let cells = (fine.n * fine.n) as f64;
    // Per triangle and fine slot: observed count, expected probability.
    let slot_index = |prim: u32, slot: usize| {
        light_prims.iter().position(|&p| p == prim).unwrap() * fine.slots() + slot
    };
    let mut observed = vec![0.0f64; 2 * fine.slots()];
    let mut expected = vec![0.0f64; 2 * fine.slots()];
    let mut total = 0.0f64;
    let mut pdfs = Vec::new();
    for &prim in &light_prims {
        let [a, b, c] = g.triangle(prim).map(glam::Vec3A::from);
        let area = halfway::shading::triangle_area(a, b, c) as f64;
        for slot in (0..fine.slots()).filter(|&s| fine.valid(s)) {
            let [p, q, r] = fine.corners(slot);
            let pdf = lights.pdf_pos(prim, (p + q + r) / 3.0) as f64;
            pdfs.push(pdf);
            expected[slot_index(prim, slot)] = pdf * area / cells;
            total += pdf * area / cells;
        }
    }
    // The density integrates to one over the emitters (they are the only ones).
    assert!((total - 1.0).abs() < 1e-4, "∫ pdf = {total}");
    // And it follows the texture: the bright disc's cells are far denser.
    let (lo, hi) = pdfs.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), &p| {
        (lo.min(p), hi.max(p))
    });
    assert!(
        hi > 4.0 * lo,
        "pdf from {lo} to {hi}: not proportional to radiance"
    );
    let n = 400_000;
    let mut state = 12345u64;
    let mut next = move || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((state >> 40) as f32) / (1u64 << 24) as f32
    };
    for _ in 0..n {
        let ls = lights
            .sample(&scene, next(), Vec2::new(next(), next()))
            .unwrap();
        observed[slot_index(ls.prim, fine.slot_of(ls.b))] += 1.0;
        let pdf = lights.pdf_pos(ls.prim, ls.b);
        assert!(
            (pdf / ls.pdf_pos - 1.0).abs() < 1e-4,
            "sampled pdf {} vs pdf_pos {pdf} at {} (slot {})",
            ls.pdf_pos,
            ls.b,
            GRID.slot_of(ls.b)
        );
    }
    let expected: Vec<f64> = expected.iter().map(|e| e * n as f64).collect();
    let p = chi_square_test(&observed, &expected, 5.0);
    assert!(p > 1e-3, "chi-square p = {p}");
}
