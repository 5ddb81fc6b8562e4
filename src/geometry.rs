//! Geometry of the factory floor: elliptic-cylinder obstacles, their inflated quadratic forms
//! (constraint Con_Ob of the paper), exact distances, and the 3D line-of-sight test.
//!
//! An obstacle is the cylinder over the ellipse {q : (q−q_c)ᵀP⁻¹(q−q_c) ≤ 1} with
//! P = R(ψ)·diag(a², b²)·R(ψ)ᵀ, from the floor up to its height. The planner keeps the robot
//! in the inflated region (q−q_c)ᵀP⁻¹(q−q_c) ≥ d_s, i.e. outside the ellipse with semi-axes
//! √d_s·(a, b).
//!
//! The LOS test is exact: the footprint chord of a 3D segment is found by parry2d's ray cast
//! against a unit ball after the affine map of the ellipse to the unit circle (the map is
//! affine, so the ray parameter is unchanged), and the height of the segment, affine along it,
//! is compared with the cylinder height at both ends of the chord.
//!
//! [`shadow`] describes the floor points an obstacle hides from a site as a convex set and a
//! second-order cone (DESIGN §6.2).

pub mod shadow;

use nalgebra::{Matrix2, Vector2, Vector3};
use rapier2d_f64::parry::math::Vector as PVec;
use rapier2d_f64::parry::query::{Ray, RayCast};
use rapier2d_f64::parry::shape::Ball;

/// A point or vector on the floor plan (m).
pub type Vec2 = Vector2<f64>;
/// A point in 3D (m), z up.
pub type Vec3 = Vector3<f64>;

/// An obstacle: a cylinder with an elliptic base standing on the floor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EllipticCylinder {
    /// Centre q_c of the base (m).
    pub center: Vec2,
    /// Semi-axes (a, b) (m); a lies along `yaw_rad`.
    pub semi_axes: [f64; 2],
    /// Angle of the first semi-axis from +x (rad, counter-clockwise).
    pub yaw_rad: f64,
    /// Height (m).
    pub height_m: f64,
    /// P⁻¹, cached.
    p_inv: Matrix2<f64>,
}

impl EllipticCylinder {
    /// A cylinder over the ellipse centred at `center` with semi-axes `semi_axes` (a along
    /// `yaw_rad`), `height_m` tall.
    pub fn new(center: Vec2, semi_axes: [f64; 2], yaw_rad: f64, height_m: f64) -> Self {
        let (s, c) = yaw_rad.sin_cos();
        let r = Matrix2::new(c, -s, s, c);
        let d = Matrix2::new(
            1.0 / (semi_axes[0] * semi_axes[0]),
            0.0,
            0.0,
            1.0 / (semi_axes[1] * semi_axes[1]),
        );
        let p_inv = r * d * r.transpose();
        EllipticCylinder {
            center,
            semi_axes,
            yaw_rad,
            height_m,
            p_inv,
        }
    }

    /// P = R·diag(a², b²)·Rᵀ, the shape matrix of Con_Ob.
    pub fn p(&self) -> Matrix2<f64> {
        let (s, c) = self.yaw_rad.sin_cos();
        let r = Matrix2::new(c, -s, s, c);
        r * Matrix2::new(
            self.semi_axes[0].powi(2),
            0.0,
            0.0,
            self.semi_axes[1].powi(2),
        ) * r.transpose()
    }

    /// P⁻¹.
    pub fn p_inv(&self) -> &Matrix2<f64> {
        &self.p_inv
    }

    /// f(q) = (q−q_c)ᵀP⁻¹(q−q_c): 1 on the ellipse, < 1 inside.
    pub fn quad_form(&self, q: Vec2) -> f64 {
        let e = q - self.center;
        e.dot(&(self.p_inv * e))
    }

    /// ∇f(q) = 2P⁻¹(q−q_c) (DESIGN §3.1: the paper's eq. grad_obs lacks the factor 2).
    pub fn quad_form_gradient(&self, q: Vec2) -> Vec2 {
        2.0 * (self.p_inv * (q - self.center))
    }

    /// The point of the segment p0→p1 where f is smallest, as (t, f) with the point
    /// p0 + t(p1 − p0), t ∈ [0, 1]. f is a quadratic in t, so this is exact.
    pub fn segment_min_quad_form(&self, p0: Vec2, p1: Vec2) -> (f64, f64) {
        let d = p1 - p0;
        let e = p0 - self.center;
        let pd = self.p_inv * d;
        let dd = d.dot(&pd);
        let t = if dd > 0.0 {
            (-(e.dot(&pd)) / dd).clamp(0.0, 1.0)
        } else {
            0.0
        };
        (t, self.quad_form(p0 + t * d))
    }

