//! Obstacle shadows as convex sets (DESIGN §6.2): `Shadow::contains` against the exact 3D LOS
//! test, the projection and supporting half-plane against samplers and an independent signed
//! distance (the support function), and the drawing polygon.
//!
//! Tolerances. Coordinates here are at most ~10² m, so one rounding is ~10²·2⁻⁵² ≈ 2·10⁻¹⁴ m;
//! the LOS test's own grazing threshold (a footprint chord of at most 10⁻⁹ m counts as clear)
//! corresponds to a depth of ℓ²/(8ρ) < 10⁻¹⁸ m into the footprint. The two membership tests
//! can therefore disagree only at points within rounding of ∂S (where `contains` is closed and
//! `blocks` treats grazing as clear); MARGIN = 10⁻⁹ m, about 10⁴ roundings, is the band such
//! points are excluded from, and every excluded point is counted and bounded. The projection's
//! target accuracy is 10⁻⁹ m (the task's), and the tests use that for the projection itself.

use irsbot::internals::geometry::shadow::{shadows_of, Shadow};
use irsbot::internals::geometry::{line_of_sight, EllipticCylinder, Vec2, Vec3};
use proptest::prelude::*;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The band around ∂S where the two exact membership tests may disagree (see the module doc).
const MARGIN: f64 = 1e-9;
/// The accuracy asked of the projection (m).
const PROJ_TOL: f64 = 1e-9;

/// Signed distance from `q` to S (negative inside), independent of `Shadow`'s own geometry:
/// sd(q) = max over unit n of n·q − h_S(n), with the support function of the union of
/// homothets h_S(n) = max over λ ∈ {λ_min, λ_max} of n·s + λ(h_E(n) − n·s) (linear in λ),
/// h_E(n) = n·c + √(nᵀPn), and h_S(n) = ∞ when λ_max = ∞ and h_E(n) > n·s. Maximised over a
/// grid of 4096 directions and refined by golden section around the best (to ~10⁻¹³ rad).
fn support_sd(sh: &Shadow, q: Vec2) -> f64 {
    let o = sh.obstacle();
    let p = o.p();
    let s = sh.site();
    let (lo, hi) = (sh.lambda_min(), sh.lambda_max());
    let f = |th: f64| {
        let n = Vec2::new(th.cos(), th.sin());
        let he = n.dot(&o.center) + n.dot(&(p * n)).sqrt();
        let k = he - n.dot(&s);
        let hs = if hi.is_finite() {
            n.dot(&s) + (lo * k).max(hi * k)
        } else if k > 0.0 {
            f64::INFINITY
        } else {
            n.dot(&s) + lo * k
        };
        n.dot(&q) - hs
    };
    let m = 4096;
    let step = std::f64::consts::TAU / m as f64;
    let (mut best_i, mut best) = (0, f64::NEG_INFINITY);
    for i in 0..m {
        let v = f(i as f64 * step);
        if v > best {
            best = v;
            best_i = i;
        }
    }
    if best == f64::NEG_INFINITY {
        return f64::NEG_INFINITY; // S is the whole plane
    }
    let (mut a, mut b) = ((best_i as f64 - 1.0) * step, (best_i as f64 + 1.0) * step);
    let r = (5f64.sqrt() - 1.0) / 2.0;
    let (mut x1, mut x2) = (b - r * (b - a), a + r * (b - a));
    let (mut f1, mut f2) = (f(x1), f(x2));
    for _ in 0..60 {
        if f1 >= f2 {
            b = x2;
            x2 = x1;
            f2 = f1;
            x1 = b - r * (b - a);
            f1 = f(x1);
        } else {
            a = x1;
            x1 = x2;
            f1 = f2;
            x2 = a + r * (b - a);
            f2 = f(x2);
        }
    }
    best.max(f1).max(f2)
}

