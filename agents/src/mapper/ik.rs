//! Inverse kinematics of the four mapped joints through the FK network, checked with the true FK.
//!
//! - [`gradient_ik`], the paper's: Adam on θ through the network, L = ‖p̂(θ) − p‖ + λ‖θ − θ0‖
//!   (λ = 0.0005, θ0 the mapped human angles), learning rate 0.01 × 0.9 every 1000 iterations,
//!   the gradient's norm clipped to 1, θ kept within the joint limits, at most 10 000
//!   iterations, stopping when the network's error is below 1 cm.
//! - [`fast_ik`]: damped least squares (Levenberg–Marquardt) on the same network with its
//!   analytic Jacobian, warm started (from the previous step's solution in a rollout); each step
//!   also moves the posture half-way towards θ0 in the null space of the tool position (at most
//!   0.2 rad), so that, like λ above, θ0 only chooses among the arm's redundant solutions and
//!   never holds the tool off its target.
//!   If Levenberg–Marquardt stalls (a local minimum, a joint limit) above 1 cm, it is run again
//!   from θ0, and then the gradient IK takes over; the benchmark reports how often.
//! - [`refine`]: both end by checking the true FK (the robot model) and, if the error is 1 cm or
//!   more, refining θ with damped Gauss–Newton steps on the true FK until it is below.
//! - [`pitch_locked_ik`]: when the task fixes the tool's pitch (pointing down at the onions,
//!   level with a bottle upright) and the map states how the pitch follows the joints
//!   ([`virl_robots::symbolic::ToolPitch`]), the wrist is given to the pitch and the other three
//!   mapped joints solve for the position: damped least squares through the network from the
//!   warm start, then on the true FK until the error is below 1 cm. Three joints for three
//!   coordinates leave no null space: θ0 then has no say beyond the warm start's branch.

use nalgebra::{Matrix3, Matrix4, Vector3, Vector4};
use serde::{Deserialize, Serialize};
use virl_robots::Robot;
use virl_robots::symbolic::{SymbolicMap, ToolPitch};

use super::dense::Scratch;
use super::fk::FkModel;
use crate::planning::distance;
use crate::{Error, Result};

/// Settings of [`gradient_ik`] (the paper's values by default).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GradientIkConfig {
    /// Adam's initial learning rate.
    pub learning_rate: f64,
    /// Learning-rate factor …
    pub decay: f64,
    /// … every this many iterations.
    pub decay_every: usize,
    /// Most iterations.
    pub max_iterations: usize,
    /// Stop below this network error, m.
    pub tolerance_m: f64,
    /// λ, the weight of ‖θ − θ0‖.
    pub regularisation: f64,
    /// Largest gradient norm.
    pub grad_clip: f64,
}

impl Default for GradientIkConfig {
    fn default() -> Self {
        GradientIkConfig {
            learning_rate: 0.01,
            decay: 0.9,
            decay_every: 1000,
            max_iterations: 10_000,
            tolerance_m: 0.01,
            regularisation: 0.0005,
            grad_clip: 1.0,
        }
    }
}

/// Settings of [`fast_ik`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FastIkConfig {
    /// Most iterations.
    pub max_iterations: usize,
    /// Stop below this network error, m (the gradient IK's).
    pub tolerance_m: f64,
    /// Initial damping of the least-squares step, m².
    pub damping: f64,
    /// Share of the way to θ0 taken per iteration in the null space of the tool position.
    pub posture_gain: f64,
    /// Most iterations of the gradient IK when it takes over.
    pub fallback_iterations: usize,
    /// Where [`pitch_locked_ik`]'s refinement on the true FK stops, m (the network's
    /// tolerance by default; the mapper's controller goes on to the baselines' IK tolerance).
    pub refine_tolerance_m: f64,
}

impl Default for FastIkConfig {
    fn default() -> Self {
        FastIkConfig {
            max_iterations: 100,
            tolerance_m: 0.01,
            damping: 1e-4,
            posture_gain: 0.5,
            fallback_iterations: 10_000,
            refine_tolerance_m: 0.01,
        }
    }
}

/// What one IK solve did.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct IkOutcome {
    /// The mapped joints' values, rad.
    pub theta: [f64; 4],
    /// Iterations through the network.
    pub iterations: usize,
    /// The network's error at θ before refinement, m.
    pub net_error_m: f64,
    /// The true FK's error at θ after refinement, m.
    pub true_error_m: f64,
    /// Gauss–Newton steps on the true FK (0 when the network's answer was already within).
    pub refine_iterations: usize,
    /// Whether the true error is below the tolerance.
    pub converged: bool,
}

