//! Regression: a controller given with `TaskEnv::with_controller` was replaced after the first
//! reset.
//!
//! Symptom: arm-mode episodes after the first silently ran the default DLS controller, and a
//! controller's IK errors were swallowed (the DLS controller fell back to the start pose).
//! Cause: `TaskEnv::reset` put back `DlsIkController::default()`; `joint_command` returned a
//! bare `Vec`. Fix: `ArmController::reset` is called at every reset and the controller stays;
//! `joint_command` returns `Result`, and its error is the step's error.

use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use nalgebra::Isometry3;
use virl_env::{ArmController, DlsIkController, Env, EnvError, TaskConfig, TaskEnv, TcpTarget};
use virl_robots::Robot;
use virl_scenes::{EffectorMode, SceneKind, SceneSpec};

/// Counts its calls and resets, and delegates to the DLS controller; fails when told to.
struct Counting {
    inner: DlsIkController,
    commands: Arc<AtomicUsize>,
    resets: Arc<AtomicUsize>,
    fail_after: Option<usize>,
}

impl ArmController for Counting {
    fn joint_command(
        &mut self,
        robot: &Robot,
        tcp_link: usize,
        world_from_root: &Isometry3<f64>,
        q: &[f64],
        target: &TcpTarget,
    ) -> Result<Vec<f64>, EnvError> {
        let n = self.commands.fetch_add(1, Ordering::SeqCst);
        if self.fail_after.is_some_and(|k| n >= k) {
            // A solver that rejects its input, as the robot does for a wrong joint count.
            return Err(EnvError::Robot(virl_robots::Error::WrongDof {
                robot: robot.name().to_string(),
                expected: robot.dof(),
                got: 0,
            }));
        }
        self.inner.joint_command(robot, tcp_link, world_from_root, q, target)
    }

    fn reset(&mut self) {
        self.resets.fetch_add(1, Ordering::SeqCst);
        self.inner.reset();
    }

    fn name(&self) -> &'static str {
        "counting"
    }
}

fn env(fail_after: Option<usize>) -> (TaskEnv, Arc<AtomicUsize>, Arc<AtomicUsize>) {
    let (commands, resets) = (Arc::new(AtomicUsize::new(0)), Arc::new(AtomicUsize::new(0)));
    let controller =
        Counting { inner: DlsIkController::default(), commands: commands.clone(), resets: resets.clone(), fail_after };
    let e = TaskEnv::new(SceneSpec::defaults(SceneKind::Onion), EffectorMode::Arm, TaskConfig::default())
        .unwrap()
        .with_controller(Box::new(controller));
    (e, commands, resets)
}

#[test]
fn a_custom_controller_stays_in_use_after_several_resets() {
    let (mut e, commands, resets) = env(None);
    for episode in 0..3 {
        e.reset(Some(episode)).unwrap();
        for _ in 0..2 {
            e.step(&[0.01, 0.0, -0.01]).unwrap();
        }
        assert_eq!(e.controller().name(), "counting", "episode {episode}");
    }
    assert_eq!(resets.load(Ordering::SeqCst), 3, "reset is called once per episode");
    assert_eq!(commands.load(Ordering::SeqCst), 6, "every step of every episode used the custom controller");
}

#[test]
fn a_controller_error_is_the_step_error() {
    let (mut e, _, _) = env(Some(1));
    e.reset(Some(0)).unwrap();
    e.step(&[0.0, 0.0, 0.0]).unwrap();
    let err = e.step(&[0.0, 0.0, 0.0]).unwrap_err();
    assert!(matches!(err, EnvError::Robot(virl_robots::Error::WrongDof { .. })), "{err}");
}
