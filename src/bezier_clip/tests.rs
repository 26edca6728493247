//! Unit tests of Bézier clipping on exact rational surfaces.

use super::*;
use crate::geometry::surface::fixtures::quarter_cylinder;
use crate::render::tests::{cylinder_view, exact, holed_exact, holed_view};
use std::sync::Arc;

fn criteria(tol: f64) -> Criteria {
    Criteria {
        tol_abs: tol,
        tol_depth: 0.0,
        forward: DVec3::ZERO,
        max_iter: 32,
        t_min: 1e-9,
        t_max: f64::INFINITY,
    }
}

#[test]
fn camera_rays_meet_the_closed_form() {
    let (scene, cam) = cylinder_view();
    let acc = ClipAccel::build(&scene).unwrap();
    let c = criteria(1e-12);
    let (hits, _) = trace_window(
        &acc,
        &scene,
        &Accept::ALL,
        &cam,
        &Window::full(&cam),
        &c,
        &AtomicBool::new(false),
    )
    .unwrap();
    let mut n = 0;
    for (k, h) in hits.iter().enumerate() {
        let (o, d) = cam.ray(k / cam.width, k % cam.width);
        match exact(o, d) {
            // within 1e-9 of the border either answer is right
            Some((_, border)) if border < 1e-9 => {}
            Some((t, _)) => {
                assert!(h.is_hit(), "pixel {k}: {h:?}");
                // tol 1e-12 off the ray; along it at most tol / cos of the
                // incidence angle (>= 0.1 here)
                assert!((h.t - t).abs() < 1e-10, "pixel {k}: {} vs {t}", h.t);
                n += 1;
            }
            None => assert_eq!(h.status, Status::NoSeed, "pixel {k}: {h:?}"),
        }
    }
    assert!(n > 100, "{n} hits");
}

#[test]
fn a_ray_through_the_cylinder_wall_twice_has_both_hits_in_order() {
    // the quarter cylinder seen along y = x from inside the first quadrant
    // through the wall: z = 0.5, from (0.2, 0.9) along +x: it leaves the
    // unit circle at x = sqrt(1 - 0.81)
    let scene = Scene::new(vec![Arc::new(quarter_cylinder())]);
    let acc = ClipAccel::build(&scene).unwrap();
    let o = DVec3::new(-2.0, 0.9, 0.5);
    let d = DVec3::X;
    let (roots, status, _, _) = trace::all(&acc, &scene, &Accept::ALL, o, d, &criteria(1e-12));
    assert_eq!(status, Status::Converged);
    // x >= 0 only: one crossing at x = +sqrt(0.19)
    assert_eq!(roots.len(), 1, "{roots:?}");
    assert!((roots[0].t - (2.0 + 0.19f64.sqrt())).abs() < 1e-10);
    // a ray along the wall's chord meets it twice: y = 0.8 - 0.5 x ...
    let o = DVec3::new(0.0, 1.2, 0.5);
    let d = DVec3::new(1.0, -1.0, 0.0).normalize();
    let (roots, _, _, _) = trace::all(&acc, &scene, &Accept::ALL, o, d, &criteria(1e-12));
    // x^2 + (1.2 - x)^2 = 1: x = 0.6 -+ sqrt(0.14)
    let xs = [0.6 - 0.14f64.sqrt(), 0.6 + 0.14f64.sqrt()];
    assert_eq!(roots.len(), 2, "{roots:?}");
    for (r, x) in roots.iter().zip(xs) {
        assert!((r.t - x * 2f64.sqrt()).abs() < 1e-10, "{r:?} vs {x}");
        assert!(r.bound < 1e-9, "{r:?}");
    }
}

#[test]
fn a_tangent_ray_has_one_double_root() {
    // the line x = 1/sqrt2 + s/sqrt2, y = 1/sqrt2 - s/sqrt2 touches the
    // unit circle at 45 degrees
    let scene = Scene::new(vec![Arc::new(quarter_cylinder())]);
    let acc = ClipAccel::build(&scene).unwrap();
    let h = std::f64::consts::FRAC_1_SQRT_2;
    let d = DVec3::new(h, -h, 0.0);
    let o = DVec3::new(h, h, 0.5) - 2.0 * d;
    let (roots, status, _, _) = trace::all(&acc, &scene, &Accept::ALL, o, d, &criteria(1e-10));
    assert_eq!(status, Status::Converged);
    assert_eq!(roots.len(), 1, "{roots:?}");
    // within its own error bound of the touching point (t = 2)
    assert!(
        (roots[0].t - 2.0).abs() <= roots[0].bound + 1e-9,
        "{:?}",
        roots[0]
    );
}

#[test]
fn trims_are_honoured() {
    let (scene, cam) = holed_view();
    let acc = ClipAccel::build(&scene).unwrap();
    let (hits, _) = trace_window(
        &acc,
        &scene,
        &Accept::for_scene(&scene),
        &cam,
        &Window::full(&cam),
        &criteria(1e-12),
        &AtomicBool::new(false),
    )
    .unwrap();
    for (k, h) in hits.iter().enumerate() {
        let (o, d) = cam.ray(k / cam.width, k % cam.width);
        let (sid, t, edge) = holed_exact(o, d);
        if edge {
            continue;
        }
        assert_eq!(h.surface, sid, "pixel {k}");
        if sid >= 0 {
            // planes: t exact up to tol / cos (cos >= 0.9 here)
            assert!((h.t - t).abs() < 1e-10, "pixel {k}");
        }
    }
}

#[test]
fn batches_do_not_depend_on_the_thread_count() {
    let (scene, cam) = cylinder_view();
    let acc = ClipAccel::build(&scene).unwrap();
    let (o, d): (Vec<_>, Vec<_>) = (0..cam.width * cam.height)
        .map(|k| cam.ray(k / cam.width, k % cam.width))
        .unzip();
    let c = criteria(1e-12);
    let run = |n: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .unwrap();
        pool.install(|| {
            trace_all(
                &acc,
                &scene,
                &Accept::ALL,
                &o,
                &d,
                &c,
                &AtomicBool::new(false),
            )
            .unwrap()
            .0
        })
    };
    let (a, b) = (run(1), run(3));
    assert_eq!(a.offsets, b.offsets);
    assert!(a
        .roots
        .iter()
        .zip(&b.roots)
        .all(|(x, y)| x.t.to_bits() == y.t.to_bits() && x.u.to_bits() == y.u.to_bits()));
}
