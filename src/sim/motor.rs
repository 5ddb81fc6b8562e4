//! The DC-motor traction drive of DESIGN §4, whose steady-state electrical power is exactly the
//! paper's energy model c1·v² + c2·v + c3 (eq. en_mot per unit time).
//!
//! # The model
//! One traction drive (a steered omni wheel: it pushes along the direction it is steered to and
//! rolls freely across it) with motor resistance R, torque constant k_t (= back-EMF constant
//! k_e in SI), gear ratio G, wheel radius r_w, Coulomb friction f_c, viscous friction b and
//! electronics power P0. The motor inductance is neglected (the electrical time constant of a
//! small robot motor is far below the 5 ms physics step), so the current follows the voltage
//! at once: V = i·R + k_e·ω with ω = G·v_∥/r_w, where v_∥ is the speed along the drive.
//! The drive force is F = G·k_t·i/r_w and the electrical input power is V·i + P0
//! = i²R + F·v_∥ + P0.
//!
//! # Derivation of the parameters from c1..c3 (DESIGN §4)
//! At constant speed v the drive supplies F = f_c + b·v, with current i = F·r_w/(G·k_t), so
//! P(v) = i²R + F·v + P0 = α F² + F v + P0 with α = R·(r_w/(G·k_t))²:
//!
//! P(v) = (αb² + b)·v² + (2αf_c·b + f_c)·v + (αf_c² + P0).
//!
//! Matching coefficients with c1·v² + c2·v + c3, given the free choice b (the world's
//! `robot.drive.viscous_friction_nspm`):
//! - α = (c1 − b)/b²  (needs 0 < b < c1),
//! - f_c = c2/(2αb + 1),
//! - P0 = c3 − α·f_c²  (needs P0 ≥ 0).
//!
//! α fixes only the combination R·(r_w/(G·k_t))²; the rest is a choice of scale that changes no
//! energy: r_w = 0.1 m, G = 10 and k_t = 0.05 N·m/A (a plausible small gear motor), and then
//! R = α·(G·k_t/r_w)². For the paper's c1 = 4.39, c2 = 24.67, c3 = 14.77 and b = 4:
//! α = 0.0244 W/N², f_c = 20.6 N, P0 = 4.38 W, R = 0.61 Ω; at 20 A the drive pushes 100 N.

use crate::world::{DriveSettings, EnergyModel};

/// Wheel radius r_w chosen for the drive (m). Only α = R·(r_w/(G·k_t))² matters for energy.
pub const WHEEL_RADIUS_M: f64 = 0.1;
/// Gear ratio G chosen for the drive.
pub const GEAR_RATIO: f64 = 10.0;
/// Torque constant k_t (= back-EMF constant k_e) chosen for the drive (N·m/A = V·s/rad).
pub const TORQUE_CONSTANT_NM_PER_A: f64 = 0.05;

/// Why no drive reproduces the energy model with the chosen viscous friction.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DriveError {
    /// α = (c1 − b)/b² would not be positive.
    #[error(
        "robot.drive.viscous_friction_nspm: b = {b} N·s/m must be positive and below c1 = {c1} \
         (α = (c1 − b)/b² must be positive, DESIGN §4)"
    )]
    ViscousFriction {
        /// c1 of the energy model.
        c1: f64,
        /// The viscous friction b.
        b: f64,
    },
    /// P0 = c3 − α·f_c² would be negative.
    #[error(
        "robot.drive.viscous_friction_nspm: with b = {b} N·s/m the electronics power \
         P0 = c3 − α·f_c² = {p0_w:.3} W is negative; choose a b closer to c1"
    )]
    NegativeElectronicsPower {
        /// The viscous friction b.
        b: f64,
        /// The offending P0 (W).
        p0_w: f64,
    },
}

