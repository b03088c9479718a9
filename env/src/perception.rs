//! Simulated RGB-D perception: a pinhole camera, projection to pixels, depth by ray casting,
//! camera occluders outside the physics (the demonstrator's body), a detector noise, miss and
//! confidence model, the paper's 2D→3D deprojection, and its object-of-interest rules.
//!
//! **Confidence** ([`ConfidenceModel`]) falls with what lowers a real detector's score: partial
//! occlusion (the share of sample rays around the point that reach it), distance from the image
//! centre (lens falloff and truncated boxes near the border), motion blur (the point's image
//! speed times the exposure time), and apparent size in pixels (small, far targets); plus a
//! little noise. A detection below [`MIN_CONFIDENCE`] is reported as missed
//! ([`Missed::LowConfidence`]) with its confidence, so the paper's rule "no detection with
//! confidence ≥ 0.5 → unknown" fires on simulated data as it does on real.
//!
//! Units are consistent throughout: pixels for image coordinates, metres for depth and space
//! (the paper's formula mixes millimetres and metres). The camera frame is OpenCV's: x right,
//! y down, z forward. Deprojection: `X = (u − cx)·Z/fx`, `Y = (v − cy)·Z/fy`, then
//! `world_from_camera`.

use nalgebra::{Isometry3, Point3, Vector3};
use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};
use virl_robots::Geometry;
use virl_scenes::Scene;
use virl_scenes::collision::cast_ray_geometry;

use crate::label::Label;

/// A shape outside the physics that still blocks the camera (e.g. the demonstrator's body).
#[derive(Clone, Debug)]
pub struct Occluder {
    /// A tag the caller uses to skip some occluders (e.g. the link a keypoint lies in).
    pub tag: usize,
    /// The shape.
    pub geometry: Geometry,
    /// Its world pose.
    pub pose: Isometry3<f64>,
}

/// Distance along the ray from `origin` towards `dir` to the nearest occluder whose tag is not in
/// `skip`, within `max` m.
pub fn cast_ray_occluders(
    occluders: &[Occluder],
    skip: &[usize],
    origin: &Vector3<f64>,
    dir: &Vector3<f64>,
    max: f64,
) -> Option<f64> {
    occluders
        .iter()
        .filter(|o| !skip.contains(&o.tag))
        .filter_map(|o| cast_ray_geometry(&o.geometry, &o.pose, origin, dir, max))
        .min_by(f64::total_cmp)
}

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

/// Detector noise, misses and confidence: the perception config, saved in every demonstration.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoiseModel {
    /// Standard deviation of pixel noise, px (2).
    pub pixel_sigma: f64,
    /// Standard deviation of depth noise, m (0.005).
    pub depth_sigma: f64,
    /// Probability that a visible keypoint is not detected (0.02).
    pub miss_probability: f64,
    /// Depth difference above which a keypoint counts as occluded (the ray hits something in front), m (0.03).
    pub occlusion_tolerance: f64,
    /// How confident the detector is.
    pub confidence: ConfidenceModel,
}

/// What lowers a detection's confidence:
///
/// confidence = clamp(`max` · visible^`occlusion_power` · (1 − `edge_drop` · r²) ·
/// 1 / (1 + (blur / `blur_half_px`)²) · size / (size + `size_half_px`) + noise, 0, 1),
///
/// where `visible` is the share of five rays (the target's centre and four points at its radius
/// around it) that reach it, r the pixel's distance from the image centre (0 at the centre, 1 at
/// a corner), blur the image speed times `exposure_s` (px), size the target's apparent radius
/// (px), and the noise normal with standard deviation `sigma`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConfidenceModel {
    /// Confidence of a large, still, fully visible target at the image centre (0.98).
    pub max: f64,
    /// Exponent of the visible share of the target (1).
    pub occlusion_power: f64,
    /// Share of confidence lost at the image corners (0.3).
    pub edge_drop: f64,
    /// Exposure time, s (1/30): the blur is the image motion during it.
    pub exposure_s: f64,
    /// Blur at which the motion factor halves, px (40).
    pub blur_half_px: f64,
    /// Apparent radius at which the size factor halves, px (4).
    pub size_half_px: f64,
    /// Radius of a body keypoint as the detector sees it, m (0.03); objects use their own size.
    pub keypoint_radius: f64,
    /// Standard deviation of the confidence noise (0.03).
    pub sigma: f64,
}

impl Default for ConfidenceModel {
    fn default() -> Self {
        ConfidenceModel {
            max: 0.98,
            occlusion_power: 1.0,
            edge_drop: 0.3,
            exposure_s: 1.0 / 30.0,
            blur_half_px: 40.0,
            size_half_px: 4.0,
            keypoint_radius: 0.03,
            sigma: 0.03,
        }
    }
}

impl ConfidenceModel {
    /// A detector that is always sure (confidence 1).
    pub fn certain() -> ConfidenceModel {
        ConfidenceModel {
            max: 1.0,
            occlusion_power: 0.0,
            edge_drop: 0.0,
            exposure_s: 0.0,
            blur_half_px: 1.0,
            size_half_px: 0.0,
            keypoint_radius: 0.03,
            sigma: 0.0,
        }
    }

