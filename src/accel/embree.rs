//! The Embree 3 backend: a safe wrapper over `embree-sys`. This file and `embree-sys`
//! are the only places with `unsafe`; each block says why it is sound.

use std::ffi::{c_char, c_void, CStr};
use std::sync::{Arc, Mutex};

use embree_sys as sys;

use super::{Hit, HitFilter, Ray, RayQuery, NO_INSTANCE};
use crate::scene::{Geometry, InstancedGeometry};

#[derive(Debug, thiserror::Error)]
pub enum EmbreeError {
    #[error("Embree: {0}")]
    Device(String),
    #[error("Embree backend: vertex {index} is NaN or infinite")]
    NonFiniteVertex { index: usize },
    #[error(
        "Embree backend: triangle {triangle} refers to vertex {vertex}, but there are only {count}"
    )]
    IndexOutOfRange {
        triangle: usize,
        vertex: u32,
        count: usize,
    },
    #[error("Embree backend: a triangle geometry needs at least one triangle")]
    NoTriangles,
}

/// Errors Embree reports through its callback, collected until checked.
struct ErrorLog(Mutex<Vec<String>>);

extern "C" fn on_error(user: *mut c_void, code: sys::RTCError, message: *const c_char) {
    if user.is_null() {
        return;
    }
    // SAFETY: `user` is the `ErrorLog` the device was created with; it lives in an
    // `Arc` owned by the `Device`, which outlives every callback (the device is
    // released before the log is dropped). `message` is a NUL-terminated string Embree
    // owns for the duration of the call, or null.
    let (log, text) = unsafe {
        let log = &*(user as *const ErrorLog);
        let text = if message.is_null() {
            String::new()
        } else {
            CStr::from_ptr(message).to_string_lossy().into_owned()
        };
        (log, text)
    };
    if let Ok(mut v) = log.0.lock() {
        v.push(format!("error {code}: {text}"));
    }
}

/// An Embree device with its error callback.
pub struct Device {
    raw: sys::RTCDevice,
    log: Arc<ErrorLog>,
}

// SAFETY: Embree devices are thread-safe: the API may be called from any thread, and
// the error log is behind a mutex.
unsafe impl Send for Device {}
// SAFETY: as above.
unsafe impl Sync for Device {}

impl Device {
    pub fn new() -> Result<Arc<Device>, EmbreeError> {
        // SAFETY: a null config string asks for the defaults.
        let raw = unsafe { sys::rtcNewDevice(std::ptr::null()) };
        if raw.is_null() {
            // SAFETY: a null device asks for the error of the last failed creation.
            let code = unsafe { sys::rtcGetDeviceError(std::ptr::null_mut()) };
            return Err(EmbreeError::Device(format!(
                "cannot create a device (error {code})"
            )));
        }
        let log = Arc::new(ErrorLog(Mutex::new(Vec::new())));
        // SAFETY: the callback and its user pointer stay valid while the device lives
        // (the Arc is held by the returned Device).
        unsafe {
            sys::rtcSetDeviceErrorFunction(raw, Some(on_error), Arc::as_ptr(&log) as *mut c_void);
        }
        Ok(Arc::new(Device { raw, log }))
    }

    /// Turns errors reported since the last check into a Rust error.
    fn check(&self) -> Result<(), EmbreeError> {
        let mut v = self
            .log
            .0
            .lock()
            .map_err(|_| EmbreeError::Device("error log poisoned".into()))?;
        if v.is_empty() {
            Ok(())
        } else {
            let msg = v.join("; ");
            v.clear();
            Err(EmbreeError::Device(msg))
        }
    }
}

impl Drop for Device {
    fn drop(&mut self) {
        // SAFETY: every scene holds an Arc<Device>, so none is alive now.
        unsafe { sys::rtcReleaseDevice(self.raw) };
    }
}

#[derive(Clone, Copy, Debug)]
pub struct EmbreeOptions {
    /// RTC_SCENE_FLAG_ROBUST: watertight traversal, needed where rays hit shared edges.
    pub robust: bool,
    /// RTC_BUILD_QUALITY_HIGH rather than MEDIUM.
    pub high_quality: bool,
}

impl EmbreeOptions {
    fn scene_flags(&self) -> sys::RTCSceneFlags {
        if self.robust {
            sys::RTC_SCENE_FLAG_ROBUST
        } else {
            sys::RTC_SCENE_FLAG_NONE
        }
    }