    /// The point of the closed triangle `pts` where f is smallest, and f there: the centre
    /// (f = 0) when the triangle holds it, else the best of its three edges (f is convex, so
    /// off the centre its minimum over a convex polygon lies on the boundary). Exact.
    pub fn triangle_min_quad_form(&self, pts: [Vec2; 3]) -> (Vec2, f64) {
        let cross = |a: Vec2, b: Vec2, c: Vec2| (b - a).perp(&(c - a));
        let d = [
            cross(pts[0], pts[1], self.center),
            cross(pts[1], pts[2], self.center),
            cross(pts[2], pts[0], self.center),
        ];
        // Inside when every edge sees the centre on the side of the triangle's orientation. A
        // degenerate triangle (a waiting robot's corner: equal or collinear points) has no
        // inside, and its edges give the exact minimum.
        let area = cross(pts[0], pts[1], pts[2]);
        let inside = (area > 0.0 && d.iter().all(|&x| x >= 0.0))
            || (area < 0.0 && d.iter().all(|&x| x <= 0.0));
        if inside {
            return (self.center, 0.0);
        }
        let mut best = (pts[0], f64::INFINITY);
        for (a, b) in [(pts[0], pts[1]), (pts[1], pts[2]), (pts[2], pts[0])] {
            let (t, f) = self.segment_min_quad_form(a, b);
            if f < best.1 {
                best = (a + t * (b - a), f);
            }
        }
        best
    }

    /// Maps a floor point into the ellipse's own frame (rotated, not scaled).
    fn local_coords(&self, q: Vec2) -> Vec2 {
        let (s, c) = self.yaw_rad.sin_cos();
        let e = q - self.center;
        Vec2::new(c * e.x + s * e.y, -s * e.x + c * e.y)
    }

    /// Maps a floor point into the frame where the ellipse is the unit circle.
    fn unit_coords(&self, q: Vec2) -> Vec2 {
        let l = self.local_coords(q);
        Vec2::new(l.x / self.semi_axes[0], l.y / self.semi_axes[1])
    }

    /// The closest point of the ellipse boundary to `q`, and its Euclidean distance.
    pub fn closest_boundary_point(&self, q: Vec2) -> (Vec2, f64) {
        let l = self.local_coords(q);
        let (a, b) = (self.semi_axes[0], self.semi_axes[1]);
        // Eberly's algorithm wants e0 ≥ e1 and the first quadrant.
        let swap = b > a;
        let (e0, e1, y0, y1) = if swap {
            (b, a, l.y.abs(), l.x.abs())
        } else {
            (a, b, l.x.abs(), l.y.abs())
        };
        let (x0, x1) = closest_on_ellipse_first_quadrant(e0, e1, y0, y1);
        let (mut lx, mut ly) = if swap { (x1, x0) } else { (x0, x1) };
        lx = lx.copysign(l.x);
        ly = ly.copysign(l.y);
        let (s, c) = self.yaw_rad.sin_cos();
        let p = self.center + Vec2::new(c * lx - s * ly, s * lx + c * ly);
        let d = (p - q).norm();
        (p, d)
    }

    /// True when the disc of radius `r` at `q` certainly clears the ellipse (signed distance
    /// ≥ r), by one quadratic form: `q` outside the ellipse scaled by 1 + r/b, which contains
    /// the ellipse grown by r (world::inflate's argument). False says nothing.
    pub fn clears_disc(&self, q: Vec2, r: f64) -> bool {
        let s = 1.0 + r / self.semi_axes[0].min(self.semi_axes[1]);
        self.quad_form(q) >= s * s
    }

    /// Signed Euclidean distance from `q` to the ellipse boundary: positive outside,
    /// negative inside (m).
    pub fn signed_distance(&self, q: Vec2) -> f64 {
        let (_, d) = self.closest_boundary_point(q);
        if self.quad_form(q) < 1.0 {
            -d
        } else {
            d
        }
    }

    /// The smallest signed distance from the segment p0→p1 to the ellipse, and where along
    /// the segment (t ∈ [0, 1]) it is reached. The signed distance to a convex set is convex
    /// along a line, so a golden-section search finds its minimum (to ~1e-12 of the length).
    pub fn segment_signed_distance(&self, p0: Vec2, p1: Vec2) -> (f64, f64) {
        let d = p1 - p0;
        if d.norm() < 1e-12 {
            return (0.0, self.signed_distance(p0));
        }
        // If the segment enters the ellipse at all, the deepest point is what matters; the
        // signed distance is convex on the whole line, so one golden-section search suffices.
        let g = |t: f64| self.signed_distance(p0 + t * d);
        let (t, v) = golden_min(g, 0.0, 1.0, 80);
        let (v0, v1) = (g(0.0), g(1.0));
        if v0 <= v && v0 <= v1 {
            (0.0, v0)
        } else if v1 <= v {
            (1.0, v1)
        } else {
            (t, v)
        }
    }

