//! The demonstrator's body: the human-arm model standing at the station, a human IK with a
//! natural-posture preference, a trunk that sways, leans and twists, and the keypoints a pose
//! detector reports.
//!
//! The human stands at the cobot's station facing +x (the belt or table), so its hand and the
//! cobot's TCP share one world frame. Like a worker at a line, it side-steps along y (up to
//! 0.5 m either way, at most 0.8 m/s) to keep its right shoulder in line with the hand's target.
//! The trunk moves as a worker's does ([`crate::expert::BodyMotion`], per subject): the pelvis
//! sways a few centimetres and shifts back to balance a lean; the torso leans forward, about the
//! hips, when the target is beyond the comfortable reach from the shoulder, and twists about the
//! vertical towards targets to the side (turning to the bin); lean and twist follow their targets
//! with a lag. The legs stay with the pelvis. The arm's IK is damped least squares on the 7-DoF
//! arm (in the leaned, twisted torso's frame) for the grasp site's position, pulled in its null
//! space towards the subject's relaxed posture, warm-started from the previous solution so the
//! arm moves continuously.

use nalgebra::{Isometry3, Point3, Vector3};
use serde::{Deserialize, Serialize};
use virl_robots::{IkOptions, IkTarget, Orientation, Robot, human};
use virl_scenes::SceneSpec;

use nalgebra::{Translation3, UnitQuaternion};

use crate::expert::{BodyMotion, Subject};
use crate::perception::Occluder;

/// The keypoints, in the order files and detectors use.
pub const KEYPOINTS: [&str; 6] = ["hip", "shoulder", "elbow", "wrist", "index", "thumb"];

/// A closed hand's index-to-thumb distance as a share of the open hand's (fingers round an
/// object).
pub const GRIP_CLOSED_SHARE: f64 = 0.5;

/// World positions of the six keypoints, m.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Keypoints(pub [[f64; 3]; 6]);

/// Where the demonstrator stands (the spec's `station.*`: floor point between the feet, facing +x).
pub fn station(spec: &SceneSpec) -> Isometry3<f64> {
    Isometry3::translation(spec.station().x, spec.station().y, 0.0)
}

/// The demonstrator's arm.
#[derive(Clone, Debug)]
pub struct HumanBody {
    /// The arm model for the subject's height and mass.
    pub robot: Robot,
    /// `world_from_human_base` of the torso (leaned and twisted): the arm's base frame.
    pub world_from_base: Isometry3<f64>,
    /// `world_from_pelvis`: where the hips and legs are (swayed, not leaned).
    pub world_from_pelvis: Isometry3<f64>,
    /// Current joint angles, rad.
    pub q: Vec<f64>,
    options: IkOptions,
    links: [usize; 6],
    /// Whether the hand is closed on an object.
    grip_closed: bool,
    thumb_in_hand: Point3<f64>,
    hip_in_base: Point3<f64>,
    station_y: f64,
    shoulder_offset: f64,
    /// The feet's point on the floor (station, side-stepped), world.
    feet: Vector3<f64>,
    motion: BodyMotion,
    lean: f64,
    twist: f64,
    time: f64,
    phase: f64,
    hip_height: f64,
    arm_length: f64,
    shoulder_height: f64,
}

impl HumanBody {
    /// The body of `subject` at the scene's station, in the subject's preferred posture.
    pub fn new(subject: &Subject, spec: &SceneSpec) -> Result<HumanBody, virl_robots::Error> {
        let robot = human::human_arm(subject.height_m, subject.mass_kg)?;
        let l = |n: &str| robot.link_index(n);
        let links = [
            l("human_base")?,
            l("r_shoulder_flex_link")?,
            l("r_elbow_link")?,
            l("r_wrist_link")?,
            l("fingertip")?,
            l("r_hand")?,
        ];
        let h = subject.height_m;
        let q: Vec<f64> = subject.posture_deg.iter().map(|d| d.to_radians()).collect();
        let options = IkOptions {
            max_iters: 80,
            tol_position: 1e-3,
            rest: Some(q.clone()),
            rest_gain: 0.1,
            ..IkOptions::default()
        };
        let feet = station(spec).translation.vector;
        Ok(HumanBody {
            robot,
            world_from_base: station(spec),
            world_from_pelvis: station(spec),
            q,
            options,
            links,
            // Thumb tip: forward of the palm (thumb forward at the zero pose), half a hand down.
            thumb_in_hand: Point3::new(human::THUMB_FORWARD * h, 0.0, -human::THUMB_DOWN * h),
            // Right hip joint: half the hip width to the right, at hip height.
            hip_in_base: Point3::new(0.0, -human::HIP_HALF_WIDTH * h, human::HIP_HEIGHT * h),
            station_y: spec.station().y,
            shoulder_offset: human::SHOULDER_OFFSET * h,
            feet,
            motion: subject.body.clone(),
            lean: 0.0,
            twist: 0.0,
            time: 0.0,
            phase: 0.0,
            hip_height: human::HIP_HEIGHT * h,
            grip_closed: false,
            arm_length: (human::UPPER_ARM + human::FOREARM + human::HAND * 0.5) * h,
            shoulder_height: human::SHOULDER_HEIGHT * h,
        })
    }

