//! Ground-truth reward, success and termination as pure functions of a [`TaskSnapshot`] (the
//! state of the objects) and the [`Progress`] scored so far, so each case can be tested without
//! stepping physics (Gymnasium-Robotics' `compute_reward` habit). For evaluation only: the IRL
//! never sees them.
//!
//! - Onions: +1 once an onion settles in its right place (blemished → bin, unblemished → good
//!   tray), −1 once it settles in the wrong one or falls to the floor; each onion is scored once.
//! - Bottles: +Δ for each step's change in the share of the bottle's liquid inside the right
//!   container, −Δ for the change in the share inside the wrong container or spilt (below the
//!   spill height); +1 once the emptied bottle is in the bin.
//! - Success: every onion in its right place; every bottle in the bin with ≥ 90 % of its liquid
//!   in the right container.

use serde::Serialize;
use virl_scenes::Region;

use crate::label::Label;
use crate::rules::TaskRules;

/// Where a bottle's liquid is, in particles.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct Liquid {
    /// Particles the bottle started with.
    pub initial: usize,
    /// Still inside the bottle.
    pub in_bottle: usize,
    /// Inside the right container.
    pub in_right: usize,
    /// Inside the wrong container.
    pub in_wrong: usize,
    /// Spilt (below the spill height).
    pub spilt: usize,
}

/// The ground truth of one object at one moment.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ObjectState {
    /// Its true label (blemished / unblemished onion, red / blue bottle).
    pub label: Label,
    /// The region its centre is in ([`Region::Held`] while held).
    pub region: Region,
    /// Height of its centre, m.
    pub height: f64,
    /// Its speed, m/s.
    pub speed: f64,
    /// Its liquid (bottles; zeros for onions).
    pub liquid: Liquid,
}

impl ObjectState {
    fn is_bottle(&self) -> bool {
        matches!(self.label, Label::Red | Label::Blue)
    }
}

/// The state the reward is computed from.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct TaskSnapshot {
    /// Every object, in scene order.
    pub objects: Vec<ObjectState>,
}

/// What has been scored so far in an episode.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Progress {
    /// Per object: the region it was scored in, once it was (placed, right or wrong).
    pub scored: Vec<Option<Region>>,
    /// Per object: shares of its liquid (in the right container, in the wrong one or spilt).
    pub poured: Vec<(f64, f64)>,
}

impl Progress {
    /// Nothing scored yet, for `n` objects.
    pub fn new(n: usize) -> Progress {
        Progress { scored: vec![None; n], poured: vec![(0.0, 0.0); n] }
    }

    /// Objects dealt with (scored).
    pub fn dealt_with(&self) -> usize {
        self.scored.iter().filter(|s| s.is_some()).count()
    }

    /// Whether every object has been dealt with.
    pub fn all_dealt_with(&self) -> bool {
        self.scored.iter().all(|s| s.is_some())
    }
}

/// The reward for reaching `now` from `progress`, and the progress after it.
pub fn step_reward(rules: &TaskRules, progress: &Progress, now: &TaskSnapshot) -> (f64, Progress) {
    let mut next = progress.clone();
    let mut r = 0.0;
    for (i, o) in now.objects.iter().enumerate() {
        if !o.is_bottle() {
            if next.scored[i].is_some() {
                continue;
            }
            let right = o.label.destination();
            let settled = o.speed < rules.settled_speed;
            let on_floor = o.height < rules.floor_height;
            if Some(o.region) == right && settled {
                r += 1.0;
                next.scored[i] = Some(o.region);
            } else if (matches!(o.region, Region::Bin | Region::GoodZone) && settled) || on_floor {
                r -= 1.0;
                next.scored[i] = Some(o.region);
            }
        } else {
            let n = o.liquid.initial.max(1) as f64;
            let share = (o.liquid.in_right as f64 / n, o.liquid.in_wrong as f64 / n + o.liquid.spilt as f64 / n);
            let before = next.poured[i];
            r += (share.0 - before.0) - (share.1 - before.1);
            next.poured[i] = share;
            if next.scored[i].is_none() && o.region == Region::Bin && o.liquid.in_bottle as f64 <= rules.empty_fill * n
            {
                r += 1.0;
                next.scored[i] = Some(Region::Bin);
            }
        }
    }
    (r, next)
}

