use super::plot::{self, Crop, Panel};
use super::*;

fn run(config: Config, budget_index: usize, repeat: u32, rel: f64, secs: f64) -> Run {
    Run {
        config,
        budget: Budget::SamplesPerPixel(4 << budget_index),
        budget_index,
        repeat,
        seed: repeat,
        spp: 4 << budget_index,
        seconds: secs,
        rays: RayStats {
            camera: 100,
            extension: 200,
            shadow: 300 + repeat as u64,
            ..RayStats::default()
        },
        rejected_samples: 0,
        rel_mse: rel,
        rmse: rel.sqrt(),
        peak_splat_bytes: 0,
        peak_scratch_bytes: 0,
        auto: None,
    }
}

const PT: Config = Config {
    integrator: IntegratorKind::Pt,
    weights: Weights::Power,
    threads: None,
};
const BDPT: Config = Config {
    integrator: IntegratorKind::Bdpt,
    weights: Weights::Power,
    threads: None,
};

#[test]
fn efficiency_is_the_inverse_of_error_times_time() {
    assert_eq!(efficiency(0.01, 2.0), 50.0);
    // Four times the time at a quarter of the error: the same efficiency.
    assert!((efficiency(0.0025, 8.0) - efficiency(0.01, 2.0)).abs() < 1e-12);
    assert!(efficiency(0.0, 1.0).is_infinite());
}

#[test]
fn rel_mse_and_rmse_of_synthetic_images_are_their_formulas() {
    // A grey reference of 0.5 and an image off by +0.1 in every channel of every pixel:
    // relMSE = 0.1² / (0.5² + 0.01), RMSE = 0.1.
    let reference = vec![[0.5f32; 3]; 64];
    let image = vec![[0.6f32; 3]; 64];
    let expected = 0.01 / (0.25 + 0.01);
    assert!((rel_mse(&image, &reference) - expected).abs() < 1e-6);
    assert!((rmse(&image, &reference) - 0.1).abs() < 1e-6);
    // Half the pixels exact: half the relMSE, RMSE by √2 less.
    let mut half = image.clone();
    for p in half.iter_mut().take(32) {
        *p = [0.5; 3];
    }
    assert!((rel_mse(&half, &reference) - expected / 2.0).abs() < 1e-6);
    assert!((rmse(&half, &reference) - 0.1 / 2f64.sqrt()).abs() < 1e-6);
}

#[test]
fn reference_noise_is_the_mean_normalised_variance() {
    let reference = vec![[0.3f32, 0.0, 1.0]; 10];
    let variance = vec![[1e-4f32, 2e-4, 3e-4]; 10];
    let expected = (1e-4 / (0.09 + 0.01) + 2e-4 / 0.01 + 3e-4 / 1.01) / 3.0;
    assert!((reference_noise(&reference, &variance) - expected).abs() < 1e-9);
}

#[test]
fn light_tracing_appears_once_in_the_cross_product() {
    let c = Config::cross(
        &[IntegratorKind::Pt, IntegratorKind::Lt, IntegratorKind::Bdpt],
        &[Weights::Power, Weights::Paper],
        &[2],
    );
    let labels: Vec<String> = c.iter().map(Config::label).collect();
    assert_eq!(
        labels,
        ["pt/power", "pt/paper", "lt", "bdpt/power", "bdpt/paper"]
    );
    // Several thread counts: each configuration on each, named by it.
    let c = Config::cross(
        &[IntegratorKind::Lt, IntegratorKind::Bdpt],
        &[Weights::Power, Weights::Paper],
        &[1, 2],
    );
    let labels: Vec<String> = c.iter().map(Config::label).collect();
    assert_eq!(
        labels,
        [
            "lt ×1",
            "lt ×2",
            "bdpt/power ×1",
            "bdpt/power ×2",
            "bdpt/paper ×1",
            "bdpt/paper ×2"
        ]
    );
    let stems: Vec<String> = c.iter().map(Config::file_stem).collect();
    assert_eq!(stems[0], "lt-1t");
    assert_eq!(stems[3], "bdpt-power-2t");
    assert_eq!(PT.file_stem(), "pt-power");
}

#[test]
fn summaries_are_the_means_over_repeats() {
    let runs = vec![
        run(PT, 0, 0, 0.04, 1.0),
        run(BDPT, 0, 0, 0.02, 2.0),
        run(PT, 1, 0, 0.01, 4.0),
        run(PT, 0, 1, 0.02, 3.0),
        run(BDPT, 0, 1, 0.01, 2.0),
        run(PT, 1, 1, 0.01, 4.0),
    ];
    let s = summarize(&runs);
    assert_eq!(s.len(), 3);
    let pt0 = &s[0];
    assert_eq!((pt0.config, pt0.runs), (PT, 2));
    assert!((pt0.rel_mse - 0.03).abs() < 1e-12);
    assert!((pt0.seconds - 2.0).abs() < 1e-12);
    // Standard error of {0.04, 0.02}: sd 0.01414, over √2.
    assert!((pt0.rel_mse_se.unwrap() - 0.01).abs() < 1e-12);
    assert!((pt0.efficiency - 1.0 / (0.03 * 2.0)).abs() < 1e-9);
    assert!((pt0.rays[2] - 300.5).abs() < 1e-12);
    assert_eq!(s[1].config, BDPT);
    assert_eq!((s[2].config, s[2].budget_label()), (PT, "8 spp".into()));
    // Identical repeats: zero spread.
    assert_eq!(s[2].rel_mse_se, Some(0.0));
}

