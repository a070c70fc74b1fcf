//! Arbitrary bytes as a saved wide tree: the loader may reject them, never panic, and a tree
//! it accepts answers as brute force over its own triangles.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| bvhrender::fuzzing::load_wide_bytes(data));