    /// Footprint chord of the floor segment p0→p1: the parameters (t_in, t_out) ⊂ [0, 1]
    /// between which the segment is inside the ellipse, or `None` if it misses it.
    /// Exact: parry2d's ray cast against the unit ball in the ellipse's unit-circle frame.
    pub fn chord(&self, p0: Vec2, p1: Vec2) -> Option<(f64, f64)> {
        let u0 = self.unit_coords(p0);
        let u1 = self.unit_coords(p1);
        let ball = Ball::new(1.0);
        let fwd = Ray::new(PVec::new(u0.x, u0.y), PVec::new(u1.x - u0.x, u1.y - u0.y));
        let t_in = ball.cast_local_ray(&fwd, 1.0, true)?;
        let back = Ray::new(PVec::new(u1.x, u1.y), PVec::new(u0.x - u1.x, u0.y - u1.y));
        let t_back = ball.cast_local_ray(&back, 1.0, true)?;
        let t_out = 1.0 - t_back;
        if t_out < t_in {
            return None;
        }
        Some((t_in, t_out))
    }

    /// True when the 3D segment a→b passes through the inside of this cylinder, i.e. some
    /// point of it with positive length lies over the interior of the ellipse at a height
    /// below `height_m`. A segment that only touches the boundary (tangent) or only runs
    /// over the top is not blocked.
    pub fn blocks(&self, a: Vec3, b: Vec3) -> bool {
        let p0 = Vec2::new(a.x, a.y);
        let p1 = Vec2::new(b.x, b.y);
        let horizontal = (p1 - p0).norm();
        if horizontal < 1e-12 {
            // Vertical segment: blocked when it stands inside the footprint below the top.
            return self.quad_form(p0) < 1.0 && a.z.min(b.z) < self.height_m;
        }
        match self.chord(p0, p1) {
            Some((t_in, t_out)) if (t_out - t_in) * horizontal > 1e-9 => {
                let z = |t: f64| a.z + t * (b.z - a.z);
                // Height is affine in t: its minimum over the chord is at one of its ends.
                z(t_in).min(z(t_out)) < self.height_m
            }
            _ => false,
        }
    }

    /// True when the two ellipses overlap (share interior points). Decided by the signed
    /// distance from 4096 points of this boundary to the other ellipse, plus containment of
    /// the centres; the sampled boundary is within a·(1 − cos(π/4096)) < 3e-7·a of the true one.
    pub fn overlaps(&self, other: &EllipticCylinder) -> bool {
        let (lo_a, hi_a) = self.aabb();
        let (lo_b, hi_b) = other.aabb();
        if lo_a.x > hi_b.x || lo_b.x > hi_a.x || lo_a.y > hi_b.y || lo_b.y > hi_a.y {
            return false;
        }
        if other.quad_form(self.center) < 1.0 || self.quad_form(other.center) < 1.0 {
            return true;
        }
        let n = 4096;
        (0..n).any(|i| {
            let th = std::f64::consts::TAU * i as f64 / n as f64;
            other.quad_form(self.boundary_point(th)) < 1.0
        })
    }

    /// The boundary point at parameter angle `theta` (not the polar angle).
    pub fn boundary_point(&self, theta: f64) -> Vec2 {
        let (st, ct) = theta.sin_cos();
        let (s, c) = self.yaw_rad.sin_cos();
        let lx = self.semi_axes[0] * ct;
        let ly = self.semi_axes[1] * st;
        self.center + Vec2::new(c * lx - s * ly, s * lx + c * ly)
    }

    /// The same obstacle with its semi-axes scaled by `factor` (the inflated ellipse of
    /// safety d_s has factor √d_s).
    pub fn scaled(&self, factor: f64) -> EllipticCylinder {
        EllipticCylinder::new(
            self.center,
            [self.semi_axes[0] * factor, self.semi_axes[1] * factor],
            self.yaw_rad,
            self.height_m,
        )
    }

