//! The `halfway` command line: the flags of each command, and the wiring of one
//! command each to its module in `cli/` (which calls the library). Exit codes: 0
//! success, 1 input or output failure, 2 usage error (clap's own).

mod cli;

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use clap::{Parser, Subcommand};

use cli::SceneArgs;
use halfway::bench::plot::Crop;
use halfway::bench::{Budget, Config, Plan};
use halfway::film::{Display, ToneMap};
use halfway::integrator::{Background, IntegratorKind, Weights};
use halfway::render::RenderSettings;
use halfway::sampler::SamplerKind;

#[derive(Parser)]
#[command(
    name = "halfway",
    version = concat!(
        env!("CARGO_PKG_VERSION"),
        " (commit ",
        env!("HALFWAY_COMMIT"),
        "; backends: ",
        env!("HALFWAY_BACKENDS"),
        ")"
    ),
    about = "Bidirectional path tracing of glTF 2.0 scenes"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Render a scene to EXR (linear) and/or PNG (tone-mapped).
    Render {
        #[command(flatten)]
        scene: SceneArgs,
        /// Output image(s): .exr or .png, by extension. May be repeated.
        #[arg(short, long = "output", required = true)]
        output: Vec<PathBuf>,
        /// Samples per pixel (default 16; with --time, a maximum).
        #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
        spp: Option<u32>,
        /// Image width in pixels (default 512, or from --height and the aspect ratio).
        #[arg(long, value_parser = clap::value_parser!(u32).range(1..=65536))]
        width: Option<u32>,
        /// Image height in pixels.
        #[arg(long, value_parser = clap::value_parser!(u32).range(1..=65536))]
        height: Option<u32>,
        #[arg(long, value_enum, default_value_t = IntegratorKind::Pt)]
        integrator: IntegratorKind,
        #[arg(long, value_enum, default_value_t = Weights::Power)]
        weights: Weights,
        #[command(flatten)]
        estimator: cli::EstimatorArgs,
        #[arg(long, value_enum, default_value_t = SamplerKind::Stratified)]
        sampler: SamplerKind,
        /// Maximum scattering events per path (default: unlimited, Russian roulette).
        #[arg(long)]
        max_depth: Option<u32>,
        /// Worker threads (default: all cores).
        #[arg(long, value_parser = clap::value_parser!(u32).range(1..=1024))]
        threads: Option<u32>,
        #[arg(long, default_value_t = 0)]
        seed: u32,
        /// Index of the glTF camera to use (in the order the scene reaches them).
        #[arg(long)]
        camera: Option<usize>,
        /// Thin-lens depth of field: the lens diameter in metres (default 0, a pinhole).
        #[arg(long, allow_negative_numbers = true)]
        aperture: Option<f32>,
        /// Distance in metres (along the view direction) of the plane in focus; by
        /// default the first surface the image centre sees.
        #[arg(long, allow_negative_numbers = true)]
        focus_distance: Option<f32>,
        /// Time budget in seconds: render whole passes until it is spent.
        #[arg(long, value_parser = parse_seconds)]
        time: Option<f64>,
        /// Exposure in stops for PNG output (-64 to 64).
        #[arg(long, default_value_t = 0.0, allow_negative_numbers = true, value_parser = parse_exposure)]
        exposure: f32,
        /// Tone mapping for PNG output: clamp to white, or Khronos PBR Neutral.
        #[arg(long, value_enum, default_value_t = ToneMap::Clamp)]
        tonemap: ToneMap,
        /// What camera rays that leave the scene show: env, transparent or R,G,B.
        #[arg(long, value_name = "env|transparent|R,G,B", default_value = "env", value_parser = parse_background)]
        background: Background,
        /// No progress bar or summary line.
        #[arg(long, short)]
        quiet: bool,
        /// Also write one EXR per strategy (s, t), weighted (`s{s}_t{t}.exr`) and
        /// unweighted (`s{s}_t{t}_unweighted.exr`), into this folder.
        #[arg(long, value_name = "DIR")]
        write_strategies: Option<PathBuf>,
        /// The longest paths --write-strategies keeps, in scattering events.
        #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u32).range(0..=16))]
        strategy_depth: u32,
        /// Time every ray query and report the share of worker time in closest-hit
        /// and in shadow (any-hit) queries (costs a clock read per query).
        #[arg(long)]
        time_rays: bool,
        /// Render part K (from 1) of N even slices of --spp's samples, for `halfway
        /// merge` (the output must be .exr).
        #[arg(long, value_name = "K/N", value_parser = halfway::parts::parse_part, conflicts_with = "samples")]
        part: Option<(u32, u32)>,
        /// Render only samples FIRST..END (END exclusive) of a render of --spp, for
        /// `halfway merge` (the output must be .exr); with --time, as many from FIRST
        /// as the budget allows, up to END.
        #[arg(long, value_name = "FIRST..END", value_parser = halfway::parts::parse_range)]
        samples: Option<(u32, u32)>,
    },
    /// Merge the EXRs of a split render (`render --part` or `--samples`) into one
    /// image: exactly the single render of the same samples, to float rounding.
    Merge {
        /// The parts (EXR files of renders, or of earlier merges).
        #[arg(required = true)]
        parts: Vec<PathBuf>,
        /// Output image(s): .exr (itself a part, for further merges) or .png.
        #[arg(short, long = "output", required = true)]
        output: Vec<PathBuf>,
        /// Merge even if some of the whole render's samples are in no part (and say
        /// how many).
        #[arg(long)]
        allow_gaps: bool,
        /// Exposure in stops for PNG output (-64 to 64).
        #[arg(long, default_value_t = 0.0, allow_negative_numbers = true, value_parser = parse_exposure)]
        exposure: f32,
        /// Tone mapping for PNG output: clamp to white, or Khronos PBR Neutral.
        #[arg(long, value_enum, default_value_t = ToneMap::Clamp)]
        tonemap: ToneMap,
        /// No summary line.
        #[arg(long, short)]
        quiet: bool,
    },
    /// Describe a scene: geometry, materials, lights, cameras, timings, warnings.
    Info {
        #[command(flatten)]
        scene: SceneArgs,
    },
    /// Compare an image with a reference: relMSE, RMSE and mean per channel.
    Compare {
        /// The image to judge (.exr).
        image: PathBuf,
        /// The reference (.exr) of the same size.
        reference: PathBuf,
    },
    /// Time renders against a reference: relMSE, RMSE, rays by kind and efficiency
    /// 1/(relMSE·time) for each configuration and budget; writes runs.csv, bench.json,
    /// error.png (relMSE against time) and crops.png (the images side by side).
    Bench {
        #[command(flatten)]
        scene: SceneArgs,
        /// The converged image (.exr) to measure against, or `auto`: render one with
        /// bdpt/power at --reference-spp and keep it in the output folder for next time.
        #[arg(long, required = true)]
        reference: String,
        /// Samples per pixel of an `auto` reference.
        #[arg(long, default_value_t = 1024, value_parser = clap::value_parser!(u32).range(1..))]
        reference_spp: u32,
        #[arg(long, value_enum, value_delimiter = ',', default_values_t = [IntegratorKind::Pt, IntegratorKind::Bdpt])]
        integrators: Vec<IntegratorKind>,
        #[arg(long, value_enum, value_delimiter = ',', default_values_t = [Weights::Power])]
        weights: Vec<Weights>,
        #[command(flatten)]
        estimator: cli::EstimatorArgs,
        /// Time budgets in seconds, one run each (default 1,2,4,8).
        #[arg(long, value_delimiter = ',', value_parser = parse_seconds, conflicts_with = "spp")]
        time: Vec<f64>,
        /// Sample budgets per pixel, one run each (instead of --time).
        #[arg(long, value_delimiter = ',', value_parser = clap::value_parser!(u32).range(1..))]
        spp: Vec<u32>,
        /// Runs of each configuration and budget, with independent seeds.
        #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=1000))]
        repeats: u32,
        /// Output folder (created if missing).
        #[arg(long, default_value = "bench")]
        out: PathBuf,
        /// Image width in pixels (default 256, or from --height and the aspect ratio).
        #[arg(long, value_parser = clap::value_parser!(u32).range(1..=65536))]
        width: Option<u32>,
        #[arg(long, value_parser = clap::value_parser!(u32).range(1..=65536))]
        height: Option<u32>,
        #[arg(long)]
        camera: Option<usize>,
        #[arg(long, value_enum, default_value_t = SamplerKind::Stratified)]
        sampler: SamplerKind,
        #[arg(long)]
        max_depth: Option<u32>,
        /// Worker threads (default: all cores); several (1,2) run every configuration
        /// on each, to measure how it scales.
        #[arg(long, value_delimiter = ',', value_parser = clap::value_parser!(u32).range(1..=1024))]
        threads: Vec<u32>,
        /// The first run's seed; the others count up from it.
        #[arg(long, default_value_t = 0)]
        seed: u32,
        /// The region of crops.png: X,Y,W,H in pixels (default: the centred square of
        /// half the shorter side).
        #[arg(long, value_parser = parse_crop)]
        crop: Option<Crop>,
        /// Exposure in stops for crops.png (-64 to 64).
        #[arg(long, default_value_t = 0.0, allow_negative_numbers = true, value_parser = parse_exposure)]
        exposure: f32,
        /// Also record each configuration's ray queries and time raw Embree
        /// (rtcIntersect1/rtcOccluded1 in a loop) on them right after each run: the
        /// renderer's share of the ray rate it could reach, overall and run by run
        /// (Embree builds).
        #[arg(long)]
        raw_embree: bool,
        /// No progress lines.
        #[arg(long, short)]
        quiet: bool,
    },
    /// Measure ray throughput of the backends on generated meshes.
    BenchRays {
        /// Triangle counts of the generated meshes (at most 20 million, which take
        /// about 3 GiB with both backends).
        #[arg(long, value_delimiter = ',', default_values_t = [100_000u32, 1_000_000], value_parser = clap::value_parser!(u32).range(1..=20_000_000))]
        triangles: Vec<u32>,
        /// Rays per measurement (at most 20 million; they are held in memory).
        #[arg(long, default_value_t = 2_000_000, value_parser = clap::value_parser!(u32).range(1..=20_000_000))]
        rays: u32,
        /// Thread counts to measure (default: 1 and all cores).
        #[arg(long, value_delimiter = ',', value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=1024))]
        threads: Vec<usize>,
        /// Interleaved rounds per measurement; each figure is the median over them.
        #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u32).range(1..))]
        rounds: u32,
    },
}

