//! libFuzzer target: [`vrm_fuzz::plan_request`].
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    vrm_fuzz::plan_request(data);
});
