//! How well can the grasp point's motion be read off the perceived keypoints?
//!
//! Every row estimates the expert's action (the grasp point's change to the next step) from
//! one episode's perceived keypoints, after recording (frames after the step are fair to use),
//! and scores its class against the expert's true action as LBA does. No learning: what the
//! labels a learner is fitted to are worth, step by step (a learner pools many steps, and may
//! do better than its labels one by one).
//!
//! ```text
//! cargo run --release -p virl-agents --example grasp_motion -- DEMO_DIR [DEMO_DIR …]
//! ```
//!
//! The rows "a missed tip from the other" read the detections only: give them a recording,
//! not a filled folder (on a filled one every tip is already there).

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use nalgebra::{DMatrix, DVector, Vector3};
use virl_agents::rl::bc::read_folder;
use virl_agents::rl::denoise::total_variation_3d;
use virl_agents::rl::lba::{DEADBAND, action_class};
use virl_env::demos::Demonstration;

type P = Option<[f64; 3]>;

/// Local polynomial (degree `d`) fit of `x` over frames `f − h ..= f + 1 + h`, the fit's change
/// from `f` to `f + 1`; `None` with fewer than `d + 2` known frames.
fn local_step(x: &[P], f: usize, h: usize, d: usize) -> P {
    let lo = f.saturating_sub(h);
    let hi = (f + 1 + h).min(x.len() - 1);
    let pts: Vec<(f64, [f64; 3])> = (lo..=hi).filter_map(|k| x[k].map(|p| (k as f64 - f as f64 - 0.5, p))).collect();
    if pts.len() < d + 2 {
        return None;
    }
    // Both ends of the step must be bracketed by known frames.
    if !pts.iter().any(|p| p.0 <= 0.0) || !pts.iter().any(|p| p.0 >= 0.0) {
        return None;
    }
    let a = DMatrix::from_fn(pts.len(), d + 1, |r, c| pts[r].0.powi(c as i32));
    let ata = a.transpose() * &a;
    let inv = ata.try_inverse()?;
    let mut out = [0.0; 3];
    for (j, o) in out.iter_mut().enumerate() {
        let y = DVector::from_iterator(pts.len(), pts.iter().map(|p| p.1[j]));
        let coef = &inv * a.transpose() * y;
        let at = |t: f64| (0..=d).map(|c| coef[c] * t.powi(c as i32)).sum::<f64>();
        *o = at(0.5) - at(-0.5);
    }
    Some(out)
}

fn diff(x: &[P], f: usize) -> P {
    let (a, b) = (x[f]?, (*x.get(f + 1)?)?);
    Some([0, 1, 2].map(|j| b[j] - a[j]))
}

fn mean(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|j| 0.5 * (a[j] + b[j]))
}

/// The grasp point from wrist, index and thumb in the hand's own frame: g = m + a (m − w) +
/// b n + c (i − t), m the tips' mean, n the unit normal of the hand's plane.
fn hand_basis(w: [f64; 3], i: [f64; 3], t: [f64; 3]) -> Option<(Vector3<f64>, [Vector3<f64>; 3])> {
    let (w, i, t) = (Vector3::from(w), Vector3::from(i), Vector3::from(t));
    let m = 0.5 * (i + t);
    let n = (m - w).cross(&(i - t));
    let n = n.try_normalize(1e-9)?;
    Some((m, [m - w, n, i - t]))
}

fn minjerk(t: f64) -> f64 {
    t * t * t * (10.0 - 15.0 * t + 6.0 * t * t)
}

