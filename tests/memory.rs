//! Memory of `check` against the size of the model file (issue 15: "memory proportional to the
//! model"). Bytes are counted by this binary's allocator, so the figure is the heap `check`
//! holds at its peak, the same on every machine (RSS adds the allocator's own slack).

mod common;
use peakmem_alloc::{PeakMemAlloc, PeakMemAllocTrait, INSTRUMENTED_SYSTEM};
use std::alloc::System;

#[global_allocator]
static ALLOCATOR: &PeakMemAlloc<System> = &INSTRUMENTED_SYSTEM;

/// The generated chain of 10^4 masses (2.25 MB of model): `check` of it (read, validate, the
/// network checks and the structure stage up to the index-1 system) held 50 times the file at
/// its peak before the stages freed their inputs and sized their lists (issue 15), 27 times
/// after. Each stage still holds 10 to 13 bytes a byte of model (docs/robustness.md).
#[test]
fn check_of_a_large_chain_holds_less_than_thirty_times_the_file() {
    let dir = common::Scratch::new("memory");
    let file = dir.join("chain.json");
    let status = std::process::Command::new(env!("CARGO_BIN_EXE_bondsim"))
        .args(["generate", "chain", "--n", "10000", "--out"])
        .arg(&file)
        .status()
        .unwrap();
    assert!(status.success());
    let text = std::fs::read_to_string(&file).unwrap();
    // Removed here, before the count: nothing of it is allocated in the measured region.
    drop(dir);
    // Counted from here: everything allocated before (the text among it) is the caller's.
    ALLOCATOR.reset_peak_memory();
    let outcome = bondsim::check_source(&text);
    let held = ALLOCATOR.get_peak_memory();
    assert!(!outcome.report.has_errors());
    assert_eq!(outcome.base.map(|b| b.components.len()), Some(30_001));
    let ratio = held as f64 / text.len() as f64;
    assert!(
        ratio < 30.0,
        "check held {held} bytes at its peak, {ratio:.1} times the {} bytes of the file",
        text.len()
    );
}
