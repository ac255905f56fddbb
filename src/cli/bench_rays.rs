//! `halfway bench-rays`: incoherent ray throughput of each backend on generated meshes.

use anyhow::Result;

pub fn run(triangles: &[u32], rays: u32, threads: &[usize], rounds: usize) -> Result<()> {
    // Default: one thread and every core.
    let threads = if threads.is_empty() {
        vec![
            1,
            std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(1),
        ]
    } else {
        threads.to_vec()
    };
    super::emit(&halfway::accel::bench::run(
        triangles, rays, &threads, rounds,
    ))
}