    fn quality(&self) -> sys::RTCBuildQuality {
        if self.high_quality {
            sys::RTC_BUILD_QUALITY_HIGH
        } else {
            sys::RTC_BUILD_QUALITY_MEDIUM
        }
    }
}

impl Default for EmbreeOptions {
    fn default() -> Self {
        EmbreeOptions {
            robust: true,
            high_quality: true,
        }
    }
}

/// A committed Embree scene over the world triangles, sharing halfway's buffers, with
/// the instanced meshes (if any) as child scenes placed by instance geometries.
pub struct EmbreeScene {
    device: Arc<Device>,
    scene: sys::RTCScene,
    invalid_id: u32,
    // Shared with Embree: must not move or be freed before the scenes.
    _buffers: Vec<TriangleBuffers>,
    // One per prototype, instanced by the top scene: released after it.
    children: Vec<sys::RTCScene>,
    /// Whether geometry moves: rays then carry their sample's time.
    moving: bool,
    // The hit filters the callbacks reach through the geometries' user pointers (thin
    // pointers to these boxes' `Arc`s): must live as long as the scenes. Boxed so that
    // their addresses stay put while the vector grows.
    #[allow(clippy::vec_box)]
    _filters: Vec<Box<Arc<dyn HitFilter>>>,
    pub build_time: std::time::Duration,
}

/// A triangle geometry's vertex arrays (one per time step) and index array, as
/// Embree reads them.
struct TriangleBuffers {
    vertices: Vec<Vec<f32>>,
    indices: Vec<u32>,
    count: usize,
}

/// Vertex positions as Embree reads them, refusing NaN and infinities.
fn vertex_buffer(positions: &[glam::Vec3]) -> Result<Vec<f32>, EmbreeError> {
    let mut vertices = Vec::with_capacity(3 * positions.len() + 4);
    for (index, p) in positions.iter().enumerate() {
        if !p.is_finite() {
            return Err(EmbreeError::NonFiniteVertex { index });
        }
        vertices.extend_from_slice(&p.to_array());
    }
    // Embree reads 16 bytes at the last vertex: pad so that read stays in bounds.
    vertices.extend_from_slice(&[0.0; 4]);
    Ok(vertices)
}

impl TriangleBuffers {
    fn of(geometry: &Geometry) -> Result<TriangleBuffers, EmbreeError> {
        let n = geometry.positions.len();
        let vertices = vec![vertex_buffer(&geometry.positions)?];
        let mut indices = Vec::with_capacity(3 * geometry.triangle_count());
        for (triangle, t) in geometry.indices.iter().enumerate() {
            for &vertex in t {
                if vertex as usize >= n {
                    return Err(EmbreeError::IndexOutOfRange {
                        triangle,
                        vertex,
                        count: n,
                    });
                }
            }
            indices.extend_from_slice(t);
        }
        Ok(TriangleBuffers {
            vertices,
            indices,
            count: n,
        })
    }

    /// Only the triangles `keep` says, the others made degenerate (every corner
    /// vertex 0, which no ray hits), so that primitive ids stay the scene's.
    fn keeping(mut self, keep: impl Fn(usize) -> bool) -> TriangleBuffers {
        for (t, tri) in self.indices.chunks_exact_mut(3).enumerate() {
            if !keep(t) {
                tri.fill(0);
            }
        }
        self
    }
}

// SAFETY: a committed Embree scene may be traversed from any number of threads at
// once; it is not modified after construction.
unsafe impl Send for EmbreeScene {}
// SAFETY: as above.
unsafe impl Sync for EmbreeScene {}

impl EmbreeScene {
    pub fn build(
        device: Arc<Device>,
        geometry: &Geometry,
        options: EmbreeOptions,
    ) -> Result<EmbreeScene, EmbreeError> {
        Self::build_filtered(device, geometry, options, None)
    }

    /// As `build`, with `filter` installed as the geometry's intersection and occlusion
    /// filter callbacks when given.
    pub fn build_filtered(
        device: Arc<Device>,
        geometry: &Geometry,
        options: EmbreeOptions,
        filter: Option<Arc<dyn HitFilter>>,
    ) -> Result<EmbreeScene, EmbreeError> {
        let none = InstancedGeometry::default();
        Self::build_instanced(device, geometry, filter, &none, Vec::new(), options)
    }