fn clamp(theta: &mut [f64; 4], limits: &[(f64, f64); 4]) {
    for (t, (lo, hi)) in theta.iter_mut().zip(limits) {
        *t = t.clamp(*lo, *hi);
    }
}

fn check(target: &[f64; 3], theta0: &[f64; 4]) -> Result<()> {
    if target.iter().chain(theta0).any(|v| !v.is_finite()) {
        return Err(Error::invalid("ik", format!("target {target:?} and θ0 {theta0:?} must be finite")));
    }
    Ok(())
}

/// The paper's gradient IK through the network, from θ0; returns θ, the iterations and the
/// network's error.
pub fn gradient_ik(
    model: &FkModel,
    target: &[f64; 3],
    theta0: &[f64; 4],
    cfg: &GradientIkConfig,
    scratch: &mut Scratch,
) -> Result<([f64; 4], usize, f64)> {
    check(target, theta0)?;
    let limits = model.map.mapped_limits();
    let mut theta = *theta0;
    clamp(&mut theta, &limits);
    let (b1, b2, eps) = (0.9f64, 0.999f64, 1e-8);
    let (mut m, mut v) = ([0.0f64; 4], [0.0f64; 4]);
    let mut err = f64::INFINITY;
    let mut it = 0;
    while it < cfg.max_iterations {
        let p = model.predict(&theta, scratch);
        err = distance(&p, target);
        if err < cfg.tolerance_m {
            break;
        }
        it += 1;
        // ∇‖p̂ − p‖ = Jᵀ (p̂ − p) / ‖p̂ − p‖; ∇‖θ − θ0‖ = (θ − θ0) / ‖θ − θ0‖.
        let e = [(p[0] - target[0]) / err, (p[1] - target[1]) / err, (p[2] - target[2]) / err];
        let g_net = model.net.backward(&e, scratch);
        let d: Vec<f64> = theta.iter().zip(theta0).map(|(a, b)| a - b).collect();
        let dn = d.iter().map(|x| x * x).sum::<f64>().sqrt();
        let mut g = [0.0; 4];
        for k in 0..4 {
            g[k] = g_net[k] + if dn > 0.0 { cfg.regularisation * d[k] / dn } else { 0.0 };
        }
        let gn = g.iter().map(|x| x * x).sum::<f64>().sqrt();
        if gn > cfg.grad_clip {
            g.iter_mut().for_each(|x| *x *= cfg.grad_clip / gn);
        }
        let lr = cfg.learning_rate * cfg.decay.powi(((it - 1) / cfg.decay_every.max(1)) as i32);
        let (c1, c2) = (1.0 - b1.powi(it as i32), 1.0 - b2.powi(it as i32));
        for k in 0..4 {
            m[k] = b1 * m[k] + (1.0 - b1) * g[k];
            v[k] = b2 * v[k] + (1.0 - b2) * g[k] * g[k];
            theta[k] -= lr * (m[k] / c1) / ((v[k] / c2).sqrt() + eps);
        }
        clamp(&mut theta, &limits);
    }
    if it == cfg.max_iterations {
        err = distance(&model.predict(&theta, scratch), target);
    }
    Ok((theta, it, err))
}

/// Joints at a limit that a step `step` would push further out: they are held for the step.
fn blocked(theta: &[f64; 4], step: &Vector4<f64>, limits: &[(f64, f64); 4]) -> [bool; 4] {
    let mut b = [false; 4];
    for k in 0..4 {
        b[k] = (theta[k] <= limits[k].0 && step[k] < 0.0) || (theta[k] >= limits[k].1 && step[k] > 0.0);
    }
    b
}

/// A damped least-squares step towards the target, `−Jᵀ (J Jᵀ + μ I)⁻¹ r`, plus `gain (θ0 − θ)`
/// projected into the null space of `J` (a posture change that leaves the tool in place, to
/// first order); joints in `held` do not move.
fn posture_step(
    j: &nalgebra::Matrix3x4<f64>,
    r: &Vector3<f64>,
    to_theta0: &Vector4<f64>,
    gain: f64,
    mu: f64,
    held: &[bool; 4],
) -> Option<Vector4<f64>> {
    let mut jf = *j;
    for (k, h) in held.iter().enumerate() {
        if *h {
            jf.set_column(k, &Vector3::zeros());
        }
    }
    let inv = (jf * jf.transpose() + Matrix3::identity() * mu).try_inverse()?;
    let pinv = jf.transpose() * inv;
    let null = Matrix4::identity() - pinv * jf;
    let mut posture = null * (gain * to_theta0);
    let n = posture.norm();
    if n > 0.2 {
        posture *= 0.2 / n;
    }
    let mut step = -(pinv * r) + posture;
    for (k, h) in held.iter().enumerate() {
        if *h {
            step[k] = 0.0;
        }
    }
    Some(step)
}

