//! Arbitrary bytes as a saved two-level tree: the loader may reject them, never panic, and a
//! tree it accepts answers as brute force over its instances' own triangles.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| bvhrender::fuzzing::load_two_level_bytes(data));
