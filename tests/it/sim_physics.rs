//! The obstacle polygons of the physics world against the true ellipses.

use irsbot::internals::geometry::{EllipticCylinder, Vec2};
use irsbot::internals::sim::physics::{
    circumscribed_polygon, polygon_deviation_bound, polygon_sides, POLYGON_TOLERANCE_M,
};
use proptest::prelude::*;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// The circumscribed N-gon contains the ellipse (so no contact is missed) and no point of
    /// its boundary lies farther than the stated bound (≤ 5 mm ≤ 1 cm) from the true ellipse.
    #[test]
    fn polygon_circumscribes_within_tolerance(
        cx in -10.0f64..10.0, cy in -10.0f64..10.0,
        a in 0.2f64..6.0, ratio in 0.1f64..1.0, yaw in -3.2f64..3.2,
    ) {
        let e = EllipticCylinder::new(Vec2::new(cx, cy), [a, a * ratio], yaw, 2.0);
        let n = polygon_sides(a, POLYGON_TOLERANCE_M);
        let bound = polygon_deviation_bound(&e, n);
        prop_assert!(bound <= POLYGON_TOLERANCE_M + 1e-12);
        prop_assert!(bound <= 0.01);
        let poly = circumscribed_polygon(&e, n);
        let mut worst: f64 = 0.0;
        for i in 0..n {
            let (p, q) = (poly[i], poly[(i + 1) % n]);
            let edge = q - p;
            let outward = Vec2::new(edge.y, -edge.x).normalize(); // CCW polygon
            // Every ellipse boundary point is on the inner side of every edge.
            for j in 0..256 {
                let b = e.boundary_point(std::f64::consts::TAU * j as f64 / 256.0);
                prop_assert!((b - p).dot(&outward) <= 1e-9, "edge {} cuts the ellipse", i);
            }
            for j in 0..=16 {
                let x = p + edge * (j as f64 / 16.0);
                let d = e.signed_distance(x);
                prop_assert!(d >= -1e-9, "polygon point inside the ellipse: {}", d);
                worst = worst.max(d);
            }
        }
        prop_assert!(worst <= bound + 1e-9, "deviation {} > bound {}", worst, bound);
        // The bound is attained: vertex 0 lies on the major axis, a·(1/cos(π/N) − 1) out.
        prop_assert!(worst >= bound - 1e-9, "deviation {} < bound {}", worst, bound);
    }
}
