//! Large meshes: what loading and building cost, each step on its own, for
//! `docs/benchmarks.md` ("Large meshes").
//!
//! ```text
//! cargo run --release --example bigmesh -- tobj FILE.obj     # tobj alone, the loader's options
//! cargo run --release --example bigmesh -- load FILE.obj     # bvhrender::scene::load
//! cargo run --release --example bigmesh -- kernel FILE.obj   # load, then WideBvh::new
//! cargo run --release --example bigmesh -- scaling FILE.obj  # the build on 1 and 2 threads
//! ```
//!
//! Each mode prints its wall-clock time; run it under `/usr/bin/time -v` for the peak
//! resident set. `kernel` is the baseline of the renderer's memory: the triangles and the
//! wide tree, nothing else. `scaling` builds the wide tree (`WideBvh::new` with
//! `WideParams::fast_build()`) in rayon pools of one and two threads, best of three each
//! (`BIGMESH_ROUNDS=n` for n), and checks that both trees are identical.

use std::path::Path;
use std::time::Instant;

use bvhrender::bvh::wide::{WideBvh, WideParams};
use bvhrender::geometry::Triangle;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [mode, file] = &args[..] else {
        eprintln!("usage: bigmesh tobj|load|kernel|scaling FILE.obj");
        std::process::exit(2);
    };
    let path = Path::new(file);
    match mode.as_str() {
        "tobj" => {
            let start = Instant::now();
            let options = tobj::LoadOptions {
                triangulate: true,
                single_index: true,
                ignore_points: true,
                ignore_lines: true,
            };
            let (models, _) = tobj::load_obj(path, &options).expect("tobj loads the file");
            let tris: usize = models.iter().map(|m| m.mesh.indices.len() / 3).sum();
            println!(
                "tobj: {tris} triangles in {:.3} s",
                start.elapsed().as_secs_f64()
            );
        }
        "load" => {
            let start = Instant::now();
            let scene = bvhrender::scene::load(path).expect("the scene loads");
            println!(
                "load: {} shapes in {:.3} s",
                scene.shapes.len(),
                start.elapsed().as_secs_f64()
            );
        }
        "kernel" => {
            let start = Instant::now();
            let tris = triangles(path);
            let loaded = start.elapsed().as_secs_f64();
            let wide = WideBvh::new(&tris, &WideParams::fast_build()).expect("the tree builds");
            println!(
                "kernel: {} triangles, loaded in {loaded:.3} s, built in {:.3} s, {} node bytes",
                wide.prim_count(),
                start.elapsed().as_secs_f64() - loaded,
                wide.memory_bytes()
            );
        }
        "scaling" => {
            let tris = triangles(path);
            let rounds: usize = std::env::var("BIGMESH_ROUNDS")
                .ok()
                .and_then(|r| r.parse().ok())
                .unwrap_or(3);
            let mut trees = Vec::new();
            let mut best = Vec::new();
            for threads in [1, 2] {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .expect("a thread pool");
                let mut fastest = f64::INFINITY;
                let mut tree = None;
                for _ in 0..rounds.max(1) {
                    let start = Instant::now();
                    let wide = pool
                        .install(|| WideBvh::new(&tris, &WideParams::fast_build()))
                        .expect("the tree builds");
                    fastest = fastest.min(start.elapsed().as_secs_f64());
                    tree = Some(wide);
                }
                println!("build, {threads} thread(s): {fastest:.3} s (best of {rounds})");
                best.push(fastest);
                trees.push(tree.expect("built"));
            }
            let same = trees[0].blocks() == trees[1].blocks()
                && trees[0].nodes4() == trees[1].nodes4()
                && trees[0].nodes8() == trees[1].nodes8()
                && trees[0].depth() == trees[1].depth();
            println!(
                "scaling 1 -> 2 threads: {:.2}x, trees identical: {same}",
                best[0] / best[1]
            );
        }
        other => {
            eprintln!("unknown mode '{other}': expected tobj, load, kernel or scaling");
            std::process::exit(2);
        }
    }
}

/// The scene's triangles, the scene itself dropped.
fn triangles(path: &Path) -> Vec<Triangle> {
    let scene = bvhrender::scene::load(path).expect("the scene loads");
    scene.triangles()
}
