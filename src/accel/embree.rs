//! The Embree 3 backend: a safe wrapper over `embree-sys`. This file and `embree-sys`
//! are the only places with `unsafe`; each block says why it is sound.

use std::ffi::{c_char, c_void, CStr};
use std::sync::{Arc, Mutex};

use embree_sys as sys;

use super::{Hit, HitFilter, Ray, RayQuery};
use crate::scene::Geometry;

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

impl Default for EmbreeOptions {
    fn default() -> Self {
        EmbreeOptions {
            robust: true,
            high_quality: true,
        }
    }
}

/// A committed Embree scene over the world triangles, sharing halfway's buffers.
pub struct EmbreeScene {
    device: Arc<Device>,
    scene: sys::RTCScene,
    invalid_id: u32,
    // Shared with Embree: must not move or be freed before the scene.
    _vertices: Vec<f32>,
    _indices: Vec<u32>,
    // The hit filter the callbacks reach through the geometry's user pointer (a thin
    // pointer to this box's `Arc`): must live as long as the scene.
    _filter: Option<Box<Arc<dyn HitFilter>>>,
    pub build_time: std::time::Duration,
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
        let start = std::time::Instant::now();
        let n = geometry.positions.len();
        let mut vertices = Vec::with_capacity(3 * n + 4);
        for (index, p) in geometry.positions.iter().enumerate() {
            if !p.is_finite() {
                return Err(EmbreeError::NonFiniteVertex { index });
            }
            vertices.extend_from_slice(&p.to_array());
        }
        // Embree reads 16 bytes at the last vertex: pad so that read stays in bounds.
        vertices.extend_from_slice(&[0.0; 4]);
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
        // SAFETY: the device is valid; the scene is released in Drop.
        let scene = unsafe { sys::rtcNewScene(device.raw) };
        // SAFETY: the id is a constant of the headers, read through the shim.
        let invalid_id = unsafe { sys::halfway_rtc_invalid_geometry_id() };
        let mut out = EmbreeScene {
            device,
            scene,
            invalid_id,
            _vertices: vertices,
            _indices: indices,
            _filter: filter.map(Box::new),
            build_time: std::time::Duration::ZERO,
        };
        let flags = if options.robust {
            sys::RTC_SCENE_FLAG_ROBUST
        } else {
            sys::RTC_SCENE_FLAG_NONE
        };
        let quality = if options.high_quality {
            sys::RTC_BUILD_QUALITY_HIGH
        } else {
            sys::RTC_BUILD_QUALITY_MEDIUM
        };
        // SAFETY: `scene` is valid. The shared buffers point into `out`'s vectors, whose
        // heap storage does not move when `out` is moved and lives until Drop releases
        // the scene. Counts match the vectors' lengths (the vertex vector has 4 extra
        // floats of padding).
        unsafe {
            sys::rtcSetSceneFlags(scene, flags);
            sys::rtcSetSceneBuildQuality(scene, quality);
            if !out._indices.is_empty() {
                let geom = sys::rtcNewGeometry(out.device.raw, sys::RTC_GEOMETRY_TYPE_TRIANGLE);
                sys::rtcSetGeometryBuildQuality(geom, quality);
                sys::rtcSetSharedGeometryBuffer(
                    geom,
                    sys::RTC_BUFFER_TYPE_VERTEX,
                    0,
                    sys::RTC_FORMAT_FLOAT3,
                    out._vertices.as_ptr().cast(),
                    0,
                    12,
                    n,
                );
                sys::rtcSetSharedGeometryBuffer(
                    geom,
                    sys::RTC_BUFFER_TYPE_INDEX,
                    0,
                    sys::RTC_FORMAT_UINT3,
                    out._indices.as_ptr().cast(),
                    0,
                    12,
                    out._indices.len() / 3,
                );
                if let Some(f) = &out._filter {
                    let user: *const Arc<dyn HitFilter> = &**f;
                    sys::rtcSetGeometryUserData(geom, user as *mut c_void);
                    sys::rtcSetGeometryIntersectFilterFunction(geom, Some(filter_callback));
                    sys::rtcSetGeometryOccludedFilterFunction(geom, Some(filter_callback));
                }
                sys::rtcCommitGeometry(geom);
                sys::rtcAttachGeometry(scene, geom);
                sys::rtcReleaseGeometry(geom);
            }
            sys::rtcCommitScene(scene);
        }
        out.device.check()?;
        out.build_time = start.elapsed();
        Ok(out)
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

    #[inline]
    fn raw_ray(ray: &Ray, t_max: f32) -> sys::RTCRay {
        sys::RTCRay {
            org_x: ray.origin.x,
            org_y: ray.origin.y,
            org_z: ray.origin.z,
            tnear: 0.0,
            dir_x: ray.dir.x,
            dir_y: ray.dir.y,
            dir_z: ray.dir.z,
            time: 0.0,
            tfar: t_max,
            mask: u32::MAX,
            id: 0,
            flags: 0,
        }
    }

