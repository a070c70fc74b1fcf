//! Embree 3's views (`--features bench-embree`): its scene of `RTC_BUILD_QUALITY_MEDIUM`,
//! built on a device of one thread, traced with `rtcIntersect1` / `rtcOccluded1` and, in the
//! batch groups, `rtcIntersect16` / `rtcOccluded16` on the renderer's 4×4 tiles. Its triangle
//! test is neither watertight nor our rounding, so it may disagree on rays through shared
//! edges (counted, at most 1 in 10⁴ + 1).

use bvhrender::geometry::{Ray, Triangle};

use super::check::Answer;
use super::embree::{Device, Scene};
use super::{time, BatchTracer, BatchView, BuildView, Query, Singles, Tolerance, Tracer, View};

impl Tracer for Scene {
    fn trace(&self, query: Query, ray: &Ray, _: &obvhs::ray::Ray) -> Answer {
        match query {
            Query::Closest => self.closest_hit(ray),
            Query::Occluded => Query::occluded(self.any_hit(ray)),
        }
    }
}

/// The packets of sixteen.
struct Packets<'a>(&'a Scene);

impl BatchTracer for Packets<'_> {
    fn trace_batch(&self, query: Query, rays: &[Ray], _: &[obvhs::ray::Ray], out: &mut [Answer]) {
        match query {
            Query::Closest => self.0.closest_hits16(rays, out),
            Query::Occluded => {
                let mut any = vec![false; rays.len()];
                self.0.any_hits16(rays, &mut any);
                for (h, o) in any.into_iter().zip(out) {
                    *o = Query::occluded(h);
                }
            }
        }
    }
}

/// Builds the scene the query groups trace, printing its build time.
pub fn scene(tris: &[Triangle]) -> Scene {
    let device = Device::new(1);
    let (scene, t) = time(|| device.scene(tris));
    eprintln!(
        "  {:<28} build {:>9.2} ms  (one thread; SAH and tree size not exposed)",
        "embree medium",
        t.as_secs_f64() * 1e3
    );
    scene
}

pub fn view(scene: &Scene) -> View<'_> {
    View {
        name: "embree-medium".into(),
        tracer: Box::new(scene),
        tolerance: Tolerance::SharedEdges { extra: 1 },
    }
}

pub fn batch_views(scene: &Scene) -> Vec<BatchView<'_>> {
    vec![
        BatchView {
            name: "embree-medium".into(),
            tracer: Box::new(Singles(scene)),
        },
        BatchView {
            name: "embree-medium-16".into(),
            tracer: Box::new(Packets(scene)),
        },
    ]
}

/// One build thread; the copy into Embree's own buffers is inside the timing (a memcpy-like
/// loop, well under 1 % of the build).
pub fn build_views(tris: &[Triangle]) -> Vec<BuildView<'_>> {
    let device = Device::new(1);
    vec![BuildView {
        name: "embree-medium".into(),
        build: Box::new(move || {
            drop(device.scene(tris));
            tris.len()
        }),
    }]
}
