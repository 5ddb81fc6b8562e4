//! Conversions at the edge: dB, dBm and linear power. Inside irsbot everything is SI.

/// dB (a loss or a gain ratio) to a linear power ratio: 10^(x/10).
pub fn db_to_linear(db: f64) -> f64 {
    10f64.powf(db / 10.0)
}

/// Linear power ratio to dB.
pub fn linear_to_db(x: f64) -> f64 {
    10.0 * x.log10()
}

/// dBm to watts.
pub fn dbm_to_w(dbm: f64) -> f64 {
    1e-3 * db_to_linear(dbm)
}