    /// `rtcIntersect1` and `rtcOccluded1` called directly in a loop over `rays` (each
    /// with its own t_max), for the benchmarks' raw baseline. Returns the number of hits.
    pub fn raw_loop(&self, rays: &[(Ray, f32)], any: bool) -> u32 {
        let mut ctx = Self::context();
        let mut hits = 0;
        for (r, t_max) in rays {
            if any {
                let mut ray = Self::raw_ray(r, *t_max);
                // SAFETY: the scene is committed; ray and context are valid locals.
                unsafe { sys::rtcOccluded1(self.scene, &mut ctx, &mut ray) };
                hits += (ray.tfar == f32::NEG_INFINITY) as u32;
            } else {
                let mut rh = sys::RTCRayHit {
                    ray: Self::raw_ray(r, *t_max),
                    hit: sys::RTCHit {
                        geomID: self.invalid_id,
                        ..Default::default()
                    },
                };
                // SAFETY: as above.
                unsafe { sys::rtcIntersect1(self.scene, &mut ctx, &mut rh) };
                hits += (rh.hit.geomID != self.invalid_id) as u32;
            }
        }
        hits
    }

    /// Any-hit queries in packets of 8 (`rtcOccluded8`), to measure whether wide
    /// queries pay for incoherent shadow rays.
    pub fn occluded8(&self, rays: &[(Ray, f32)]) -> u32 {
        let mut ctx = Self::context();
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
                sys::rtcOccluded8(v.0.as_ptr(), self.scene, &mut ctx, &mut p);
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

/// Embree's filter callback for both query kinds: asks the scene's `HitFilter` about
/// each valid lane's candidate and clears the lane's valid flag to reject it (Embree
/// then goes on looking). The ray's `tfar` holds the candidate's distance meanwhile.
///
/// The lanes are read as `rtcore_ray.h` (Embree 3.13) lays out `RTCRayN` and
/// `RTCHitN` for its `RTCRayN_*`/`RTCHitN_*` accessors: field k of lane i is element
/// k·N + i, ray fields org_x, org_y, org_z, tnear, dir_x, dir_y, dir_z, time, tfar, …
/// and hit fields Ng_x, Ng_y, Ng_z, u, v, primID, ….
unsafe extern "C" fn filter_callback(args: *const sys::RTCFilterFunctionNArguments) {
    // SAFETY: Embree passes valid arguments for the call's duration: `valid` has N
    // ints, `ray` and `hit` hold N lanes in the layout above, and the user pointer is
    // the `Arc` that `build_filtered` set, owned by the scene being traversed.
    unsafe {
        let args = &*args;
        let filter = &*(args.geometryUserPtr as *const Arc<dyn HitFilter>);
        let n = args.N as usize;
        let ray = args.ray as *const f32;
        let hit = args.hit as *const f32;
        for i in 0..n {
            let valid = args.valid.add(i);
            if *valid == 0 {
                continue;
            }
            let r = |k: usize| *ray.add(k * n + i);
            let query = Ray::new(
                glam::Vec3A::new(r(0), r(1), r(2)),
                glam::Vec3A::new(r(4), r(5), r(6)),
            );
            let candidate = Hit {
                t: r(8),
                prim: *(hit as *const u32).add(5 * n + i),
                u: *hit.add(3 * n + i),
                v: *hit.add(4 * n + i),
            };
            if !filter.accepts(&query, &candidate) {
                *valid = 0;
            }
        }
    }
}

impl Drop for EmbreeScene {
    fn drop(&mut self) {
        // SAFETY: the scene was created by rtcNewScene and is released once.
        unsafe { sys::rtcReleaseScene(self.scene) };
    }
}

impl RayQuery for EmbreeScene {
    fn intersect(&self, ray: &Ray, t_max: f32) -> Option<Hit> {
        let mut ctx = Self::context();
        let mut rh = sys::RTCRayHit {
            ray: Self::raw_ray(ray, t_max),
            hit: sys::RTCHit {
                geomID: self.invalid_id,
                ..Default::default()
            },
        };
        // SAFETY: the scene is committed and immutable; rh and ctx are valid locals.
        unsafe { sys::rtcIntersect1(self.scene, &mut ctx, &mut rh) };
        (rh.hit.geomID != self.invalid_id).then_some(Hit {
            t: rh.ray.tfar,
            prim: rh.hit.primID,
            u: rh.hit.u,
            v: rh.hit.v,
        })
    }

    fn occluded(&self, ray: &Ray, t_max: f32) -> bool {
        let mut ctx = Self::context();
        let mut r = Self::raw_ray(ray, t_max);
        // SAFETY: as in `intersect`.
        unsafe { sys::rtcOccluded1(self.scene, &mut ctx, &mut r) };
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
