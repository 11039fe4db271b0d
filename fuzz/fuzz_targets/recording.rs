//! libFuzzer target: [`vrm_fuzz::recording`].
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    vrm_fuzz::recording(data);
});
