//! Geometry: exact ellipse distances, segment minima, footprint chords and the 3D LOS test,
//! against hand-computed cases and brute-force samplers.

use irsbot::internals::geometry::{line_of_sight, EllipticCylinder, Vec2, Vec3};
use proptest::prelude::*;

/// O1 of the paper world: centre (25, 19), semi-axes 3 × 2, yaw 0, 2 m tall.
fn o1() -> EllipticCylinder {
    EllipticCylinder::new(Vec2::new(25.0, 19.0), [3.0, 2.0], 0.0, 2.0)
}

// ------------------------------------------------------------------ hand-computed LOS cases

#[test]
fn ray_just_over_the_top_is_clear() {
    // A level ray at 2.001 m over the centre line of a 2 m cylinder.
    let o = o1();
    let a = Vec3::new(20.0, 19.0, 2.001);
    let b = Vec3::new(30.0, 19.0, 2.001);
    assert!(!o.blocks(a, b));
    // ... and 1 mm lower it is blocked.
    assert!(o.blocks(Vec3::new(20.0, 19.0, 1.999), Vec3::new(30.0, 19.0, 1.999)));
}

#[test]
fn rising_ray_blocked_only_where_it_enters_below_the_top() {
    // Ray from (20, 19, 0.5) to (30, 19, z1): it enters the footprint at x = 22 (t = 0.2),
    // where z = 0.5 + 0.2 (z1 − 0.5). Blocked iff that is below 2, i.e. z1 < 8.
    let o = o1();
    assert!(o.blocks(Vec3::new(20.0, 19.0, 0.5), Vec3::new(30.0, 19.0, 7.99)));
    assert!(!o.blocks(Vec3::new(20.0, 19.0, 0.5), Vec3::new(30.0, 19.0, 8.01)));
    // Falling the other way: it leaves at x = 28 (t = 0.8): z = z0 + 0.8 (0.5 − z0) < 2 iff z0 < 8.
    assert!(o.blocks(Vec3::new(20.0, 19.0, 7.99), Vec3::new(30.0, 19.0, 0.5)));
    assert!(!o.blocks(Vec3::new(20.0, 19.0, 8.01), Vec3::new(30.0, 19.0, 0.5)));
}

#[test]
fn ray_grazing_the_side() {
    // The ellipse's top point is (25, 21); a horizontal ray at y = 21 ± 1 mm.
    let o = o1();
    let low = 1.0;
    assert!(!o.blocks(Vec3::new(20.0, 21.001, low), Vec3::new(30.0, 21.001, low)));
    assert!(o.blocks(Vec3::new(20.0, 20.999, low), Vec3::new(30.0, 20.999, low)));
}

#[test]
fn tangent_ray_is_clear() {
    // Exactly tangent at (25, 21): touching a single boundary point does not block.
    let o = o1();
    assert!(!o.blocks(Vec3::new(20.0, 21.0, 1.0), Vec3::new(30.0, 21.0, 1.0)));
    // A tangent to a rotated ellipse: the line through the boundary point p along the tangent.
    let r = EllipticCylinder::new(Vec2::new(3.0, 4.0), [3.0, 2.0], 0.6, 2.0);
    let th = 1.1_f64;
    let p = r.boundary_point(th);
    let tangent = r.boundary_point(th + 1e-6) - r.boundary_point(th - 1e-6);
    let t = tangent.normalize() * 5.0;
    assert!(!r.blocks(
        Vec3::new(p.x - t.x, p.y - t.y, 0.5),
        Vec3::new(p.x + t.x, p.y + t.y, 0.5)
    ));
}

#[test]
fn segment_entirely_inside_the_footprint_but_above_is_clear() {
    let o = o1();
    assert!(!o.blocks(Vec3::new(24.0, 19.0, 2.5), Vec3::new(26.0, 19.5, 3.0)));
    // The same footprint chord below the top is blocked.
    assert!(o.blocks(Vec3::new(24.0, 19.0, 1.5), Vec3::new(26.0, 19.5, 1.0)));
}

