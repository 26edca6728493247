//! Unit tests of the trace entry points on an exact rational surface.

use super::*;
use crate::intersect::accept::Accept;
use crate::render::tests::{cylinder_view, exact};
use glam::DVec3;
use std::sync::atomic::AtomicBool;

fn criteria() -> Criteria {
    Criteria {
        tol_abs: 1e-12,
        tol_depth: 0.0,
        forward: DVec3::ZERO,
        max_iter: 32,
        t_min: 1e-9,
        t_max: f64::INFINITY,
    }
}

#[test]
fn trace_camera_matches_the_closed_form() {
    let (scene, cam) = cylinder_view();
    let acc = Accel::build(&scene, DEFAULT_FLATNESS).unwrap();
    let (hits, _) = trace_camera(
        &acc,
        &scene,
        &Accept::ALL,
        &cam,
        &criteria(),
        &AtomicBool::new(false),
    )
    .unwrap();
    let mut n = 0;
    for (k, h) in hits.iter().enumerate() {
        let (o, d) = cam.ray(k / cam.width, k % cam.width);
        match exact(o, d) {
            // within 1e-3 of the border either answer is right
            Some((_, border)) if border < 1e-3 => {}
            Some((t, _)) => {
                assert!(h.is_hit(), "pixel {k}: {h:?}");
                // |F| < 1e-12 across the ray; along it the hit moves by at
                // most 1e-12 / sin(angle of incidence), well below 1e-9
                assert!((h.t - t).abs() <= 1e-9, "pixel {k}: {} vs {t}", h.t);
                n += 1;
            }
            None => assert!(!h.is_hit(), "pixel {k}: {h:?}"),
        }
    }
    assert!(n > 100, "{n}");
}

