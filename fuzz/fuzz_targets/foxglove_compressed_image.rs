//! libFuzzer target: [`vrm_fuzz::foxglove_compressed_image`].
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    vrm_fuzz::foxglove_compressed_image(data);
});
