//! libFuzzer target: [`vrm_fuzz::joint_state`].
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    vrm_fuzz::joint_state(data);
});
