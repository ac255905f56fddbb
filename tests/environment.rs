//! The shipped sky (`scenes/sky/sky.hdr`, run-length encoded RGBE written by
//! `scenes/sky/make_sky.py`) read as the script wrote it, and a distribution by
//! luminance × sin θ over it sampled as its weights say, hot sun and all.

use std::path::Path;

use glam::Vec2;
use halfway::sampling::Distribution2D;
use halfway::scene::environment;

fn sky() -> environment::EnvironmentImage {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/sky/sky.hdr");
    environment::read(&path).unwrap_or_else(|e| panic!("{e}"))
}

/// The script's sky at a texel, to RGBE's precision (8 bits of mantissa).
fn near(got: [f32; 3], want: [f32; 3]) -> bool {
    got.iter()
        .zip(want)
        .all(|(g, w)| (g - w).abs() <= 2.0 / 256.0 * w.max(1e-3))
}

#[test]
fn the_shipped_sky_reads_as_written() {
    let img = sky();
    assert_eq!((img.width, img.height), (512, 256));
    let at = |x: usize, y: usize| img.texels[y * 512 + x];
    // The ground, uniform below the horizon.
    for (x, y) in [(0, 200), (511, 255), (100, 129)] {
        assert!(near(at(x, y), [0.12, 0.11, 0.09]), "{:?}", at(x, y));
    }
    // The zenith row: the script's zenith colour with a faint glow of the sun 55° away.
    let glow = 1.0 + 2.0 * (-55.0f32 / 10.0).exp();
    let z = at(0, 0);
    assert!(
        z[2] > z[1] && z[1] > z[0] && (z[2] / 0.80 - glow).abs() < 0.05,
        "{z:?}"
    );
    // The sun: the hottest texels, at column 320 and elevation 35° (row 78).
    let (hot, _) = img
        .texels
        .iter()
        .enumerate()
        .max_by(|a, b| a.1[0].total_cmp(&b.1[0]))
        .unwrap();
    let (hx, hy) = (hot % 512, hot / 512);
    assert!(
        hx.abs_diff(320) <= 2 && hy.abs_diff(78) <= 2,
        "sun at ({hx}, {hy})"
    );
    assert!(
        near(at(hx, hy), [5000.0, 4750.0, 4250.0]),
        "{:?}",
        at(hx, hy)
    );
    let sun_texels = img.texels.iter().filter(|t| t[0] > 1000.0).count();
    assert!((1..=16).contains(&sun_texels), "{sun_texels} sun texels");
}

/// Texels weighted by luminance × sin θ (their solid angle), as an environment is
/// sampled: the sun's few texels take the share of the samples that their weight
/// says, and every texel's count passes a chi-square test against its weight.
#[test]
fn sampling_the_sky_by_luminance_and_solid_angle_chi_square() {
    let img = sky();
    let (w, h) = (img.width as usize, img.height as usize);
    let weights: Vec<f32> = img
        .texels
        .iter()
        .enumerate()
        .map(|(i, t)| {
            let theta = std::f32::consts::PI * ((i / w) as f32 + 0.5) / h as f32;
            (0.2126 * t[0] + 0.7152 * t[1] + 0.0722 * t[2]) * theta.sin()
        })
        .collect();
    let d = Distribution2D::new(&weights, w, h).unwrap();
    let total: f64 = weights.iter().map(|&x| x as f64).sum();
    let n = 2_000_000u32;
    let mut hist = vec![0f64; w * h];
    let mut s = 0x9e37_79b9_7f4a_7c15u64;
    let mut next = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 40) as f32 / (1u64 << 24) as f32
    };
    for _ in 0..n {
        let (p, pdf) = d.sample(Vec2::new(next(), next()));
        let (u, v) = d.cell(p);
        assert!(pdf > 0.0 && pdf == d.pdf(p));
        hist[v * w + u] += 1.0;
    }
    let expected: Vec<f64> = weights
        .iter()
        .map(|&x| x as f64 / total * n as f64)
        .collect();
    let p = halfway::stats::chi_square_test(&hist, &expected, 5.0);
    assert!(p > 1e-3, "chi-square p = {p}");
    // The sun's share, against the binomial spread of the count.
    let sun: Vec<usize> = (0..w * h).filter(|&i| img.texels[i][0] > 1000.0).collect();
    let share: f64 = sun.iter().map(|&i| weights[i] as f64).sum::<f64>() / total;
    let got: f64 = sun.iter().map(|&i| hist[i]).sum();
    let sigma = (n as f64 * share * (1.0 - share)).sqrt();
    assert!(share > 0.3, "the sun carries {share} of the weight");
    assert!(
        (got - n as f64 * share).abs() < 5.0 * sigma,
        "{got} against {}",
        n as f64 * share
    );
}