/// One random (obstacle, site, antenna height) case of kind `kind` (0..7): general, unbounded
/// (h ≥ z_s), h barely above z_r, a rotated thin ellipse, the site over the footprint (bounded
/// and unbounded), the site barely outside the footprint, the site below the antenna.
fn random_case(rng: &mut ChaCha8Rng, kind: usize) -> (EllipticCylinder, Vec3, f64) {
    let z_r = rng.random_range(0.2..1.0);
    let c = Vec2::new(rng.random_range(5.0..45.0), rng.random_range(5.0..25.0));
    let mut axes = [rng.random_range(0.3..4.0), rng.random_range(0.3..4.0)];
    let yaw = rng.random_range(-3.2..3.2);
    let mut s = Vec2::new(rng.random_range(0.0..50.0), rng.random_range(0.0..30.0));
    let mut z_s = rng.random_range(1.5..6.0);
    let mut h = rng.random_range(z_r..z_s);
    match kind {
        1 => h = rng.random_range(z_s..z_s + 3.0),
        2 => h = z_r + rng.random_range(1e-7..1e-3),
        3 => axes = [rng.random_range(2.0..6.0), rng.random_range(0.05..0.2)],
        4 | 5 => {
            let probe = EllipticCylinder::new(c, axes, yaw, 1.0);
            s = probe.boundary_point(rng.random_range(0.0..6.3));
            s = c + rng.random_range(0.0..0.95) * (s - c);
            if kind == 5 {
                h = rng.random_range(z_s..z_s + 2.0);
            }
        }
        6 => {
            let probe = EllipticCylinder::new(c, axes, yaw, 1.0);
            let p = probe.boundary_point(rng.random_range(0.0..6.3));
            let n = probe.quad_form_gradient(p).normalize();
            s = p + rng.random_range(1e-6..1e-2) * n;
        }
        7 => {
            z_s = rng.random_range(0.05..z_r);
            h = if rng.random_bool(0.5) {
                rng.random_range(z_s..z_r)
            } else {
                rng.random_range(z_r..3.0)
            };
        }
        _ => {}
    }
    (
        EllipticCylinder::new(c, axes, yaw, h),
        Vec3::new(s.x, s.y, z_s),
        z_r,
    )
}

/// Points biased to the shadow, in the box [−10, 60] × [−10, 40] m around the 50 × 30 m
/// rooms of these cases: cone samples s + λ(p − s) with p in and around E, the same with p
/// near ∂E and λ near its ends, and uniform points in the box.
///
/// Why a box: the LOS reference's ray cast works in the ellipse's unit-circle frame, where a
/// point at distance D from the footprint has coordinates U ≈ D/b (b the smaller semi-axis);
/// the discriminant of its quadratic carries a rounding of ε·U⁴ against a value ≈ 2U²·δ for a
/// ray δ inside a tangent, so it decides tangency to ε·U² in that frame, ε·U²·b m at the
/// footprint and λ times that at q. For D ≤ 70 m, b ≥ 0.05 m and λ ≤ 40 that is < 10⁻⁹ m;
/// at D = 700 m (a 34-fold shadow of a 6 cm-thin ellipse) it is ~10⁻⁷ m, and there the LOS
/// reference, not `contains`, was found wrong by 10⁻⁸ m (checked in 60-digit arithmetic).
fn biased_point(rng: &mut ChaCha8Rng, o: &EllipticCylinder, sh: &Shadow) -> Vec2 {
    loop {
        let q = biased_point_anywhere(rng, o, sh);
        if (-10.0..=60.0).contains(&q.x) && (-10.0..=40.0).contains(&q.y) {
            return q;
        }
    }
}

