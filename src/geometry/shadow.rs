//! The shadow of an elliptic-cylinder obstacle as seen from an antenna site (DESIGN §6.2): the
//! floor points where a robot antenna has no line of sight to the site because of this
//! obstacle, as a convex set and a second-order cone.
//!
//! A site at floor point s and height z_s, an obstacle with footprint
//! E = {p : ‖L(p − c)‖ ≤ 1} (LᵀL = P⁻¹) and height h, and a robot antenna at floor point q and
//! height z_r. The segment from the antenna to the site, p(t) = q + t(s − q), is below the top
//! of the obstacle for t in an interval [t₀, t₁] ⊂ [0, 1]; it is blocked when p(t) ∈ E for such
//! a t. With λ = 1/(1 − t), p(t) ∈ E ⇔ q − s = λ(p − s) for p ∈ E, so
//!
//! q ∈ S ⇔ ∃ λ ∈ [λ_min, λ_max]: ‖L((q − s) − λ(c − s))‖ ≤ λ ⇔ ‖L q + λ u + w‖ ≤ λ,
//!
//! with u = L(s − c), w = −L s, λ_min = 1/(1 − t₀), λ_max = 1/(1 − t₁). For a site above the
//! antenna (the usual case) λ_min = 1 and λ_max = (z_s − z_r)/(z_s − h), or ∞ when h ≥ z_s;
//! there is no shadow when h ≤ z_r. For a site at or below the antenna (allowed by the world
//! format) λ_max = ∞ and λ_min = 1 when h > z_r, (z_r − z_s)/(h − z_s) when z_s < h ≤ z_r; no
//! shadow when h ≤ z_s. S is the union of the homothets E_λ = s + λ(E − s), λ ∈ [λ_min, λ_max],
//! i.e. the convex hull of E_λmin and E_λmax. When s is outside E, the two common tangents of
//! these homothets pass through their centre of homothety s: ∂S is an arc of E_λmin, an arc of
//! E_λmax (or nothing when λ_max = ∞) and two segments (rays when λ_max = ∞) on the tangent
//! lines from s to E. When s is over E the homothets are nested and S = E_λmax (the whole
//! plane when λ_max = ∞).
//!
//! S is closed here ([`Shadow::contains`] is true on its boundary), while
//! [`crate::geometry::EllipticCylinder::blocks`] treats a grazing ray (tangent to the footprint,
//! or level with the top at its entry) as clear: the two differ on ∂S only.

use nalgebra::Matrix2;

use super::{EllipticCylinder, Vec2, Vec3};

/// The shadow of one obstacle for one site: a closed convex set of floor points (see the module
/// documentation), with the data of its second-order cone.
#[derive(Debug, Clone, PartialEq)]
pub struct Shadow {
    /// The obstacle at λ = 1 (its own footprint).
    obstacle: EllipticCylinder,
    /// Site floor point s.
    site: Vec2,
    /// L = diag(1/a, 1/b)·R(ψ)ᵀ, so LᵀL = P⁻¹.
    l: Matrix2<f64>,
    /// u = L(s − c).
    u: Vec2,
    /// w = −L s.
    w: Vec2,
    lambda_min: f64,
    /// `f64::INFINITY` when unbounded.
    lambda_max: f64,
    /// E_λmin.
    near: EllipticCylinder,
    /// E_λmax when λ_max is finite.
    far: Option<EllipticCylinder>,
    /// The tangent points of the two tangent lines from s to E (λ = 1), when s is outside E.
    tangents: Option<[Vec2; 2]>,
}

/// The piece of ∂S a projection landed on, with the outward unit normal there.
struct Projection {
    point: Vec2,
    normal: Vec2,
}

