//! End-to-end tests live in tests/tests; this library holds what they share with the long-run
//! examples (the fuzzer).

pub mod fuzz;