    /// Sets the sway's phase (rad), e.g. from the episode's seed, so episodes differ.
    pub fn with_sway_phase(mut self, phase: f64) -> HumanBody {
        self.phase = phase;
        self
    }

    /// Closes the hand on an object (`true`) or opens it: closed, the index and thumb tips are
    /// half as far apart ([`GRIP_CLOSED_SHARE`]), about their unchanged midpoint.
    pub fn set_grip(&mut self, closed: bool) {
        self.grip_closed = closed;
    }

    /// The current forward lean and waist twist, rad.
    pub fn trunk(&self) -> (f64, f64) {
        (self.lean, self.twist)
    }

    /// Moves the pelvis and the trunk for one step towards a hand target (see the module docs).
    fn move_trunk(&mut self, hand_world: &Vector3<f64>, dt: f64) {
        let m = &self.motion;
        self.time += dt;
        // Where the shoulder would be, upright and facing +x.
        let shoulder = self.feet + Vector3::new(0.0, -self.shoulder_offset, self.shoulder_height);
        let beyond = ((hand_world - shoulder).norm() - m.comfortable_reach * self.arm_length).max(0.0);
        let lean_goal = (m.lean_deg_per_m * beyond).min(m.max_lean_deg).to_radians();
        let hips = self.feet + Vector3::new(0.0, 0.0, self.hip_height);
        let to = hand_world - hips;
        let azimuth = to.y.atan2(to.x.max(0.05));
        let twist_goal = (m.twist_gain * azimuth).clamp(-m.max_twist_deg.to_radians(), m.max_twist_deg.to_radians());
        let k = (dt / m.trunk_time_constant_s.max(dt)).min(1.0);
        self.lean += (lean_goal - self.lean) * k;
        self.twist += (twist_goal - self.twist) * k;
        let w = 2.0 * std::f64::consts::PI * self.time / m.sway_period_s + self.phase;
        // Side to side, a third of it front to back, and a quarter of it up and down (the weight
        // passes over each leg twice per period).
        let sway = Vector3::new(m.sway_m / 3.0 * (2.0 * w).sin(), m.sway_m * w.sin(), m.sway_m / 4.0 * (2.0 * w).cos());
        // Balancing a lean: the hips go back, and a little down as the knees bend.
        let lean_deg = self.lean.to_degrees();
        let back = Vector3::new(-m.pelvis_back_per_deg * lean_deg, 0.0, -0.5 * m.pelvis_back_per_deg * lean_deg);
        let pelvis = self.feet + sway + back;
        // The pelvis turns with a third of the waist's twist; the torso leans and twists about the hips.
        self.world_from_pelvis = Isometry3::from_parts(
            Translation3::from(pelvis),
            UnitQuaternion::from_euler_angles(0.0, 0.0, self.twist / 3.0),
        );
        let about_hips = Isometry3::translation(0.0, 0.0, self.hip_height);
        let turn = UnitQuaternion::from_euler_angles(0.0, self.lean, 0.0);
        let twist = UnitQuaternion::from_euler_angles(0.0, 0.0, self.twist);
        // Rotate about the hip point, not the floor: pelvis · R · (base from hips).
        self.world_from_base = Isometry3::from_parts(Translation3::from(pelvis), UnitQuaternion::identity())
            * about_hips
            * Isometry3::from_parts(Translation3::identity(), twist * turn)
            * about_hips.inverse();
    }

