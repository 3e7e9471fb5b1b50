//! Model text -> `bondsim::check_source` -> the diagnostics rendered as `bondsim check` prints
//! them (text and `--json`). Invariants: nothing panics; a report without errors comes with a
//! checked base model; no control character other than newline and tab reaches the rendered text.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    bondsim_fuzz::on_big_stack(text.into_owned(), |t| bondsim_fuzz::check_and_render(&t));
});