#[test]
fn the_intersector_contract_and_batches_agree_with_one_ray_traces() {
    let (scene, cam) = cylinder_view();
    let acc = Accel::build(&scene, DEFAULT_FLATNESS).unwrap();
    let c = criteria();
    let m = Martin {
        accel: &acc,
        scene: &scene,
        criteria: c,
    };
    let rays: Vec<(DVec3, DVec3)> = (0..cam.height)
        .flat_map(|i| (0..cam.width).map(move |j| (i, j)))
        .map(|(i, j)| cam.ray(i, j))
        .collect();
    let (o, d): (Vec<_>, Vec<_>) = rays.iter().copied().unzip();
    let run = |n: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .unwrap();
        pool.install(|| {
            trace(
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
    let (a, b) = (run(1), run(2));
    for (k, (&(o, d), (ha, hb))) in rays.iter().zip(a.iter().zip(&b)).enumerate() {
        let one = trace_ray(&acc, &scene, o, d, &c);
        let via = m.nearest(
            &crate::intersect::Ray {
                origin: o,
                direction: d,
            },
            c.t_min,
            c.t_max,
        );
        // bitwise: a ray's result depends on that ray only
        for h in [hb, &one, &via] {
            assert_eq!(ha.t.to_bits(), h.t.to_bits(), "ray {k}");
            assert_eq!(
                (ha.surface, ha.status, ha.iterations),
                (h.surface, h.status, h.iterations)
            );
            assert_eq!(
                (ha.u.to_bits(), ha.v.to_bits()),
                (h.u.to_bits(), h.v.to_bits())
            );
        }
    }
    // a nearer t_max than the hit hides it
    let (o, d) = cam.ray(cam.height / 2, cam.width / 2);
    let full = trace_ray(&acc, &scene, o, d, &c);
    assert!(full.is_hit());
    let cut = m.nearest(
        &crate::intersect::Ray {
            origin: o,
            direction: d,
        },
        c.t_min,
        0.5 * full.t,
    );
    assert!(!cut.is_hit());
}

#[test]
fn a_cancelled_batch_reports_interrupted() {
    let (scene, cam) = cylinder_view();
    let acc = Accel::build(&scene, DEFAULT_FLATNESS).unwrap();
    let r = trace_camera(
        &acc,
        &scene,
        &Accept::ALL,
        &cam,
        &criteria(),
        &AtomicBool::new(true),
    );
    assert_eq!(r.unwrap_err(), crate::Error::Interrupted);
}

#[test]
fn martin_honours_the_trims() {
    use crate::render::tests::{holed_exact, holed_view};
    let (scene, cam) = holed_view();
    let acc = Accel::build(&scene, DEFAULT_FLATNESS).unwrap();
    let (hits, _) = trace_camera(
        &acc,
        &scene,
        &Accept::for_scene(&scene),
        &cam,
        &criteria(),
        &AtomicBool::new(false),
    )
    .unwrap();
    let mut through = 0;
    for (k, h) in hits.iter().enumerate() {
        let (o, d) = cam.ray(k / cam.width, k % cam.width);
        let (sid, t, edge) = holed_exact(o, d);
        if edge {
            continue;
        }
        assert_eq!(h.surface, sid, "pixel {k}: {h:?}");
        if sid >= 0 {
            // tol_abs 1e-12 across the ray, rays at most ~20 degrees off the normal
            assert!((h.t - t).abs() <= 1e-11, "pixel {k}: {} vs {t}", h.t);
        }
        through += (sid == 1) as usize;
    }
    assert!(through > 100, "{through}");
}

#[test]
fn trace_window_traces_the_same_pixels_as_trace_camera() {
    let (scene, cam) = cylinder_view();
    let acc = Accel::build(&scene, DEFAULT_FLATNESS).unwrap();
    let cancel = AtomicBool::new(false);
    let (full, _) = trace_camera(&acc, &scene, &Accept::ALL, &cam, &criteria(), &cancel).unwrap();
    let key = |h: &crate::intersect::hit::Hit| {
        (
            h.t.to_bits(),
            h.surface,
            h.u.to_bits(),
            h.v.to_bits(),
            h.status as u8,
        )
    };
    for win in crate::render::tests::windows(&cam) {
        let (hits, _) =
            trace_window(&acc, &scene, &Accept::ALL, &cam, &win, &criteria(), &cancel).unwrap();
        let want: Vec<_> = (0..win.len())
            .map(|k| {
                let (i, j) = win.pixel(k);
                key(&full[i * cam.width + j])
            })
            .collect();
        assert_eq!(hits.iter().map(key).collect::<Vec<_>>(), want, "{win:?}");
    }
}

#[test]
fn a_sub_patch_far_from_the_origin_keeps_its_precision() {
    // The quarter cylinder and the camera moved by (1e6, -1e6, 1e6): the
    // certified search works relative to each sub-patch's centre, so every
    // pixel is decided as near the origin. Points of the moved patch carry
    // rounding of 1e6 * 2^-52 ~ 2e-10, so Newton's tolerance is 1e-8 here
    // (1e-12 near the origin), and t agrees with the closed form within
    // 1e-7 (the tolerance over the sine of the incidence, >= 0.1 here).
    let (scene, _) = cylinder_view();
    let off = DVec3::new(1e6, -1e6, 1e6);
    let moved = Scene::new(vec![std::sync::Arc::new(
        scene.surfaces()[0].map_points(|p| p + off),
    )]);
    let cam = crate::camera::Camera::try_look_at(
        DVec3::new(2.5, 2.0, 0.9) + off,
        DVec3::new(0.5, 0.5, 0.5) + off,
        DVec3::Z,
        false,
        50.0,
        32,
        24,
        0.01,
        f64::INFINITY,
    )
    .unwrap();
    let acc = Accel::build(&moved, DEFAULT_FLATNESS).unwrap();
    let c = Criteria {
        tol_abs: 1e-8,
        ..criteria()
    };
    let (hits, _) = trace_camera(
        &acc,
        &moved,
        &Accept::ALL,
        &cam,
        &c,
        &AtomicBool::new(false),
    )
    .unwrap();
    let mut n = 0;
    for (k, h) in hits.iter().enumerate() {
        assert_ne!(h.status, crate::intersect::Status::Unresolved, "pixel {k}");
        let (o, d) = cam.ray(k / cam.width, k % cam.width);
        match exact(o - off, d) {
            Some((_, border)) if border < 1e-3 => {}
            Some((t, _)) => {
                assert!(h.is_hit(), "pixel {k}: {h:?}");
                assert!((h.t - t).abs() <= 1e-7, "pixel {k}: {} vs {t}", h.t);
                n += 1;
            }
            None => assert!(!h.is_hit(), "pixel {k}: {h:?}"),
        }
    }
    assert!(n > 100, "{n}");
}
