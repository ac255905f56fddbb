fn main() {
    for arg in std::env::args().skip(1) {
        let t = std::time::Instant::now();
        match halfway::scene::load(std::path::Path::new(&arg), &Default::default()) {
            Ok(s) => println!(
                "OK {arg}: {} tris, {} inst, {} mats, {} lights, {} cams, {:?} warn={:?}",
                s.triangle_count(),
                s.instances.len(),
                s.materials.len(),
                s.punctual_lights.len(),
                s.cameras.len(),
                t.elapsed(),
                s.warnings
            ),
            Err(e) => println!("ERR {e}"),
        }
    }
}