    /// The world's triangles (geometry 0 of the top scene) and, for each placement
    /// `i`, an instance geometry with id `i + 1` of its prototype's child scene;
    /// `filters[k]` is prototype k's hit filter.
    pub fn build_instanced(
        device: Arc<Device>,
        geometry: &Geometry,
        filter: Option<Arc<dyn HitFilter>>,
        instanced: &InstancedGeometry,
        filters: Vec<Option<Arc<dyn HitFilter>>>,
        options: EmbreeOptions,
    ) -> Result<EmbreeScene, EmbreeError> {
        let start = std::time::Instant::now();
        let mut buffers = vec![TriangleBuffers::of(geometry)?];
        for g in &instanced.prototypes {
            buffers.push(TriangleBuffers::of(g)?);
        }
        let mut out = Self::empty(device, buffers, false, &options);
        let (scene, flags, quality) = (out.scene, options.scene_flags(), options.quality());
        let mut filters = filters.into_iter();
        let world_user = out.keep_filter(filter);
        let proto_users: Vec<Option<*mut c_void>> = (0..instanced.prototypes.len())
            .map(|_| out.keep_filter(filters.next().flatten()))
            .collect();
        // SAFETY: `scene` is valid. The shared buffers point into `out`'s vectors, whose
        // heap storage does not move when `out` is moved and lives until Drop releases
        // the scenes; each child scene is released by Drop too, after the top scene.
        // The transforms are read by `rtcSetGeometryTransform` during the call.
        unsafe {
            attach_triangles(&out.device, scene, &out._buffers[0], quality, world_user, 0);
            for (k, user) in proto_users.into_iter().enumerate() {
                let child = sys::rtcNewScene(out.device.raw);
                out.children.push(child);
                sys::rtcSetSceneFlags(child, flags);
                sys::rtcSetSceneBuildQuality(child, quality);
                attach_triangles(&out.device, child, &out._buffers[k + 1], quality, user, 0);
                sys::rtcCommitScene(child);
            }
            for (i, p) in instanced.placements.iter().enumerate() {
                let geom = sys::rtcNewGeometry(out.device.raw, sys::RTC_GEOMETRY_TYPE_INSTANCE);
                sys::rtcSetGeometryInstancedScene(geom, out.children[p.prototype as usize]);
                let m = p.to_world.to_cols_array();
                // 3×4 column major: the linear part's columns, then the translation.
                let xfm: [f32; 12] = [
                    m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10], m[12], m[13], m[14],
                ];
                sys::rtcSetGeometryTransform(
                    geom,
                    0,
                    sys::RTC_FORMAT_FLOAT3X4_COLUMN_MAJOR,
                    xfm.as_ptr().cast(),
                );
                sys::rtcCommitGeometry(geom);
                sys::rtcAttachGeometryByID(scene, geom, i as u32 + 1);
                sys::rtcReleaseGeometry(geom);
            }
            sys::rtcCommitScene(scene);
        }
        out.device.check()?;
        out.build_time = start.elapsed();
        Ok(out)
    }

    /// Geometry that moves during the shutter: the still triangles as geometry 0, the
    /// moving ones as geometry 1 with a vertex buffer per time step (Embree's
    /// multi-segment motion blur, linear between steps); both keep the scene's
    /// triangle ids, each with the other's triangles degenerate.
    pub fn build_moving(
        device: Arc<Device>,
        geometry: &Geometry,
        m: &crate::scene::motion::Motion,
        filter: Option<Arc<dyn HitFilter>>,
        options: EmbreeOptions,
    ) -> Result<EmbreeScene, EmbreeError> {
        let start = std::time::Instant::now();
        let still = TriangleBuffers::of(geometry)?;
        let moving = TriangleBuffers {
            vertices: m
                .steps
                .iter()
                .map(|s| vertex_buffer(&s.positions))
                .collect::<Result<_, _>>()?,
            indices: still.indices.clone(),
            count: still.count,
        }
        .keeping(|t| m.moving[t]);
        let still = still.keeping(|t| !m.moving[t]);
        let mut out = Self::empty(device, vec![still, moving], true, &options);
        let (scene, quality) = (out.scene, options.quality());
        let user = out.keep_filter(filter);
        // SAFETY: as in `build_instanced`: the buffers and the filter live in `out`,
        // which releases the scene in Drop before they are freed.
        unsafe {
            attach_triangles(&out.device, scene, &out._buffers[0], quality, user, 0);
            attach_triangles(&out.device, scene, &out._buffers[1], quality, user, 1);
            sys::rtcCommitScene(scene);
        }
        out.device.check()?;
        out.build_time = start.elapsed();
        Ok(out)
    }

    /// A new, empty top scene with `options`' flags and quality, owning `buffers`.
    fn empty(
        device: Arc<Device>,
        buffers: Vec<TriangleBuffers>,
        moving: bool,
        options: &EmbreeOptions,
    ) -> EmbreeScene {
        // SAFETY: the device is valid; the scene is released in Drop.
        let scene = unsafe { sys::rtcNewScene(device.raw) };
        // SAFETY: `scene` was just created; flags and quality are the headers' values.
        unsafe {
            sys::rtcSetSceneFlags(scene, options.scene_flags());
            sys::rtcSetSceneBuildQuality(scene, options.quality());
        }
        EmbreeScene {
            device,
            scene,
            // SAFETY: the id is a constant of the headers, read through the shim.
            invalid_id: unsafe { sys::halfway_rtc_invalid_geometry_id() },
            _buffers: buffers,
            children: Vec::new(),
            moving,
            _filters: Vec::new(),
            build_time: std::time::Duration::ZERO,
        }
    }

    /// Keeps `filter` for the scene's lifetime and gives the user pointer its
    /// geometries' filter callbacks read it through.
    fn keep_filter(&mut self, filter: Option<Arc<dyn HitFilter>>) -> Option<*mut c_void> {
        filter.map(|f| {
            let b = Box::new(f);
            let user: *const Arc<dyn HitFilter> = &*b;
            self._filters.push(b);
            user as *mut c_void
        })
    }

    /// A single triangle geometry from raw arrays, refusing what Embree cannot take.
    pub fn from_triangles(
        positions: &[glam::Vec3],
        indices: &[[u32; 3]],
    ) -> Result<EmbreeScene, EmbreeError> {
        if indices.is_empty() {
            return Err(EmbreeError::NoTriangles);
        }
        let g = Geometry {
            positions: positions.to_vec(),
            indices: indices.to_vec(),
            ..Geometry::default()
        };
        EmbreeScene::build(Device::new()?, &g, EmbreeOptions::default())
    }

    #[inline]
    fn context() -> sys::RTCIntersectContext {
        let mut ctx = sys::RTCIntersectContext::default();
        // SAFETY: initialises a plain struct owned by this frame.
        unsafe { sys::halfway_rtc_init_intersect_context(&mut ctx) };
        ctx
    }

    /// The context of a one-ray query, carrying the ray as asked to the filter.
    #[inline]
    fn query_context(ray: &Ray) -> QueryContext {
        QueryContext {
            ctx: Self::context(),
            query: ray,
        }
    }

    /// The ray as Embree takes it, at its sample's time where the scene moves.
    #[inline]
    fn raw_ray(&self, ray: &Ray, t_max: f32) -> sys::RTCRay {
        let time = if self.moving {
            crate::scene::motion::sample_time()
        } else {
            0.0
        };
        sys::RTCRay {
            org_x: ray.origin.x,
            org_y: ray.origin.y,
            org_z: ray.origin.z,
            tnear: 0.0,
            dir_x: ray.dir.x,
            dir_y: ray.dir.y,
            dir_z: ray.dir.z,
            time,
            tfar: t_max,
            mask: u32::MAX,
            id: 0,
            flags: 0,
        }
    }

    /// `rtcIntersect1` and `rtcOccluded1` called directly in a loop over `rays` (each
    /// with its own t_max), for the benchmarks' raw baseline. Returns the number of hits.
    pub fn raw_loop(&self, rays: &[(Ray, f32)], any: bool) -> u32 {
        let mut hits = 0;
        for (r, t_max) in rays {
            let mut query = Self::query_context(r);
            let ctx = &mut query.ctx;
            if any {
                let mut ray = self.raw_ray(r, *t_max);
                // SAFETY: the scene is committed; ray and context are valid locals.
                unsafe { sys::rtcOccluded1(self.scene, ctx, &mut ray) };
                hits += (ray.tfar == f32::NEG_INFINITY) as u32;
            } else {
                let mut rh = sys::RTCRayHit {
                    ray: self.raw_ray(r, *t_max),
                    hit: sys::RTCHit {
                        geomID: self.invalid_id,
                        ..Default::default()
                    },
                };
                // SAFETY: as above.
                unsafe { sys::rtcIntersect1(self.scene, ctx, &mut rh) };
                hits += (rh.hit.geomID != self.invalid_id) as u32;
            }
        }
        hits
    }

    /// Any-hit queries in packets of 8 (`rtcOccluded8`), to measure whether wide
    /// queries pay for incoherent shadow rays.
    pub fn occluded8(&self, rays: &[(Ray, f32)]) -> u32 {
        // No one ray to hand the filter: it reads each lane's (instance-space) ray.
        let mut query = QueryContext {
            ctx: Self::context(),
            query: std::ptr::null(),
        };
        let ctx = &mut query.ctx;
        let mut hits = 0;
        for chunk in rays.chunks(8) {
            let mut p = sys::RTCRay8::default();
            let mut valid = [0i32; 8];
            for (i, (r, t)) in chunk.iter().enumerate() {
                valid[i] = -1;
                p.org_x[i] = r.origin.x;
                p.org_y[i] = r.origin.y;
                p.org_z[i] = r.origin.z;
                p.dir_x[i] = r.dir.x;
                p.dir_y[i] = r.dir.y;
                p.dir_z[i] = r.dir.z;
                p.tfar[i] = *t;
                p.mask[i] = u32::MAX;
            }
            // SAFETY: `valid` and `p` are 32-byte aligned locals (RTCRay8 is declared
            // aligned by bindgen; the valid mask is read as 8 ints); the scene is committed.
            unsafe {
                let v = Aligned32(valid);
                sys::rtcOccluded8(v.0.as_ptr(), self.scene, ctx, &mut p);
            }
            hits += p
                .tfar
                .iter()
                .take(chunk.len())
                .filter(|&&t| t == f32::NEG_INFINITY)
                .count() as u32;
        }
        hits
    }
}