fn biased_point_anywhere(rng: &mut ChaCha8Rng, o: &EllipticCylinder, sh: &Shadow) -> Vec2 {
    let s = sh.site();
    let lo = sh.lambda_min();
    let hi = if sh.is_bounded() {
        sh.lambda_max()
    } else {
        lo + 60.0 / (o.center - s).norm().max(1.0)
    };
    match rng.random_range(0..10) {
        0..=3 => {
            let lam = rng.random_range(lo..=hi) * rng.random_range(0.9..1.1);
            let rho = rng.random_range(0.0..1.4f64);
            let p = o.center + rho * (o.boundary_point(rng.random_range(0.0..6.3)) - o.center);
            s + lam * (p - s)
        }
        4..=6 => {
            let lam = match rng.random_range(0..3) {
                0 => lo * (1.0 + rng.random_range(-1e-3..1e-3)),
                1 => hi * (1.0 + rng.random_range(-1e-3..1e-3)),
                _ => rng.random_range(lo..=hi),
            };
            let rho = 1.0 + rng.random_range(-1e-3..1e-3);
            let p = o.center + rho * (o.boundary_point(rng.random_range(0.0..6.3)) - o.center);
            s + lam * (p - s)
        }
        _ => Vec2::new(rng.random_range(-10.0..60.0), rng.random_range(-10.0..40.0)),
    }
}

/// Outcome of comparing `contains` with `line_of_sight` on a set of points.
#[derive(Default, Debug)]
struct Tally {
    points: usize,
    blocked: usize,
    /// Disagreements within MARGIN of ∂S (excluded).
    excluded: usize,
    /// Disagreements farther than MARGIN from ∂S: (point, signed distance).
    failures: Vec<(Vec2, f64)>,
}

fn compare(tally: &mut Tally, o: &EllipticCylinder, site: Vec3, z_r: f64, q: Vec2) {
    let blocked = !line_of_sight(&[*o], Vec3::new(q.x, q.y, z_r), site);
    let sh = Shadow::new(o, site, z_r);
    let inside = sh.as_ref().is_some_and(|sh| sh.contains(q));
    tally.points += 1;
    tally.blocked += blocked as usize;
    if blocked != inside {
        let sd = sh.as_ref().map_or(f64::INFINITY, |sh| support_sd(sh, q));
        if sd.abs() <= MARGIN {
            tally.excluded += 1;
        } else {
            tally.failures.push((q, sd));
        }
    }
}

#[test]
fn contains_matches_the_3d_los_test() {
    let mut rng = ChaCha8Rng::seed_from_u64(62);
    let mut random = Tally::default();
    let mut near_boundary = Tally::default();
    let mut on_boundary = Tally::default();
    let mut cases = 0;
    let mut with_shadow = 0;
    for kind in 0..8 {
        for _ in 0..6 {
            let (o, site, z_r) = random_case(&mut rng, kind);
            cases += 1;
            let Some(sh) = Shadow::new(&o, site, z_r) else {
                for _ in 0..2000 {
                    let q = Vec2::new(rng.random_range(-10.0..60.0), rng.random_range(-10.0..40.0));
                    compare(&mut random, &o, site, z_r, q);
                }
                continue;
            };
            with_shadow += 1;
            for _ in 0..10_000 {
                let q = biased_point(&mut rng, &o, &sh);
                compare(&mut random, &o, site, z_r, q);
            }
            // Points on ∂S (projections of outside points) and 10⁻⁸…10⁻⁴ m either side of it
            // along the normal.
            // (None of them when S is the whole plane.)
            for _ in 0..600 {
                let q = biased_point(&mut rng, &o, &sh);
                let Some((n, _)) = sh.supporting_half_plane(q) else {
                    continue;
                };
                let p = sh.nearest_point(q);
                compare(&mut on_boundary, &o, site, z_r, p);
                for d in [1e-8, 1e-7, 1e-6, 1e-4] {
                    compare(&mut near_boundary, &o, site, z_r, p + d * n);
                    compare(&mut near_boundary, &o, site, z_r, p - d * n);
                }
            }
        }
    }
    eprintln!(
        "{cases} cases ({with_shadow} with a shadow): random {random:?}, near ∂S \
         {near_boundary:?}, on ∂S {on_boundary:?}"
    );
    assert!(with_shadow >= 40);
    assert!(random.failures.is_empty(), "random: {:?}", random.failures);
    assert!(
        near_boundary.failures.is_empty(),
        "{:?}",
        near_boundary.failures
    );
    assert!(
        on_boundary.failures.is_empty(),
        "{:?}",
        on_boundary.failures
    );
    // No random point lands within 10⁻⁹ m of ∂S, and no point 10⁻⁸ m or more from it is
    // excluded: only points on ∂S itself may be.
    assert_eq!(random.excluded, 0);
    assert_eq!(near_boundary.excluded, 0);
    assert!(random.blocked * 5 >= random.points, "{random:?}");
}

