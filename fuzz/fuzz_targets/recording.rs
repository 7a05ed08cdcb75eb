//! Any bytes as a recording: a `Recording` or a `DataError`, never a panic; an accepted one has
//! finite, strictly increasing times and its window either works or is refused.
#![no_main]

use libfuzzer_sys::fuzz_target;
use neolung::data::Recording;

fuzz_target!(|bytes: &[u8]| {
    if let Ok(r) = Recording::from_bytes("fuzz.csv", bytes) {
        assert!(r.t.windows(2).all(|w| w[0] < w[1]));
        assert!(r.t.iter().chain(&r.vdot).chain(&r.ppl).all(|v| v.is_finite()));
        let _ = r.window("fuzz.csv", (2.0, 4.0), 6);
    }
});