#[repr(C, align(32))]
struct Aligned32([i32; 8]);

/// Embree's intersect context extended, as its documentation allows, with the ray as
/// the caller asked it: inside an instance the filter sees the ray in object space,
/// and the alpha hash is a function of the world-space query (`alpha::hash_unit`).
/// Null where a query has several rays.
#[repr(C)]
struct QueryContext {
    ctx: sys::RTCIntersectContext,
    query: *const Ray,
}

/// Attaches a triangle geometry over `b`'s shared arrays to `scene` with id `id` (with
/// a time step per vertex array), with the filter callbacks reading `user` where
/// given; nothing for an empty one.
///
/// # Safety
/// `scene` must be valid and uncommitted, `b`'s vectors must outlive it, and `user`,
/// where given, must point to an `Arc<dyn HitFilter>` that outlives it.
unsafe fn attach_triangles(
    device: &Device,
    scene: sys::RTCScene,
    b: &TriangleBuffers,
    quality: sys::RTCBuildQuality,
    user: Option<*mut c_void>,
    id: u32,
) {
    if b.indices.is_empty() {
        return;
    }
    // SAFETY: as the caller promises; counts match the vectors' lengths (the vertex
    // vector has 4 extra floats of padding).
    unsafe {
        let geom = sys::rtcNewGeometry(device.raw, sys::RTC_GEOMETRY_TYPE_TRIANGLE);
        sys::rtcSetGeometryBuildQuality(geom, quality);
        if b.vertices.len() > 1 {
            sys::rtcSetGeometryTimeStepCount(geom, b.vertices.len() as u32);
        }
        for (step, v) in b.vertices.iter().enumerate() {
            sys::rtcSetSharedGeometryBuffer(
                geom,
                sys::RTC_BUFFER_TYPE_VERTEX,
                step as u32,
                sys::RTC_FORMAT_FLOAT3,
                v.as_ptr().cast(),
                0,
                12,
                b.count,
            );
        }
        sys::rtcSetSharedGeometryBuffer(
            geom,
            sys::RTC_BUFFER_TYPE_INDEX,
            0,
            sys::RTC_FORMAT_UINT3,
            b.indices.as_ptr().cast(),
            0,
            12,
            b.indices.len() / 3,
        );
        if let Some(user) = user {
            sys::rtcSetGeometryUserData(geom, user);
            sys::rtcSetGeometryIntersectFilterFunction(geom, Some(filter_callback));
            sys::rtcSetGeometryOccludedFilterFunction(geom, Some(filter_callback));
        }
        sys::rtcCommitGeometry(geom);
        sys::rtcAttachGeometryByID(scene, geom, id);
        sys::rtcReleaseGeometry(geom);
    }
}