#[test]
fn line_of_sight_is_outside_every_shadow() {
    let mut rng = ChaCha8Rng::seed_from_u64(63);
    let mut disagreements = 0;
    let mut excluded = 0;
    let mut blocked_count = 0;
    let mut points = 0;
    for world in 0..12 {
        let obstacles: Vec<EllipticCylinder> = (0..6)
            .map(|_| random_case(&mut rng, [0, 1, 3][world % 3]).0)
            .collect();
        let z_r = 0.5;
        let site = Vec3::new(
            rng.random_range(0.0..50.0),
            rng.random_range(0.0..30.0),
            [2.5, 5.0, 0.3][world % 3],
        );
        let shadows = shadows_of(&obstacles, site, z_r);
        for &(i, ref sh) in &shadows {
            assert_eq!(Some(sh), Shadow::new(&obstacles[i], site, z_r).as_ref());
        }
        for _ in 0..4000 {
            let (_, ref sh) = shadows[rng.random_range(0..shadows.len())];
            let q = biased_point(&mut rng, sh.obstacle(), sh);
            let blocked = !line_of_sight(&obstacles, Vec3::new(q.x, q.y, z_r), site);
            let inside = shadows.iter().any(|(_, sh)| sh.contains(q));
            points += 1;
            blocked_count += blocked as usize;
            if blocked != inside {
                if shadows
                    .iter()
                    .any(|(_, sh)| support_sd(sh, q).abs() <= MARGIN)
                {
                    excluded += 1;
                } else {
                    disagreements += 1;
                }
            }
        }
    }
    eprintln!("{points} points, {blocked_count} blocked, {excluded} excluded, {disagreements} disagreements");
    assert_eq!(disagreements, 0);
    assert_eq!(excluded, 0);
    assert!(blocked_count * 5 >= points);
}

#[test]
fn none_when_no_shadow_and_the_cone_data() {
    let o = EllipticCylinder::new(Vec2::new(10.0, 10.0), [2.0, 1.0], 0.6, 2.0);
    // No taller than the antenna, or (site below the antenna) than the site.
    assert!(Shadow::new(&o, Vec3::new(0.0, 0.0, 5.0), 2.0).is_none());
    assert!(Shadow::new(&o, Vec3::new(0.0, 0.0, 2.0), 3.0).is_none());
    let sh = Shadow::new(&o, Vec3::new(0.0, 0.0, 5.0), 0.5).unwrap();
    assert_eq!(sh.lambda_min(), 1.0);
    assert!((sh.lambda_max() - 4.5 / 3.0).abs() < 1e-15);
    let unb = Shadow::new(&o, Vec3::new(0.0, 0.0, 1.5), 0.5).unwrap();
    assert!(!unb.is_bounded() && unb.lambda_max() == f64::INFINITY);
    // Site below the antenna, obstacle between them in height: λ_min = (z_r − z_s)/(h − z_s).
    let below = Shadow::new(&o, Vec3::new(0.0, 0.0, 1.0), 3.0).unwrap();
    assert!((below.lambda_min() - 2.0).abs() < 1e-15 && !below.is_bounded());
    // LᵀL = P⁻¹, and the cone ‖Lq + λu + w‖ ≤ λ is ‖L((q − s) − λ(c − s))‖ ≤ λ.
    let l = *sh.l();
    assert!((l.transpose() * l - o.p_inv()).norm() < 1e-12);
    let s = sh.site();
    for (q, lam) in [(Vec2::new(3.0, -2.0), 1.2), (Vec2::new(14.0, 13.0), 1.5)] {
        let a = l * q + lam * sh.u() + sh.w();
        let b = l * ((q - s) - lam * (o.center - s));
        assert!((a - b).norm() < 1e-12);
    }
    // lambda_for certifies: λ in range and inside the cone.
    let mut rng = ChaCha8Rng::seed_from_u64(64);
    for sh in [&sh, &unb, &below] {
        let mut certified = 0;
        for _ in 0..5000 {
            let q = biased_point(&mut rng, &o, sh);
            if let Some(lam) = sh.lambda_for(q) {
                certified += 1;
                assert!(lam >= sh.lambda_min() && lam <= sh.lambda_max());
                assert!((l * q + lam * sh.u() + sh.w()).norm() <= lam);
            }
        }
        assert!(certified > 500);
    }
}