impl Shadow {
    /// The shadow of `o` for a site at `site` (floor x, y and height z) and a robot antenna at
    /// height `z_r`, or `None` when the obstacle casts none (it is no taller than the lower of
    /// the antenna and the site, so every antenna–site segment passes over it).
    pub fn new(o: &EllipticCylinder, site: Vec3, z_r: f64) -> Option<Shadow> {
        let (z_s, h) = (site.z, o.height_m);
        let (lambda_min, lambda_max) = if z_s > z_r {
            if h <= z_r {
                return None;
            }
            let hi = if h >= z_s {
                f64::INFINITY
            } else {
                (z_s - z_r) / (z_s - h)
            };
            (1.0, hi)
        } else {
            if h <= z_s {
                return None;
            }
            let lo = if h > z_r {
                1.0
            } else {
                (z_r - z_s) / (h - z_s)
            };
            (lo, f64::INFINITY)
        };
        let s = Vec2::new(site.x, site.y);
        let (sn, cs) = o.yaw_rad.sin_cos();
        let [a, b] = o.semi_axes;
        let l = Matrix2::new(cs / a, sn / a, -sn / b, cs / b);
        let sigma = l * (s - o.center);
        let r2 = sigma.norm_squared();
        let tangents = (r2 > 1.0).then(|| {
            let along = sigma / r2;
            let across = Vec2::new(-sigma.y, sigma.x) * ((r2 - 1.0).sqrt() / r2);
            let to_floor = |t: Vec2| {
                let (x, y) = (a * t.x, b * t.y);
                o.center + Vec2::new(cs * x - sn * y, sn * x + cs * y)
            };
            [to_floor(along + across), to_floor(along - across)]
        });
        let homothet = |lam: f64| {
            EllipticCylinder::new(
                s + lam * (o.center - s),
                [lam * a, lam * b],
                o.yaw_rad,
                o.height_m,
            )
        };
        Some(Shadow {
            obstacle: *o,
            site: s,
            l,
            u: l * (s - o.center),
            w: -(l * s),
            lambda_min,
            lambda_max,
            near: homothet(lambda_min),
            far: lambda_max.is_finite().then(|| homothet(lambda_max)),
            tangents,
        })
    }

    /// L of the cone ‖L q + λ u + w‖ ≤ λ (LᵀL = P⁻¹ of the obstacle).
    pub fn l(&self) -> &Matrix2<f64> {
        &self.l
    }

    /// u = L(s − c) of the cone.
    pub fn u(&self) -> Vec2 {
        self.u
    }

    /// w = −L s of the cone.
    pub fn w(&self) -> Vec2 {
        self.w
    }

    /// The smallest λ of the cone: 1, unless the site is at or below the antenna and the
    /// obstacle no taller than the antenna (DESIGN §6.2 assumes 1).
    pub fn lambda_min(&self) -> f64 {
        self.lambda_min
    }

    /// The largest λ of the cone, (z_s − z_r)/(z_s − h) for a site above the antenna;
    /// `f64::INFINITY` when the shadow is unbounded.
    pub fn lambda_max(&self) -> f64 {
        self.lambda_max
    }

    /// True when λ_max is finite (S is then compact).
    pub fn is_bounded(&self) -> bool {
        self.lambda_max.is_finite()
    }

    /// The site's floor point s.
    pub fn site(&self) -> Vec2 {
        self.site
    }

    /// The obstacle whose shadow this is.
    pub fn obstacle(&self) -> &EllipticCylinder {
        &self.obstacle
    }

    /// True when the site stands over the footprint (closed ellipse); S is then E_λmax.
    pub fn site_over_footprint(&self) -> bool {
        self.tangents.is_none()
    }

    /// The homothet E_λ = s + λ(E − s) as an obstacle (same height and yaw).
    pub fn homothet(&self, lambda: f64) -> EllipticCylinder {
        let o = &self.obstacle;
        EllipticCylinder::new(
            self.site + lambda * (o.center - self.site),
            [lambda * o.semi_axes[0], lambda * o.semi_axes[1]],
            o.yaw_rad,
            o.height_m,
        )
    }

