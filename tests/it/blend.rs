//! The planner's samples on the blended reference are the simulated reference's positions:
//! `plan::promise::Blend` (closed form per knot) against `trajectory::Reference::blended` (integrated
//! knots), at every sample time, from rest and from a moving start, for K = 1..6.

use irsbot::internals::geometry::Vec2;
use irsbot::internals::plan::promise::{sample_path, Blend};
use irsbot::internals::trajectory::Reference;
use proptest::prelude::*;

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]
    #[test]
    fn planner_samples_lie_on_the_simulated_reference(
        pts in prop::collection::vec((-20.0f64..20.0, -20.0f64..20.0), 2..8),
        first_frac in 0.0f64..1.0,
        v0 in (-2.0f64..2.0, -2.0f64..2.0),
        blend in 0.05f64..0.5,
        slot in 0.5f64..2.0,
    ) {
        let all: Vec<Vec2> = pts.iter().map(|&(x, y)| Vec2::new(x, y)).collect();
        let k_all = all.len() - 1;
        let first = ((first_frac * k_all as f64) as usize).min(k_all - 1);
        let v0 = if first == 0 { Vec2::zeros() } else { Vec2::new(v0.0, v0.1) };
        let blend_s = blend * slot;
        let r = Reference::blended(&all, first, v0, slot, blend_s);
        let tail = &all[first..];
        let b = Blend { tau_s: 0.5 * blend_s, slot_s: slot, v0 };
        let scale = 1.0 + all.iter().map(|p| p.norm()).fold(0.0, f64::max);
        for s in sample_path(tail, 8, Some(&b)) {
            let t = (first as f64 + s.seg as f64 + s.tau) * slot;
            let (q, _) = r.at(t);
            prop_assert!((q - s.p).norm() <= 1e-9 * scale, "t = {t}: {q:?} vs {:?}", s.p);
            // And the affine form reproduces the point.
            let p = s.weights().iter().fold(v0 * s.v0_coefficient, |a, &(k, c)| a + tail[k] * c);
            prop_assert!((p - s.p).norm() <= 1e-9 * scale);
        }
    }
}