#[test]
fn site_over_the_footprint() {
    let o = EllipticCylinder::new(Vec2::new(10.0, 10.0), [2.0, 1.0], 0.6, 2.0);
    // Bounded: S = E_λmax.
    let sh = Shadow::new(&o, Vec3::new(10.5, 10.2, 5.0), 0.5).unwrap();
    assert!(sh.site_over_footprint());
    let far = sh.homothet(sh.lambda_max());
    let q = Vec2::new(20.0, 3.0);
    let p = sh.nearest_point(q);
    assert!((p - far.closest_boundary_point(q).0).norm() < 1e-12);
    // Unbounded: the whole plane.
    let all = Shadow::new(&o, Vec3::new(10.5, 10.2, 1.5), 0.5).unwrap();
    for q in [Vec2::new(-100.0, 3.0), Vec2::new(40.0, 30.0)] {
        assert!(all.contains(q));
        assert_eq!(all.nearest_point(q), q);
        assert!(all.supporting_half_plane(q).is_none());
    }
    let poly = all.boundary_polygon(Vec2::zeros(), Vec2::new(50.0, 30.0), 64);
    assert_eq!(poly.len(), 4, "{poly:?}");
}

// ------------------------------------------------------------------ projection properties

fn case() -> impl Strategy<Value = (EllipticCylinder, Vec3, f64)> {
    (
        (
            5.0..45.0f64,
            5.0..25.0f64,
            0.2..4.0f64,
            0.2..4.0f64,
            -3.2..3.2f64,
        ),
        (0.0..50.0f64, 0.0..30.0f64, 1.5..6.0f64),
        (0.2..1.0f64, 0.0..1.0f64, 0usize..4),
    )
        .prop_map(|((cx, cy, a, b, yaw), (sx, sy, zs), (zr, t, kind))| {
            let h = match kind {
                0 | 1 => zr + t * (zs - zr),
                2 => zs + t,
                _ => zr + 1e-4 * t + 1e-9,
            };
            (
                EllipticCylinder::new(Vec2::new(cx, cy), [a, b], yaw, h),
                Vec3::new(sx, sy, zs),
                zr,
            )
        })
}