    /// True when q ∈ S (closed: true on the boundary). Exact up to rounding: see
    /// [`Shadow::lambda_for`].
    pub fn contains(&self, q: Vec2) -> bool {
        self.lambda_for(q).is_some()
    }

    /// A λ ∈ [λ_min, λ_max] with ‖L q + λ u + w‖ ≤ λ, or `None` when q ∉ S.
    ///
    /// With a = L(q − s) and b = L(c − s), g(λ) = ‖a − λb‖² − λ² = Aλ² − 2Bλ + C with
    /// A = ‖b‖² − 1, B = a·b, C = ‖a‖², and g has the sign of ‖a − λb‖ − λ for λ > 0, so
    /// q ∈ S exactly when min g over [λ_min, λ_max] is ≤ 0. The λ returned is the minimiser of
    /// g there: the clamped vertex B/A when A > 0 (site outside the footprint), the better end
    /// when A ≤ 0 and λ_max is finite. When λ_max = ∞ and g is unbounded below (A < 0: the
    /// site over the footprint, or A = 0 and B > 0), every q is in S and there is no minimiser:
    /// the λ returned is max(λ_min, 2λ₊) with λ₊ = C/(B + √(B² − AC)) the root beyond which
    /// g < 0 (strictly inside the cone). Membership is decided by ‖a − λb‖ ≤ λ at that λ.
    pub fn lambda_for(&self, q: Vec2) -> Option<f64> {
        let a = self.l * (q - self.site);
        let b = -self.u;
        let (ca, cb, cc) = (b.norm_squared() - 1.0, a.dot(&b), a.norm_squared());
        let (lo, hi) = (self.lambda_min, self.lambda_max);
        let g = |lam: f64| ca * lam * lam - 2.0 * cb * lam + cc;
        let lam = if ca > 0.0 {
            (cb / ca).clamp(lo, hi)
        } else if hi.is_finite() {
            if g(lo) <= g(hi) {
                lo
            } else {
                hi
            }
        } else if ca < 0.0 || cb > 0.0 {
            let root = cc / (cb + (cb * cb - ca * cc).sqrt());
            return Some(if root.is_finite() {
                lo.max(2.0 * root)
            } else {
                lo
            });
        } else {
            lo
        };
        ((a - lam * b).norm() <= lam).then_some(lam)
    }

    /// A lower bound of the cone's slack at `q`, max over λ ∈ [λ_min, λ_max] of
    /// λ − ‖L q + λ u + w‖, in the cone's units: positive inside S (then q is inside the
    /// homothet E_λ by that margin), +∞ when S is the whole plane.
    ///
    /// With a = L(q − s), b = L(c − s) = −u, β = ‖b‖², B = a·b, C = ‖a‖², the slack
    /// σ(λ) = λ − ‖a − λb‖ is concave. For β > 1 (the site outside the footprint) its
    /// stationary point is λ* = (B + √((βC − B²)/(β − 1)))/β (βC ≥ B² by Cauchy–Schwarz), so
    /// the maximum over the interval is σ at λ* clamped to it. For β ≤ 1 σ is non-decreasing
    /// (|βλ − B| = |b·(λb − a)| ≤ ‖b‖‖a − λb‖), so the maximum is at λ_max, and S is the
    /// whole plane when λ_max = ∞ and β < 1. Any λ of the interval certifies its σ(λ), so λ is
    /// capped at 10⁶ where λ* runs off (β → 1⁺), and the value returned is σ less an allowance
    /// for its rounding (10⁻¹² of the terms' size: several roundings for the obstacles' axis
    /// ratios, far below the cone's margin of 10⁻⁷ it is compared with).
    pub fn cone_slack(&self, q: Vec2) -> f64 {
        let a = self.l * (q - self.site);
        let b = -self.u;
        let beta = b.norm_squared();
        let (lo, hi) = (self.lambda_min, self.lambda_max);
        let lam = if beta > 1.0 + 1e-9 {
            let (cb, cc) = (a.dot(&b), a.norm_squared());
            let root = ((beta * cc - cb * cb).max(0.0) / (beta - 1.0)).sqrt();
            ((cb + root) / beta).clamp(lo, hi)
        } else if hi.is_finite() {
            hi
        } else if beta < 1.0 - 1e-9 {
            return f64::INFINITY;
        } else {
            return f64::NEG_INFINITY; // β ≈ 1, unbounded: no certificate taken
        };
        let lam = lam.min(1e6).max(lo);
        let dist = (a - lam * b).norm();
        let rounding = 1e-12 * (lam * (1.0 + beta.sqrt()) + a.norm() + 1.0);
        lam - dist - rounding
    }

