//! The fuzz smoke: every target's seeds and corpus, then 1000 seeded mutations
//! ([`virl_tests::fuzz`] explains the targets and the mutations; the long runs are
//! `cargo run --release -p virl-tests --example fuzz -- SECONDS SEED`).

use std::time::Duration;

macro_rules! targets {
    ($($name:ident),*) => {
        $(#[test]
        fn $name() {
            virl_tests::fuzz::fuzz(stringify!($name), 1000, Duration::from_secs(120), 1, false);
        })*
    };
}

targets!(urdf, spec, demo, keypoints, problem, rrd);
