//! The simulated human expert: does the tasks the way the paper's demonstrators do, with
//! minimum-jerk reaches, in hand mode (its hand is the task's end effector).
//!
//! Onions: watch the belt; take the most downstream onion (the object of interest); if its
//! blemish is visible, pick it and drop it in the bin; otherwise pick it, bring it in front of
//! the eyes and let it be turned (the task's inspection rule), then bin it if blemished or put it
//! in the good tray; next onion. Bottles: take the next bottle from the robot's side, lift it,
//! carry it over the container of its colour so that the mouth comes over the container when
//! tilted, let it pour (the task's tilt rule), drop the empty bottle in the bin; next bottle.
//!
//! Reaches follow the minimum-jerk profile `s(τ) = 10τ³ − 15τ⁴ + 6τ⁵` (Flash & Hogan), straight in
//! Cartesian space; moving onions are intercepted where they will be at the end of the reach.
//! Each step's action is the displacement to the next point of the current reach, so the hand
//! closes small errors. Subjects differ in body height (for the human IK and keypoints),
//! preferred posture, movement time and hesitation before each reach.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use virl_scenes::{Region, SceneKind};

use crate::label::Label;
use crate::task::{Routine, TaskEnv};

/// A demonstrator's parameters.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Subject {
    /// Name.
    pub name: &'static str,
    /// Body height, m.
    pub height_m: f64,
    /// Body mass, kg.
    pub mass_kg: f64,
    /// Movement time of a 0.5 m reach, s (scaled by √(D / 0.5) for other distances).
    pub reach_time_s: f64,
    /// Pause before each reach, s.
    pub hesitation_s: f64,
    /// Preferred arm posture (the human IK's rest pose), degrees: shoulder flexion, abduction,
    /// rotation, elbow flexion, pronation, wrist flexion, wrist deviation.
    pub posture_deg: [f64; 7],
    /// How the body moves besides the arm (weight shift, sway, lean, twist).
    pub body: BodyMotion,
}

/// A demonstrator's trunk: the pelvis shifts weight and sways, the waist leans towards far
/// reaches and twists towards targets to the side. Angles in degrees, lengths in metres.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BodyMotion {
    /// Amplitude of the pelvis sway (side to side; a third of it front to back, a quarter up and
    /// down), m.
    pub sway_m: f64,
    /// Period of the sway, s.
    pub sway_period_s: f64,
    /// A reach farther than this share of the arm's length from the shoulder leans the torso.
    pub comfortable_reach: f64,
    /// Forward lean per metre of reach beyond the comfortable range, degrees per m.
    pub lean_deg_per_m: f64,
    /// Largest forward lean, degrees.
    pub max_lean_deg: f64,
    /// Share of the target's direction (azimuth from the hips) the waist turns towards.
    pub twist_gain: f64,
    /// Largest waist twist, degrees.
    pub max_twist_deg: f64,
    /// How far the pelvis moves back per degree of lean (balance), m; it drops half as much.
    pub pelvis_back_per_deg: f64,
    /// Time constant of lean and twist, s.
    pub trunk_time_constant_s: f64,
}

/// The two subjects (as the paper's two humans): a taller, quicker one and a shorter, slower one.
pub fn subjects() -> [Subject; 2] {
    [
        Subject {
            name: "subject_1",
            height_m: 1.78,
            mass_kg: 78.0,
            reach_time_s: 0.8,
            hesitation_s: 0.1,
            posture_deg: [25.0, 10.0, 0.0, 70.0, 0.0, 0.0, 0.0],
            body: BodyMotion {
                sway_m: 0.015,
                sway_period_s: 3.4,
                comfortable_reach: 0.75,
                lean_deg_per_m: 90.0,
                max_lean_deg: 22.0,
                twist_gain: 0.35,
                max_twist_deg: 30.0,
                pelvis_back_per_deg: 0.002,
                trunk_time_constant_s: 0.35,
            },
        },
        // Elbow held out and more bent, wrist slightly flexed.
        Subject {
            name: "subject_2",
            height_m: 1.62,
            mass_kg: 60.0,
            reach_time_s: 1.05,
            hesitation_s: 0.3,
            posture_deg: [30.0, 25.0, 10.0, 90.0, 10.0, 10.0, 0.0],
            // Shorter: leans sooner and more; sways more, turns the trunk more.
            body: BodyMotion {
                sway_m: 0.025,
                sway_period_s: 2.7,
                comfortable_reach: 0.7,
                lean_deg_per_m: 110.0,
                max_lean_deg: 28.0,
                twist_gain: 0.45,
                max_twist_deg: 35.0,
                pelvis_back_per_deg: 0.0025,
                trunk_time_constant_s: 0.45,
            },
        },
    ]
}

