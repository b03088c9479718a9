//! Simulated RGB-D perception: a pinhole camera, projection to pixels, depth by ray casting,
//! a detector noise and miss model, the paper's 2D→3D deprojection, and its object-of-interest
//! rules.
//!
//! Units are consistent throughout: pixels for image coordinates, metres for depth and space
//! (the paper's formula mixes millimetres and metres). The camera frame is OpenCV's: x right,
//! y down, z forward. Deprojection: `X = (u − cx)·Z/fx`, `Y = (v − cy)·Z/fy`, then
//! `world_from_camera`.

use nalgebra::{Isometry3, Point3, Vector3};
use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};
use virl_scenes::Scene;
use virl_scenes::collision::{Occluder, cast_ray_occluders};

/// Pinhole intrinsics.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Intrinsics {
    /// Image width, px.
    pub width: u32,
    /// Image height, px.
    pub height: u32,
    /// Focal length along x, px.
    pub fx: f64,
    /// Focal length along y, px.
    pub fy: f64,
    /// Principal point x, px.
    pub cx: f64,
    /// Principal point y, px.
    pub cy: f64,
}

impl Intrinsics {
    /// RealSense L515-like colour stream, 1280×720 with a 70° × 43° field of view (depth aligned to it).
    pub fn l515() -> Intrinsics {
        let fx = 640.0 / 35f64.to_radians().tan();
        let fy = 360.0 / 21.5f64.to_radians().tan();
        Intrinsics { width: 1280, height: 720, fx, fy, cx: 639.5, cy: 359.5 }
    }

    /// Whether a pixel lies in the image.
    pub fn in_image(&self, u: f64, v: f64) -> bool {
        u >= 0.0 && v >= 0.0 && u < self.width as f64 && v < self.height as f64
    }
}

/// A camera: intrinsics and pose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Intrinsics.
    pub intrinsics: Intrinsics,
    /// `world_from_camera`.
    pub pose: Isometry3<f64>,
}

/// A point projected to the image.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Pixel {
    /// Column, px.
    pub u: f64,
    /// Row, px.
    pub v: f64,
    /// Depth along the camera's z axis, m.
    pub z: f64,
}

impl Camera {
    /// Projects a world point; `None` behind the camera or outside the image.
    pub fn project(&self, p_world: &Vector3<f64>) -> Option<Pixel> {
        let p = self.pose.inverse_transform_point(&Point3::from(*p_world));
        if p.z <= 1e-6 {
            return None;
        }
        let k = &self.intrinsics;
        let (u, v) = (k.fx * p.x / p.z + k.cx, k.fy * p.y / p.z + k.cy);
        k.in_image(u, v).then_some(Pixel { u, v, z: p.z })
    }

    /// The paper's deprojection with metric depth, then camera → world.
    pub fn deproject(&self, px: &Pixel) -> Vector3<f64> {
        let k = &self.intrinsics;
        let p = Point3::new((px.u - k.cx) * px.z / k.fx, (px.v - k.cy) * px.z / k.fy, px.z);
        (self.pose * p).coords
    }

    /// Depth at a pixel by ray casting into the scene: the z (camera frame) of the first surface
    /// hit, and the object hit. `None` when nothing is hit within `max_range`.
    pub fn ray_depth(&self, scene: &Scene, u: f64, v: f64, max_range: f64) -> Option<(f64, Option<usize>)> {
        let k = &self.intrinsics;
        let dir_cam = Vector3::new((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0);
        let dir_world = self.pose.rotation * dir_cam;
        let origin = self.pose.translation.vector;
        let (t, hit) = scene.cast_ray(&origin, &dir_world, max_range * dir_cam.norm())?;
        // t is along the unit direction; depth is its z component in the camera frame.
        Some((t / dir_cam.norm(), hit))
    }
}

/// Detector noise and misses.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct NoiseModel {
    /// Standard deviation of pixel noise, px.
    pub pixel_sigma: f64,
    /// Standard deviation of depth noise, m.
    pub depth_sigma: f64,
    /// Probability that a visible keypoint is not detected.
    pub miss_probability: f64,
    /// Depth difference above which a keypoint counts as occluded (the ray hits something in front), m.
    pub occlusion_tolerance: f64,
}

impl Default for NoiseModel {
    fn default() -> Self {
        NoiseModel { pixel_sigma: 2.0, depth_sigma: 0.005, miss_probability: 0.02, occlusion_tolerance: 0.03 }
    }
}

impl NoiseModel {
    /// No noise and no misses.
    pub fn exact() -> NoiseModel {
        NoiseModel { pixel_sigma: 0.0, depth_sigma: 0.0, miss_probability: 0.0, occlusion_tolerance: 0.03 }
    }
}

/// A standard normal sample (Box-Muller).
pub fn gaussian(rng: &mut impl Rng) -> f64 {
    let u1: f64 = rng.random_range(f64::EPSILON..1.0);
    let u2: f64 = rng.random_range(0.0..1.0);
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

/// Why a keypoint was not detected.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Missed {
    /// Outside the image or behind the camera.
    OutOfView,
    /// Something in front of it along the ray.
    Occluded,
    /// A random detector miss.
    Dropped,
}

/// A keypoint as the detector reports it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Detection {
    /// Detected at a noisy pixel with a noisy depth; `confidence` in (0, 1].
    Seen {
        /// Pixel and depth.
        pixel: Pixel,
        /// Detector confidence.
        confidence: f64,
    },
    /// Not detected.
    Missed(Missed),
}

impl Camera {
    /// Detects a world point: projection, a ray cast for occlusion (the surface hit must be within
    /// the tolerance of the point's depth, or be `own_object`), then noise and random misses.
    pub fn detect(
        &self,
        scene: Option<&Scene>,
        p_world: &Vector3<f64>,
        own_object: Option<usize>,
        noise: &NoiseModel,
        rng: &mut impl Rng,
    ) -> Detection {
        self.detect_with(scene, &[], &[], p_world, own_object, noise, rng)
    }