/// The perceived path as a chain of straight minimum-jerk submovements between knots at frames
/// (rests are submovements with equal ends): knots chosen by dynamic programming on each
/// segment's own least-squares fit plus `beta` per segment, then the knot positions refitted
/// jointly so the path is continuous.
fn submovements(x: &[P], beta: f64, lmax: usize) -> Vec<P> {
    let n = x.len();
    let Some(first) = x.iter().position(|p| p.is_some()) else { return vec![None; n] };
    let last = x.iter().rposition(|p| p.is_some()).unwrap();
    if last == first {
        return x.to_vec();
    }
    // Segment fit: per axis LS of y ≈ a (1 − s) + b s over known frames of i..=j.
    let seg_cost = |i: usize, j: usize| -> f64 {
        let mut sw = [[0.0f64; 2]; 2];
        let mut sy = [[0.0f64; 3]; 2];
        let mut yy = 0.0;
        let mut cnt = 0;
        for k in i..=j {
            let Some(y) = x[k] else { continue };
            cnt += 1;
            let s = minjerk((k - i) as f64 / (j - i) as f64);
            let w = [1.0 - s, s];
            for r in 0..2 {
                for c in 0..2 {
                    sw[r][c] += w[r] * w[c];
                }
                for ax in 0..3 {
                    sy[r][ax] += w[r] * y[ax];
                }
            }
            yy += y[0] * y[0] + y[1] * y[1] + y[2] * y[2];
        }
        if cnt == 0 {
            return 0.0;
        }
        let det = sw[0][0] * sw[1][1] - sw[0][1] * sw[1][0];
        if det.abs() < 1e-12 {
            // One known frame: fitted exactly.
            return 0.0;
        }
        let mut fit = 0.0;
        for ax in 0..3 {
            let a = (sw[1][1] * sy[0][ax] - sw[0][1] * sy[1][ax]) / det;
            let b = (sw[0][0] * sy[1][ax] - sw[1][0] * sy[0][ax]) / det;
            fit += a * sy[0][ax] + b * sy[1][ax];
        }
        (yy - fit).max(0.0)
    };
    let mut best = vec![f64::INFINITY; last + 1];
    let mut from = vec![usize::MAX; last + 1];
    best[first] = 0.0;
    for j in first + 1..=last {
        for i in j.saturating_sub(lmax).max(first)..j {
            let c = best[i] + seg_cost(i, j) + beta;
            if c < best[j] {
                best[j] = c;
                from[j] = i;
            }
        }
    }
    let mut knots = vec![last];
    while *knots.last().unwrap() != first {
        knots.push(from[*knots.last().unwrap()]);
    }
    knots.reverse();
    let m = knots.len();
    // Joint refit of the knot positions.
    let mut ata = DMatrix::<f64>::zeros(m, m);
    let mut atb = DMatrix::<f64>::zeros(m, 3);
    let mut rows: Vec<(usize, usize, f64)> = Vec::new();
    for a in 0..m - 1 {
        let (i, j) = (knots[a], knots[a + 1]);
        let start = if a == 0 { i } else { i + 1 };
        for k in start..=j {
            let s = minjerk((k - i) as f64 / (j - i) as f64);
            rows.push((k, a, s));
        }
    }
    for &(k, a, s) in &rows {
        let Some(y) = x[k] else { continue };
        let w = [(a, 1.0 - s), (a + 1, s)];
        for &(r, wr) in &w {
            for &(c, wc) in &w {
                ata[(r, c)] += wr * wc;
            }
            for ax in 0..3 {
                atb[(r, ax)] += wr * y[ax];
            }
        }
    }
    for d in 0..m {
        ata[(d, d)] += 1e-9;
    }
    let Some(sol) = ata.clone().cholesky().map(|c| c.solve(&atb)) else { return x.to_vec() };
    let mut out = vec![None; n];
    for &(k, a, s) in &rows {
        out[k] = Some([0, 1, 2].map(|ax| (1.0 - s) * sol[(a, ax)] + s * sol[(a + 1, ax)]));
    }
    out
}

/// Linear interpolation of a series over its interior gaps, held at the ends.
fn interp(x: &[P]) -> Vec<P> {
    let n = x.len();
    let known: Vec<usize> = (0..n).filter(|&k| x[k].is_some()).collect();
    if known.is_empty() {
        return vec![None; n];
    }
    (0..n)
        .map(|f| {
            if x[f].is_some() {
                return x[f];
            }
            let after = known.partition_point(|&k| k < f);
            match (after.checked_sub(1).map(|b| known[b]), known.get(after)) {
                (Some(a), Some(&b)) => {
                    let (pa, pb) = (x[a].unwrap(), x[b].unwrap());
                    let u = (f - a) as f64 / (b - a) as f64;
                    Some([0, 1, 2].map(|j| pa[j] + u * (pb[j] - pa[j])))
                }
                (Some(a), None) => x[a],
                (None, Some(&b)) => x[b],
                (None, None) => None,
            }
        })
        .collect()
}