/// What the expert is doing, recorded as the phase label of each step.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ExpertPhase {
    /// Nothing to do (waiting for an onion, or done).
    Idle,
    /// Pausing before a reach.
    Hesitate,
    /// Reaching to the pre-grasp point.
    Reach,
    /// Closing in on the object.
    Grasp,
    /// Lifting it.
    Lift,
    /// Carrying an onion to the eyes.
    ToInspection,
    /// Turning it in front of the eyes.
    Inspect,
    /// Carrying an object to the bin.
    ToBin,
    /// Carrying an onion to the good tray.
    ToGoodZone,
    /// Carrying a bottle over its container.
    ToContainer,
    /// Pouring.
    Pour,
    /// Moving away after a release.
    Retreat,
}

#[derive(Clone, Copy, Debug)]
struct Reach {
    from: Vector3<f64>,
    to: Vector3<f64>,
    duration: f64,
    t: f64,
}

impl Reach {
    fn position(&self, t: f64) -> Vector3<f64> {
        let tau = (t / self.duration).clamp(0.0, 1.0);
        let s = tau * tau * tau * (10.0 - 15.0 * tau + 6.0 * tau * tau);
        self.from + (self.to - self.from) * s
    }
    fn done(&self) -> bool {
        self.t >= self.duration - 1e-9
    }
}

/// The expert policy.
pub struct HumanExpert {
    /// The subject.
    pub subject: Subject,
    phase: ExpertPhase,
    reach: Option<Reach>,
    hesitate_left: f64,
    target: Option<usize>,
    /// The environment's control period, s (set from it at every action).
    dt: f64,
}

impl HumanExpert {
    /// An expert with a subject's parameters.
    pub fn new(subject: Subject) -> HumanExpert {
        HumanExpert {
            subject,
            phase: ExpertPhase::Idle,
            reach: None,
            hesitate_left: 0.0,
            target: None,
            dt: crate::task::CONTROL_PERIOD,
        }
    }

    /// The current phase.
    pub fn phase(&self) -> ExpertPhase {
        self.phase
    }

    /// Where the current reach ends (world, m): the sub-task's goal (above the object, the grasp,
    /// the lift, the inspection point, the bin, the tray, the container); `None` between reaches.
    pub fn goal(&self) -> Option<Vector3<f64>> {
        self.reach.as_ref().map(|r| r.to)
    }

    fn duration(&self, from: &Vector3<f64>, to: &Vector3<f64>, max_step: f64) -> f64 {
        let d = (to - from).norm();
        let human = self.subject.reach_time_s * (d / 0.5).sqrt().max(0.5);
        // The minimum-jerk peak speed is 1.875·D/T per axis; keep it inside the action bound.
        let axis = (to - from).amax();
        let bound = 1.875 * axis / (0.95 * max_step / self.dt);
        human.max(bound).max(self.dt)
    }

    fn start(&mut self, phase: ExpertPhase, from: Vector3<f64>, to: Vector3<f64>, max_step: f64) {
        self.phase = phase;
        self.reach = Some(Reach { from, to, duration: self.duration(&from, &to, max_step), t: 0.0 });
    }

