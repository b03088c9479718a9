//! Recording demonstrations: the expert does the task in hand mode while its body is tracked
//! and the camera detects keypoints and objects.

use nalgebra::Vector3;
use rand::SeedableRng;
use rand::rngs::StdRng;
use virl_scenes::{EffectorMode, SceneSpec};

use super::{
    DemoError, Demonstration, DetectionRecord, FORMAT, ObjectRecord, StepRecord, Tracker, VERSION, arr, perceived,
};
use crate::expert::{ExpertPhase, HumanExpert, Subject};
use crate::human::{HumanBody, KEYPOINTS};
use crate::perception::{Camera, Detection, Intrinsics, NoiseModel, ObjectDetection, Pixel, Target};
use crate::{Env, TaskConfig, TaskEnv};

/// Generates one demonstration: the expert does the task in hand mode while the camera watches.
pub fn record_episode(
    spec: &SceneSpec,
    subject: &Subject,
    seed: u64,
    noise: &NoiseModel,
    horizon: usize,
) -> Result<Demonstration, DemoError> {
    record_episode_with(spec, subject, seed, noise, horizon, |_| {})
}

/// What [`record_episode_with`] shows its callback at every step, before the step is taken.
pub struct StepView<'a> {
    /// Step index.
    pub index: usize,
    /// The environment (scene, state).
    pub env: &'a TaskEnv,
    /// The demonstrator's body.
    pub body: &'a HumanBody,
    /// The camera.
    pub camera: &'a Camera,
}

/// What the camera perceived of one frame (the step's fields before the step is taken).
pub struct Frame {
    /// The body's true keypoints.
    pub keypoints_true: [[f64; 3]; 6],
    /// Detector output per keypoint.
    pub keypoints_detected: [DetectionRecord; 6],
    /// Deprojected keypoints (null when missed).
    pub keypoints_3d: [Option<[f64; 3]>; 6],
    /// Objects.
    pub objects: Vec<ObjectRecord>,
    /// The perceived state.
    pub s: super::PerceivedState,
}

impl Frame {
    /// The step record of this frame: the step's time, the actor's phase (if it has one), the
    /// state it acted in and its action; the perceived action is set by
    /// [`Observer::demonstration`].
    pub fn into_step(self, t: f64, phase: Option<ExpertPhase>, s_star: Vec<f64>, a_star: [f64; 3]) -> StepRecord {
        StepRecord {
            t,
            phase,
            keypoints_true: Some(self.keypoints_true),
            keypoints_detected: self.keypoints_detected,
            keypoints_3d: self.keypoints_3d,
            objects: self.objects,
            s: self.s,
            a: None,
            s_star: Some(s_star),
            a_star: Some(a_star),
            filled: None,
        }
    }
}

/// A demonstrator's body following the end effector of a hand-mode environment, watched by the
/// scene's camera: the frames a demonstration is recorded from, whoever moves the hand (the
/// simulated expert, or a learner acting in hand mode, seen the same way).
pub struct Observer {
    body: HumanBody,
    camera: Camera,
    noise: NoiseModel,
    rng: StdRng,
    tracker: Tracker,
    near_ee: f64,
    dt: f64,
    // Each target's image position in the previous frame (for the motion blur).
    previous_kp: [Option<Pixel>; 6],
    previous_obj: Vec<Option<Pixel>>,
}

impl Observer {
    /// An observer of the episode `env` was just reset to with `seed` (the body's sway phase and
    /// the detector's noise follow from it).
    pub fn new(env: &TaskEnv, subject: &Subject, seed: u64, noise: &NoiseModel) -> Result<Observer, DemoError> {
        let scene = env.scene().ok_or_else(|| crate::EnvError::BadConfig("the environment is not reset".into()))?;
        // The sway's phase differs from episode to episode.
        let phase = (seed % 1000) as f64 * 0.0063;
        let body = HumanBody::new(subject, &scene.spec).map_err(crate::EnvError::from)?.with_sway_phase(phase);
        let camera = Camera { intrinsics: Intrinsics::l515(), pose: scene.camera_pose() };
        Ok(Observer {
            body,
            camera,
            noise: *noise,
            rng: StdRng::seed_from_u64(seed ^ 0x9e37_79b9_7f4a_7c15),
            tracker: Tracker::default(),
            near_ee: env.config().rules.near_ee_radius,
            dt: env.config().control_period,
            previous_kp: [None; 6],
            previous_obj: vec![None; scene.objects().len()],
        })
    }

