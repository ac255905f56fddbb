//! Raw bindings to Embree 3 (`rtc*` functions, `RTC*` types and constants), generated
//! by bindgen from the installed headers, plus a C shim for the header-only inline
//! functions. The safe wrapper lives in halfway's `accel/embree.rs`.
#![allow(non_upper_case_globals, non_camel_case_types, non_snake_case)]
#![allow(clippy::all)]

include!(concat!(env!("OUT_DIR"), "/bindings.rs"));

extern "C" {
    /// `rtcInitIntersectContext`, an inline function in `rtcore_common.h`.
    pub fn halfway_rtc_init_intersect_context(context: *mut RTCIntersectContext);
    /// `RTC_INVALID_GEOMETRY_ID`, a macro in `rtcore_common.h`.
    pub fn halfway_rtc_invalid_geometry_id() -> ::std::os::raw::c_uint;
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::ptr;

    /// The raw API once: a device, one triangle, one ray that hits it and one that
    /// misses.
    #[test]
    fn one_triangle_one_ray() {
        // SAFETY: plain FFI calls in the order Embree documents; every buffer outlives
        // the scene that reads it, and all handles are released at the end.
        unsafe {
            let device = rtcNewDevice(ptr::null());
            assert!(
                !device.is_null(),
                "rtcNewDevice failed: {}",
                rtcGetDeviceError(ptr::null_mut())
            );
            let scene = rtcNewScene(device);
            let geom = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
            // Four floats of padding: Embree may read 16 bytes at the last vertex.
            let vertices: [f32; 13] = [
                0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0,
            ];
            let indices: [u32; 3] = [0, 1, 2];
            rtcSetSharedGeometryBuffer(
                geom,
                RTC_BUFFER_TYPE_VERTEX,
                0,
                RTC_FORMAT_FLOAT3,
                vertices.as_ptr().cast(),
                0,
                12,
                3,
            );
            rtcSetSharedGeometryBuffer(
                geom,
                RTC_BUFFER_TYPE_INDEX,
                0,
                RTC_FORMAT_UINT3,
                indices.as_ptr().cast(),
                0,
                12,
                1,
            );
            rtcCommitGeometry(geom);
            let id = rtcAttachGeometry(scene, geom);
            rtcReleaseGeometry(geom);
            rtcCommitScene(scene);
            assert_eq!(rtcGetDeviceError(device), RTC_ERROR_NONE);

            let mut ctx = RTCIntersectContext::default();
            halfway_rtc_init_intersect_context(&mut ctx);
            let invalid = halfway_rtc_invalid_geometry_id();
            let mut rh = RTCRayHit::default();
            rh.ray.org_x = 0.25;
            rh.ray.org_y = 0.25;
            rh.ray.org_z = 1.0;
            rh.ray.dir_z = -1.0;
            rh.ray.tfar = f32::INFINITY;
            rh.ray.mask = u32::MAX;
            rh.hit.geomID = invalid;
            rtcIntersect1(scene, &mut ctx, &mut rh);
            assert_eq!(rh.hit.geomID, id);
            assert_eq!(rh.hit.primID, 0);
            assert!((rh.ray.tfar - 1.0).abs() < 1e-6);
            assert!((rh.hit.u - 0.25).abs() < 1e-6 && (rh.hit.v - 0.25).abs() < 1e-6);

            let mut miss = RTCRay::default();
            miss.org_x = 2.0;
            miss.org_z = 1.0;
            miss.dir_z = -1.0;
            miss.tfar = f32::INFINITY;
            miss.mask = u32::MAX;
            rtcOccluded1(scene, &mut ctx, &mut miss);
            assert_eq!(miss.tfar, f32::INFINITY, "a miss leaves tfar alone");

            rtcReleaseScene(scene);
            rtcReleaseDevice(device);
        }
    }
}
