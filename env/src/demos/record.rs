//! Recording demonstrations: the expert does the task in hand mode while its body is tracked
//! and the camera detects keypoints and objects.

use nalgebra::Vector3;
use rand::SeedableRng;
use rand::rngs::StdRng;
use virl_scenes::{EffectorMode, SceneSpec};

use super::{
    DemoError, Demonstration, DetectionRecord, FORMAT, ObjectRecord, StepRecord, Tracker, VERSION, arr, perceived,
};
use crate::expert::{HumanExpert, Subject};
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

/// [`record_episode`], calling `on_step` at every step (e.g. to render depth images).
pub fn record_episode_with(
    spec: &SceneSpec,
    subject: &Subject,
    seed: u64,
    noise: &NoiseModel,
    horizon: usize,
    mut on_step: impl FnMut(&StepView),
) -> Result<Demonstration, DemoError> {
    let kind = spec.kind;
    let config = TaskConfig { horizon, early_termination: true, ..TaskConfig::default() };
    let near_ee = config.rules.near_ee_radius;
    let dt = config.control_period;
    let mut env = TaskEnv::new(spec.clone(), EffectorMode::Hand, config)?;
    let (mut obs, info) = env.reset(Some(seed))?;
    let mut expert = HumanExpert::new(subject.clone());
    // The sway's phase differs from episode to episode.
    let phase = (seed % 1000) as f64 * 0.0063;
    let mut body = HumanBody::new(subject, spec).map_err(crate::EnvError::from)?.with_sway_phase(phase);
    let scene = env.scene().expect("reset");
    let camera = Camera { intrinsics: Intrinsics::l515(), pose: scene.camera_pose() };
    let mut rng = StdRng::seed_from_u64(seed ^ 0x9e37_79b9_7f4a_7c15);
    let mut steps: Vec<StepRecord> = Vec::new();
    let mut tracker = Tracker::default();
    let mut success = false;
    // Each target's image position in the previous frame (for the motion blur).
    let mut previous_kp: [Option<Pixel>; 6] = [None; 6];
    let mut previous_obj: Vec<Option<Pixel>> = vec![None; env.scene().expect("reset").objects().len()];
    for _ in 0..horizon {
        let scene = env.scene().expect("reset");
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
                previous: previous_kp[k].map(|px| (px, dt)),
            };
            detections.push(camera.detect_with(Some(scene), &occluders, &target, &p, noise, &mut rng));
            previous_kp[k] = camera.project(&p);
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
        for (i, previous) in previous_obj.iter_mut().enumerate() {
            let p = scene.object_pose(i).translation.vector;
            let half = scene.objects()[i].half_extents;
            let target = Target {
                own_object: Some(i),
                skip: &[],
                radius: half[0].min(half[2]),
                previous: previous.map(|px| (px, dt)),
            };
            let d = camera.detect_with(Some(scene), &occluders, &target, &p, noise, &mut rng);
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
        let perceived_state = perceived(&kp3, &dets, &weak, near_ee, &mut tracker);
        on_step(&StepView { index: steps.len(), env: &env, body: &body, camera: &camera });
        let (a_star, phase) = expert.act(&env);
        let s_star = obs.clone();
        let step = env.step(&a_star)?;
        obs = step.obs.clone();
        steps.push(StepRecord {
            t: env.scene().expect("reset").time(),
            phase: Some(phase),
            keypoints_true: Some(kp.0),
            keypoints_detected: detections
                .into_iter()
                .map(DetectionRecord::from)
                .collect::<Vec<_>>()
                .try_into()
                .expect("six keypoints"),
            keypoints_3d: kp3.try_into().expect("six keypoints"),
            objects,
            s: perceived_state,
            a: None,
            s_star: Some(s_star),
            a_star: Some(a_star),
            filled: None,
        });
        if step.terminated || step.truncated {
            success = step.info.success;
            break;
        }
    }
    // Perceived actions: the change of the perceived end effector to the next step.
    for k in 0..steps.len().saturating_sub(1) {
        if let (Some(a), Some(b)) = (steps[k].s.ee, steps[k + 1].s.ee) {
            steps[k].a = Some([b[0] - a[0], b[1] - a[1], b[2] - a[2]]);
        }
    }
    let scene = env.scene().expect("reset");
    let q = camera.pose.rotation.coords;
    let t = camera.pose.translation.vector;
    Ok(Demonstration {
        format: FORMAT.into(),
        version: VERSION,
        task: kind.name().into(),
        source: "simulated".into(),
        subject: subject.name.into(),
        subject_height_m: Some(subject.height_m),
        seed,
        episode_seed: info.episode_seed,
        spec: scene.spec.values().clone(),
        intrinsics: camera.intrinsics,
        camera_translation: [t.x, t.y, t.z],
        camera_rotation_xyzw: [q.x, q.y, q.z, q.w],
        noise: *noise,
        keypoint_names: KEYPOINTS.iter().map(|s| s.to_string()).collect(),
        success: Some(success),
        hash: String::new(),
        steps,
    }
    .seal())
}
