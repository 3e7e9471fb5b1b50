//! Value text -> `expr::parse` -> `symbolic::simplify` and `diff` -> `Display` -> `parse`,
//! with the properties of `bondsim_fuzz::exprcheck` asserted. The first 8 bytes place the
//! unknowns; the rest is the text.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    bondsim_fuzz::on_big_stack(data.to_vec(), |d| bondsim_fuzz::exprcheck::run(&d));
});