    /// Moves the hand (grasp site) towards `hand_world` for one 100 ms step (side-stepping as
    /// needed); returns the remaining error, m.
    pub fn reach(&mut self, hand_world: &Vector3<f64>) -> f64 {
        let want_y = (hand_world.y + self.shoulder_offset).clamp(self.station_y - 0.5, self.station_y + 0.5);
        let y = &mut self.feet.y;
        *y += (want_y - *y).clamp(-0.08, 0.08);
        self.move_trunk(hand_world, 0.1);
        let target = IkTarget {
            link: self.robot.ee_link(),
            point_in_link: Point3::origin(),
            position: (self.world_from_base.inverse() * Point3::from(*hand_world)).coords,
            orientation: Orientation::Free,
        };
        // Warm start first (continuity); if that is stuck in a poor posture, restart from the
        // relaxed posture and from the arm hanging, and keep the best.
        let mut best: Option<(f64, Vec<f64>)> = None;
        let rest = self.options.rest.clone().unwrap_or_else(|| vec![0.0; self.q.len()]);
        let starts = [self.q.clone(), rest, vec![0.0; self.q.len()]];
        for (k, start) in starts.iter().enumerate() {
            if let Ok(sol) = self.robot.solve_ik(&target, start, &self.options)
                && best.as_ref().is_none_or(|(e, _)| sol.position_error < *e - 1e-4)
            {
                best = Some((sol.position_error, sol.q));
            }
            if k == 0 && best.as_ref().is_some_and(|(e, _)| *e < 5e-3) {
                break;
            }
        }
        match best {
            Some((err, q)) => {
                self.q = q;
                err
            }
            None => f64::INFINITY,
        }
    }

    /// The keypoints at the current posture, world.
    pub fn keypoints(&self) -> Keypoints {
        let poses = self.robot.link_poses_unchecked(&self.q);
        let w = |p: Point3<f64>| {
            let v = (self.world_from_base * p).coords;
            [v.x, v.y, v.z]
        };
        let at = |link: usize| w(Point3::from(poses[link].translation.vector));
        let hip = (self.world_from_pelvis * self.hip_in_base).coords;
        let (mut index, mut thumb) = (at(self.links[4]), w(poses[self.links[5]] * self.thumb_in_hand));
        if self.grip_closed {
            for j in 0..3 {
                let (m, d) = ((index[j] + thumb[j]) / 2.0, (index[j] - thumb[j]) / 2.0);
                (index[j], thumb[j]) = (m + d * GRIP_CLOSED_SHARE, m - d * GRIP_CLOSED_SHARE);
            }
        }
        Keypoints([[hip.x, hip.y, hip.z], at(self.links[1]), at(self.links[2]), at(self.links[3]), index, thumb])
    }

    /// The body's collision shapes (torso, legs, head, arms) as camera occluders, tagged with
    /// their link index.
    pub fn occluders(&self) -> Vec<Occluder> {
        let poses = self.link_poses();
        let mut out = Vec::new();
        let root = self.robot.root_link();
        for (l, link) in self.robot.links().iter().enumerate() {
            for c in &link.collisions {
                // The legs stay with the pelvis; the rest of the body leans with the torso.
                let legs = l == root && c.origin.translation.z < self.hip_height;
                let pose = if legs { self.world_from_pelvis * c.origin } else { poses[l] * c.origin };
                out.push(Occluder { tag: l, geometry: c.geometry.clone(), pose });
            }
        }
        out
    }

    /// The links keypoint `k` lies in (they do not hide it): the joint's neighbours.
    pub fn own_links(&self, k: usize) -> Vec<usize> {
        let l = |n: &str| self.robot.link_index(n).unwrap_or(usize::MAX);
        match k {
            0 => vec![l("human_base")],
            1 => vec![l("human_base"), l("r_upper_arm")],
            2 => vec![l("r_upper_arm"), l("r_forearm")],
            3 => vec![l("r_forearm"), l("r_hand")],
            _ => vec![l("r_hand")],
        }
    }

    /// World pose of every link (for drawing and for the body's colliders).
    pub fn link_poses(&self) -> Vec<Isometry3<f64>> {
        self.robot.link_poses_unchecked(&self.q).into_iter().map(|p| self.world_from_base * p).collect()
    }
}