/// Levenberg–Marquardt through the network with its analytic Jacobian, from `start`, the posture
/// drawn towards θ0 in the null space of the tool position; joints at a limit that a step pushes
/// outwards are held for that step.
fn lm(
    model: &FkModel,
    target: &[f64; 3],
    theta0: &[f64; 4],
    start: &[f64; 4],
    cfg: &FastIkConfig,
    scratch: &mut Scratch,
) -> ([f64; 4], usize, f64) {
    let limits = model.map.mapped_limits();
    let mut theta = *start;
    clamp(&mut theta, &limits);
    let mut p = model.predict(&theta, scratch);
    let mut err = distance(&p, target);
    let mut mu = cfg.damping;
    let mut it = 0;
    while it < cfg.max_iterations && err >= cfg.tolerance_m {
        it += 1;
        let j = nalgebra::Matrix3x4::from_row_slice(&model.net.jacobian(scratch));
        let r = Vector3::new(p[0] - target[0], p[1] - target[1], p[2] - target[2]);
        let d = Vector4::from_iterator(theta0.iter().zip(&theta).map(|(a, b)| a - b));
        let mut accepted = false;
        for _ in 0..16 {
            let Some(free) = posture_step(&j, &r, &d, cfg.posture_gain, mu, &[false; 4]) else {
                mu *= 10.0;
                continue;
            };
            let held = blocked(&theta, &free, &limits);
            let step = if held.iter().any(|b| *b) {
                posture_step(&j, &r, &d, cfg.posture_gain, mu, &held).unwrap_or(free)
            } else {
                free
            };
            let mut cand = theta;
            for k in 0..4 {
                cand[k] += step[k];
            }
            clamp(&mut cand, &limits);
            let pc = model.predict(&cand, scratch);
            let ec = distance(&pc, target);
            if ec < err {
                (theta, err) = (cand, ec);
                mu = (mu * 0.3).max(1e-9);
                accepted = true;
                break;
            }
            mu *= 10.0;
        }
        // Leave the scratch at θ's pass for the next Jacobian.
        p = model.predict(&theta, scratch);
        if !accepted {
            break;
        }
    }
    (theta, it, err)
}

/// The fast IK: Levenberg–Marquardt from `start` (the warm start); if the network's error is
/// still 1 cm or more, again from θ0; and if that fails too, the gradient IK from θ0. Returns θ,
/// the network iterations (all attempts), the network's error and how many fallbacks ran.
pub fn fast_ik(
    model: &FkModel,
    target: &[f64; 3],
    theta0: &[f64; 4],
    start: &[f64; 4],
    cfg: &FastIkConfig,
    scratch: &mut Scratch,
) -> Result<([f64; 4], usize, f64, usize)> {
    check(target, theta0)?;
    check(target, start)?;
    let (theta, it, err) = lm(model, target, theta0, start, cfg, scratch);
    if err < cfg.tolerance_m {
        return Ok((theta, it, err, 0));
    }
    let (theta2, it2, err2) = lm(model, target, theta0, theta0, cfg, scratch);
    if err2 < cfg.tolerance_m {
        return Ok((theta2, it + it2, err2, 1));
    }
    let g = GradientIkConfig {
        tolerance_m: cfg.tolerance_m,
        max_iterations: cfg.fallback_iterations,
        ..GradientIkConfig::default()
    };
    let (theta3, it3, err3) = gradient_ik(model, target, theta0, &g, scratch)?;
    let best =
        [(theta, err), (theta2, err2), (theta3, err3)].into_iter().min_by(|a, b| a.1.total_cmp(&b.1)).expect("three");
    Ok((best.0, it + it2 + it3, best.1, 2))
}

/// The true FK's position and Jacobian (position rows, mapped columns) in the base frame.
fn true_fk_jacobian(robot: &Robot, map: &SymbolicMap, theta: &[f64; 4]) -> Result<([f64; 3], Matrix3x4)> {
    let q = map.with_mapped(theta);
    let poses = robot.link_poses(&q)?;
    let base = poses[robot.base_link()];
    let p = (base.inverse() * poses[robot.ee_link()]).translation.vector;
    let jac = robot.ee_jacobian(&q)?;
    let r = base.rotation.inverse().to_rotation_matrix();
    let mut j = Matrix3x4::zeros();
    for (c, e) in map.entries.iter().enumerate() {
        let col = Vector3::new(jac[(0, e.dof)], jac[(1, e.dof)], jac[(2, e.dof)]);
        j.set_column(c, &(r * col));
    }
    Ok(([p.x, p.y, p.z], j))
}

