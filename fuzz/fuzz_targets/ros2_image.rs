//! libFuzzer target: [`vrm_fuzz::ros2_image`].
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    vrm_fuzz::ros2_image(data);
});