    /// The confidence before noise, from the visible share (0..1), the pixel's distance from the
    /// image centre (0..1), the image speed (px/s) and the apparent radius (px).
    pub fn score(&self, visible: f64, edge: f64, speed_px_s: f64, radius_px: f64) -> f64 {
        let occlusion = visible.clamp(0.0, 1.0).powf(self.occlusion_power);
        let edge = 1.0 - self.edge_drop * edge.clamp(0.0, 1.0).powi(2);
        let blur = speed_px_s * self.exposure_s / self.blur_half_px;
        let motion = 1.0 / (1.0 + blur * blur);
        let size = if self.size_half_px > 0.0 { radius_px / (radius_px + self.size_half_px) } else { 1.0 };
        (self.max * occlusion * edge * motion * size).clamp(0.0, 1.0)
    }

    /// Checks every value; names the field.
    pub fn validate(&self) -> Result<(), String> {
        let fields = [
            ("max", self.max, 0.0, 1.0),
            ("occlusion_power", self.occlusion_power, 0.0, 10.0),
            ("edge_drop", self.edge_drop, 0.0, 1.0),
            ("exposure_s", self.exposure_s, 0.0, 1.0),
            ("blur_half_px", self.blur_half_px, 1e-6, 1e6),
            ("size_half_px", self.size_half_px, 0.0, 1e4),
            ("keypoint_radius", self.keypoint_radius, 0.0, 0.5),
            ("sigma", self.sigma, 0.0, 1.0),
        ];
        for (name, v, lo, hi) in fields {
            if !(v.is_finite() && v >= lo && v <= hi) {
                return Err(format!("confidence.{name} = {v}: must be in [{lo}, {hi}]"));
            }
        }
        Ok(())
    }
}

impl Default for NoiseModel {
    fn default() -> Self {
        NoiseModel {
            pixel_sigma: 2.0,
            depth_sigma: 0.005,
            miss_probability: 0.02,
            occlusion_tolerance: 0.03,
            confidence: ConfidenceModel::default(),
        }
    }
}

impl NoiseModel {
    /// No noise, no misses, full confidence.
    pub fn exact() -> NoiseModel {
        NoiseModel {
            pixel_sigma: 0.0,
            depth_sigma: 0.0,
            miss_probability: 0.0,
            occlusion_tolerance: 0.03,
            confidence: ConfidenceModel::certain(),
        }
    }

    /// Checks every value; names the field.
    pub fn validate(&self) -> Result<(), String> {
        for (name, v, hi) in [
            ("pixel_sigma", self.pixel_sigma, 1e3),
            ("depth_sigma", self.depth_sigma, 1.0),
            ("miss_probability", self.miss_probability, 1.0),
            ("occlusion_tolerance", self.occlusion_tolerance, 1.0),
        ] {
            if !(v.is_finite() && (0.0..=hi).contains(&v)) {
                return Err(format!("noise.{name} = {v}: must be in [0, {hi}]"));
            }
        }
        self.confidence.validate()
    }
}

/// A standard normal sample (Box-Muller).
pub(crate) fn gaussian(rng: &mut impl Rng) -> f64 {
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
    /// Detected, but with confidence below [`MIN_CONFIDENCE`] (the record keeps the confidence).
    LowConfidence,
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
    /// Detected with a confidence below [`MIN_CONFIDENCE`]: treated as missed, except that
    /// perception may continue the track of an object it holds with it.
    Unsure {
        /// Pixel and depth (with the same noise as a confident detection).
        pixel: Pixel,
        /// Detector confidence, below 0.5.
        confidence: f64,
    },
}

/// What the detector knows of a target besides its position.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Target<'a> {
    /// The object the target is (rays that hit it are not occluded), if it is one.
    pub own_object: Option<usize>,
    /// Occluder tags that do not hide it (the links a keypoint lies in).
    pub skip: &'a [usize],
    /// Its radius, m (the apparent size, and the ring of occlusion samples).
    pub radius: f64,
    /// Its pixel in the previous frame and the time since, s (for the motion blur).
    pub previous: Option<(Pixel, f64)>,
}

/// Directions of the occlusion sample rays around a target, in the camera's image plane.
const RING: [(f64, f64); 4] = [(1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0)];

impl Camera {
    /// Detects a still, keypoint-sized world point against the scene only (see
    /// [`Camera::detect_with`]); rays that hit `own_object` do not occlude it.
    pub fn detect(
        &self,
        scene: Option<&Scene>,
        p_world: &Vector3<f64>,
        own_object: Option<usize>,
        noise: &NoiseModel,
        rng: &mut impl Rng,
    ) -> Detection {
        let target = Target { own_object, skip: &[], radius: noise.confidence.keypoint_radius, previous: None };
        self.detect_with(scene, &[], &target, p_world, noise, rng)
    }