    /// Axis-aligned bounding box of the footprint: (min, max).
    pub fn aabb(&self) -> (Vec2, Vec2) {
        let (s, c) = self.yaw_rad.sin_cos();
        let (a, b) = (self.semi_axes[0], self.semi_axes[1]);
        let hx = ((a * c).powi(2) + (b * s).powi(2)).sqrt();
        let hy = ((a * s).powi(2) + (b * c).powi(2)).sqrt();
        (
            self.center - Vec2::new(hx, hy),
            self.center + Vec2::new(hx, hy),
        )
    }
}

/// True when no obstacle blocks the 3D segment a→b (line of sight).
pub fn line_of_sight(obstacles: &[EllipticCylinder], a: Vec3, b: Vec3) -> bool {
    !obstacles.iter().any(|o| o.blocks(a, b))
}

/// Golden-section minimisation of a unimodal `f` on [lo, hi]: (argmin, min).
fn golden_min(f: impl Fn(f64) -> f64, mut lo: f64, mut hi: f64, iters: usize) -> (f64, f64) {
    let r = (5f64.sqrt() - 1.0) / 2.0;
    let mut x1 = hi - r * (hi - lo);
    let mut x2 = lo + r * (hi - lo);
    let mut f1 = f(x1);
    let mut f2 = f(x2);
    for _ in 0..iters {
        if f1 <= f2 {
            hi = x2;
            x2 = x1;
            f2 = f1;
            x1 = hi - r * (hi - lo);
            f1 = f(x1);
        } else {
            lo = x1;
            x1 = x2;
            f1 = f2;
            x2 = lo + r * (hi - lo);
            f2 = f(x2);
        }
    }
    if f1 <= f2 {
        (x1, f1)
    } else {
        (x2, f2)
    }
}

/// A lower bound of [`nearest_signed_distance`]: the smallest max(r − a, −b) over the
/// obstacles (r = ‖q − c‖, a ≥ b the semi-axes); `None` without obstacles.
pub fn signed_distance_lower_bound(obstacles: &[EllipticCylinder], q: Vec2) -> Option<f64> {
    obstacles
        .iter()
        .map(|o| {
            let r = (q - o.center).norm();
            let (a, b) = (
                o.semi_axes[0].max(o.semi_axes[1]),
                o.semi_axes[0].min(o.semi_axes[1]),
            );
            (r - a).max(-b) - 1e-9 * (1.0 + r)
        })
        .reduce(f64::min)
}

/// The smallest signed distance from `q` to the boundaries of `obstacles` (negative inside
/// one; `None` without obstacles): exactly the minimum of [`EllipticCylinder::signed_distance`]
/// over all of them, computed only for the obstacles that can hold it. With r = ‖q − c‖ and
/// semi-axes a ≥ b, the signed distance lies in [max(r − a, −b), r − b] (the boundary is
/// between b and a from the centre); an obstacle whose lower bound exceeds the best upper
/// bound, or the best exact value found so far, cannot be the nearest.
pub fn nearest_signed_distance(obstacles: &[EllipticCylinder], q: Vec2) -> Option<f64> {
    if obstacles.is_empty() {
        return None;
    }
    // (lower bound, upper bound) of obstacle i's signed distance.
    let bounds = |o: &EllipticCylinder| {
        let r = (q - o.center).norm();
        let (a, b) = (
            o.semi_axes[0].max(o.semi_axes[1]),
            o.semi_axes[0].min(o.semi_axes[1]),
        );
        ((r - a).max(-b), r - b)
    };
    let best_ub = obstacles
        .iter()
        .map(|o| bounds(o).1)
        .fold(f64::INFINITY, f64::min);
    let mut best = f64::INFINITY;
    for o in obstacles {
        let lb = bounds(o).0;
        // A small slack keeps the bounds' rounding from skipping the nearest obstacle.
        if lb - 1e-9 * (1.0 + lb.abs()) > best_ub.min(best) {
            continue;
        }
        best = best.min(o.signed_distance(q));
    }
    Some(best)
}

