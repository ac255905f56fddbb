fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let (w, h, x) = halfway::film::read_exr(std::path::Path::new(&a[0])).unwrap();
    let (_, _, r) = halfway::film::read_exr(std::path::Path::new(&a[1])).unwrap();
    let mean = |v: &[[f32; 3]]| { let mut m = [0f64; 3]; for p in v { for c in 0..3 { m[c] += p[c] as f64; } } m.map(|s| s / v.len() as f64) };
    println!("{w}x{h} relMSE {:.5} rmse {:.5} mean {:?} ref mean {:?}", halfway::stats::rel_mse(&x, &r), halfway::stats::rmse(&x, &r), mean(&x), mean(&r));
}