/// Per object, whether it is done right now: an onion in its right place, a bottle in the bin
/// with at least 90 % of its liquid poured into the right container.
pub fn done_right(progress: &Progress, now: &TaskSnapshot) -> Vec<bool> {
    now.objects
        .iter()
        .enumerate()
        .map(|(i, o)| {
            if o.is_bottle() {
                o.region == Region::Bin && progress.poured[i].0 >= 0.9
            } else {
                Some(o.region) == o.label.destination()
            }
        })
        .collect()
}

/// Whether the task is done right: every object done right ([`done_right`]).
pub fn success(progress: &Progress, now: &TaskSnapshot) -> bool {
    done_right(progress, now).into_iter().all(|r| r)
}

/// Whether the episode ends (terminated): the physics failed, or, with early termination, every
/// object has been dealt with.
pub fn terminated(early_termination: bool, failed: bool, progress: &Progress) -> bool {
    failed || (early_termination && progress.all_dealt_with())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn onion(label: Label, region: Region, height: f64, speed: f64) -> ObjectState {
        ObjectState { label, region, height, speed, liquid: Liquid::default() }
    }

    fn bottle(label: Label, region: Region, liquid: Liquid) -> ObjectState {
        ObjectState { label, region, height: 0.9, speed: 0.0, liquid }
    }

    fn snap(objects: Vec<ObjectState>) -> TaskSnapshot {
        TaskSnapshot { objects }
    }

    #[test]
    fn onion_in_its_right_place_scores_plus_one_once() {
        let rules = TaskRules::default();
        let now = snap(vec![onion(Label::Blemished, Region::Bin, 0.1, 0.0)]);
        let (r, p) = step_reward(&rules, &Progress::new(1), &now);
        assert_eq!(r, 1.0);
        assert_eq!(p.scored[0], Some(Region::Bin));
        let (again, _) = step_reward(&rules, &p, &now);
        assert_eq!(again, 0.0, "scored once");
        let good = snap(vec![onion(Label::Unblemished, Region::GoodZone, 0.98, 0.01)]);
        assert_eq!(step_reward(&rules, &Progress::new(1), &good).0, 1.0);
        assert!(success(&Progress::new(1), &good));
    }

    #[test]
    fn onion_in_the_wrong_place_or_on_the_floor_scores_minus_one() {
        let rules = TaskRules::default();
        let wrong = snap(vec![onion(Label::Unblemished, Region::Bin, 0.1, 0.0)]);
        assert_eq!(step_reward(&rules, &Progress::new(1), &wrong).0, -1.0);
        assert!(!success(&Progress::new(1), &wrong));
        let wrong_tray = snap(vec![onion(Label::Blemished, Region::GoodZone, 0.98, 0.0)]);
        assert_eq!(step_reward(&rules, &Progress::new(1), &wrong_tray).0, -1.0);
        let floor = snap(vec![onion(Label::Blemished, Region::Elsewhere, 0.03, 0.4)]);
        let (r, p) = step_reward(&rules, &Progress::new(1), &floor);
        assert_eq!(r, -1.0);
        assert_eq!(p.scored[0], Some(Region::Elsewhere));
    }

    #[test]
    fn done_right_counts_each_object_and_success_needs_all() {
        let now = snap(vec![
            onion(Label::Blemished, Region::Bin, 0.1, 0.0),
            onion(Label::Unblemished, Region::Bin, 0.1, 0.0),
            onion(Label::Unblemished, Region::GoodZone, 0.98, 0.0),
        ]);
        let p = Progress::new(3);
        assert_eq!(done_right(&p, &now), vec![true, false, true]);
        assert!(!success(&p, &now));
        let all = snap(vec![now.objects[0], now.objects[2]]);
        assert_eq!(done_right(&Progress::new(2), &all), vec![true, true]);
        assert!(success(&Progress::new(2), &all));
    }

    #[test]
    fn a_moving_onion_is_not_scored_until_it_settles() {
        let rules = TaskRules::default();
        let falling = snap(vec![onion(Label::Blemished, Region::Bin, 0.5, 0.8)]);
        let (r, p) = step_reward(&rules, &Progress::new(1), &falling);
        assert_eq!((r, p.scored[0]), (0.0, None));
        let belt = snap(vec![onion(Label::Blemished, Region::Belt, 1.03, 0.05)]);
        assert_eq!(step_reward(&rules, &Progress::new(1), &belt).0, 0.0);
        let held = snap(vec![onion(Label::Blemished, Region::Held, 1.2, 0.0)]);
        assert_eq!(step_reward(&rules, &Progress::new(1), &held).0, 0.0);
    }

    #[test]
    fn pouring_into_the_right_container_is_rewarded_by_share() {
        let rules = TaskRules::default();
        let half = Liquid { initial: 20, in_bottle: 10, in_right: 10, in_wrong: 0, spilt: 0 };
        let (r, p) = step_reward(&rules, &Progress::new(1), &snap(vec![bottle(Label::Blue, Region::Held, half)]));
        assert!((r - 0.5).abs() < 1e-12, "{r}");
        let all = Liquid { in_bottle: 0, in_right: 20, ..half };
        let (r2, p2) = step_reward(&rules, &p, &snap(vec![bottle(Label::Blue, Region::Held, all)]));
        assert!((r2 - 0.5).abs() < 1e-12, "only the change is rewarded: {r2}");
        assert_eq!(p2.poured[0], (1.0, 0.0));
    }

    #[test]
    fn pouring_into_the_wrong_container_and_spilling_are_penalised() {
        let rules = TaskRules::default();
        let wrong = Liquid { initial: 10, in_bottle: 6, in_right: 0, in_wrong: 4, spilt: 0 };
        let (r, _) = step_reward(&rules, &Progress::new(1), &snap(vec![bottle(Label::Red, Region::Held, wrong)]));
        assert!((r + 0.4).abs() < 1e-12, "{r}");
        let spilt = Liquid { initial: 10, in_bottle: 7, in_right: 0, in_wrong: 0, spilt: 3 };
        let (r, _) = step_reward(&rules, &Progress::new(1), &snap(vec![bottle(Label::Red, Region::Held, spilt)]));
        assert!((r + 0.3).abs() < 1e-12, "{r}");
    }

    #[test]
    fn an_emptied_bottle_in_the_bin_scores_once_and_a_full_one_does_not() {
        let rules = TaskRules::default();
        let poured = Liquid { initial: 10, in_bottle: 1, in_right: 9, in_wrong: 0, spilt: 0 };
        let p = Progress { scored: vec![None], poured: vec![(0.9, 0.0)] };
        let now = snap(vec![bottle(Label::Blue, Region::Bin, poured)]);
        let (r, p2) = step_reward(&rules, &p, &now);
        assert_eq!(r, 1.0);
        assert!(success(&p2, &now));
        assert_eq!(step_reward(&rules, &p2, &now).0, 0.0);
        let full = Liquid { initial: 10, in_bottle: 10, ..Liquid::default() };
        let binned_full = snap(vec![bottle(Label::Blue, Region::Bin, full)]);
        let (r, p3) = step_reward(&rules, &Progress::new(1), &binned_full);
        assert_eq!((r, p3.scored[0]), (0.0, None));
        assert!(!success(&p3, &binned_full), "a full bottle in the bin is not a success");
    }

    #[test]
    fn termination_needs_failure_or_early_termination_with_everything_dealt_with() {
        let mut p = Progress::new(2);
        assert!(!terminated(true, false, &p));
        assert!(terminated(false, true, &p));
        p.scored = vec![Some(Region::Bin), Some(Region::GoodZone)];
        assert!(terminated(true, false, &p));
        assert!(!terminated(false, false, &p));
        assert_eq!(p.dealt_with(), 2);
    }
}