    /// True when the disc of radius `r_m` about `q` lies in S with the cone's slack at least
    /// `margin` at every point of it: one homothet E_λ holds the whole disc, since
    /// ‖L q' + λu + w‖ ≤ ‖L q + λu + w‖ + ‖L‖₂·r for ‖q' − q‖ ≤ r, and ‖L‖₂ = 1/min(a, b).
    /// Sufficient, not necessary (the disc may need several homothets). False for a negative
    /// or non-finite radius.
    pub fn contains_disc(&self, q: Vec2, r_m: f64, margin: f64) -> bool {
        let [a, b] = self.obstacle.semi_axes;
        let grow = r_m / a.min(b);
        r_m >= 0.0 && grow.is_finite() && self.cone_slack(q) - grow >= margin
    }

    /// The Euclidean projection of `q` onto S (`q` itself when q ∈ S).
    ///
    /// Exact, no search and no cap: ∂S is made of ellipse arcs (of E_λmin and E_λmax) and
    /// segments or rays on the tangent lines from s, all of them subsets of S, so the
    /// projection is the nearest of the projections onto each piece (the exact point-to-ellipse
    /// distance of [`EllipticCylinder::closest_boundary_point`] and point-to-segment). The
    /// unbounded case (λ_max = ∞) needs nothing more: the pieces are then an arc and two rays.
    /// The one degenerate case is a site exactly on the footprint's edge with λ_max = ∞: S is
    /// then an open half-plane and s, and the projection onto its closure is returned.
    pub fn nearest_point(&self, q: Vec2) -> Vec2 {
        if self.contains(q) {
            return q;
        }
        self.project_outside(q).map(|p| p.point).unwrap_or(q)
    }

    /// A half-plane {q : n·q ≥ h} (unit n) that contains `q_prev` and does not meet the
    /// interior of S: the supporting line of S at the projection p* of `q_prev`, or `None`
    /// when `q_prev` ∈ S (also when S is the whole plane).
    ///
    /// n is the outward normal of ∂S at p* (∂S is C¹), which equals
    /// (q_prev − p*)/‖q_prev − p*‖ by the projection theorem but, taken from the boundary
    /// itself, keeps its accuracy when `q_prev` is within rounding of S (the difference
    /// quotient would not). h = n·p*, lowered to n·q_prev in the (rounding-level) case where
    /// that is smaller, so that `q_prev` always satisfies the half-plane.
    pub fn supporting_half_plane(&self, q_prev: Vec2) -> Option<(Vec2, f64)> {
        if self.contains(q_prev) {
            return None;
        }
        let p = self.project_outside(q_prev)?;
        let h = p.normal.dot(&p.point).min(p.normal.dot(&q_prev));
        Some((p.normal, h))
    }