impl Summary {
    fn budget_label(&self) -> String {
        self.budget.label()
    }
}

fn setup(scene: &str) -> Setup {
    Setup {
        scene: scene.into(),
        width: 8,
        height: 4,
        backend: "bvh".into(),
        triangles: 12,
        threads: 2,
        load_seconds: 0.5,
        build_seconds: 0.25,
        reference: "ref.exr".into(),
        reference_noise: None,
        peak_memory_bytes: None,
    }
}

#[test]
fn the_csv_has_a_field_per_header_column_and_quotes_what_needs_it() {
    let runs = vec![run(PT, 0, 0, 0.04, 1.0), run(BDPT, 1, 0, 0.02, 2.0)];
    let csv = runs_csv(&setup("my, \"odd\" scene.gltf"), &runs);
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 3);
    assert_eq!(lines[0], CSV_HEADER);
    let columns = CSV_HEADER.split(',').count();
    for l in &lines[1..] {
        assert!(l.starts_with("\"my, \"\"odd\"\" scene.gltf\","), "{l}");
        let rest = l.rsplit_once("scene.gltf\",").unwrap().1;
        assert_eq!(rest.split(',').count(), columns - 1, "{l}");
    }
    let fields: Vec<&str> = lines[2].rsplit_once("\",").unwrap().1.split(',').collect();
    let col = |name: &str| CSV_HEADER.split(',').position(|c| c == name).unwrap() - 1;
    assert_eq!(fields[col("config")], "bdpt/power");
    assert_eq!(fields[col("budget_kind")], "spp");
    assert_eq!(fields[col("budget")], "8");
    assert_eq!(fields[col("rays_total")], "600");
    assert_eq!(fields[col("relmse")].parse::<f64>().unwrap(), 0.02);
    assert_eq!(fields[col("efficiency")].parse::<f64>().unwrap(), 25.0);
}

#[test]
fn the_json_report_parses_and_holds_every_run() {
    let runs = vec![run(PT, 0, 0, 0.04, 1.0), run(PT, 0, 1, 0.02, 1.0)];
    let plan = Plan {
        configs: vec![PT],
        budgets: vec![Budget::SamplesPerPixel(4)],
        repeats: 2,
        seed: 0,
        threads: 1,
        sampler: SamplerKind::Stratified,
        max_depth: None,
        estimator: Default::default(),
    };
    let v: serde_json::Value =
        serde_json::from_str(&report_json(&setup("s.gltf"), &plan, &runs, &[], false)).unwrap();
    assert_eq!(v["runs"].as_array().unwrap().len(), 2);
    assert_eq!(v["summary"].as_array().unwrap().len(), 1);
    assert!((v["summary"][0]["relmse"].as_f64().unwrap() - 0.03).abs() < 1e-12);
    assert_eq!(v["runs"][1]["rays"]["shadow"].as_u64(), Some(301));
}

#[test]
fn seeds_differ_between_every_repeat_and_budget() {
    let plan = Plan {
        configs: vec![PT],
        budgets: vec![
            Budget::Seconds(1.0),
            Budget::Seconds(2.0),
            Budget::Seconds(4.0),
        ],
        repeats: 3,
        seed: 7,
        threads: 1,
        sampler: SamplerKind::Stratified,
        max_depth: None,
        estimator: Default::default(),
    };
    let mut seeds: Vec<u32> = (0..3)
        .flat_map(|r| (0..3).map(move |b| (r, b)))
        .map(|(r, b)| plan.seed(r, b))
        .collect();
    seeds.sort();
    seeds.dedup();
    assert_eq!(seeds.len(), 9);
}

fn decode(png: &[u8]) -> image::RgbImage {
    image::load_from_memory(png).unwrap().to_rgb8()
}

#[test]
fn the_error_plot_draws_a_line_per_configuration() {
    let runs = vec![
        run(PT, 0, 0, 0.04, 1.0),
        run(PT, 1, 0, 0.01, 4.0),
        run(BDPT, 0, 0, 0.01, 1.0),
        run(BDPT, 1, 0, 0.0025, 4.0),
    ];
    let img = decode(&plot::error_plot(&summarize(&runs), "test").unwrap());
    assert_eq!(img.dimensions(), (900, 600));
    // The two series' colours (the palette's first two) are both drawn.
    for i in 0..2 {
        use plotters::style::{Color, Palette};
        let c = plotters::style::Palette99::pick(i).to_rgba();
        let found = img.pixels().filter(|p| p.0 == [c.0, c.1, c.2]).count();
        assert!(found > 50, "series {i}: {found} pixels");
    }
}

