//! Rerun recordings of a scene.
//!
//! Entity paths mirror the kinematic tree: `world/robot/<root>/<link>/…/<link>` for the arm (each
//! link's transform relative to its parent, its URDF visuals under `…/<link>/visual_<k>`),
//! `world/fixtures/<name>` for static parts, `world/objects/<name>` for onions and bottles (with
//! colour and label), `world/liquid` for the liquid particles, `world/tcp` for the tool centre
//! point, `world/camera` for the camera rig, `plots/joints/<joint>` for joint angles (rad) and
//! `events` for the script's phase changes. Timelines: `step` (physics steps) and `sim_time`.
//! A placed recording ([`SceneRecorder::create_placed`]) puts the same under `world/<name>`
//! (moved by its offset), `plots/<name>` and `events/<name>`, so that several of one scene and
//! seed, opened together, play side by side.
//! Every recording carries its layout ([`send_layout`]): the viewer opens on a large 3D view of
//! `world`, with the plots and the events in a column beside it.
//!
//! The file is written to a temporary name next to the target and renamed when the stream is
//! closed, so a recording that exists is complete (it has its footer).

use std::path::{Path, PathBuf};

use virl_env::fsio::Existing;

use crate::{Error, Result};
use nalgebra::Isometry3;
use virl_robots::{Geometry, Robot, Shape};
use virl_scenes::{BottleColor, FixtureShape, ObjectKind, Scene};

/// Depth images are logged at 1/DEPTH_SCALE of the camera's resolution.
pub const DEPTH_SCALE: u32 = 10;

/// Writes a scene's evolution to an `.rrd` file.
pub struct SceneRecorder {
    rec: rerun::RecordingStream,
    tmp: PathBuf,
    path: PathBuf,
    link_paths: Vec<String>,
    joint_names: Vec<String>,
    finished: bool,
    /// The scene's entity root (`world`, or `world/<name>` for a placed copy).
    root: String,
    /// The joint plots' root (`plots`, or `plots/<name>`).
    plots: String,
    /// The events' path (`events`, or `events/<name>`).
    events: String,
}

/// Where a recording's scene goes when several recordings are viewed together (see
/// [`SceneRecorder::create_placed`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Placement {
    /// The copy's name: its entities are under `world/<name>`, `plots/<name>`, `events/<name>`.
    pub name: String,
    /// Where its scene sits in the shared world, m.
    pub offset: [f64; 3],
}