fn parse_seconds(s: &str) -> std::result::Result<f64, String> {
    let v: f64 = s
        .parse()
        .map_err(|_| format!("'{s}' is not a number of seconds"))?;
    if !(v > 0.0 && v.is_finite()) {
        return Err("the time budget must be a positive number of seconds".into());
    }
    // A budget the clock can hold (about 584 billion years).
    Duration::try_from_secs_f64(v).map_err(|_| format!("{s} seconds is too long a time budget"))?;
    Ok(v)
}

fn parse_crop(s: &str) -> std::result::Result<Crop, String> {
    let v: Vec<u32> = s
        .split(',')
        .map(|p| p.trim().parse::<u32>())
        .collect::<std::result::Result<_, _>>()
        .map_err(|_| format!("'{s}' is not X,Y,W,H in whole pixels"))?;
    match v[..] {
        [x, y, width, height] if width > 0 && height > 0 => Ok(Crop {
            x,
            y,
            width,
            height,
        }),
        _ => Err(format!("'{s}' is not X,Y,W,H with W and H above 0")),
    }
}

/// An exposure in stops: a finite number whose power of two a float holds.
fn parse_exposure(s: &str) -> std::result::Result<f32, String> {
    match s.parse::<f32>() {
        Ok(v) if (-64.0..=64.0).contains(&v) => Ok(v),
        Ok(_) => Err(format!("'{s}' is not an exposure from -64 to 64 stops")),
        Err(_) => Err(format!("'{s}' is not a number of stops")),
    }
}

