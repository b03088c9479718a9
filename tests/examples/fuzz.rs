//! Long fuzz runs: `cargo run --release -p virl-tests --example fuzz -- SECONDS SEED [TARGET…]`
//! runs each target (all six by default) for SECONDS, all at once (one thread each), and prints
//! their counts.

use std::time::Duration;

use virl_tests::fuzz::{TARGETS, fuzz};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: fuzz SECONDS SEED [TARGET…] (targets: urdf spec demo keypoints problem rrd)";
    let seconds: u64 = args.first().and_then(|s| s.parse().ok()).unwrap_or_else(|| panic!("{usage}"));
    let seed: u64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or_else(|| panic!("{usage}"));
    let names: Vec<String> =
        if args.len() > 2 { args[2..].to_vec() } else { TARGETS.iter().map(|s| s.to_string()).collect() };
    let handles: Vec<_> = names
        .into_iter()
        .map(|n| std::thread::spawn(move || fuzz(&n, usize::MAX, Duration::from_secs(seconds), seed, true)))
        .collect();
    let failed = handles.into_iter().filter_map(|h| h.join().err()).count();
    assert_eq!(failed, 0, "{failed} target(s) failed (their failures are listed above)");
}