    /// The next action (Δxyz for one step) and the phase label, given the environment's state.
    pub fn act(&mut self, env: &TaskEnv) -> ([f64; 3], ExpertPhase) {
        let scene = env.scene().expect("reset before acting");
        let max_step = env.config().max_step;
        self.dt = env.config().control_period;
        let tcp = scene.tcp_pose().translation.vector;
        // The task's own routines (inspection, pouring) move the hand: wait, then plan afresh.
        match env.routine() {
            Routine::Inspecting(_) => {
                self.reach = None;
                return ([0.0; 3], ExpertPhase::Inspect);
            }
            Routine::Tilting(_) | Routine::Pouring(_) | Routine::Untilting(_) => {
                self.reach = None;
                self.phase = ExpertPhase::Pour;
                return ([0.0; 3], ExpertPhase::Pour);
            }
            Routine::Free => {}
        }
        let held = scene.held();
        // Decide what to do when no reach is running, or the running one is obsolete (the grasp
        // closed, or the object was released).
        let obsolete = matches!(
            (self.phase, held),
            (ExpertPhase::Reach | ExpertPhase::Grasp, Some(_))
                | (ExpertPhase::ToBin | ExpertPhase::ToGoodZone | ExpertPhase::ToInspection, None)
        );
        let finished = obsolete || self.reach.is_none_or(|r| r.done());
        if finished {
            if self.hesitate_left > 0.0 {
                self.hesitate_left -= self.dt;
                return ([0.0; 3], ExpertPhase::Hesitate);
            }
            self.plan_next(env, tcp, held, max_step);
        }
        // Moving onions: keep re-aiming the grasp at where the onion will be.
        if let (Some(i), None, Some(r)) = (self.target, held, self.reach.as_mut())
            && matches!(self.phase, ExpertPhase::Reach | ExpertPhase::Grasp)
            && scene.conveyor_speed() > 0.0
        {
            let left = (r.duration - r.t).max(0.0);
            let o = scene.object_pose(i).translation.vector + Vector3::new(0.0, -scene.conveyor_speed() * left, 0.0);
            let above = if self.phase == ExpertPhase::Reach { 0.08 } else { 0.0 };
            r.to = o + Vector3::new(0.0, 0.0, above);
        }
        let Some(r) = self.reach.as_mut() else { return ([0.0; 3], self.phase) };
        r.t = (r.t + self.dt).min(r.duration);
        let next = r.position(r.t);
        let a = next - tcp;
        let clip = |v: f64| v.clamp(-max_step, max_step);
        ([clip(a.x), clip(a.y), clip(a.z)], self.phase)
    }

    /// Where the hand waits before closing on a bottle at `o`: in front of it, on the robot's side.
    fn standoff(o: &Vector3<f64>) -> Vector3<f64> {
        o - Vector3::new(0.12, 0.0, 0.0)
    }