#[test]
fn segment_ending_before_the_obstacle_is_clear() {
    let o = o1();
    assert!(!o.blocks(Vec3::new(15.0, 19.0, 0.5), Vec3::new(21.9, 19.0, 0.5)));
    assert!(o.blocks(Vec3::new(15.0, 19.0, 0.5), Vec3::new(22.1, 19.0, 0.5)));
}

#[test]
fn line_of_sight_checks_every_obstacle() {
    let obs = [
        o1(),
        EllipticCylinder::new(Vec2::new(10.0, 19.0), [1.0, 1.0], 0.0, 2.0),
    ];
    let a = Vec3::new(5.0, 19.0, 0.5);
    assert!(!line_of_sight(&obs, a, Vec3::new(15.0, 19.0, 0.5)));
    assert!(line_of_sight(&obs, a, Vec3::new(15.0, 25.0, 0.5)));
    assert!(line_of_sight(&[], a, Vec3::new(40.0, 19.0, 0.5)));
}

// ------------------------------------------------------------------ erratum 3.1

#[test]
fn obstacle_linearisation_needs_the_factor_two() {
    // DESIGN §3.1: on O1, q0 = (25, 16.123) and q = (25, 17.123).
    let o = o1();
    let ds = 1.35;
    let q0 = Vec2::new(25.0, 16.123);
    let q = Vec2::new(25.0, 17.123);
    let f0 = o.quad_form(q0);
    // Axis-aligned at (25, 19), semi-axes (3, 2): f(q0) = (0/3)² + ((16.123 − 19)/2)² = 2.0693.
    let want = ((16.123f64 - 19.0) / 2.0).powi(2);
    assert!((f0 - want).abs() < 1e-12, "f(q0) = {f0}, want {want}");
    // The paper's form (no factor 2) accepts q, which is inside the obstacle itself.
    let paper_grad = o.quad_form_gradient(q0) / 2.0;
    let paper_lin = f0 + paper_grad.dot(&(q - q0));
    assert!(
        (paper_lin - ds).abs() < 1e-3,
        "paper's linearisation {paper_lin}"
    );
    assert!(o.quad_form(q) < 1.0);
    // The correct first-order expansion under-estimates f, so it rejects q.
    let lin = f0 + o.quad_form_gradient(q0).dot(&(q - q0));
    assert!(lin < ds);
    assert!(lin <= o.quad_form(q) + 1e-12);
}

// ------------------------------------------------------------------ properties

fn ellipse() -> impl Strategy<Value = EllipticCylinder> {
    (
        -5.0..5.0f64,
        -5.0..5.0f64,
        0.2..4.0f64,
        0.2..4.0f64,
        -4.0..4.0f64,
        0.5..4.0f64,
    )
        .prop_map(|(x, y, a, b, yaw, h)| EllipticCylinder::new(Vec2::new(x, y), [a, b], yaw, h))
}

fn point() -> impl Strategy<Value = Vec2> {
    (-12.0..12.0f64, -12.0..12.0f64).prop_map(|(x, y)| Vec2::new(x, y))
}