/// Embree's filter callback for both query kinds: asks the scene's `HitFilter` about
/// each valid lane's candidate and clears the lane's valid flag to reject it (Embree
/// then goes on looking). The ray's `tfar` holds the candidate's distance meanwhile.
///
/// The lanes are read as `rtcore_ray.h` (Embree 3.13) lays out `RTCRayN` and
/// `RTCHitN` for its `RTCRayN_*`/`RTCHitN_*` accessors: field k of lane i is element
/// k·N + i, ray fields org_x, org_y, org_z, tnear, dir_x, dir_y, dir_z, time, tfar, …
/// and hit fields Ng_x, Ng_y, Ng_z, u, v, primID, geomID, instID[0], …. In an
/// instance the ray is the one taken into its object space.
unsafe extern "C" fn filter_callback(args: *const sys::RTCFilterFunctionNArguments) {
    // SAFETY: Embree passes valid arguments for the call's duration: `valid` has N
    // ints, `ray` and `hit` hold N lanes in the layout above, and the user pointer is
    // the `Arc` that `build_instanced` set, owned by the scene being traversed. The
    // context is the one the query was called with, which every query of this file
    // makes as a `QueryContext` (its first member, `repr(C)`), with `query` null or
    // pointing to a ray that outlives the call.
    unsafe {
        let args = &*args;
        let filter = &*(args.geometryUserPtr as *const Arc<dyn HitFilter>);
        let asked = (*(args.context as *const QueryContext)).query;
        let n = args.N as usize;
        let ray = args.ray as *const f32;
        let hit = args.hit as *const f32;
        for i in 0..n {
            let valid = args.valid.add(i);
            if *valid == 0 {
                continue;
            }
            let r = |k: usize| *ray.add(k * n + i);
            let query = if asked.is_null() {
                Ray::new(
                    glam::Vec3A::new(r(0), r(1), r(2)),
                    glam::Vec3A::new(r(4), r(5), r(6)),
                )
            } else {
                *asked
            };
            let inst = *(hit as *const u32).add(7 * n + i);
            let candidate = Hit {
                t: r(8),
                prim: *(hit as *const u32).add(5 * n + i),
                u: *hit.add(3 * n + i),
                v: *hit.add(4 * n + i),
                inst: if inst == u32::MAX {
                    NO_INSTANCE
                } else {
                    inst - 1
                },
            };
            if !filter.accepts(&query, &candidate) {
                *valid = 0;
            }
        }
    }
}