    fn plan_next(&mut self, env: &TaskEnv, tcp: Vector3<f64>, held: Option<usize>, max_step: f64) {
        let scene = env.scene().expect("reset");
        let kind = scene.kind;
        let previous = self.phase;
        // A reach that ended short of its goal (an arm lagging behind the hand's pace) is
        // done again from where the hand is, not taken as arrived.
        let arrived = self.reach.as_ref().is_none_or(|r| (tcp - r.to).norm() <= 0.03);
        self.reach = None;
        match held {
            None => {
                // After a release, lift away first.
                if matches!(previous, ExpertPhase::ToBin | ExpertPhase::ToGoodZone) {
                    self.start(ExpertPhase::Retreat, tcp, tcp + Vector3::new(0.0, 0.0, 0.12), max_step);
                    self.hesitate_left = self.subject.hesitation_s;
                    return;
                }
                let Some(i) = env.object_of_interest() else {
                    self.phase = ExpertPhase::Idle;
                    return;
                };
                // Onions are taken once they are on the belt within reach.
                let o = scene.object_pose(i).translation.vector;
                if kind == SceneKind::Onion && (scene.region_of(i) != Region::Belt || o.y > 0.45) {
                    self.phase = ExpertPhase::Idle;
                    return;
                }
                self.target = Some(i);
                match (previous, kind) {
                    (ExpertPhase::Reach, SceneKind::Onion) if arrived => {
                        self.start(ExpertPhase::Grasp, tcp, o, max_step)
                    }
                    (ExpertPhase::Reach, SceneKind::Pour) if arrived && (tcp - Self::standoff(&o)).norm() <= 0.03 => {
                        self.start(ExpertPhase::Grasp, tcp, o, max_step)
                    }
                    (ExpertPhase::Grasp, _) => {
                        // Missed (the object moved): try again from above.
                        self.start(ExpertPhase::Reach, tcp, o + Vector3::new(0.0, 0.0, 0.08), max_step)
                    }
                    (_, SceneKind::Onion) => {
                        self.start(ExpertPhase::Reach, tcp, o + Vector3::new(0.0, 0.0, 0.08), max_step)
                    }
                    // Bottles: come in from the robot's side, at the bottle's height; from
                    // farther away, over the table's containers and bottles first, then down.
                    (_, SceneKind::Pour) => {
                        let low = Self::standoff(&o);
                        let high = Vector3::new(low.x, low.y, low.z.max(scene.spec.work_height() + 0.3));
                        let to = if (tcp.xy() - low.xy()).norm() <= 0.03 { low } else { high };
                        self.start(ExpertPhase::Reach, tcp, to, max_step)
                    }
                }
            }
            Some(h) => {
                let label = env.visible_label(h);
                let lift_z = scene.spec.work_height()
                    + match kind {
                        SceneKind::Onion => 0.2,
                        SceneKind::Pour => 0.45,
                    };
                if matches!(previous, ExpertPhase::Grasp | ExpertPhase::Reach) {
                    self.start(ExpertPhase::Lift, tcp, Vector3::new(tcp.x, tcp.y, lift_z), max_step);
                    return;
                }
                match kind {
                    SceneKind::Onion => {
                        let bin = *scene.region_box(Region::Bin).expect("bin");
                        let good = *scene.region_box(Region::GoodZone).expect("good zone");
                        match label {
                            Label::Blemished => {
                                // Over the tray high enough to clear its walls and its release
                                // zone, then down into the bin once above it.
                                let c = bin.center();
                                let rules = &env.config().rules;
                                let travel_z = (good.min.z + rules.tray_release_height)
                                    .max(bin.max.z + rules.bin_release_height)
                                    + 0.06;
                                let above_bin = tcp.x >= bin.min.x
                                    && tcp.x <= bin.max.x
                                    && tcp.y >= bin.min.y
                                    && tcp.y <= bin.max.y;
                                let z = if above_bin { bin.max.z + 0.2 } else { travel_z };
                                self.start(ExpertPhase::ToBin, tcp, Vector3::new(c.x, c.y, z), max_step);
                            }
                            Label::Unblemished => {
                                // A free spot in the tray: the quadrant farthest from the onions there.
                                let spots = [(-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0), (1.0, 1.0)]
                                    .map(|(dx, dy)| good.center() + Vector3::new(dx * 0.045, dy * 0.045, 0.0));
                                let lying: Vec<Vector3<f64>> = (0..scene.objects().len())
                                    .filter(|&k| k != h && scene.region_of(k) == Region::GoodZone)
                                    .map(|k| scene.object_pose(k).translation.vector)
                                    .collect();
                                let clearance = |p: &Vector3<f64>| {
                                    lying.iter().map(|q| (q.xy() - p.xy()).norm()).fold(f64::INFINITY, f64::min)
                                };
                                let c = *spots
                                    .iter()
                                    .max_by(|a, b| clearance(a).total_cmp(&clearance(b)))
                                    .expect("four spots");
                                let above = Vector3::new(c.x, c.y, good.min.z + 0.18);
                                let into = Vector3::new(c.x, c.y, good.min.z + 0.07);
                                let to = if previous == ExpertPhase::ToGoodZone || (tcp - above).norm() < 0.02 {
                                    into
                                } else {
                                    above
                                };
                                self.start(ExpertPhase::ToGoodZone, tcp, to, max_step);
                            }
                            _ => {
                                let eyes = env.inspection_point().expect("the onion line has an inspection point");
                                self.start(ExpertPhase::ToInspection, tcp, eyes, max_step)
                            }
                        }
                    }
                    SceneKind::Pour => {
                        let fill = env.fill_of(h);
                        if fill > env.config().rules.empty_fill {
                            let region = Label::of(&scene.objects()[h].kind).destination().unwrap_or(Region::Bin);
                            let b = *scene.region_box(region).expect("container");
                            let c = b.center();
                            // The tilt swings the mouth 9 cm towards −y: hold the bottle 9 cm to +y.
                            let pour = Vector3::new(c.x, c.y + 0.085, b.max.z + 0.1);
                            self.start(ExpertPhase::ToContainer, tcp, pour, max_step);
                        } else {
                            let bin = *scene.region_box(Region::Bin).expect("bin");
                            let c = bin.center();
                            let above = Vector3::new(c.x, c.y, bin.max.z + 0.2);
                            // From the far container the hand comes round in front of the body
                            // (between the containers, high over the bottles), not past the chest.
                            let [blue, black] = [Region::BlueContainer, Region::BlackContainer]
                                .map(|r| scene.region_box(r).expect("the pour scene has both containers").center());
                            let front = Vector3::new((blue.x + black.x) / 2.0, (blue.y + black.y) / 2.0, lift_z);
                            let far_side =
                                (tcp.y - front.y) * (front.y - c.y) > 0.0 && (tcp.xy() - front.xy()).norm() > 0.05;
                            let to = if far_side { front } else { above };
                            self.start(ExpertPhase::ToBin, tcp, to, max_step);
                        }
                    }
                }
            }
        }
    }
}