/// Independent chord: solve f(p0 + t d) = 1 with the quadratic formula.
fn analytic_chord(o: &EllipticCylinder, p0: Vec2, p1: Vec2) -> Option<(f64, f64)> {
    let d = p1 - p0;
    let e = p0 - o.center;
    let pinv = o.p_inv();
    let a = d.dot(&(pinv * d));
    let b = 2.0 * e.dot(&(pinv * d));
    let c = e.dot(&(pinv * e)) - 1.0;
    let disc = b * b - 4.0 * a * c;
    if disc <= 0.0 || a <= 0.0 {
        return None;
    }
    let t0 = (-b - disc.sqrt()) / (2.0 * a);
    let t1 = (-b + disc.sqrt()) / (2.0 * a);
    let (t0, t1) = (t0.max(0.0), t1.min(1.0));
    (t1 > t0).then_some((t0, t1))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn signed_distance_matches_a_boundary_sampler(o in ellipse(), q in point()) {
        let n = 20_000;
        let brute = (0..n)
            .map(|i| (o.boundary_point(std::f64::consts::TAU * i as f64 / n as f64) - q).norm())
            .fold(f64::INFINITY, f64::min);
        let exact = o.signed_distance(q);
        // Samples are at most `step` apart along the boundary, so the nearest one is within
        // step/2 of the true closest point (triangle inequality).
        let step = std::f64::consts::TAU * o.semi_axes[0].max(o.semi_axes[1]) / n as f64;
        prop_assert!(exact.abs() <= brute + 1e-9);
        prop_assert!(brute - exact.abs() <= 0.5 * step + 1e-9, "exact {exact}, brute {brute}");
        prop_assert_eq!(exact < 0.0, o.quad_form(q) < 1.0);
    }

    #[test]
    fn segment_minima_match_a_sampler(o in ellipse(), p0 in point(), p1 in point()) {
        let n = 4000;
        let samples: Vec<Vec2> = (0..=n).map(|i| p0 + (p1 - p0) * (i as f64 / n as f64)).collect();
        let (t, f) = o.segment_min_quad_form(p0, p1);
        let brute_f = samples.iter().map(|&p| o.quad_form(p)).fold(f64::INFINITY, f64::min);
        prop_assert!(f <= brute_f + 1e-9);
        prop_assert!((0.0..=1.0).contains(&t));
        prop_assert!((o.quad_form(p0 + (p1 - p0) * t) - f).abs() < 1e-9);
        let (_, dmin) = o.segment_signed_distance(p0, p1);
        let brute_d = samples.iter().map(|&p| o.signed_distance(p)).fold(f64::INFINITY, f64::min);
        prop_assert!(dmin <= brute_d + 1e-9);
        let spacing = (p1 - p0).norm() / n as f64;
        prop_assert!(brute_d - dmin <= spacing + 1e-9, "exact {dmin}, brute {brute_d}");
    }

    #[test]
    fn chord_matches_the_quadratic_formula(o in ellipse(), p0 in point(), p1 in point()) {
        let exact = o.chord(p0, p1);
        let analytic = analytic_chord(&o, p0, p1);
        match (exact, analytic) {
            (Some((a0, a1)), Some((b0, b1))) => {
                prop_assert!((a0 - b0).abs() < 1e-7 && (a1 - b1).abs() < 1e-7,
                    "parry {:?} vs analytic {:?}", (a0, a1), (b0, b1));
            }
            (None, None) => {}
            // Only a chord of negligible length may be seen by one and not the other.
            (Some((a0, a1)), None) => prop_assert!((a1 - a0) * (p1 - p0).norm() < 1e-6),
            (None, Some((b0, b1))) => prop_assert!((b1 - b0) * (p1 - p0).norm() < 1e-6),
        }
    }

    #[test]
    fn los_matches_a_brute_force_sampler(
        o in ellipse(), p0 in point(), p1 in point(), z0 in 0.0..6.0f64, z1 in 0.0..6.0f64,
    ) {
        let a = Vec3::new(p0.x, p0.y, z0);
        let b = Vec3::new(p1.x, p1.y, z1);
        let n = 20_000;
        // Depth of a sample inside the solid cylinder: positive inside.
        let depth = |t: f64| {
            let p = p0 + (p1 - p0) * t;
            let z = z0 + (z1 - z0) * t;
            (1.0 - o.quad_form(p)).min(o.height_m - z)
        };
        let best = (0..=n).map(|i| depth(i as f64 / n as f64)).fold(f64::NEG_INFINITY, f64::max);
        let blocked = o.blocks(a, b);
        // Sound: a sample strictly inside means blocked.
        if best > 0.0 {
            prop_assert!(blocked, "a sample is {best} inside but blocks() said clear");
        }
        // Complete, away from the boundary: blocked with a clear margin means some sample
        // well inside (a margin of 1e-2 in the depth is far above the sampling error).
        if blocked {
            prop_assert!(best > -1e-2 * (1.0 + (p1 - p0).norm()), "blocked but best depth {best}");
        }
    }
}

