//! End-to-end tests live in tests/tests; this library holds what they share with the long-run
//! examples (the fuzzer).

pub mod fuzz;

/// The `virl` binary the suite runs: the tests run from `<target>/<profile>/deps/`, the binary is
/// in `<target>/<profile>/` (built by `cargo test --workspace`).
pub fn virl_path() -> std::path::PathBuf {
    let exe = std::env::current_exe().expect("test binary path");
    let dir = exe.parent().and_then(std::path::Path::parent).expect("target folder");
    let bin = dir.join(format!("virl{}", std::env::consts::EXE_SUFFIX));
    assert!(bin.exists(), "{} is missing: run the suite with `cargo test --workspace`", bin.display());
    bin
}
