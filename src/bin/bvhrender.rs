//! `bvhrender`: renders a scene through a BVH and measures it. Everything is in
//! `bvhrender::render::cli`; see `bvhrender --help`.

fn main() -> std::process::ExitCode {
    bvhrender::render::cli::main()
}