impl Drop for SceneRecorder {
    /// A recording that was not finished (an error, an interrupt) leaves no file behind.
    fn drop(&mut self) {
        if !self.finished {
            self.rec.disconnect();
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

fn translation(iso: &Isometry3<f64>) -> [f32; 3] {
    let t = iso.translation.vector;
    [t.x as f32, t.y as f32, t.z as f32]
}

fn quaternion(iso: &Isometry3<f64>) -> rerun::Quaternion {
    let q = iso.rotation.coords;
    rerun::Quaternion::from_xyzw([q.x as f32, q.y as f32, q.z as f32, q.w as f32])
}

fn transform(iso: &Isometry3<f64>) -> rerun::Transform3D {
    rerun::Transform3D::from_translation_rotation(translation(iso), quaternion(iso))
}

fn color(rgba: [f32; 4]) -> rerun::Color {
    rerun::Color::from_unmultiplied_rgba(
        (rgba[0] * 255.0) as u8,
        (rgba[1] * 255.0) as u8,
        (rgba[2] * 255.0) as u8,
        (rgba[3] * 255.0) as u8,
    )
}

/// Entity path of every link of `robot`, under `prefix`, mirroring the tree.
pub fn link_entity_paths(robot: &Robot, prefix: &str) -> Vec<String> {
    let mut paths = vec![String::new(); robot.links().len()];
    paths[robot.root_link()] = format!("{prefix}/{}", robot.links()[robot.root_link()].name);
    for &j in robot.joint_order() {
        let joint = &robot.joints()[j];
        paths[joint.child] = format!("{}/{}", paths[joint.parent], robot.links()[joint.child].name);
    }
    paths
}

impl SceneRecorder {
    /// Opens a recording at `path` (written to a hidden temporary sibling until
    /// [`SceneRecorder::finish`] renames it) and logs the scene's static parts. An existing `path`
    /// is an error unless `existing` is [`Existing::Replace`].
    pub fn create(path: &Path, scene: &Scene, existing: Existing) -> Result<SceneRecorder> {
        Self::create_placed(path, scene, existing, None)
    }

    /// [`SceneRecorder::create`] with the scene under `world/<name>`, moved by `offset`: the
    /// recordings of one scene and seed share a recording id, so files opened together in the
    /// viewer (`rerun a.rrd b.rrd`) merge into one recording, each placed copy beside the others,
    /// on the same timelines.
    pub fn create_placed(
        path: &Path,
        scene: &Scene,
        existing: Existing,
        placement: Option<&Placement>,
    ) -> Result<SceneRecorder> {
        if existing != Existing::Replace && std::fs::symlink_metadata(path).is_ok() {
            return Err(Error::file(path, "already exists (pass --force to replace it)"));
        }
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| Error::file(dir, format!("cannot create the folder: {e}")))?;
        }
        let tmp = virl_env::fsio::temp_sibling(path, "tmp");
        let rec = rerun::RecordingStreamBuilder::new("virl")
            .recording_id(format!("virl-{}-seed-{}", scene.kind, scene.seed))
            .enabled(true)
            .save(&tmp)
            .map_err(|e| Error::file(&tmp, format!("cannot write the recording: {e}")))?;
        let mut me = SceneRecorder {
            rec,
            tmp,
            path: path.to_path_buf(),
            link_paths: Vec::new(),
            joint_names: Vec::new(),
            finished: false,
            root: placement.map_or("world".into(), |p| format!("world/{}", p.name)),
            plots: placement.map_or("plots".into(), |p| format!("plots/{}", p.name)),
            events: placement.map_or("events".into(), |p| format!("events/{}", p.name)),
        };
        if let Some(p) = placement {
            let o = p.offset.map(|v| v as f32);
            me.rec.log_static(me.root.as_str(), &rerun::Transform3D::from_translation(o))?;
        }
        me.log_static(scene)?;
        send_layout(&me.rec)?;
        Ok(me)
    }

    fn log_static(&mut self, scene: &Scene) -> Result<()> {
        let rec = &self.rec;
        rec.log_static("world", &rerun::ViewCoordinates::RIGHT_HAND_Z_UP())?;
        for f in scene.fixtures() {
            let path = format!("{}/fixtures/{}", self.root, f.name);
            rec.log_static(path.as_str(), &transform(&f.pose))?;
            match f.shape {
                FixtureShape::Box(h) => rec.log_static(
                    path.as_str(),
                    &rerun::Boxes3D::from_half_sizes([[h[0] as f32, h[1] as f32, h[2] as f32]])
                        .with_colors([color(f.rgba)])
                        .with_fill_mode(rerun::FillMode::Solid),
                )?,
                FixtureShape::Cylinder { radius, half_height } => rec.log_static(
                    path.as_str(),
                    &rerun::Cylinders3D::from_lengths_and_radii([2.0 * half_height as f32], [radius as f32])
                        .with_colors([color(f.rgba)]),
                )?,
            }
        }
        for (i, o) in scene.objects().iter().enumerate() {
            let path = format!("{}/objects/{}", self.root, o.name);
            let [hx, hy, hz] = o.half_extents.map(|v| v as f32);
            match o.kind {
                ObjectKind::Onion { blemished, blemish_dir } => {
                    let label = if blemished { format!("{} (blemished)", o.name) } else { o.name.clone() };
                    rec.log_static(
                        format!("{path}/body").as_str(),
                        &rerun::Ellipsoids3D::from_half_sizes([[hx, hy, hz]])
                            .with_colors([color([0.80, 0.62, 0.33, 1.0])])
                            .with_fill_mode(rerun::FillMode::Solid)
                            .with_labels([label]),
                    )?;
                    if blemished {
                        let d = blemish_dir.map(|v| v as f32);
                        rec.log_static(
                            format!("{path}/blemish").as_str(),
                            &rerun::Ellipsoids3D::from_centers_and_half_sizes(
                                [[d[0] * hx, d[1] * hy, 0.0]],
                                [[0.015, 0.015, 0.015]],
                            )
                            .with_colors([color([0.25, 0.15, 0.05, 1.0])])
                            .with_fill_mode(rerun::FillMode::Solid),
                        )?;
                    }
                }
                ObjectKind::Bottle { color: c } => {
                    let rgba = match c {
                        BottleColor::Red => [0.85, 0.1, 0.1, 0.6],
                        BottleColor::Blue => [0.1, 0.25, 0.9, 0.6],
                    };
                    rec.log_static(
                        format!("{path}/body").as_str(),
                        &rerun::Cylinders3D::from_lengths_and_radii([2.0 * hz], [hx])
                            .with_colors([color(rgba)])
                            .with_labels([format!(
                                "{} ({})",
                                o.name,
                                if c == BottleColor::Red { "red" } else { "blue" }
                            )]),
                    )?;
                }
            }
            let _ = i;
        }
        let camera = scene.camera_pose();
        let camera_path = format!("{}/camera", self.root);
        rec.log_static(camera_path.as_str(), &transform(&camera))?;
        // The L515-like colour camera, logged at a tenth of its resolution (as its depth images are).
        let k = virl_env::perception::Intrinsics::l515();
        let (w, h) = (k.width / DEPTH_SCALE, k.height / DEPTH_SCALE);
        let s = DEPTH_SCALE as f64;
        rec.log_static(
            camera_path.as_str(),
            &rerun::Pinhole::from_focal_length_and_resolution(
                [(k.fx / s) as f32, (k.fy / s) as f32],
                [w as f32, h as f32],
            )
            .with_principal_point([(k.cx / s) as f32, (k.cy / s) as f32])
            .with_camera_xyz(rerun::components::ViewCoordinates::RDF)
            .with_image_plane_distance(0.15),
        )?;
        if let Some(arm) = scene.arm() {
            let robot = &arm.robot;
            self.link_paths = link_entity_paths(robot, &format!("{}/robot", self.root));
            self.joint_names = robot.actuated_joints().map(|j| j.name.clone()).collect();
            for (l, link) in robot.links().iter().enumerate() {
                for (k, shape) in link.visuals.iter().enumerate() {
                    log_shape(rec, &format!("{}/visual_{k}", self.link_paths[l]), shape)?;
                }
            }
            rec.log_static(self.link_paths[robot.root_link()].as_str(), &transform(&arm.world_from_root))?;
        }
        Ok(())
    }

    /// Logs the scene's current state at its current step and time.
    pub fn log(&mut self, scene: &Scene) -> Result<()> {
        let rec = &self.rec;
        rec.set_time_sequence("step", scene.steps() as i64);
        rec.set_duration_secs("sim_time", scene.time());
        for (i, o) in scene.objects().iter().enumerate() {
            rec.log(format!("{}/objects/{}", self.root, o.name).as_str(), &transform(&scene.object_pose(i)))?;
        }
        let particles = scene.particle_positions();
        if !particles.is_empty() {
            let pr = scene.spec.pour().map_or(0.009, |p| p.particle_radius) as f32;
            let colors: Vec<rerun::Color> = scene
                .particles()
                .iter()
                .map(|p| match scene.objects()[p.bottle].kind {
                    ObjectKind::Bottle { color: BottleColor::Red } => color([0.9, 0.35, 0.2, 1.0]),
                    _ => color([0.3, 0.6, 1.0, 1.0]),
                })
                .collect();
            rec.log(
                format!("{}/liquid", self.root).as_str(),
                &rerun::Points3D::new(particles.iter().map(|p| [p.x as f32, p.y as f32, p.z as f32]))
                    .with_radii([pr])
                    .with_colors(colors),
            )?;
        }
        let tcp = scene.tcp_pose();
        rec.log(
            format!("{}/tcp", self.root).as_str(),
            &rerun::Points3D::new([translation(&tcp)]).with_radii([0.01]).with_colors([color([1.0, 0.9, 0.1, 1.0])]),
        )?;
        if let Some(arm) = scene.arm() {
            let robot = &arm.robot;
            let q = arm.joint_positions(scene.world());
            for &j in robot.joint_order() {
                let joint = &robot.joints()[j];
                let v = joint.dof_index.map_or(0.0, |k| q[k]);
                rec.log(self.link_paths[joint.child].as_str(), &transform(&robot.joint_transform(j, v)))?;
            }
            for (name, v) in self.joint_names.iter().zip(&q) {
                rec.log(format!("{}/joints/{name}", self.plots).as_str(), &rerun::Scalars::single(*v))?;
            }
        }
        Ok(())
    }

    /// Logs a text event (e.g. a phase change).
    pub fn event(&self, scene: &Scene, text: &str) -> Result<()> {
        self.rec.set_time_sequence("step", scene.steps() as i64);
        self.rec.set_duration_secs("sim_time", scene.time());
        self.rec.log(self.events.as_str(), &rerun::TextLog::new(text))?;
        Ok(())
    }

    /// The underlying stream, to log more entities.
    pub fn stream(&self) -> &rerun::RecordingStream {
        &self.rec
    }

    /// Closes the stream (writing the footer) and moves the file to its final name.
    pub fn finish(mut self) -> Result<PathBuf> {
        self.rec.flush_blocking().map_err(|e| Error::file(&self.tmp, format!("flushing the recording: {e}")))?;
        self.rec.disconnect();
        std::fs::rename(&self.tmp, &self.path)
            .map_err(|e| Error::file(&self.path, format!("cannot move {} here: {e}", self.tmp.display())))?;
        self.finished = true;
        Ok(self.path.clone())
    }
}

/// The viewer's layout for a scene recording (its default blueprint, sent with the data): the
/// 3D scene large on the left; the joint angles and the other plots, and the task's events, in
/// a column on the right.
pub fn send_layout(rec: &rerun::RecordingStream) -> Result<()> {
    use rerun::blueprint::{
        Blueprint, BlueprintActivation, Horizontal, Spatial3DView, TextLogView, TimeSeriesView, Vertical,
    };
    let layout = Blueprint::new(
        Horizontal::new([
            Spatial3DView::new("scene").with_origin("/world").into(),
            Vertical::new([
                TimeSeriesView::new("plots").with_origin("/plots").into(),
                TextLogView::new("events").with_origin("/events").into(),
            ])
            .with_row_shares([3.0, 1.0])
            .into(),
        ])
        .with_column_shares([3.0, 1.0]),
    );
    layout.send(rec, BlueprintActivation { make_active: true, make_default: true })?;
    Ok(())
}

fn log_shape(rec: &rerun::RecordingStream, path: &str, shape: &Shape) -> Result<()> {
    let rgba = shape.rgba.map_or([0.7, 0.7, 0.7, 1.0], |c| c.map(|v| v as f32));
    let c = color(rgba);
    match &shape.geometry {
        Geometry::Box { size } => {
            rec.log_static(path, &transform(&shape.origin))?;
            rec.log_static(
                path,
                &rerun::Boxes3D::from_half_sizes([[size[0] as f32 / 2.0, size[1] as f32 / 2.0, size[2] as f32 / 2.0]])
                    .with_colors([c])
                    .with_fill_mode(rerun::FillMode::Solid),
            )?;
        }
        Geometry::Cylinder { radius, length } => {
            rec.log_static(path, &transform(&shape.origin))?;
            rec.log_static(
                path,
                &rerun::Cylinders3D::from_lengths_and_radii([*length as f32], [*radius as f32]).with_colors([c]),
            )?;
        }
        Geometry::Capsule { radius, length } => {
            // Rerun's capsule runs from the origin along +z; URDF's is centred.
            let origin = shape.origin * nalgebra::Translation3::new(0.0, 0.0, -length / 2.0);
            rec.log_static(path, &transform(&origin))?;
            rec.log_static(
                path,
                &rerun::Capsules3D::from_lengths_and_radii([*length as f32], [*radius as f32]).with_colors([c]),
            )?;
        }
        Geometry::Sphere { radius } => {
            rec.log_static(path, &transform(&shape.origin))?;
            rec.log_static(
                path,
                &rerun::Ellipsoids3D::from_radii([*radius as f32])
                    .with_colors([c])
                    .with_fill_mode(rerun::FillMode::Solid),
            )?;
        }
        Geometry::Mesh { .. } => {}
    }
    Ok(())
}

/// Writes a demonstration as a Rerun recording: the scene's fixtures, the human skeleton (true
/// keypoints, detected keypoints deprojected, and the true positions of missed ones in red), the
/// objects, the object of interest, and the state/action time series (`plots/s/*`, `plots/a/*`).
pub fn record_demo(path: &Path, demo: &virl_env::demos::Demonstration, existing: Existing) -> Result<PathBuf> {
    record_demo_placed(path, demo, existing, None)
}

/// [`record_demo`] with the scene and the human under `world/<name>`, moved by the placement's
/// offset (its plots under `plots/<name>`, its events under `events/<name>`), so that it plays
/// beside arm rollouts of the same scene and seed recorded with [`SceneRecorder::create_placed`]
/// (`rerun human.rrd mapper.rrd rrt.rrd`: one recording, on the `sim_time` timeline).
pub fn record_demo_placed(
    path: &Path,
    demo: &virl_env::demos::Demonstration,
    existing: Existing,
    placement: Option<&Placement>,
) -> Result<PathBuf> {
    let kind = virl_scenes::SceneKind::from_name(&demo.task)?;
    let mut spec = virl_scenes::SceneSpec::defaults(kind);
    for (k, v) in &demo.spec {
        spec.set(k, *v, "demonstration file")?;
    }
    let scene = Scene::new(&spec, demo.episode_seed, virl_scenes::EffectorMode::Hand)?;
    let recorder = SceneRecorder::create_placed(path, &scene, existing, placement)?;
    let rec = recorder.stream();
    let (world, plots, events) = (recorder.root.clone(), recorder.plots.clone(), recorder.events.clone());
    // Simulated demonstrations are re-run (bit for bit) to ray cast a depth image every 0.5 s.
    let subject =
        virl_env::expert::subjects().into_iter().find(|s| s.name == demo.subject && demo.source == "simulated");
    if let Some(subject) = subject {
        let k = virl_env::perception::Intrinsics::l515();
        let (w, h) = (k.width / DEPTH_SCALE, k.height / DEPTH_SCALE);
        let mut result = Ok(());
        let again = virl_env::demos::record_episode_with(
            &spec,
            &subject,
            demo.seed,
            &demo.noise,
            demo.steps.len().max(1),
            |v| {
                if v.index % 5 != 0 || result.is_err() {
                    return;
                }
                let Some(scene) = v.env.scene() else { return };
                let depth = v.camera.depth_image(scene, &v.body.occluders(), w, h, 5.0);
                let mm: Vec<u8> = depth
                    .iter()
                    .flat_map(|d| ((d * 1000.0).round().clamp(0.0, 65535.0) as u16).to_le_bytes())
                    .collect();
                rec.set_time_sequence("step", v.index as i64);
                rec.set_duration_secs("sim_time", scene.time());
                result = rec
                    .log(
                        format!("{world}/camera/depth").as_str(),
                        &rerun::DepthImage::from_gray16(mm, [w, h]).with_meter(1000.0),
                    )
                    .map_err(Error::from);
            },
        )?;
        result?;
        if again.steps != demo.steps {
            return Err(Error::file(
                path,
                "re-running the demonstration did not reproduce its steps (a different build or settings)",
            ));
        }
    }
    let bones = [(0usize, 1usize), (1, 2), (2, 3), (3, 4), (3, 5)];
    let f = |p: &[f64; 3]| [p[0] as f32, p[1] as f32, p[2] as f32];
    for (k, s) in demo.steps.iter().enumerate() {
        rec.set_time_sequence("step", k as i64);
        rec.set_duration_secs("sim_time", s.t);
        if let Some(kt) = &s.keypoints_true {
            let truth: Vec<[f32; 3]> = kt.iter().map(f).collect();
            rec.log(
                format!("{world}/human/keypoints_true").as_str(),
                &rerun::Points3D::new(truth.clone())
                    .with_radii([0.012])
                    .with_colors([color([0.9, 0.9, 0.9, 1.0])])
                    .with_labels(demo.keypoint_names.clone()),
            )?;
            rec.log(
                format!("{world}/human/skeleton").as_str(),
                &rerun::LineStrips3D::new(bones.iter().map(|(a, b)| vec![truth[*a], truth[*b]]))
                    .with_colors([color([0.95, 0.75, 0.55, 1.0])]),
            )?;
            let missed: Vec<[f32; 3]> =
                kt.iter().zip(&s.keypoints_3d).filter(|(_, d)| d.is_none()).map(|(t, _)| f(t)).collect();
            rec.log(
                format!("{world}/human/keypoints_missed").as_str(),
                &rerun::Points3D::new(missed).with_radii([0.015]).with_colors([color([0.9, 0.1, 0.1, 1.0])]),
            )?;
        }
        let seen: Vec<[f32; 3]> = s.keypoints_3d.iter().flatten().map(f).collect();
        rec.log(
            format!("{world}/human/keypoints_detected").as_str(),
            &rerun::Points3D::new(seen).with_radii([0.01]).with_colors([color([0.1, 0.8, 0.3, 1.0])]),
        )?;
        for o in &s.objects {
            if let Some(p) = o.true_position.or(o.position) {
                rec.log(format!("{world}/objects/{}", o.name).as_str(), &rerun::Transform3D::from_translation(f(&p)))?;
            }
        }
        if let Some(p) = s.s.object {
            rec.log(
                format!("{world}/object_of_interest").as_str(),
                &rerun::Points3D::new([f(&p)]).with_radii([0.05]).with_colors([color([1.0, 0.9, 0.1, 0.5])]),
            )?;
        }
        for (i, name) in ["ee_x", "ee_y", "ee_z"].iter().enumerate() {
            if let Some(e) = s.s.ee {
                rec.log(format!("{plots}/s/{name}").as_str(), &rerun::Scalars::single(e[i]))?;
            }
            if let Some(star) = &s.s_star {
                rec.log(format!("{plots}/s_star/{name}").as_str(), &rerun::Scalars::single(star[i]))?;
            }
            if let Some(a) = s.a_star {
                rec.log(format!("{plots}/a_star/{}", ["dx", "dy", "dz"][i]).as_str(), &rerun::Scalars::single(a[i]))?;
            }
            if let Some(a) = s.a {
                rec.log(format!("{plots}/a/{}", ["dx", "dy", "dz"][i]).as_str(), &rerun::Scalars::single(a[i]))?;
            }
        }
        if let Some(phase) = s.phase {
            rec.log(format!("{events}/phase").as_str(), &rerun::TextLog::new(format!("{phase:?}")))?;
        }
    }
    recorder.finish()
}

/// What [`record_learned`] draws: a learned reward over the end effector's positions, and the
/// learned policy acting.
pub struct Learned<'a> {
    /// The policy.
    pub policy: &'a dyn crate::rl::bc::StatePolicy,
    /// The learned reward at a policy input (the state features and the policy's extras), when
    /// it has one there.
    pub reward: &'a dyn Fn(&[f64]) -> Option<f64>,
    /// The training pairs: the heat map spans their hand positions (1st to 99th percentile per
    /// axis) and puts the object of each label at its median position among them.
    pub training: &'a crate::rl::bc::Pairs,
}