#[test]
fn the_crop_figure_shows_each_panel_magnified_in_srgb() {
    let (w, h) = (40u32, 30u32);
    let a: Vec<[f32; 3]> = (0..w * h)
        .map(|i| [(i % w) as f32 / w as f32, 0.25, 0.0])
        .collect();
    let b = vec![[0.0f32, 0.0, 1.0]; (w * h) as usize];
    let crop = Crop {
        x: 10,
        y: 5,
        width: 20,
        height: 20,
    };
    assert!(crop.fits(w, h));
    assert!(!Crop { x: 30, ..crop }.fits(w, h));
    let panels = [
        Panel {
            label: "a\nsecond line".into(),
            pixels: &a,
        },
        Panel {
            label: "b".into(),
            pixels: &b,
        },
    ];
    let img = decode(&plot::side_by_side(&panels, w, crop, 0.0).unwrap());
    // 20-pixel crops magnified 10× to 200, two panels and three 8-pixel gaps.
    assert_eq!(img.dimensions(), (2 * 200 + 3 * 8, 40 + 200 + 8));
    // Crop pixel (3, 4) of panel a is image pixel (13, 9), magnified into 10×10.
    let expected = crate::film::srgb8(&[a[(9 * w + 13) as usize]], 0.0);
    for (dx, dy) in [(0, 0), (9, 9)] {
        let p = img.get_pixel(8 + 3 * 10 + dx, 40 + 4 * 10 + dy).0;
        assert_eq!(p.to_vec(), expected);
    }
    assert_eq!(img.get_pixel(8 + 200 + 8 + 100, 140).0, [0, 0, 255]);
    // The labels are drawn: dark pixels above the panels.
    let dark = (0..img.width())
        .flat_map(|x| (0..40).map(move |y| (x, y)))
        .filter(|&(x, y)| img.get_pixel(x, y).0[0] < 128)
        .count();
    assert!(dark > 30, "{dark}");
    assert_eq!(
        Crop::centre(400, 300),
        Crop {
            x: 125,
            y: 75,
            width: 150,
            height: 150
        }
    );
    assert_eq!(
        Crop::centre(50, 300),
        Crop {
            x: 0,
            y: 125,
            width: 50,
            height: 50
        }
    );
}

#[test]
fn the_ceiling_pairs_each_run_with_the_replay_after_it() {
    use crate::accel::replay::RawRate;
    // Three runs of 600 rays (+ the repeat's extra shadow rays) in 1, 2 and 3 s, and
    // raw Embree at 1000, 500 and 250 rays/s right after each: the machine slowing by
    // half each time, as a renderer slowed alike. Each pair's ratio is its own.
    let runs: Vec<Run> = (0..3)
        .map(|k| run(BDPT, 0, k, 0.1, (k + 1) as f64))
        .collect();
    let raw = [1000.0, 500.0, 250.0].map(|r| RawRate::of_mix(r, 10, r, 30));
    for r in &raw {
        // One rate for both kinds: the mix is that rate.
        assert!((r.mixed - r.closest).abs() < 1e-9);
    }
    let refs: Vec<&Run> = runs.iter().collect();
    let c = Ceiling::new(BDPT, [10, 30], &refs, &raw);
    let expected: Vec<f64> = (0..3)
        .map(|k| (600 + k) as f64 / (k + 1) as f64 / raw[k as usize].mixed)
        .collect();
    for (got, want) in c.paired.iter().zip(&expected) {
        assert!((got - want).abs() < 1e-12, "{got} against {want}");
    }
    let (median, lo, hi) = c.paired_median();
    assert_eq!((median, lo, hi), (expected[1], expected[0], expected[2]));
    // Over all runs: all rays over all time, against raw Embree over all replays
    // (equal replays: the harmonic mean of their rates).
    let renderer = (600 + 601 + 602) as f64 / 6.0;
    assert!((c.renderer - renderer).abs() < 1e-9);
    let harmonic = 3.0 / (1.0 / 1000.0 + 1.0 / 500.0 + 1.0 / 250.0);
    assert!((c.raw.mixed - harmonic).abs() < 1e-9);
    assert!((c.share() - renderer / harmonic).abs() < 1e-12);
    // The mix weighs each kind by its share of the time: 10 closest-hit queries at
    // 100/s and 30 any-hit at 300/s take 0.2 s, 200 rays/s.
    let mix = RawRate::of_mix(100.0, 10, 300.0, 30);
    assert!((mix.mixed - 200.0).abs() < 1e-9);
    // An even count of runs: the median is the middle pair's mean.
    let c2 = Ceiling::new(BDPT, [10, 30], &refs[..2], &raw[..2]);
    assert!((c2.paired_median().0 - 0.5 * (expected[0] + expected[1])).abs() < 1e-12);
}
