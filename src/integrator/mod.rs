//! The integrators of docs/algorithm.md: one random walk (`walk.rs`) builds subpaths of
//! [`vertex::Vertex`] records (`vertex.rs`); the strategies that join them (`bdpt.rs`)
//! are weighted by `mis.rs`. `pt`, `lt` and `bdpt` differ only in which strategies
//! exist, and so in which walks are traced.

pub mod auto;
pub mod bdpt;
pub mod media;
pub mod mis;
pub mod pool;
pub mod vertex;
pub mod walk;

use crate::accel::RayQuery;
use crate::camera::Camera;
use crate::lights::Lights;
use crate::scene::Scene;

/// Which strategies exist (docs/algorithm.md §3).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum IntegratorKind {
    /// Eye walk with next-event estimation and emitter hits (s ∈ {0, 1}).
    Pt,
    /// Light walk splatted onto the film through the camera (t = 1).
    Lt,
    /// Every strategy (s, t): both walks, every vertex joined to every vertex.
    Bdpt,
    /// Vertex connection and merging: bdpt's strategies over a pass of stored light
    /// subpaths, and merging of eye vertices with the light vertices near them.
    Vcm,
    /// The efficiency-aware choice (docs/algorithm.md §7): probe passes with every
    /// technique estimate what each configuration would cost and leave, and the
    /// render takes the best, a light subpath ratio and a technique mask per region.
    Auto,
}

impl IntegratorKind {
    pub fn name(self) -> &'static str {
        match self {
            IntegratorKind::Pt => "pt",
            IntegratorKind::Lt => "lt",
            IntegratorKind::Bdpt => "bdpt",
            IntegratorKind::Vcm => "vcm",
            IntegratorKind::Auto => "auto",
        }
    }
}

/// How the strategies' estimates are combined.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Weights {
    /// Veach's power heuristic (β = 2) over the feasible strategies.
    Power,
    /// The paper's classical path tracer: next-event estimation wherever it can join,
    /// emitter hits only for the camera ray and after delta events.
    Nee,
    /// Lafortune–Willems: the eye path's specularity decides where light is gathered.
    Paper,
    /// Veach's balance heuristic over the feasible strategies.
    Balance,
}

impl Weights {
    /// The exponent β of the heuristics (2 power, 1 balance); None for the raw
    /// weightings (`nee`, `paper`).
    pub fn heuristic_beta(self) -> Option<i32> {
        match self {
            Weights::Power => Some(2),
            Weights::Balance => Some(1),
            Weights::Nee | Weights::Paper => None,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Weights::Power => "power",
            Weights::Nee => "nee",
            Weights::Paper => "paper",
            Weights::Balance => "balance",
        }
    }
}

/// What camera rays that leave the scene see. The environment lights the scene
/// whatever this is; only the rays straight from the camera are replaced.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Background {
    /// The environment itself (black without one).
    Environment,
    /// Nothing: black, and the pixel's coverage (alpha) tells where the scene is.
    Transparent,
    /// One colour (linear radiance).
    Color(glam::Vec3A),
}

/// Everything a sample needs, shared read-only by the worker threads.
pub struct RenderContext<'a> {
    pub scene: &'a Scene,
    pub accel: &'a dyn RayQuery,
    pub lights: &'a Lights,
    pub camera: &'a Camera,
    /// The volumes the walks start in.
    pub media: media::StartMedia,
    /// Each material's BSDF where no texture varies it (`shading::uniform_bsdfs`).
    pub uniform_bsdfs: Vec<Option<crate::bsdf::Bsdf>>,
    pub background: Background,
}

impl<'a> RenderContext<'a> {
    /// The context of a render, the walks' starting volumes probed (`media.rs`).
    pub fn new(
        scene: &'a Scene,
        accel: &'a dyn RayQuery,
        lights: &'a Lights,
        camera: &'a Camera,
    ) -> Self {
        let media = media::StartMedia::build(scene, accel, lights, camera.origin);
        RenderContext {
            scene,
            accel,
            lights,
            camera,
            media,
            uniform_bsdfs: crate::shading::uniform_bsdfs(scene),
            background: Background::Environment,
        }
    }

    /// The same context with camera rays that escape seeing `background`.
    pub fn with_background(mut self, background: Background) -> Self {
        self.background = background;
        self
    }
}

/// Ray counts by kind, as the paper's Table 1 reports them.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RayStats {
    pub camera: u64,
    pub extension: u64,
    pub shadow: u64,
    /// Worker-thread nanoseconds in closest-hit (camera and extension) and any-hit
    /// (shadow) queries; measured only with `accel::timed::TimedQuery` installed.
    pub closest_ns: u64,
    pub any_ns: u64,
    /// Worker-thread nanoseconds spent on samples, queries included.
    pub busy_ns: u64,
}

impl RayStats {
    pub fn total(&self) -> u64 {
        self.camera + self.extension + self.shadow
    }
    pub fn add(&mut self, o: &RayStats) {
        self.camera += o.camera;
        self.extension += o.extension;
        self.shadow += o.shadow;
        self.closest_ns += o.closest_ns;
        self.any_ns += o.any_ns;
        self.busy_ns += o.busy_ns;
    }
}

/// Sampler dimensions: the pixel position first, then a fixed block per bounce so the
/// same bounce always reads the same dimensions.
pub mod dims {
    pub const PIXEL: u32 = 0;
    pub const FIRST_BOUNCE: u32 = 2;
    pub const PER_BOUNCE: u32 = 8;
    /// Within a bounce's block: BSDF lobe, BSDF direction (2), roulette.
    pub const BSDF_LOBE: u32 = 0;
    pub const BSDF_DIR: u32 = 1;
    pub const ROULETTE: u32 = 3;
    /// Next-event estimation: emitter choice, point on it (2).
    pub const LIGHT_SELECT: u32 = 4;
    pub const LIGHT_POINT: u32 = 5;
    /// In a light bounce's block: the lens point of the camera join from that vertex.
    pub const CAMERA_LENS: u32 = 4;
    /// The eye ray's lens point (2), below the light walk's dimensions.
    pub const LENS: u32 = LIGHT_START - 2;
    /// The sample's time in the shutter, where the scene moves.
    pub const TIME: u32 = LIGHT_START - 3;

    #[inline]
    pub fn bounce(k: u32) -> u32 {
        FIRST_BOUNCE + PER_BOUNCE * k
    }

    /// The light walk's dimensions start far above the eye walk's: emitter choice (1),
    /// point (2), direction (2), then a block per bounce as for the eye walk.
    pub const LIGHT_START: u32 = 4096;

    #[inline]
    pub fn light_bounce(k: u32) -> u32 {
        LIGHT_START + 8 + PER_BOUNCE * k
    }
}
