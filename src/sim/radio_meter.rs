//! The realised radio of an episode: the fading draw of the current coherence block, the
//! throughput integral ∫ r dt (realised and on the exact mean map), and the rates at the slot
//! instants.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::radio::{FadingStats, Link, RadioEnv};

/// The radio measured along the robot's true path.
#[derive(Debug, Clone)]
pub(super) struct RadioMeter {
    /// The channel.
    pub env: RadioEnv,
    seed: u64,
    coherence_s: f64,
    /// The fading block b in force and its draw (ChaCha8 stream b of `seed`).
    block: usize,
    fading: FadingStats,
    /// ∫ r dt of the realised rate so far (bit).
    pub bits: f64,
    /// ∫ r dt of the exact-mean-map rate so far (bit).
    pub map_bits: f64,
    /// The realised rates at the slot instants so far (bit/s).
    pub slot_rates: Vec<f64>,
    /// The exact-map rates at the slot instants so far (bit/s).
    pub map_rates: Vec<f64>,
}

impl RadioMeter {
    /// The radio of `env` with fading seed `seed` and blocks of `coherence_s`, for `k_slots`
    /// slots.
    pub fn new(env: RadioEnv, seed: u64, coherence_s: f64, k_slots: usize) -> RadioMeter {
        let fading = Self::draw(&env, seed, 0);
        RadioMeter {
            env,
            seed,
            coherence_s,
            block: 0,
            fading,
            bits: 0.0,
            map_bits: 0.0,
            slot_rates: Vec::with_capacity(k_slots + 1),
            map_rates: Vec::with_capacity(k_slots + 1),
        }
    }

    fn draw(env: &RadioEnv, seed: u64, block: usize) -> FadingStats {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(block as u64);
        FadingStats::draw(&mut rng, env.m, env.n)
    }

    /// The fading block of time `t_s`, drawing it when it changes.
    pub fn enter_block(&mut self, t_s: f64) -> usize {
        let block = crate::radio::fading_block(t_s, self.coherence_s);
        if block != self.block {
            self.fading = Self::draw(&self.env, self.seed, block);
            self.block = block;
        }
        block
    }

    /// (SNR*, rate (bit/s)) of `link` with the draw in force.
    pub fn realised(&self, link: &Link) -> (f64, f64) {
        let snr = self.env.snr(link, &self.fading);
        (snr, self.env.rate_bps(snr))
    }

    /// Records the slot-instant rates: the realised `rate` and the exact map's at `link`,
    /// which it returns (bit/s).
    pub fn add_slot(&mut self, link: &Link, rate: f64) -> f64 {
        let map_rate = self.env.rate_bps(self.env.mean_snr(link));
        self.slot_rates.push(rate);
        self.map_rates.push(map_rate);
        map_rate
    }

    /// Throughput over a step [t, t + dt): the rate at `link` with the draw in force
    /// (rectangle rule).
    pub fn integrate(&mut self, link: &Link, dt: f64) {
        self.bits += self.env.rate_bps(self.env.snr(link, &self.fading)) * dt;
        self.map_bits += self.env.rate_bps(self.env.mean_snr(link)) * dt;
    }
}