    /// The projection of a point outside S onto ∂S, with the outward normal there; `None` when
    /// S is the whole plane.
    fn project_outside(&self, q: Vec2) -> Option<Projection> {
        let s = self.site;
        let on_ellipse = |e: &EllipticCylinder| {
            let (p, _) = e.closest_boundary_point(q);
            let g = e.quad_form_gradient(p);
            Projection {
                point: p,
                normal: g / g.norm(),
            }
        };
        let Some(tangents) = self.tangents else {
            // Site over the footprint: nested homothets.
            if let Some(far) = &self.far {
                return Some(on_ellipse(far));
            }
            let g = self.obstacle.quad_form_gradient(s);
            if self.obstacle.quad_form(s) < 1.0 || g.norm() == 0.0 {
                return None;
            }
            // Site exactly on the edge: the closed half-plane n·(x − s) ≤ 0.
            let n = g / g.norm();
            return Some(Projection {
                point: q - n.dot(&(q - s)) * n,
                normal: n,
            });
        };
        let mut best = on_ellipse(&self.near);
        let mut best_d = (q - best.point).norm_squared();
        let mut consider = |p: Projection| {
            let d = (q - p.point).norm_squared();
            if d < best_d {
                best_d = d;
                best = p;
            }
        };
        if let Some(far) = &self.far {
            consider(on_ellipse(far));
        }
        let c = self.obstacle.center;
        for t in tangents {
            let dir = t - s;
            let start = s + self.lambda_min * dir;
            let len = self.lambda_max - self.lambda_min;
            let tau = ((q - start).dot(&dir) / dir.norm_squared()).clamp(0.0, len);
            let mut n = Vec2::new(-dir.y, dir.x) / dir.norm();
            if n.dot(&(c - t)) > 0.0 {
                n = -n;
            }
            consider(Projection {
                point: start + tau * dir,
                normal: n,
            });
        }
        Some(best)
    }

    /// The boundary of S clipped to the rectangle [room_min, room_max], counter-clockwise, for
    /// drawing: the convex hull of `n` points on each of E_λmin and E_far (with the exact
    /// tangent points of both), clipped to the rectangle (Sutherland–Hodgman). E_far is E_λmax,
    /// or, when λ_max = ∞, the homothet whose every point is at least twice the distance from
    /// s to the farthest room corner (λ = 2R/dist(s, ∂E), at most 10⁶), so that no part of S
    /// in the room is missed. Empty when S does not meet the rectangle.
    pub fn boundary_polygon(&self, room_min: Vec2, room_max: Vec2, n: usize) -> Vec<Vec2> {
        let n = n.max(8);
        let s = self.site;
        let far_lambda = if self.lambda_max.is_finite() {
            self.lambda_max
        } else {
            let r = [
                room_min,
                room_max,
                Vec2::new(room_min.x, room_max.y),
                Vec2::new(room_max.x, room_min.y),
            ]
            .iter()
            .map(|&p| (p - s).norm())
            .fold(0.0, f64::max);
            let d = self.obstacle.signed_distance(s).abs();
            let lam = if d > 0.0 { 2.0 * r / d } else { 1e6 };
            lam.clamp(self.lambda_min, 1e6)
        };
        let far = self.homothet(far_lambda);
        let mut pts = Vec::with_capacity(2 * n + 4);
        for e in [&self.near, &far] {
            for k in 0..n {
                pts.push(e.boundary_point(std::f64::consts::TAU * k as f64 / n as f64));
            }
        }
        if let Some(tangents) = self.tangents {
            for t in tangents {
                for lam in [self.lambda_min, far_lambda] {
                    pts.push(s + lam * (t - s));
                }
            }
        }
        clip_to_rect(&convex_hull(pts), room_min, room_max)
    }
}

/// The shadows of `obstacles` for a site at `site` (floor x, y and height z) and a robot
/// antenna at height `z_r`, as (obstacle index, shadow), for the obstacles that cast one. q has
/// no line of sight to the site exactly when some shadow contains it (up to the boundaries).
pub fn shadows_of(obstacles: &[EllipticCylinder], site: Vec3, z_r: f64) -> Vec<(usize, Shadow)> {
    obstacles
        .iter()
        .enumerate()
        .filter_map(|(i, o)| Shadow::new(o, site, z_r).map(|s| (i, s)))
        .collect()
}