/// The hand (the tips' mean) with a missing tip put where the other tip and the hand's own
/// index-to-thumb vector (interpolated over the gap) say, and with both missing, from the
/// wrist and the wrist-to-hand vector; what is still missing, interpolated.
fn relative_hand(d: &Demonstration) -> Vec<P> {
    let k = |j: usize| -> Vec<P> { d.steps.iter().map(|s| s.keypoints_3d[j]).collect() };
    let (w, i, t) = (k(3), k(4), k(5));
    let n = w.len();
    let both: Vec<P> = (0..n).map(|f| Some(mean(i[f]?, t[f]?))).collect();
    // y − x where both are known.
    let between = |x: &[P], y: &[P]| -> Vec<P> {
        x.iter().zip(y).map(|(a, b)| a.zip(*b).map(|(a, b)| [0, 1, 2].map(|j| b[j] - a[j]))).collect()
    };
    let it = interp(&between(&i, &t));
    let wm = interp(&between(&w, &both));
    let m: Vec<P> = (0..n)
        .map(|f| {
            if both[f].is_some() {
                return both[f];
            }
            if let (Some(a), Some(o)) = (i[f], it[f]) {
                return Some([0, 1, 2].map(|j| a[j] + 0.5 * o[j]));
            }
            if let (Some(b), Some(o)) = (t[f], it[f]) {
                return Some([0, 1, 2].map(|j| b[j] - 0.5 * o[j]));
            }
            if let (Some(a), Some(o)) = (w[f], wm[f]) {
                return Some([0, 1, 2].map(|j| a[j] + o[j]));
            }
            None
        })
        .collect();
    interp(&m)
}