    /// The body put at the environment's end effector and the camera's detections of it and
    /// of the objects.
    pub fn observe(&mut self, env: &TaskEnv) -> Frame {
        let scene = env.scene().expect("an observer is made after a reset");
        let (body, camera, noise, dt) = (&mut self.body, &self.camera, &self.noise, self.dt);
        let tcp = scene.tcp_pose().translation.vector;
        body.reach(&tcp);
        body.set_grip(scene.held().is_some());
        let kp = body.keypoints();
        let occluders = body.occluders();
        let mut detections: Vec<Detection> = Vec::with_capacity(6);
        for (k, p) in kp.0.iter().enumerate() {
            let p = Vector3::from(*p);
            let skip = body.own_links(k);
            let target = Target {
                own_object: None,
                skip: &skip,
                radius: noise.confidence.keypoint_radius,
                previous: self.previous_kp[k].map(|px| (px, dt)),
            };
            detections.push(camera.detect_with(Some(scene), &occluders, &target, &p, noise, &mut self.rng));
            self.previous_kp[k] = camera.project(&p);
        }
        let kp3: Vec<Option<[f64; 3]>> = detections
            .iter()
            .map(|d| match d {
                Detection::Seen { pixel, .. } => Some(arr(&camera.deproject(pixel))),
                Detection::Missed(_) | Detection::Unsure { .. } => None,
            })
            .collect();
        let mut objects = Vec::new();
        let mut dets = Vec::new();
        let mut weak = Vec::new();
        for (i, previous) in self.previous_obj.iter_mut().enumerate() {
            let p = scene.object_pose(i).translation.vector;
            let half = scene.objects()[i].half_extents;
            let target = Target {
                own_object: Some(i),
                skip: &[],
                radius: half[0].min(half[2]),
                previous: previous.map(|px| (px, dt)),
            };
            let d = camera.detect_with(Some(scene), &occluders, &target, &p, noise, &mut self.rng);
            *previous = camera.project(&p);
            let label = env.visible_label(i);
            let position = match &d {
                Detection::Seen { pixel, .. } => Some(arr(&camera.deproject(pixel))),
                Detection::Missed(_) | Detection::Unsure { .. } => None,
            };
            let dealt = matches!(scene.region_of(i), virl_scenes::Region::Bin | virl_scenes::Region::GoodZone);
            if let Detection::Unsure { pixel, confidence } = &d {
                weak.push(ObjectDetection {
                    object: i,
                    position: camera.deproject(pixel),
                    confidence: *confidence,
                    label,
                    dealt_with: dealt,
                });
            }
            if let (Detection::Seen { confidence, .. }, Some(pos)) = (&d, position) {
                dets.push(ObjectDetection {
                    object: i,
                    position: Vector3::from(pos),
                    confidence: *confidence,
                    label,
                    dealt_with: dealt,
                });
            }
            objects.push(ObjectRecord {
                name: scene.objects()[i].name.clone(),
                true_position: Some(arr(&p)),
                detection: d.into(),
                position,
                label: label.into(),
            });
        }
        let s = perceived(&kp3, &dets, &weak, self.near_ee, &mut self.tracker);
        Frame {
            keypoints_true: kp.0,
            keypoints_detected: detections
                .into_iter()
                .map(DetectionRecord::from)
                .collect::<Vec<_>>()
                .try_into()
                .expect("six keypoints"),
            keypoints_3d: kp3.try_into().expect("six keypoints"),
            objects,
            s,
        }
    }

    /// The demonstrator's body.
    pub fn body(&self) -> &HumanBody {
        &self.body
    }

    /// The camera.
    pub fn camera(&self) -> &Camera {
        &self.camera
    }

    /// A demonstration of the recorded `steps` (their perceived actions set from the perceived
    /// end effector), with the episode's settings from `env`.
    pub fn demonstration(
        &self,
        env: &TaskEnv,
        subject: &Subject,
        seed: u64,
        episode_seed: u64,
        success: Option<bool>,
        mut steps: Vec<StepRecord>,
    ) -> Demonstration {
        // Perceived actions: the change of the perceived end effector to the next step.
        for k in 0..steps.len().saturating_sub(1) {
            if let (Some(a), Some(b)) = (steps[k].s.ee, steps[k + 1].s.ee) {
                steps[k].a = Some([b[0] - a[0], b[1] - a[1], b[2] - a[2]]);
            }
        }
        let scene = env.scene().expect("reset");
        let q = self.camera.pose.rotation.coords;
        let t = self.camera.pose.translation.vector;
        Demonstration {
            format: FORMAT.into(),
            version: VERSION,
            task: scene.spec.kind.name().into(),
            source: "simulated".into(),
            subject: subject.name.into(),
            subject_height_m: Some(subject.height_m),
            seed,
            episode_seed,
            spec: scene.spec.values().clone(),
            intrinsics: self.camera.intrinsics,
            camera_translation: [t.x, t.y, t.z],
            camera_rotation_xyzw: [q.x, q.y, q.z, q.w],
            noise: self.noise,
            keypoint_names: KEYPOINTS.iter().map(|s| s.to_string()).collect(),
            success,
            hash: String::new(),
            steps,
        }
    }
}

/// [`record_episode`], calling `on_step` at every step (e.g. to render depth images).
pub fn record_episode_with(
    spec: &SceneSpec,
    subject: &Subject,
    seed: u64,
    noise: &NoiseModel,
    horizon: usize,
    mut on_step: impl FnMut(&StepView),
) -> Result<Demonstration, DemoError> {
    let config = TaskConfig { horizon, early_termination: true, ..TaskConfig::default() };
    let mut env = TaskEnv::new(spec.clone(), EffectorMode::Hand, config)?;
    let (mut obs, info) = env.reset(Some(seed))?;
    let mut expert = HumanExpert::new(subject.clone());
    let mut observer = Observer::new(&env, subject, seed, noise)?;
    let mut steps: Vec<StepRecord> = Vec::new();
    let mut success = false;
    for _ in 0..horizon {
        let frame = observer.observe(&env);
        on_step(&StepView { index: steps.len(), env: &env, body: &observer.body, camera: &observer.camera });
        let (a_star, phase) = expert.act(&env);
        let s_star = obs.clone();
        let step = env.step(&a_star)?;
        obs = step.obs.clone();
        steps.push(frame.into_step(env.scene().expect("reset").time(), Some(phase), s_star, a_star));
        if step.terminated || step.truncated {
            success = step.info.success;
            break;
        }
    }
    Ok(observer.demonstration(&env, subject, seed, info.episode_seed, Some(success), steps).seal())
}
