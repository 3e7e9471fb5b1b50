//! Structure-aware: a generated model (`bondsim_fuzz::gen`: a random network of the library's
//! components, random values, variants, a short transient) -> `check_source`, `compile_source`
//! for the base model and each variant (with a `--set`), and for one model in 16 that compiles,
//! the transient itself (at most 10 ms of model time).
#![no_main]

use bondsim_fuzz::gen::GenModel;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|m: GenModel| {
    bondsim_fuzz::on_big_stack(m, |m| {
        bondsim_fuzz::compile_generated(&m);
    });
});