impl Drop for EmbreeScene {
    fn drop(&mut self) {
        // SAFETY: each scene was created by rtcNewScene and is released once, the top
        // scene (which holds the children) first.
        unsafe {
            sys::rtcReleaseScene(self.scene);
            for &c in &self.children {
                sys::rtcReleaseScene(c);
            }
        }
    }
}

impl RayQuery for EmbreeScene {
    fn intersect(&self, ray: &Ray, t_max: f32) -> Option<Hit> {
        let mut query = Self::query_context(ray);
        let mut rh = sys::RTCRayHit {
            ray: self.raw_ray(ray, t_max),
            hit: sys::RTCHit {
                geomID: self.invalid_id,
                ..Default::default()
            },
        };
        // SAFETY: the scene is committed and immutable; rh and the context are valid
        // locals, and the context's ray outlives the call.
        unsafe { sys::rtcIntersect1(self.scene, &mut query.ctx, &mut rh) };
        let inst = rh.hit.instID[0];
        (rh.hit.geomID != self.invalid_id).then_some(Hit {
            t: rh.ray.tfar,
            prim: rh.hit.primID,
            u: rh.hit.u,
            v: rh.hit.v,
            // Instance geometries have ids from 1 (0 is the world's triangles).
            inst: if inst == self.invalid_id {
                NO_INSTANCE
            } else {
                inst - 1
            },
        })
    }

    fn occluded(&self, ray: &Ray, t_max: f32) -> bool {
        let mut query = Self::query_context(ray);
        let mut r = self.raw_ray(ray, t_max);
        // SAFETY: as in `intersect`.
        unsafe { sys::rtcOccluded1(self.scene, &mut query.ctx, &mut r) };
        r.tfar == f32::NEG_INFINITY
    }

    fn backend_name(&self) -> &'static str {
        "embree"
    }
}

/// Sets flush-to-zero and denormals-are-zero on the calling thread, as Embree asks of
/// every thread that traces rays.
pub fn flush_denormals() {
    #[cfg(target_arch = "x86_64")]
    {
        let mut csr: u32 = 0;
        // SAFETY: reads and writes the MXCSR register of this thread only; bits 15
        // (FTZ) and 6 (DAZ) change how denormals round, nothing else.
        unsafe {
            std::arch::asm!("stmxcsr [{}]", in(reg) &mut csr, options(nostack));
            csr |= (1 << 15) | (1 << 6);
            std::arch::asm!("ldmxcsr [{}]", in(reg) &csr, options(nostack));
        }
    }
}