type Matrix3x4 = nalgebra::Matrix3x4<f64>;

/// Damped Gauss–Newton on the true FK from θ until its error is below `tolerance_m` (at most
/// `max_iterations` steps); returns θ, the true error and the steps taken.
pub fn refine(
    robot: &Robot,
    map: &SymbolicMap,
    theta: &[f64; 4],
    target: &[f64; 3],
    tolerance_m: f64,
    max_iterations: usize,
) -> Result<([f64; 4], f64, usize)> {
    let limits = map.mapped_limits();
    let mut theta = *theta;
    let (mut p, mut j) = true_fk_jacobian(robot, map, &theta)?;
    let mut err = distance(&p, target);
    let mut mu = 1e-4;
    let mut it = 0;
    while err >= tolerance_m && it < max_iterations {
        it += 1;
        let r = Vector3::new(target[0] - p[0], target[1] - p[1], target[2] - p[2]);
        let jjt: Matrix3<f64> = j * j.transpose();
        let Some(y) = (jjt + Matrix3::identity() * mu).lu().solve(&r) else {
            mu *= 10.0;
            continue;
        };
        let mut step = j.transpose() * y;
        // Joints at a limit the step pushes outwards are held: solve again without them.
        let held = blocked(&theta, &step, &limits);
        if held.iter().any(|b| *b) {
            let mut jf = j;
            for (k, h) in held.iter().enumerate() {
                if *h {
                    jf.set_column(k, &Vector3::zeros());
                }
            }
            if let Some(y) = (jf * jf.transpose() + Matrix3::identity() * mu).lu().solve(&r) {
                step = jf.transpose() * y;
            }
        }
        let mut cand = theta;
        for k in 0..4 {
            cand[k] += step[k];
        }
        clamp(&mut cand, &limits);
        let (pc, jc) = true_fk_jacobian(robot, map, &cand)?;
        let ec = distance(&pc, target);
        if ec < err {
            (theta, p, j, err) = (cand, pc, jc, ec);
            mu = (mu * 0.3).max(1e-10);
        } else {
            mu *= 10.0;
            if mu > 1e3 {
                break;
            }
        }
    }
    Ok((theta, err, it))
}

/// Which IK.
#[derive(Clone, Debug, PartialEq)]
pub enum Method {
    /// [`gradient_ik`] from θ0.
    Gradient(GradientIkConfig),
    /// [`fast_ik`] from a warm start (θ0 when there is none).
    Fast(FastIkConfig),
}

/// One IK solve: the method through the network, then the true-FK check and refinement.
pub fn solve(
    model: &FkModel,
    method: &Method,
    target: &[f64; 3],
    theta0: &[f64; 4],
    warm: Option<&[f64; 4]>,
    scratch: &mut Scratch,
) -> Result<IkOutcome> {
    let (theta, iterations, net_error_m, tol) = match method {
        Method::Gradient(c) => {
            let (t, i, e) = gradient_ik(model, target, theta0, c, scratch)?;
            (t, i, e, c.tolerance_m)
        }
        Method::Fast(c) => {
            let (t, i, e, _) = fast_ik(model, target, theta0, warm.unwrap_or(theta0), c, scratch)?;
            (t, i, e, c.tolerance_m)
        }
    };
    let (theta, true_error_m, refine_iterations) = refine(&model.robot, &model.map, &theta, target, tol, 100)?;
    Ok(IkOutcome { theta, iterations, net_error_m, true_error_m, refine_iterations, converged: true_error_m < tol })
}

/// The tool's pitch held by the wrist: the last mapped joint with a non-zero pitch coefficient
/// takes `θ_w = (pitch − offset − Σ_{k≠w} c_k θ_k) / c_w`.
#[derive(Clone, Debug, PartialEq)]
pub struct PitchLock {
    tool: ToolPitch,
    /// The pitch held, rad.
    pub pitch: f64,
    /// Which mapped joint (entry order) holds it.
    pub wrist: usize,
}

impl PitchLock {
    /// A lock at `pitch` (rad) for the map's pitch relation.
    pub fn new(tool: &ToolPitch, pitch: f64) -> PitchLock {
        let wrist = (0..4).rev().find(|&k| tool.coefficients[k] != 0.0).expect("a validated map has one");
        PitchLock { tool: tool.clone(), pitch, wrist }
    }