/// Points of S from its cone parametrisation: s + λ(p − s), p on and inside ∂E, λ over
/// [λ_min, λ_max] (λ_max capped 40 m out when unbounded).
fn cone_samples(sh: &Shadow) -> Vec<Vec2> {
    let o = sh.obstacle();
    let s = sh.site();
    let lo = sh.lambda_min();
    let hi = if sh.is_bounded() {
        sh.lambda_max()
    } else {
        lo + 40.0 / (o.center - s).norm().max(0.5)
    };
    let mut out = Vec::new();
    for i in 0..=24 {
        let lam = lo + (hi - lo) * i as f64 / 24.0;
        for k in 0..360 {
            let th = std::f64::consts::TAU * k as f64 / 360.0;
            for rho in [1.0, 0.5] {
                let p = o.center + rho * (o.boundary_point(th) - o.center);
                out.push(s + lam * (p - s));
            }
        }
    }
    out
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    #[test]
    fn nearest_point_is_the_projection(
        (o, site, z_r) in case(),
        q in (-10.0..60.0f64, -10.0..40.0f64).prop_map(|(x, y)| Vec2::new(x, y)),
    ) {
        let sh = Shadow::new(&o, site, z_r);
        prop_assume!(sh.is_some());
        let sh = sh.unwrap();
        prop_assume!(!sh.contains(q));
        let p = sh.nearest_point(q);
        let d = (q - p).norm();
        let (n, h) = sh.supporting_half_plane(q).expect("outside S");
        prop_assert!((n.norm() - 1.0).abs() < 1e-12);
        // On ∂S: just inside along −n is in S, just outside is not.
        prop_assert!(sh.contains(p - PROJ_TOL * n), "p − tol·n not in S");
        prop_assert!(!sh.contains(p + PROJ_TOL * n), "p + tol·n in S");
        // n is the direction to q: a p error ε moves (q − p)/d by at most 2ε/d.
        if d > 0.1 {
            prop_assert!(((q - p) / d - n).norm() <= 2.0 * PROJ_TOL / d + 1e-12);
        }
        // Independent distance (support function).
        let sd = support_sd(&sh, q);
        prop_assert!((sd - d).abs() <= PROJ_TOL, "d {d}, support sd {sd}");
        // No sampled point of S is closer, and none is beyond the half-plane's line.
        prop_assert!(n.dot(&q) >= h);
        for x in cone_samples(&sh) {
            prop_assert!((q - x).norm() >= d - PROJ_TOL, "{x} closer than {p}");
            prop_assert!(n.dot(&x) <= h + PROJ_TOL, "{x} violates the half-plane by {}", n.dot(&x) - h);
        }
    }

    /// `contains_disc` is sound against the independent support-function distance and
    /// points on the disc's rim, `cone_slack` is the maximum over λ (no λ of the interval does
    /// better), and the certificate is not vacuous: a disc of 0.9 of the inscribed radius about
    /// a homothet's centre is accepted. Radii drawn at random and at the certificate's own
    /// limit (the largest it accepts, so the soundness check meets the edge case), with the
    /// planner's margin 10⁻⁷ or none, and sites above or below the antenna (λ_min > 1, λ_max
    /// = ∞).
    #[test]
    fn a_disc_certified_inside_the_shadow_is_inside(
        (o, site, z_r) in case(),
        (lam_t, th, rho, r) in (0.0..1.0f64, 0.0..6.3f64, 0.0..1.0f64, 0.0..4.0f64),
        (at_limit, margin, below) in (any::<bool>(), prop_oneof![Just(0.0), Just(1e-7)], 0.0..1.0f64),
    ) {
        // A third of the cases with the site below the antenna: the obstacle then casts a
        // shadow when it is taller than the site, from λ_min = 1 (taller than the antenna)
        // or (z_r − z_s)/(h − z_s) (between the two).
        let (o, site) = if below < 1.0 / 3.0 {
            let z_s = z_r * (0.05 + 2.7 * below);
            let h = z_s + (z_r + 1.0 - z_s) * (0.05 + 2.7 * below);
            (EllipticCylinder::new(o.center, o.semi_axes, o.yaw_rad, h), Vec3::new(site.x, site.y, z_s))
        } else {
            (o, site)
        };
        let sh = Shadow::new(&o, site, z_r);
        prop_assume!(sh.is_some());
        let sh = sh.unwrap();
        let s = sh.site();
        let (lo, hi) = (sh.lambda_min(), sh.lambda_max());
        let hi_used = if sh.is_bounded() { hi } else { lo + 40.0 / (o.center - s).norm().max(0.5) };
        let lam = lo + lam_t * (hi_used - lo);
        let p = o.center + rho * (o.boundary_point(th) - o.center);
        let q = s + lam * (p - s);
        let slack = sh.cone_slack(q);
        prop_assert!(!slack.is_nan());
        // The maximum over λ: no λ of a 64-point grid has a larger slack (rounding aside).
        let a = sh.l() * q + sh.w();
        for i in 0..=64 {
            let l = lo + (hi_used - lo) * i as f64 / 64.0;
            let sigma = l - (a + l * sh.u()).norm();
            prop_assert!(slack >= sigma - 1e-9 * (1.0 + l), "λ {l}: {sigma} > {slack}");
        }
        let b_min = o.semi_axes[0].min(o.semi_axes[1]);
        let r = if at_limit && slack.is_finite() && slack > margin {
            let r = (slack - margin) * b_min * (1.0 - 1e-9);
            prop_assert!(sh.contains_disc(q, r, margin), "the limit radius {r} refused");
            r.min(50.0)
        } else {
            r
        };
        prop_assert!(!sh.contains_disc(q, -r - 1e-3, margin), "a negative radius accepted");
        if sh.contains_disc(q, r, margin) {
            let sd = support_sd(&sh, q);
            prop_assert!(sd <= -r + PROJ_TOL, "disc of {r} m accepted, boundary {} m away", -sd);
            for k in 0..32 {
                let phi = std::f64::consts::TAU * k as f64 / 32.0;
                let rim = q + r * Vec2::new(phi.cos(), phi.sin());
                prop_assert!(sh.contains(rim), "rim point {rim} outside S");
            }
        }
        // Not vacuous: the centre of E_λ with 0.9 of its inscribed radius (the site outside
        // the footprint, where the homothets are not nested).
        if !sh.site_over_footprint() {
            let centre = s + lam * (o.center - s);
            let inscribed = lam * b_min;
            prop_assert!(sh.contains_disc(centre, 0.9 * inscribed, 0.0), "centre of E_{lam} refused");
        }
    }

    #[test]
    fn boundary_polygon_is_s_in_the_room(
        (o, site, z_r) in case(),
        seed in 0u64..1000,
    ) {
        let sh = Shadow::new(&o, site, z_r);
        prop_assume!(sh.is_some());
        let sh = sh.unwrap();
        let (lo, hi) = (Vec2::zeros(), Vec2::new(50.0, 30.0));
        let n = 128;
        let poly = sh.boundary_polygon(lo, hi, n);
        for v in &poly {
            prop_assert!(v.x >= lo.x && v.x <= hi.x && v.y >= lo.y && v.y <= hi.y);
            prop_assert!(support_sd(&sh, *v) <= PROJ_TOL, "vertex {v} outside S");
        }
        // A point of S deeper than the sampling error of the inscribed n-gons (sagitta
        // λ·max(a, b)·(1 − cos(π/n)) of the largest homothet that can reach the room) is
        // inside the polygon; a point of the polygon is in S (convexity).
        // Unbounded: the far homothet (λ = 2R/dist(s, ∂E)) must clear the room even as an
        // inscribed polygon for the check to apply; its sagitta then does not matter.
        let chord = 1.0 - (std::f64::consts::PI / n as f64).cos();
        let a_max = o.semi_axes[0].max(o.semi_axes[1]);
        let s = sh.site();
        let r = [lo, hi, Vec2::new(lo.x, hi.y), Vec2::new(hi.x, lo.y)]
            .iter()
            .map(|&p| (p - s).norm())
            .fold(0.0, f64::max);
        let (lam_far, far_clear) = if sh.is_bounded() {
            (sh.lambda_max(), true)
        } else {
            let d = o.signed_distance(s).abs();
            let lam = (2.0 * r / d).min(1e6);
            (sh.lambda_min(), lam * (d - a_max * chord) > r)
        };
        let sag = lam_far * a_max * chord;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        for _ in 0..200 {
            let q = Vec2::new(rng.random_range(0.0..50.0), rng.random_range(0.0..30.0));
            let in_poly = poly.len() >= 3 && (0..poly.len()).all(|i| {
                let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
                (b - a).perp(&(q - a)) >= -1e-9
            });
            if in_poly {
                prop_assert!(support_sd(&sh, q) <= PROJ_TOL);
            } else if far_clear {
                prop_assert!(support_sd(&sh, q) >= -sag - PROJ_TOL, "{q} deep in S, not in the polygon");
            }
        }
    }
}
