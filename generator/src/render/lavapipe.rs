//! How many rasteriser threads lavapipe (llvmpipe under Vulkan or GL) should start.
//!
//! llvmpipe hands each submitted frame to its own rasteriser threads, one per core by default,
//! and waits for them at a barrier. When every core already runs a render worker of its own,
//! those threads add nothing but the handoffs, and on small frames the handoffs are a sizeable
//! share of a frame: `evr generate --profile ci` (200×160) took 42.0–44.5 s with
//! `LP_NUM_THREADS=0` (each worker rasterises in its own thread) against 45.7–47.7 s with the
//! default, alternated in the same minutes, the bytes identical. At 800×640 the two measured
//! alike (`evr bench generate --profile paper`), and a lone worker (a split with one group, the
//! end of a queue) loses its second core without the threads, so the default stays there.
//! `docs/render.md`, "Rasteriser threads".
use evr_core::camera::CameraConfig;

/// The environment variable llvmpipe reads when a device is created.
pub const LP_NUM_THREADS: &str = "LP_NUM_THREADS";

/// Frames up to this many image pixels count as small (ci's 200×160 is 32,000; the paper's
/// 800×640 is 512,000; sizes in between were not measured).
pub const SMALL_FRAME_PIXELS: u64 = 128_000;

/// The `LP_NUM_THREADS` for `workers` render workers of `cam`-sized frames on `cores` cores:
/// `Some(0)` (rasterise in the submitting thread) when there are at least as many workers as
/// cores and the frames are small; `None` leaves llvmpipe's default.
pub fn raster_threads(cam: &CameraConfig, workers: usize, cores: usize) -> Option<u32> {
    let pixels = u64::from(cam.width) * u64::from(cam.height);
    (workers >= cores.max(1) && pixels <= SMALL_FRAME_PIXELS).then_some(0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cam(width: u32, height: u32) -> CameraConfig {
        CameraConfig {
            width,
            height,
            ..CameraConfig::default()
        }
    }

    #[test]
    fn small_frames_on_every_core_rasterise_in_their_worker() {
        assert_eq!(raster_threads(&cam(200, 160), 2, 2), Some(0));
        assert_eq!(raster_threads(&cam(200, 160), 4, 2), Some(0));
        // A core without a worker of its own: llvmpipe's threads can use it.
        assert_eq!(raster_threads(&cam(200, 160), 1, 2), None);
        // Paper-size frames keep the default.
        assert_eq!(raster_threads(&cam(800, 640), 2, 2), None);
        assert_eq!(raster_threads(&cam(400, 320), 2, 2), Some(0));
        assert_eq!(raster_threads(&cam(200, 160), 1, 0), Some(0));
    }
}
