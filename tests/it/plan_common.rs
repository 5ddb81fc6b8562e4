//! Shared helpers of the planner tests: worlds and hand-built SNR models.
#![allow(dead_code)]

use std::path::Path;

use irsbot::internals::rate_model::SnrModel;
use irsbot::internals::world::World;

/// The closed-form all-LOS mean model of a world: eq. snr_max with the fading means
/// (A = Nργ²(M + M(M−1)π/4), B = 2√Nργ·Mπ/4, C = ρN, ν = μ = 2).
pub fn los_model(world: &World) -> SnrModel {
    let n = world.access_point.antennas as f64;
    let m = world.irs.elements as f64;
    let rho = world.radio.rho;
    let ap = world.access_point.site;
    let irs = world.irs.site;
    let d_ia = ((ap.position_m - irs.position_m).norm_squared()
        + (ap.height_m - irs.height_m).powi(2))
    .sqrt();
    let gamma2 = world.radio.rho_irs_ap * d_ia.powf(-world.radio.irs_ap_exponent);
    let pi = std::f64::consts::PI;
    SnrModel {
        a: n * rho * gamma2 * (m + m * (m - 1.0) * pi / 4.0),
        b: 2.0 * n.sqrt() * rho * gamma2.sqrt() * m * pi / 4.0,
        c: rho * n,
        nu: 2.0,
        mu: 2.0,
        snr_scale: world.radio.snr_scale(),
        bandwidth_hz: world.radio.bandwidth_hz,
    }
}

/// The paper world, read from the repository.
pub fn paper() -> World {
    World::from_file(Path::new(env!("CARGO_MANIFEST_DIR")).join("worlds/paper.toml"))
        .expect("worlds/paper.toml is valid")
}

/// A world from `worlds/...` or `tests/...` under the crate root.
pub fn world(rel: &str) -> World {
    World::from_file(Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)).expect("valid world")
}

/// `w` with the file edited by `edit`, validated again.
pub fn edited(w: &World, edit: impl FnOnce(&mut irsbot::internals::world::WorldFile)) -> World {
    let mut f = w.file().clone();
    edit(&mut f);
    World::from_parts(f, String::new(), w.source.clone()).expect("edited world is valid")
}

/// `file` (relative to the working directory, the crate root under `cargo test`) with M and
/// r_min overridden.
pub fn world_with(file: &str, m: i64, r_gbps: f64) -> World {
    World::from_file(file)
        .expect("world")
        .with_overrides(&irsbot::internals::world::Overrides {
            irs_elements: Some(m),
            rate_min_gbps: Some(r_gbps),
            seed: None,
        })
        .expect("overrides")
}