proptest::proptest! {
    /// The pruned nearest signed distance is exactly the minimum over every obstacle (the
    /// episode's clearance, bit for bit).
    #[test]
    fn nearest_signed_distance_is_the_exact_minimum(
        obs in proptest::collection::vec(
            ((-20.0f64..20.0, -20.0f64..20.0), (0.05f64..5.0, 0.05f64..5.0), -3.2f64..3.2),
            0..8,
        ),
        q in (-25.0f64..25.0, -25.0f64..25.0),
    ) {
        let obstacles: Vec<irsbot::internals::geometry::EllipticCylinder> = obs
            .iter()
            .map(|&((x, y), (a, b), yaw)| {
                irsbot::internals::geometry::EllipticCylinder::new(irsbot::internals::geometry::Vec2::new(x, y), [a, b], yaw, 1.0)
            })
            .collect();
        let q = irsbot::internals::geometry::Vec2::new(q.0, q.1);
        let want = obstacles
            .iter()
            .map(|o| o.signed_distance(q))
            .fold(None, |m: Option<f64>, c| Some(m.map_or(c, |m| m.min(c))));
        let got = irsbot::internals::geometry::nearest_signed_distance(&obstacles, q);
        proptest::prop_assert_eq!(want.map(f64::to_bits), got.map(f64::to_bits));
    }
}

/// A triangle's three corners, with a chance of a degenerate one (a waiting robot's corner:
/// equal points, or three collinear points).
fn triangle() -> impl Strategy<Value = [Vec2; 3]> {
    (point(), point(), point(), 0..3usize, 0.0..1.0f64).prop_map(|(a, b, c, kind, t)| match kind {
        0 => [a, b, c],
        1 => [a, a, a],
        _ => [a, b, a + t * (b - a)],
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// The exact minimum of the quadratic form over a closed triangle: attained at the point
    /// returned (which lies in the triangle), and no barycentric sample of the triangle is
    /// lower. The sampling grid of step h is within h·diameter of every point, and f grows at
    /// most ‖∇f‖ = 2‖P⁻¹(q − c)‖ per metre, so f at the returned point may exceed the
    /// samples' minimum by nothing (it is the exact minimum), and the samples may exceed it by
    /// up to the Lipschitz step.
    #[test]
    fn triangle_minimum_is_exact_and_degenerate_triangles_have_no_inside(
        o in ellipse(),
        pts in triangle(),
    ) {
        let (q, f) = o.triangle_min_quad_form(pts);
        prop_assert!((o.quad_form(q) - f).abs() <= 1e-9 * (1.0 + f.abs()), "f {f} at q");
        let n = 60;
        let mut sampled = f64::INFINITY;
        for i in 0..=n {
            for j in 0..=(n - i) {
                let (u, v) = (i as f64 / n as f64, j as f64 / n as f64);
                let p = pts[0] + u * (pts[1] - pts[0]) + v * (pts[2] - pts[0]);
                sampled = sampled.min(o.quad_form(p));
            }
        }
        prop_assert!(f <= sampled + 1e-9 * (1.0 + sampled), "exact {f} above a sample {sampled}");
        // The returned point is in the triangle: a convex combination of its corners, up to
        // rounding (for a degenerate triangle, on its segment or its point).
        let diam = (pts[0] - pts[1]).norm().max((pts[1] - pts[2]).norm()).max((pts[2] - pts[0]).norm());
        let on_edges = [(pts[0], pts[1]), (pts[1], pts[2]), (pts[2], pts[0])].iter().any(|&(a, b)| {
            let d = b - a;
            let t = if d.norm_squared() > 0.0 { ((q - a).dot(&d) / d.norm_squared()).clamp(0.0, 1.0) } else { 0.0 };
            (a + t * d - q).norm() <= 1e-9 * (1.0 + diam)
        });
        prop_assert!(f == 0.0 || on_edges, "minimum off the edges at f = {f}");
        if f == 0.0 {
            prop_assert!(q == o.center);
            // The centre is really in the triangle (not on the line of a flat one outside it).
            let cross = |a: Vec2, b: Vec2, c: Vec2| (b - a).perp(&(c - a));
            let area = cross(pts[0], pts[1], pts[2]);
            prop_assert!(area != 0.0, "a degenerate triangle reported the centre inside");
        }
    }
}