fn cross(o: Vec2, a: Vec2, b: Vec2) -> f64 {
    (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x)
}

/// Convex hull, counter-clockwise (Andrew's monotone chain), collinear points dropped.
fn convex_hull(mut pts: Vec<Vec2>) -> Vec<Vec2> {
    pts.retain(|p| p.x.is_finite() && p.y.is_finite());
    pts.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    pts.dedup();
    if pts.len() < 3 {
        return pts;
    }
    let mut hull: Vec<Vec2> = Vec::with_capacity(pts.len() + 1);
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &Vec2>> = if pass == 0 {
            Box::new(pts.iter())
        } else {
            Box::new(pts.iter().rev())
        };
        for &p in iter {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0
            {
                hull.pop();
            }
            hull.push(p);
        }
        hull.pop();
    }
    hull
}

/// Sutherland–Hodgman clipping of a convex polygon to an axis-aligned rectangle.
fn clip_to_rect(poly: &[Vec2], lo: Vec2, hi: Vec2) -> Vec<Vec2> {
    // Each edge of the box as (axis, bound, keep-greater).
    let edges = [
        (0, lo.x, true),
        (0, hi.x, false),
        (1, lo.y, true),
        (1, hi.y, false),
    ];
    let mut out = poly.to_vec();
    for (axis, bound, greater) in edges {
        if out.is_empty() {
            break;
        }
        let inside = |p: &Vec2| {
            if greater {
                p[axis] >= bound
            } else {
                p[axis] <= bound
            }
        };
        let input = std::mem::take(&mut out);
        for i in 0..input.len() {
            let (a, b) = (input[i], input[(i + 1) % input.len()]);
            let (ia, ib) = (inside(&a), inside(&b));
            if ia {
                out.push(a);
            }
            if ia != ib {
                let t = (bound - a[axis]) / (b[axis] - a[axis]);
                let mut x = a + t * (b - a);
                x[axis] = bound;
                out.push(x);
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hull_and_clip_of_a_square() {
        let pts = vec![
            Vec2::new(0.0, 0.0),
            Vec2::new(2.0, 0.0),
            Vec2::new(2.0, 2.0),
            Vec2::new(0.0, 2.0),
            Vec2::new(1.0, 1.0),
            Vec2::new(1.0, 0.0),
        ];
        let h = convex_hull(pts);
        assert_eq!(h.len(), 4);
        let c = clip_to_rect(&h, Vec2::new(1.0, -1.0), Vec2::new(3.0, 1.0));
        let area: f64 = (0..c.len())
            .map(|i| {
                let (a, b) = (c[i], c[(i + 1) % c.len()]);
                a.x * b.y - a.y * b.x
            })
            .sum::<f64>()
            / 2.0;
        assert!((area - 1.0).abs() < 1e-12, "{c:?}");
    }

    #[test]
    fn paper_o1_from_the_ap() {
        // AP at (25, 30, 5 m), O1 at (25, 19), 3 × 2, 2 m, antenna at 0.5 m:
        // λ_max = 4.5/3 = 1.5; the shadow reaches y = 30 − 1.5·(30 − 17) = 10.5.
        let o = EllipticCylinder::new(Vec2::new(25.0, 19.0), [3.0, 2.0], 0.0, 2.0);
        let sh = Shadow::new(&o, Vec3::new(25.0, 30.0, 5.0), 0.5).unwrap();
        assert_eq!(sh.lambda_max(), 1.5);
        assert!(sh.contains(Vec2::new(25.0, 10.5 + 1e-9)));
        assert!(!sh.contains(Vec2::new(25.0, 10.5 - 1e-9)));
        let p = sh.nearest_point(Vec2::new(25.0, 9.0));
        assert!((p - Vec2::new(25.0, 10.5)).norm() < 1e-12, "{p}");
        assert!(Shadow::new(&o, Vec3::new(25.0, 30.0, 5.0), 2.0).is_none());
    }
}
