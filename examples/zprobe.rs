use halfway::*;
fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let weights = if a[0] == "power" {
        integrator::Weights::Power
    } else {
        integrator::Weights::Nee
    };
    let sampler = if a[1] == "sobol" {
        sampler::SamplerKind::Sobol
    } else {
        sampler::SamplerKind::Stratified
    };
    let spp: u32 = a[2].parse().unwrap();
    let seed: u32 = a[3].parse().unwrap();
    let scene = scene::load(
        std::path::Path::new("scenes/cornell-box/cornell-box.gltf"),
        &Default::default(),
    )
    .unwrap();
    let cam = camera::Camera::from_desc(&scene.cameras[0], 256, 256);
    let lights = lights::Lights::build(&scene);
    let accel = accel::build(&scene.geometry, accel::Backend::Bvh);
    let ctx = integrator::RenderContext {
        scene: &scene,
        accel: accel.as_ref(),
        lights: &lights,
        camera: &cam,
    };
    let s = render::RenderSettings {
        spp: Some(spp),
        weights,
        sampler,
        seed,
        ..Default::default()
    };
    let r = render::render(
        &ctx,
        &s,
        &std::sync::atomic::AtomicBool::new(false),
        &|_| {},
    )
    .unwrap();
    let (_, _, refp) =
        film::read_exr(std::path::Path::new("scenes/cornell-box/reference.exr")).unwrap();
    // z per 32x32 block of the green channel, printed as a grid, and overall mean z
    let mut sumd = 0.0f64;
    let mut sumv = 0.0f64;
    for by in 0..8 {
        let mut line = String::new();
        for bx in 0..8 {
            let (mut d, mut v) = (0.0f64, 0.0f64);
            for y in by * 32..by * 32 + 32 {
                for x in bx * 32..bx * 32 + 32 {
                    let i = y * 256 + x;
                    d += (r.pixels[i][1] - refp[i][1]) as f64;
                    v += r.variance[i][1] as f64;
                }
            }
            sumd += d;
            sumv += v;
            line += &format!("{:6.2}", d / v.sqrt());
        }
        println!("{line}");
    }
    println!(
        "global z (green) = {:.2}, relMSE {:.4}",
        sumd / sumv.sqrt(),
        stats::rel_mse(&r.pixels, &refp)
    );
    let mut z2 = 0.0;
    let mut m = 0.0;
    for by in 0..4 {
        for bx in 0..4 {
            for c in 0..3 {
                let (mut d, mut v) = (0.0f64, 0.0f64);
                for y in by * 64..by * 64 + 64 {
                    for x in bx * 64..bx * 64 + 64 {
                        let i = y * 256 + x;
                        let rr = refp[i][c] as f64;
                        d += r.pixels[i][c] as f64 - rr;
                        v += r.variance[i][c] as f64 + 9.08e-5 * (rr * rr + 0.01);
                    }
                }
                z2 += d * d / v;
                m += 1.0;
            }
        }
    }
    println!("mean z2 {:.3}", z2 / m);
    let (mut sd, mut sd2, mut maxz) = (0.0f64, 0.0f64, 0.0f64);
    for i in 0..r.pixels.len() {
        for c in 0..3 {
            let rr = refp[i][c] as f64;
            let w = 1.0 / (rr * rr + 0.01);
            let e = r.pixels[i][c] as f64 - rr;
            let d = w * (e * e - r.variance[i][c] as f64 - 9.08e-5 * (rr * rr + 0.01));
            sd += d;
            sd2 += d * d;
        }
    }
    for by in 0..4 {
        for bx in 0..4 {
            for c in 0..3 {
                let (mut d, mut v) = (0.0f64, 0.0f64);
                for y in by * 64..by * 64 + 64 {
                    for x in bx * 64..bx * 64 + 64 {
                        let i = y * 256 + x;
                        let rr = refp[i][c] as f64;
                        d += r.pixels[i][c] as f64 - rr;
                        v += r.variance[i][c] as f64 + 9.08e-5 * (rr * rr + 0.01);
                    }
                }
                maxz = maxz.max((d / v.sqrt()).abs());
            }
        }
    }
    println!("zR {:.2} max|z| {:.2}", sd / sd2.sqrt(), maxz);
}