/// The drive's parameters (SI units), derived by [`DcDrive::from_energy_model`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DcDrive {
    /// Motor resistance R (Ω).
    pub resistance_ohm: f64,
    /// Torque constant k_t = back-EMF constant k_e (N·m/A).
    pub torque_constant: f64,
    /// Gear ratio G.
    pub gear_ratio: f64,
    /// Wheel radius r_w (m).
    pub wheel_radius_m: f64,
    /// Coulomb friction f_c (N).
    pub coulomb_friction_n: f64,
    /// Viscous friction b (N·s/m).
    pub viscous_friction_nspm: f64,
    /// Electronics power P0 (W), drawn at all times.
    pub electronics_power_w: f64,
    /// Supply voltage limit |V| ≤ V_max (V).
    pub voltage_max_v: f64,
    /// Current limit |i| ≤ i_max (A).
    pub current_max_a: f64,
    /// Battery internal resistance R_int (Ω): the supply sags to V_max − R_int·|i| and the
    /// battery loses R_int·i² (0 for the nominal drive).
    pub battery_resistance_ohm: f64,
}

/// What the drive does in one step for a commanded force.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DriveOutput {
    /// Motor voltage V (V).
    pub voltage_v: f64,
    /// Motor current i (A).
    pub current_a: f64,
    /// Traction force delivered along the drive direction, G·k_t·i/r_w (N).
    pub force_n: f64,
    /// Electrical input power V·i + P0 (W); negative V·i is regeneration.
    pub power_w: f64,
    /// True when the voltage or current limit cut the commanded force.
    pub saturated: bool,
}

impl DcDrive {
    /// The drive whose steady-state power is exactly c1·v² + c2·v + c3 (see the module docs
    /// for the derivation), with the world's viscous friction and limits.
    pub fn from_energy_model(e: &EnergyModel, d: &DriveSettings) -> Result<DcDrive, DriveError> {
        let b = d.viscous_friction_nspm;
        if !(b > 0.0 && b < e.c1) {
            return Err(DriveError::ViscousFriction { c1: e.c1, b });
        }
        let alpha = (e.c1 - b) / (b * b);
        let f_c = e.c2 / (2.0 * alpha * b + 1.0);
        let p0 = e.c3 - alpha * f_c * f_c;
        if p0 < 0.0 {
            return Err(DriveError::NegativeElectronicsPower { b, p0_w: p0 });
        }
        let k = GEAR_RATIO * TORQUE_CONSTANT_NM_PER_A / WHEEL_RADIUS_M;
        Ok(DcDrive {
            resistance_ohm: alpha * k * k,
            torque_constant: TORQUE_CONSTANT_NM_PER_A,
            gear_ratio: GEAR_RATIO,
            wheel_radius_m: WHEEL_RADIUS_M,
            coulomb_friction_n: f_c,
            viscous_friction_nspm: b,
            electronics_power_w: p0,
            voltage_max_v: d.voltage_max_v,
            current_max_a: d.current_max_a,
            battery_resistance_ohm: 0.0,
        })
    }

    /// G·k_t/r_w: newtons per ampere, and volts of back-EMF per m/s (N/A = V·s/m).
    pub fn force_per_amp(&self) -> f64 {
        self.gear_ratio * self.torque_constant / self.wheel_radius_m
    }

    /// α = R·(r_w/(G·k_t))² (W/N²): copper loss per squared newton.
    pub fn alpha(&self) -> f64 {
        self.resistance_ohm / self.force_per_amp().powi(2)
    }

    /// Friction force magnitude f_c + b·v at speed v > 0 (N).
    pub fn friction_n(&self, speed_mps: f64) -> f64 {
        self.coulomb_friction_n + self.viscous_friction_nspm * speed_mps
    }

    /// Steady-state electrical power at constant speed v > 0 (W): i²R + F·v + P0 with
    /// F = f_c + b·v; equals c1·v² + c2·v + c3 by construction (DESIGN §4).
    pub fn steady_power_w(&self, speed_mps: f64) -> f64 {
        let f = self.friction_n(speed_mps);
        self.alpha() * f * f + f * speed_mps + self.electronics_power_w
    }