    /// Sets the wrist of `theta` for the pitch.
    pub fn apply(&self, theta: &mut [f64; 4]) {
        let c = &self.tool.coefficients;
        let others: f64 = (0..4).filter(|&k| k != self.wrist).map(|k| c[k] * theta[k]).sum();
        theta[self.wrist] = (self.pitch - self.tool.offset - others) / c[self.wrist];
    }

    /// dθ / dθ_free: identity on the free joints, the wrist's row following them, its column 0.
    fn chain(&self) -> Matrix4<f64> {
        let c = &self.tool.coefficients;
        let mut s = Matrix4::identity();
        s[(self.wrist, self.wrist)] = 0.0;
        for k in (0..4).filter(|&k| k != self.wrist) {
            s[(self.wrist, k)] = -c[k] / c[self.wrist];
        }
        s
    }
}

/// One damped least-squares step of the free joints for position residual `r` (p − target),
/// through the chain of the lock.
fn locked_step(j: &nalgebra::Matrix3x4<f64>, chain: &Matrix4<f64>, r: &Vector3<f64>, mu: f64) -> Option<Vector4<f64>> {
    let je = j * chain;
    let y = (je * je.transpose() + Matrix3::identity() * mu).try_inverse()? * r;
    Some(chain * (-(je.transpose() * y)))
}

/// IK with the tool's pitch held by the wrist (see the module notes): through the network from
/// `start`, then on the true FK. Returns θ, the iterations (both stages) and the true error, m.
/// When the wrist would leave its limits it is clamped and the pitch is not exact.
pub fn pitch_locked_ik(
    model: &FkModel,
    target: &[f64; 3],
    lock: &PitchLock,
    start: &[f64; 4],
    cfg: &FastIkConfig,
    scratch: &mut Scratch,
) -> Result<([f64; 4], usize, f64)> {
    check(target, start)?;
    if !lock.pitch.is_finite() {
        return Err(Error::invalid("pitch", format!("{}: must be finite", lock.pitch)));
    }
    let limits = model.map.mapped_limits();
    let chain = lock.chain();
    let settle = |t: &mut [f64; 4]| {
        lock.apply(t);
        clamp(t, &limits);
    };
    let mut theta = *start;
    settle(&mut theta);
    let mut iterations = 0;
    // Through the network.
    let mut p = model.predict(&theta, scratch);
    let mut err = distance(&p, target);
    let mut mu = cfg.damping;
    while iterations < cfg.max_iterations && err >= cfg.tolerance_m {
        iterations += 1;
        let j = nalgebra::Matrix3x4::from_row_slice(&model.net.jacobian(scratch));
        let r = Vector3::new(p[0] - target[0], p[1] - target[1], p[2] - target[2]);
        let mut accepted = false;
        for _ in 0..16 {
            let Some(step) = locked_step(&j, &chain, &r, mu) else {
                mu *= 10.0;
                continue;
            };
            let mut cand = theta;
            for k in 0..4 {
                cand[k] += step[k];
            }
            settle(&mut cand);
            let ec = distance(&model.predict(&cand, scratch), target);
            if ec < err {
                (theta, err) = (cand, ec);
                mu = (mu * 0.3).max(1e-9);
                accepted = true;
                break;
            }
            mu *= 10.0;
        }
        p = model.predict(&theta, scratch);
        if !accepted {
            break;
        }
    }
    // On the true FK.
    let (mut p, mut j) = true_fk_jacobian(&model.robot, &model.map, &theta)?;
    let mut err = distance(&p, target);
    let mut mu = 1e-4;
    let mut refine_steps = 0;
    while err >= cfg.refine_tolerance_m && refine_steps < 100 {
        refine_steps += 1;
        let r = Vector3::new(p[0] - target[0], p[1] - target[1], p[2] - target[2]);
        let Some(step) = locked_step(&j, &chain, &r, mu) else {
            mu *= 10.0;
            continue;
        };
        let mut cand = theta;
        for k in 0..4 {
            cand[k] += step[k];
        }
        settle(&mut cand);
        let (pc, jc) = true_fk_jacobian(&model.robot, &model.map, &cand)?;
        let ec = distance(&pc, target);
        if ec < err {
            (theta, p, j, err) = (cand, pc, jc, ec);
            mu = (mu * 0.3).max(1e-10);
        } else {
            mu *= 10.0;
            if mu > 1e3 {
                break;
            }
        }
    }
    Ok((theta, iterations + refine_steps, err))
}
