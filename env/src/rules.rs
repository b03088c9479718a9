//! The task rules' numbers in one documented place: radii, heights, times and thresholds that
//! trigger grasp, release, inspection and pouring, decide the object of interest, and score the
//! ground-truth reward. [`TaskRules::default`] is what every command uses; the perception's
//! object-of-interest rules read the same radius.

use serde::Serialize;

/// Settings of the task rules (SI units; steps are control steps of 100 ms).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TaskRules {
    /// The gripper closes on the object of interest within this distance of the TCP, m (0.04).
    pub grasp_radius: f64,
    /// An object within this distance of the end effector is the object of interest (the
    /// paper's 20 cm; also the perception rules'), m (0.2).
    pub near_ee_radius: f64,
    /// A held object is released above the bin when the TCP and the object are in its footprint
    /// and the TCP at most this high above its rim, m (0.3).
    pub bin_release_height: f64,
    /// A held onion is released in the good tray when the TCP and the onion are in its
    /// footprint and the TCP at most this high above its floor, m (0.12).
    pub tray_release_height: f64,
    /// A held object is released (in the bin or the tray) only while it moves slower than this,
    /// m/s (0.25): it is placed or dropped, not thrown (a bin 26 cm wide does not keep an object
    /// let go at 1 m/s).
    pub place_speed: f64,
    /// A held onion is inspected when the TCP comes this close to the inspection point, m (0.08).
    pub inspect_radius: f64,
    /// A blemish is seen while its patch faces the camera within acos of this (cos 60° = 0.5).
    pub blemish_view_cos: f64,
    /// Steps of a routine move: turning an onion half a revolution, tilting, tilting back (10 = 1 s).
    pub routine_steps: usize,
    /// The pouring tilt about the tool axis, rad (2.0).
    pub tilt_angle: f64,
    /// Longest hold of the tilt, steps (30 = 3 s).
    pub pour_max_steps: usize,
    /// The hand counts as still when the last action was shorter than this, m per step (0.01);
    /// in arm mode a held bottle must also move less than this per control period.
    pub still_step: f64,
    /// The tilted mouth must be this far inside a container's walls, m (0.03).
    pub container_margin: f64,
    /// A bottle is tilted only while it holds more than this fraction of its liquid, and counts
    /// as empty below it (0.1).
    pub empty_fill: f64,
    /// An object counts as settled below this speed, m/s (0.05).
    pub settled_speed: f64,
    /// An object whose centre is below this height is on the floor, m (0.2).
    pub floor_height: f64,
    /// A particle below this height has been spilt, m (0.3).
    pub spill_height: f64,
    /// The hand's set-point stays in this box, world, m: x and y within ±1.5, z in 0.05 .. 2.0.
    pub workspace_min: [f64; 3],
    /// Upper corner of the workspace box, m.
    pub workspace_max: [f64; 3],
}

impl Default for TaskRules {
    fn default() -> Self {
        TaskRules {
            grasp_radius: 0.04,
            near_ee_radius: 0.2,
            bin_release_height: 0.3,
            tray_release_height: 0.12,
            place_speed: 0.25,
            inspect_radius: 0.08,
            blemish_view_cos: 0.5,
            routine_steps: 10,
            tilt_angle: 2.0,
            pour_max_steps: 30,
            still_step: 0.01,
            container_margin: 0.03,
            empty_fill: 0.1,
            settled_speed: 0.05,
            floor_height: 0.2,
            spill_height: 0.3,
            workspace_min: [-1.5, -1.5, 0.05],
            workspace_max: [1.5, 1.5, 2.0],
        }
    }
}

impl TaskRules {
    /// Checks that every value is finite and positive where it must be; names the field.
    pub fn validate(&self) -> Result<(), String> {
        let positive = [
            ("grasp_radius", self.grasp_radius),
            ("near_ee_radius", self.near_ee_radius),
            ("bin_release_height", self.bin_release_height),
            ("tray_release_height", self.tray_release_height),
            ("place_speed", self.place_speed),
            ("inspect_radius", self.inspect_radius),
            ("tilt_angle", self.tilt_angle),
            ("still_step", self.still_step),
            ("settled_speed", self.settled_speed),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("rules.{name} = {v}: must be finite and > 0"));
            }
        }
        let finite = [
            ("blemish_view_cos", self.blemish_view_cos),
            ("container_margin", self.container_margin),
            ("empty_fill", self.empty_fill),
            ("floor_height", self.floor_height),
            ("spill_height", self.spill_height),
        ];
        for (name, v) in finite {
            if !v.is_finite() {
                return Err(format!("rules.{name} = {v}: must be finite"));
            }
        }
        if self.routine_steps == 0 || self.pour_max_steps == 0 {
            return Err("rules.routine_steps and rules.pour_max_steps must be ≥ 1".into());
        }
        if !(0..3).all(|i| self.workspace_min[i].is_finite() && self.workspace_min[i] < self.workspace_max[i]) {
            return Err(format!("rules.workspace: {:?} .. {:?} is not a box", self.workspace_min, self.workspace_max));
        }
        Ok(())
    }
}