    /// The drive's response to a commanded traction force `force_n` (N, along the drive) while
    /// the robot moves at `v_along_mps` along the drive: current i = F/(G·k_t/r_w) clipped to
    /// ±i_max, voltage V = i·R + k_e·G·v/r_w clipped to ±V_max (the current then follows from
    /// the voltage), and the force and power that result.
    pub fn command(&self, force_n: f64, v_along_mps: f64) -> DriveOutput {
        let kf = self.force_per_amp();
        let emf = kf * v_along_mps;
        let wanted_i = force_n / kf;
        let mut i = wanted_i.clamp(-self.current_max_a, self.current_max_a);
        let mut v = i * self.resistance_ohm + emf;
        let r_int = self.battery_resistance_ohm;
        if r_int > 0.0 {
            // The supply V_max − R_int·|i| with the motor's own i·R + emf: where it binds,
            // i = (±V_max − emf)/(R + R_int).
            let supply = self.voltage_max_v - r_int * i.abs();
            if v.abs() > supply {
                let sign = v.signum();
                i = ((sign * self.voltage_max_v - emf) / (self.resistance_ohm + r_int))
                    .clamp(-self.current_max_a, self.current_max_a);
                v = i * self.resistance_ohm + emf;
            }
        } else if v.abs() > self.voltage_max_v {
            v = v.clamp(-self.voltage_max_v, self.voltage_max_v);
            i = ((v - emf) / self.resistance_ohm).clamp(-self.current_max_a, self.current_max_a);
        }
        let battery_loss_w = if r_int > 0.0 { r_int * i * i } else { 0.0 };
        DriveOutput {
            voltage_v: v,
            current_a: i,
            force_n: kf * i,
            power_w: v * i + battery_loss_w + self.electronics_power_w,
            saturated: (i - wanted_i).abs() > 1e-9 * (1.0 + wanted_i.abs()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper() -> (EnergyModel, DriveSettings) {
        (
            EnergyModel {
                c1: 4.39,
                c2: 24.67,
                c3: 14.77,
            },
            DriveSettings {
                viscous_friction_nspm: 4.0,
                voltage_max_v: 48.0,
                current_max_a: 20.0,
                regen_efficiency: 0.0,
            },
        )
    }

    #[test]
    fn steady_power_is_the_energy_model() {
        let (e, d) = paper();
        let drive = DcDrive::from_energy_model(&e, &d).expect("paper drive");
        for v in [0.01, 0.5, 1.0, 2.0, 3.0] {
            let p = drive.steady_power_w(v);
            assert!((p - e.power_w(v)).abs() < 1e-9 * e.power_w(v), "v={v}");
            // The commanded steady force gives the same power through V·i + P0.
            let out = drive.command(drive.friction_n(v), v);
            assert!(!out.saturated);
            assert!((out.power_w - e.power_w(v)).abs() < 1e-9 * e.power_w(v));
        }
        assert!(drive.resistance_ohm > 0.0 && drive.coulomb_friction_n > 0.0);
        assert!(drive.electronics_power_w > 0.0);
    }

    #[test]
    fn at_rest_the_drive_draws_only_p0() {
        let (e, d) = paper();
        let drive = DcDrive::from_energy_model(&e, &d).expect("paper drive");
        let out = drive.command(0.0, 0.0);
        assert_eq!(out.power_w, drive.electronics_power_w);
        assert!(drive.electronics_power_w < e.c3);
    }

    #[test]
    fn limits_cut_the_force() {
        let (e, d) = paper();
        let drive = DcDrive::from_energy_model(&e, &d).expect("paper drive");
        let out = drive.command(1e4, 0.0);
        assert!(out.saturated);
        assert!((out.current_a - d.current_max_a).abs() < 1e-12);
        // At high speed the voltage limit binds before the current limit.
        let fast = drive.command(1e4, 9.0);
        assert!(fast.voltage_v <= d.voltage_max_v + 1e-12);
        assert!(fast.current_a < d.current_max_a);
    }

    #[test]
    fn impossible_viscous_friction_is_an_error() {
        let (e, mut d) = paper();
        d.viscous_friction_nspm = 5.0;
        assert!(matches!(
            DcDrive::from_energy_model(&e, &d),
            Err(DriveError::ViscousFriction { .. })
        ));
        d.viscous_friction_nspm = 0.5; // α = 15.6, f_c = 1.47, P0 = 14.77 − 33.7 < 0
        assert!(matches!(
            DcDrive::from_energy_model(&e, &d),
            Err(DriveError::NegativeElectronicsPower { .. })
        ));
    }
}