fn main() -> Result<()> {
    let dirs: Vec<PathBuf> = std::env::args().skip(1).map(PathBuf::from).collect();
    if dirs.is_empty() {
        bail!("usage: grasp_motion DEMO_DIR [DEMO_DIR …]");
    }
    let mut demos: Vec<Demonstration> = Vec::new();
    for d in &dirs {
        demos.extend(read_folder(d).with_context(|| d.display().to_string())?.1);
    }
    // The hand-frame coefficients, fitted on the true keypoints against the true grasp point.
    let (mut ata, mut atb) = (nalgebra::Matrix3::<f64>::zeros(), Vector3::<f64>::zeros());
    for d in &demos {
        for s in &d.steps {
            let (Some(k), Some(star)) = (s.keypoints_true, s.s_star.as_ref()) else { continue };
            let Some((m, b)) = hand_basis(k[3], k[4], k[5]) else { continue };
            let g = Vector3::new(star[0], star[1], star[2]);
            let r = g - m;
            // r = Σ c_k b_k: rows are the three axes.
            let bm = nalgebra::Matrix3::from_columns(&b);
            ata += bm.transpose() * bm;
            atb += bm.transpose() * r;
        }
    }
    let coef = ata.try_inverse().context("no true keypoints")? * atb;
    println!("hand frame: g = m + {:.3} (m − w) + {:.4} n + {:.3} (i − t)", coef[0], coef[1], coef[2]);
    let grasp = move |w: P, i: P, t: P| -> P {
        let (m, b) = hand_basis(w?, i?, t?)?;
        let g = m + coef[0] * b[0] + coef[1] * b[1] + coef[2] * b[2];
        Some([g.x, g.y, g.z])
    };

    type Est = Box<dyn Fn(&Demonstration) -> Vec<P>>;
    let series = |d: &Demonstration, k: usize, truth: bool| -> Vec<P> {
        d.steps.iter().map(|s| if truth { s.keypoints_true.map(|v| v[k]) } else { s.keypoints_3d[k] }).collect()
    };
    let tips = move |d: &Demonstration, truth: bool| -> Vec<P> {
        let (i, t) = (series(d, 4, truth), series(d, 5, truth));
        i.iter().zip(&t).map(|(i, t)| Some(mean((*i)?, (*t)?))).collect()
    };
    let palm = move |d: &Demonstration, truth: bool| -> Vec<P> {
        let (w, i, t) = (series(d, 3, truth), series(d, 4, truth), series(d, 5, truth));
        (0..w.len()).map(|f| grasp(w[f], i[f], t[f])).collect()
    };
    let mut rows: Vec<(String, Est)> = vec![
        (
            "true grasp point (s_star), difference".into(),
            Box::new(|d: &Demonstration| {
                let x: Vec<P> = d.steps.iter().map(|s| s.s_star.as_ref().map(|v| [v[0], v[1], v[2]])).collect();
                (0..x.len()).map(|f| diff(&x, f)).collect()
            }),
        ),
        (
            "true tips' mean, difference".into(),
            Box::new(move |d: &Demonstration| {
                let x = tips(d, true);
                (0..x.len()).map(|f| diff(&x, f)).collect()
            }),
        ),
        (
            "true hand frame, difference".into(),
            Box::new(move |d: &Demonstration| {
                let x = palm(d, true);
                (0..x.len()).map(|f| diff(&x, f)).collect()
            }),
        ),
        (
            "perceived s.ee, difference (the files' actions)".into(),
            Box::new(|d: &Demonstration| {
                let x: Vec<P> = d.steps.iter().map(|s| s.s.ee).collect();
                (0..x.len()).map(|f| diff(&x, f)).collect()
            }),
        ),
    ];
    for (h, deg) in [(2, 2), (3, 2), (4, 2), (5, 2), (4, 3), (6, 3), (8, 3), (10, 3), (6, 4), (8, 4)] {
        rows.push((
            format!("perceived s.ee, local fit ±{h} deg {deg}"),
            Box::new(move |d: &Demonstration| {
                let x: Vec<P> = d.steps.iter().map(|s| s.s.ee).collect();
                (0..x.len()).map(|f| local_step(&x, f, h, deg)).collect()
            }),
        ));
    }
    for lambda in [0.001, 0.002, 0.003, 0.005, 0.01] {
        rows.push((
            format!("perceived s.ee, total variation λ {:.0} mm", lambda * 1e3),
            Box::new(move |d: &Demonstration| {
                let x: Vec<P> = d.steps.iter().map(|s| s.s.ee).collect();
                let x = total_variation_3d(&x, lambda);
                (0..x.len()).map(|f| diff(&x, f)).collect()
            }),
        ));
    }
    for (h, deg) in [(4, 2), (6, 3), (8, 3)] {
        rows.push((
            format!("perceived hand frame, local fit ±{h} deg {deg}"),
            Box::new(move |d: &Demonstration| {
                let x = palm(d, false);
                (0..x.len()).map(|f| local_step(&x, f, h, deg)).collect()
            }),
        ));
    }
    for (k, name) in [(3usize, "wrist"), (4, "index"), (5, "thumb")] {
        rows.push((
            format!("true {name}, difference"),
            Box::new(move |d: &Demonstration| {
                let x = series(d, k, true);
                (0..x.len()).map(|f| diff(&x, f)).collect()
            }),
        ));
        for lambda in [0.0, 0.002, 0.003, 0.005] {
            rows.push((
                format!("perceived {name} interpolated, total variation λ {:.0} mm", lambda * 1e3),
                Box::new(move |d: &Demonstration| {
                    let x = total_variation_3d(&interp(&series(d, k, false)), lambda);
                    (0..x.len()).map(|f| diff(&x, f)).collect()
                }),
            ));
        }
    }
    for beta in [1e-4, 3e-4] {
        rows.push((
            format!("perceived s.ee, minimum-jerk submovements β {beta:.0e}"),
            Box::new(move |d: &Demonstration| {
                let x: Vec<P> = d.steps.iter().map(|s| s.s.ee).collect();
                let x = submovements(&x, beta, 20);
                (0..x.len()).map(|f| diff(&x, f)).collect()
            }),
        ));
    }
    // On a recording (not a filled folder): a missed tip from the other one.
    rows.push((
        "perceived, a missed tip from the other, difference".into(),
        Box::new(|d: &Demonstration| {
            let x = relative_hand(d);
            (0..x.len()).map(|f| diff(&x, f)).collect()
        }),
    ));
    rows.push((
        "perceived, a missed tip from the other, total variation λ 3 mm".into(),
        Box::new(|d: &Demonstration| {
            let x = total_variation_3d(&relative_hand(d), 0.003);
            (0..x.len()).map(|f| diff(&x, f)).collect()
        }),
    ));
    rows.push((
        "perceived, a missed tip from the other, submovements β 3e-4".into(),
        Box::new(|d: &Demonstration| {
            let x = submovements(&relative_hand(d), 3e-4, 20);
            (0..x.len()).map(|f| diff(&x, f)).collect()
        }),
    ));
    println!("| estimate | agrees with a_star | steps estimated / with a_star |\n| --- | --- | --- |");
    for (name, est) in &rows {
        let (mut same, mut n, mut total) = (0usize, 0usize, 0usize);
        for d in &demos {
            let e = est(d);
            for (f, s) in d.steps.iter().enumerate() {
                let Some(star) = s.a_star else { continue };
                total += 1;
                if let Some(a) = e[f] {
                    n += 1;
                    same += usize::from(action_class(&a, DEADBAND) == action_class(&star, DEADBAND));
                }
            }
        }
        println!("| {name} | {:.1} % | {n} / {total} |", 100.0 * same as f64 / n.max(1) as f64);
    }
    Ok(())
}
