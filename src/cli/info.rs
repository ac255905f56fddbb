//! `halfway info`: what a scene holds and what loading and building it cost.

use anyhow::Result;

use halfway::accel;

use super::SceneArgs;

pub fn run(args: &SceneArgs) -> Result<()> {
    let backend = args.backend()?;
    let scene = args.load()?;
    let lights = args.lights(&scene, false)?;
    let accel = accel::build(&scene, backend)?;
    super::emit(&halfway::info::report(
        &scene,
        &lights,
        backend.name(),
        accel.build_time,
        accel.memory_bytes,
    ))
}
