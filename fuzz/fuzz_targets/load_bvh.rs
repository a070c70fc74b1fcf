//! Arbitrary bytes as a saved tree: the loader may reject them, never panic.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| bvhrender::fuzzing::load_bvh_bytes(data));