    /// Whether the straight line from the camera to `p_world` is blocked (by the scene, except
    /// the target's own object, or by an occluder not skipped) more than the tolerance before it.
    fn blocked(
        &self,
        scene: Option<&Scene>,
        occluders: &[Occluder],
        target: &Target,
        p_world: &Vector3<f64>,
        tolerance: f64,
    ) -> bool {
        let Some(px) = self.project(p_world) else { return true };
        if !occluders.is_empty() {
            let origin = self.pose.translation.vector;
            let to_point = p_world - origin;
            if let Some(t) = cast_ray_occluders(occluders, target.skip, &origin, &to_point, to_point.norm() + 1.0)
                && t < to_point.norm() - tolerance
            {
                return true;
            }
        }
        if let Some(scene) = scene
            && let Some((z, hit)) = self.ray_depth(scene, px.u, px.v, px.z + 1.0)
        {
            let own = target.own_object.is_some() && hit == target.own_object;
            if z < px.z - tolerance && !own {
                return true;
            }
        }
        false
    }

    /// Detects a world point: projection, a ray cast for occlusion (the surface hit must be within
    /// the tolerance of the point's depth, or be the target's own object; an object is occluded
    /// only when its centre and the four rays around it are all blocked), random misses, then
    /// the confidence model (partial occlusion from the share of those five rays that get
    /// through, position in the image, motion blur, apparent size) and pixel and depth noise.
    pub fn detect_with(
        &self,
        scene: Option<&Scene>,
        occluders: &[Occluder],
        target: &Target,
        p_world: &Vector3<f64>,
        noise: &NoiseModel,
        rng: &mut impl Rng,
    ) -> Detection {
        let Some(px) = self.project(p_world) else { return Detection::Missed(Missed::OutOfView) };
        let model = &noise.confidence;
        let centre = !self.blocked(scene, occluders, target, p_world, noise.occlusion_tolerance);
        // An object (it has extent) is seen while any of it is: its centre or a point of the ring
        // around it (an onion in a hand shows around the fingers); a keypoint is seen only at its
        // centre.
        let is_object = target.own_object.is_some() && target.radius > 0.0;
        let ring = (is_object && !centre || model.occlusion_power > 0.0 && target.radius > 0.0).then(|| {
            let (x, y) = (self.pose.rotation * Vector3::x(), self.pose.rotation * Vector3::y());
            RING.iter()
                .filter(|(a, b)| {
                    let p = p_world + (x * *a + y * *b) * target.radius;
                    !self.blocked(scene, occluders, target, &p, noise.occlusion_tolerance)
                })
                .count()
        });
        if !(centre || (is_object && ring.unwrap_or(0) > 0)) {
            return Detection::Missed(Missed::Occluded);
        }
        if noise.miss_probability > 0.0 && rng.random::<f64>() < noise.miss_probability {
            return Detection::Missed(Missed::Dropped);
        }
        let visible = match ring {
            Some(seen) if model.occlusion_power > 0.0 => (usize::from(centre) + seen) as f64 / (1 + RING.len()) as f64,
            _ => 1.0,
        };
        let k = &self.intrinsics;
        let edge = (((px.u - k.cx) / k.cx).powi(2) + ((px.v - k.cy) / k.cy).powi(2)).sqrt() / std::f64::consts::SQRT_2;
        let speed = target
            .previous
            .filter(|(_, dt)| *dt > 0.0)
            .map_or(0.0, |(p, dt)| ((px.u - p.u).powi(2) + (px.v - p.v).powi(2)).sqrt() / dt);
        let radius_px = k.fx * target.radius / px.z;
        let score = model.score(visible, edge, speed, radius_px);
        let confidence = (score + model.sigma * gaussian(rng)).clamp(0.0, 1.0);
        let pixel = Pixel {
            u: px.u + noise.pixel_sigma * gaussian(rng),
            v: px.v + noise.pixel_sigma * gaussian(rng),
            z: px.z + noise.depth_sigma * gaussian(rng),
        };
        if confidence < MIN_CONFIDENCE {
            return Detection::Unsure { pixel, confidence };
        }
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
    /// Label seen.
    pub label: Label,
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
        label: Label,
    },
    /// Nothing detected with confidence ≥ 0.5: label unknown, position missing.
    Missing,
}

/// Confidence needed to count a detection (the paper's 0.5).
pub const MIN_CONFIDENCE: f64 = 0.5;
/// The paper's rules: sort detections by world y; none with confidence ≥ 0.5 (among objects not
/// yet dealt with) → missing; an object within `near_ee_radius` (the paper's 20 cm,
/// [`crate::TaskRules::near_ee_radius`]) of the end effector wins (the nearest, if several); else
/// the lowest-y object.
pub fn object_of_interest(detections: &[ObjectDetection], ee: &Vector3<f64>, near_ee_radius: f64) -> ObjectOfInterest {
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
        .filter(|(_, dist)| *dist <= near_ee_radius)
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
