//! The DC-motor drive (DESIGN §4) against its closed forms.

use irsbot::internals::sim::DcDrive;
use irsbot::internals::world::World;
use proptest::prelude::*;

fn paper() -> World {
    World::from_file(concat!(env!("CARGO_MANIFEST_DIR"), "/worlds/paper.toml")).expect("paper")
}

/// Energy of the drive along a prescribed speed profile v(t) = v1 + a·t, t ∈ [0, T], with the
/// drive supplying F = f_c + b·v + m·a (midpoint rule, fine steps).
fn drive_energy(d: &DcDrive, m: f64, v1: f64, a: f64, t_end: f64) -> f64 {
    let n = 20_000;
    let dt = t_end / n as f64;
    (0..n)
        .map(|i| {
            let v = v1 + a * (i as f64 + 0.5) * dt;
            let out = d.command(d.friction_n(v) + m * a, v);
            assert!(!out.saturated);
            out.power_w * dt
        })
        .sum()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    /// A speed change from v1 to v2 at constant acceleration costs, on top of the steady-state
    /// model ∫(c1v² + c2v + c3)dt, exactly the m·a work ½m(v2² − v1²) plus the extra copper
    /// loss α∫((F_ss + m·a)² − F_ss²)dt.
    #[test]
    fn a_speed_step_costs_the_kinetic_energy_and_the_copper_loss(
        v1 in 0.1f64..2.5, v2 in 0.1f64..2.5, t_end in 0.5f64..2.0,
    ) {
        let w = paper();
        let e = w.robot.energy;
        let d = DcDrive::from_energy_model(&e, &w.robot.drive).expect("drive");
        let m = w.robot.mass_kg;
        let a = (v2 - v1) / t_end;
        let measured = drive_energy(&d, m, v1, a, t_end);
        // ∫v dt, ∫v² dt of the linear profile.
        let iv = v1 * t_end + 0.5 * a * t_end * t_end;
        let iv2 = (v2.powi(3) - v1.powi(3)) / (3.0 * a.abs().max(1e-300)) * a.signum();
        let iv2 = if a.abs() < 1e-9 { v1 * v1 * t_end } else { iv2 };
        let steady = e.c1 * iv2 + e.c2 * iv + e.c3 * t_end;
        let work = 0.5 * m * (v2 * v2 - v1 * v1);
        let f_ss_int = d.coulomb_friction_n * t_end + d.viscous_friction_nspm * iv;
        let copper = d.alpha() * m * a * (2.0 * f_ss_int + m * a * t_end);
        let predicted = steady + work + copper;
        prop_assert!((measured - predicted).abs() < 1e-3 * predicted.abs(),
            "measured {} J, predicted {} J", measured, predicted);
    }

    /// At any constant speed the drive's power is the paper's c1·v² + c2·v + c3.
    #[test]
    fn steady_power_is_the_energy_model(v in 0.001f64..3.0, b in 0.5f64..4.3) {
        let w = paper();
        let mut drive = w.robot.drive;
        drive.viscous_friction_nspm = b;
        if let Ok(d) = DcDrive::from_energy_model(&w.robot.energy, &drive) {
            let out = d.command(d.friction_n(v), v);
            let p = w.robot.energy.power_w(v);
            prop_assert!((out.power_w - p).abs() < 1e-9 * p);
            prop_assert!(d.resistance_ohm > 0.0 && d.electronics_power_w >= 0.0);
        }
    }
}