/// Closest point of the ellipse (x/e0)² + (x/e1)² = 1, e0 ≥ e1 > 0, to (y0, y1) with y0, y1 ≥ 0
/// (D. Eberly, "Distance from a point to an ellipse", robust bisection form).
fn closest_on_ellipse_first_quadrant(e0: f64, e1: f64, y0: f64, y1: f64) -> (f64, f64) {
    // Within 1e-8·e1 of the major axis the bisection below loses its precision (x1 =
    // y1/(s̄ + 1) with s̄ + 1 ≈ y1/e1: at y1 ~ 1e-16 the result is wrong by O(e1)). The
    // distance to the boundary is 1-Lipschitz in the point, so treating such a point as on
    // the axis changes the distance by at most y1 ≤ 1e-8·e1.
    if y1 > 1e-8 * e1 {
        if y0 > 0.0 {
            let z0 = y0 / e0;
            let z1 = y1 / e1;
            let g = z0 * z0 + z1 * z1 - 1.0;
            if g != 0.0 {
                let r0 = (e0 / e1) * (e0 / e1);
                let sbar = ellipse_root(r0, z0, z1, g);
                (r0 * y0 / (sbar + r0), y1 / (sbar + 1.0))
            } else {
                (y0, y1)
            }
        } else {
            (0.0, e1)
        }
    } else {
        let numer0 = e0 * y0;
        let denom0 = e0 * e0 - e1 * e1;
        if numer0 < denom0 {
            let xde0 = numer0 / denom0;
            (e0 * xde0, e1 * (1.0 - xde0 * xde0).max(0.0).sqrt())
        } else {
            (e0, 0.0)
        }
    }
}

fn ellipse_root(r0: f64, z0: f64, z1: f64, g: f64) -> f64 {
    let n0 = r0 * z0;
    let mut s0 = z1 - 1.0;
    let mut s1 = if g < 0.0 {
        0.0
    } else {
        (n0 * n0 + z1 * z1).sqrt() - 1.0
    };
    let mut s = 0.0;
    for _ in 0..200 {
        s = 0.5 * (s0 + s1);
        if s == s0 || s == s1 {
            break;
        }
        let ratio0 = n0 / (s + r0);
        let ratio1 = z1 / (s + 1.0);
        let g = ratio0 * ratio0 + ratio1 * ratio1 - 1.0;
        if g > 0.0 {
            s0 = s;
        } else if g < 0.0 {
            s1 = s;
        } else {
            break;
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn o1() -> EllipticCylinder {
        EllipticCylinder::new(Vec2::new(25.0, 19.0), [3.0, 2.0], 0.0, 2.0)
    }

    #[test]
    fn quad_form_is_one_on_the_boundary() {
        let o = EllipticCylinder::new(Vec2::new(1.0, -2.0), [3.0, 2.0], 0.7, 2.0);
        for i in 0..64 {
            let p = o.boundary_point(i as f64 * 0.1);
            assert!((o.quad_form(p) - 1.0).abs() < 1e-12);
            assert!(o.signed_distance(p).abs() < 1e-9);
        }
    }

    /// Found by `segment_minima_match_a_sampler`: a point inside, 1e-16 off the major axis
    /// between the foci, got a distance wrong by 0.09 m. On the axis (y = 0) the closest
    /// point is (x₀, y₀) = (a²x/(a²−b²), b·√(1 − x₀²/a²)) and the distance
    /// √((x−x₀)² + y₀²); a point 1e-16 or 1e-10 off the axis must agree with it to that offset.
    #[test]
    fn points_a_hair_off_the_major_axis() {
        let (a, b) = (1.818783392051047, 1.0425332384668042);
        let o = EllipticCylinder::new(Vec2::zeros(), [a, b], 0.0, 1.0);
        let x = 0.7564786283897411;
        let x0 = a * a * x / (a * a - b * b);
        let on_axis = ((x - x0).powi(2) + b * b * (1.0 - (x0 / a).powi(2))).sqrt();
        for dy in [0.0, 6.1e-16, -6.1e-16, 1e-12, 1e-10, 1e-9, 1e-7] {
            let d = o.signed_distance(Vec2::new(x, dy));
            assert!(
                (d + on_axis).abs() <= dy.abs() + 1e-12,
                "dy = {dy:e}: {d} vs −{on_axis}"
            );
        }
    }

    #[test]
    fn distances_on_axes_are_exact() {
        let o = o1();
        assert!((o.signed_distance(Vec2::new(30.0, 19.0)) - 2.0).abs() < 1e-12);
        assert!((o.signed_distance(Vec2::new(25.0, 22.0)) - 1.0).abs() < 1e-12);
        assert!((o.signed_distance(Vec2::new(25.0, 19.0)) + 2.0).abs() < 1e-12);
    }

    #[test]
    fn chord_of_a_horizontal_line_through_the_centre() {
        let o = o1();
        let (t0, t1) = o
            .chord(Vec2::new(20.0, 19.0), Vec2::new(30.0, 19.0))
            .unwrap();
        assert!((t0 - 0.2).abs() < 1e-12 && (t1 - 0.8).abs() < 1e-12);
        assert!(o
            .chord(Vec2::new(20.0, 21.5), Vec2::new(30.0, 21.5))
            .is_none());
    }
}