fn parse_background(s: &str) -> Result<Background, String> {
    match s {
        "env" => Ok(Background::Environment),
        "transparent" => Ok(Background::Transparent),
        _ => cli::parse_rgb(s)
            .map(|c| Background::Color(glam::Vec3A::from_array(c)))
            .map_err(|_| format!("'{s}' is not env, transparent or a colour R,G,B")),
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Info { scene } => cli::info::run(&scene),
        Command::Render {
            scene,
            output,
            spp,
            width,
            height,
            integrator,
            weights,
            estimator,
            sampler,
            max_depth,
            threads,
            seed,
            camera,
            aperture,
            focus_distance,
            time,
            exposure,
            tonemap,
            background,
            quiet,
            write_strategies,
            strategy_depth,
            time_rays,
            part,
            samples,
        } => {
            let split = cli::render::split_samples(part, samples, spp, &write_strategies)
                .and_then(|split| Ok((split, estimator.estimator(&[integrator], &[weights])?)));
            let settings = split.map(|(split, estimator)| RenderSettings {
                spp: split
                    .count
                    .or(spp)
                    .or(if time.is_some() { None } else { Some(16) }),
                time_budget: time.map(Duration::from_secs_f64),
                integrator,
                weights,
                sampler,
                max_depth,
                seed,
                threads: threads.unwrap_or(0) as usize,
                record_strategies: write_strategies.as_ref().map(|_| strategy_depth),
                first_sample: split.first,
                sampler_spp: spp,
                estimator,
            });
            let outputs = cli::render::Outputs {
                images: output,
                strategies: write_strategies,
                display: Display { exposure, tonemap },
                time_rays,
            };
            let view = cli::render::View {
                camera,
                width,
                height,
                aperture,
                focus_distance,
                background,
            };
            settings
                .and_then(|settings| cli::render::run(&scene, &outputs, &view, &settings, quiet))
        }
        Command::Merge {
            parts,
            output,
            allow_gaps,
            exposure,
            tonemap,
            quiet,
        } => cli::merge::run(
            &parts,
            &output,
            allow_gaps,
            Display { exposure, tonemap },
            quiet,
        ),
        Command::Compare { image, reference } => cli::compare::run(&image, &reference),
        Command::Bench {
            scene,
            reference,
            reference_spp,
            integrators,
            weights,
            estimator,
            time,
            spp,
            repeats,
            out,
            width,
            height,
            camera,
            sampler,
            max_depth,
            threads,
            seed,
            crop,
            exposure,
            raw_embree,
            quiet,
        } => {
            let budgets = if !spp.is_empty() {
                spp.iter().map(|&n| Budget::SamplesPerPixel(n)).collect()
            } else if !time.is_empty() {
                time.iter().map(|&t| Budget::Seconds(t)).collect()
            } else {
                [1.0, 2.0, 4.0, 8.0].map(Budget::Seconds).to_vec()
            };
            let threads: Vec<usize> = threads.iter().map(|&n| n as usize).collect();
            let estimator = match estimator.estimator(&integrators, &weights) {
                Ok(e) => e,
                Err(e) => {
                    eprintln!("halfway: error: {}", cli::error_message(&e));
                    return ExitCode::from(1);
                }
            };
            let plan = Plan {
                configs: Config::cross(&integrators, &weights, &threads),
                budgets,
                repeats,
                seed,
                threads: if threads.len() == 1 { threads[0] } else { 0 },
                sampler,
                max_depth,
                estimator,
            };
            let opts = cli::bench::BenchOptions {
                reference,
                reference_spp,
                out,
                width,
                height,
                camera,
                crop,
                exposure,
                raw_embree,
                verbose: !quiet,
            };
            cli::bench::run(&scene, &plan, &opts)
        }
        Command::BenchRays {
            triangles,
            rays,
            threads,
            rounds,
        } => cli::bench_rays::run(&triangles, rays, &threads, rounds as usize),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("halfway: error: {}", cli::error_message(&e));
            ExitCode::from(1)
        }
    }
}