    /// [`Camera::detect`] with extra occluders outside the physics (the demonstrator's body);
    /// occluders tagged with a value in `skip` (the links a keypoint lies in) do not hide it.
    #[allow(clippy::too_many_arguments)]
    pub fn detect_with(
        &self,
        scene: Option<&Scene>,
        occluders: &[Occluder],
        skip: &[usize],
        p_world: &Vector3<f64>,
        own_object: Option<usize>,
        noise: &NoiseModel,
        rng: &mut impl Rng,
    ) -> Detection {
        let Some(px) = self.project(p_world) else { return Detection::Missed(Missed::OutOfView) };
        if !occluders.is_empty() {
            let origin = self.pose.translation.vector;
            let to_point = p_world - origin;
            if let Some(t) = cast_ray_occluders(occluders, skip, &origin, &to_point, to_point.norm() + 1.0)
                && t < to_point.norm() - noise.occlusion_tolerance
            {
                return Detection::Missed(Missed::Occluded);
            }
        }
        if let Some(scene) = scene
            && let Some((z, hit)) = self.ray_depth(scene, px.u, px.v, px.z + 1.0)
        {
            let own = own_object.is_some() && hit == own_object;
            if z < px.z - noise.occlusion_tolerance && !own {
                return Detection::Missed(Missed::Occluded);
            }
        }
        if noise.miss_probability > 0.0 && rng.random::<f64>() < noise.miss_probability {
            return Detection::Missed(Missed::Dropped);
        }
        let pixel = Pixel {
            u: px.u + noise.pixel_sigma * gaussian(rng),
            v: px.v + noise.pixel_sigma * gaussian(rng),
            z: px.z + noise.depth_sigma * gaussian(rng),
        };
        let confidence = (1.0 - 0.1 * (noise.pixel_sigma / 10.0).min(1.0)).clamp(0.5, 1.0);
        Detection::Seen { pixel, confidence }
    }
}

/// An object detection in world coordinates, as the object-of-interest rules take it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ObjectDetection {
    /// Index of the object (for ground-truth bookkeeping).
    pub object: usize,
    /// World position, m.
    pub position: Vector3<f64>,
    /// Detector confidence, 0..1.
    pub confidence: f64,
    /// Label seen: 0 unknown, 1 blemished / red, 2 unblemished / blue.
    pub label: usize,
    /// Whether the object is already dealt with (in the bin, the good zone; an emptied bottle in the bin).
    pub dealt_with: bool,
}

/// The object of interest, or its explicit absence.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ObjectOfInterest {
    /// An object: its index, world position and label.
    Object {
        /// Index of the object.
        object: usize,
        /// World position, m.
        position: Vector3<f64>,
        /// Label.
        label: usize,
    },
    /// Nothing detected with confidence ≥ 0.5: label unknown, position missing.
    Missing,
}

/// Confidence needed to count a detection (the paper's 0.5).
pub const MIN_CONFIDENCE: f64 = 0.5;
/// An object within this distance of the end effector wins (the paper's 20 cm).
pub const NEAR_EE: f64 = 0.2;

/// The paper's rules: sort detections by world y; none with confidence ≥ 0.5 (among objects not
/// yet dealt with) → missing; an object within 20 cm of the end effector wins (the nearest, if
/// several); else the lowest-y object.
pub fn object_of_interest(detections: &[ObjectDetection], ee: &Vector3<f64>) -> ObjectOfInterest {
    let mut candidates: Vec<&ObjectDetection> = detections
        .iter()
        .filter(|d| d.confidence >= MIN_CONFIDENCE && !d.dealt_with && d.position.iter().all(|v| v.is_finite()))
        .collect();
    if candidates.is_empty() {
        return ObjectOfInterest::Missing;
    }
    candidates.sort_by(|a, b| a.position.y.total_cmp(&b.position.y));
    let pick = candidates
        .iter()
        .map(|d| (d, (d.position - ee).norm()))
        .filter(|(_, dist)| *dist <= NEAR_EE)
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(d, _)| *d)
        .unwrap_or(candidates[0]);
    ObjectOfInterest::Object { object: pick.object, position: pick.position, label: pick.label }
}

impl Camera {
    /// A `width` × `height` depth image (m along the camera's z axis; 0 where nothing is hit
    /// within `max_range`), ray cast into the scene and the occluders, at a reduced resolution of
    /// the camera's intrinsics.
    pub fn depth_image(
        &self,
        scene: &Scene,
        occluders: &[Occluder],
        width: u32,
        height: u32,
        max_range: f64,
    ) -> Vec<f32> {
        let k = &self.intrinsics;
        let (sx, sy) = (k.width as f64 / width as f64, k.height as f64 / height as f64);
        let origin = self.pose.translation.vector;
        let mut out = Vec::with_capacity((width * height) as usize);
        for r in 0..height {
            for c in 0..width {
                let (u, v) = ((c as f64 + 0.5) * sx, (r as f64 + 0.5) * sy);
                let dir_cam = Vector3::new((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0);
                let scale = dir_cam.norm();
                let dir = self.pose.rotation * dir_cam;
                let scene_t = scene.cast_ray(&origin, &dir, max_range * scale).map(|(t, _)| t);
                let body_t = cast_ray_occluders(occluders, &[], &origin, &dir, max_range * scale);
                let t = match (scene_t, body_t) {
                    (Some(a), Some(b)) => Some(a.min(b)),
                    (a, b) => a.or(b),
                };
                out.push(t.map_or(0.0, |t| (t / scale) as f32));
            }
        }
        out
    }
}