/// Writes a Rerun recording of a learned reward and policy: for each object label, the reward
/// as a heat map over end-effector positions (`world/reward/<label>`: points coloured from blue,
/// lowest, to red, highest, over all labels; the object at its median training position for that
/// label, the hand open and the previous action zero), then one episode of the policy acting in
/// hand mode in `spec`'s scene with `seed` (the scene as [`SceneRecorder`] logs it, the rules'
/// events under `events`).
pub fn record_learned(
    path: &Path,
    spec: &virl_scenes::SceneSpec,
    seed: u64,
    learned: &Learned,
    existing: Existing,
) -> Result<PathBuf> {
    use virl_env::{Env, TaskConfig, TaskEnv};
    let kind = spec.kind;
    let train = learned.training;
    if train.is_empty() {
        return Err(Error::invalid("record", "no training pairs to span the heat map"));
    }
    let config =
        TaskConfig { horizon: virl_env::demos::DEMO_HORIZON, early_termination: true, ..TaskConfig::default() };
    let mut env = TaskEnv::new(spec.clone(), virl_scenes::EffectorMode::Hand, config)?;
    let (mut obs, _) = env.reset(Some(seed))?;
    let mut recorder = SceneRecorder::create(path, env.scene().expect("reset"), existing)?;
    let q = |j: usize, at: f64| {
        let mut v: Vec<f64> = train.states.iter().map(|s| s[j]).collect();
        v.sort_by(f64::total_cmp);
        v[((v.len() - 1) as f64 * at).round() as usize]
    };
    let (lo, hi) = ([0, 1, 2].map(|j| q(j, 0.01)), [0, 1, 2].map(|j| q(j, 0.99)));
    let n = [12usize, 12, 6];
    let extras = learned.policy.extras();
    let labels: Vec<(usize, &str)> = std::iter::once((0, "unknown"))
        .chain(virl_env::Label::classes(kind).iter().enumerate().map(|(i, l)| (i + 1, l.name())))
        .collect();
    // Per label: its name, the object's position, and the (end effector, reward) points.
    type Map = (String, Option<[f64; 3]>, Vec<([f32; 3], f64)>);
    let mut maps: Vec<Map> = Vec::new();
    for (code, name) in labels {
        let mut objects: Vec<[f64; 3]> =
            train.states.iter().filter(|s| s[6] > 0.5 && s[7 + code] > 0.5).map(|s| [s[3], s[4], s[5]]).collect();
        let object = (!objects.is_empty()).then(|| {
            std::array::from_fn(|j| {
                objects.sort_by(|a, b| a[j].total_cmp(&b[j]));
                objects[objects.len() / 2][j]
            })
        });
        let mut points = Vec::new();
        for i in 0..n[0] {
            for k in 0..n[1] {
                for m in 0..n[2] {
                    let t = [i, k, m];
                    let ee: [f64; 3] =
                        std::array::from_fn(|j| lo[j] + (hi[j] - lo[j]) * (t[j] as f64 + 0.5) / n[j] as f64);
                    let x = extras.input(
                        &crate::rl::bc::perceived_features(ee, object, code as u8),
                        0.0,
                        1.0,
                        &[0.0; crate::rl::bc::TRAY_DIM],
                        &[0.0; 3],
                    );
                    if let Some(r) = (learned.reward)(&x).filter(|r| r.is_finite()) {
                        points.push((ee.map(|v| v as f32), r));
                    }
                }
            }
        }
        maps.push((name.to_string(), object, points));
    }
    let all = maps.iter().flat_map(|(_, _, p)| p.iter().map(|(_, r)| *r));
    let (rmin, rmax) = all.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), r| (a.min(r), b.max(r)));
    let span = (rmax - rmin).max(1e-12);
    let radius = (0..3).map(|j| (hi[j] - lo[j]) / n[j] as f64).fold(f64::INFINITY, f64::min) as f32 / 4.0;
    let rec = recorder.stream();
    for (name, object, points) in &maps {
        let colors = points.iter().map(|(_, r)| {
            let u = ((r - rmin) / span) as f32;
            color([u, 0.2, 1.0 - u, 0.8])
        });
        rec.log_static(
            format!("world/reward/{name}").as_str(),
            &rerun::Points3D::new(points.iter().map(|(p, _)| *p))
                .with_radii([radius])
                .with_colors(colors.collect::<Vec<_>>())
                .with_labels(points.iter().map(|(_, r)| format!("{r:.3}")).collect::<Vec<_>>()),
        )?;
        if let Some(o) = object {
            rec.log_static(
                format!("world/reward/{name}/object").as_str(),
                &rerun::Points3D::new([[o[0] as f32, o[1] as f32, o[2] as f32]])
                    .with_radii([0.03])
                    .with_colors([color([1.0, 0.9, 0.1, 1.0])]),
            )?;
        }
    }
    rec.log_static(
        "events/reward",
        &rerun::TextLog::new(format!(
            "learned reward heat maps under world/reward/<label>: {rmin:.3} (blue) to {rmax:.3} (red)"
        )),
    )?;
    let mut previous = [0.0; 3];
    loop {
        recorder.log(env.scene().expect("reset"))?;
        if virl_env::fsio::interrupted() {
            return Err(Error::invalid("record", "interrupted"));
        }
        let x = learned
            .policy
            .input_from_obs(&env, &obs, &previous)
            .ok_or_else(|| Error::invalid("record", "the observation is not the task's"))?;
        let a = learned.policy.act(&x);
        let (step, next) = crate::rl::bc::step_acting(&mut env, learned.policy.extras(), &obs, &a)?;
        for e in &step.info.events {
            recorder.event(env.scene().expect("reset"), e)?;
        }
        (obs, previous) = (step.obs, next);
        if step.terminated || step.truncated {
            recorder.log(env.scene().expect("reset"))?;
            break;
        }
    }
    recorder.finish()
}
