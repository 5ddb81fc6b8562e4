//! `irsbot run`: a closed-loop episode.
use std::path::PathBuf;

/// Flags of `irsbot run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// The world file.
    pub world: PathBuf,
    /// Number of IRS elements M (overrides the world).
    #[arg(long, allow_hyphen_values = true)]
    pub irs_elements: Option<i64>,
    /// Minimum average rate r_min in Gbit/s (overrides the world).
    #[arg(long, allow_hyphen_values = true)]
    pub rmin_gbps: Option<f64>,
    /// Seed of the fading draws (overrides the world).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Recording file (default `recordings/<world>-M<M>-r<rmin>-s<seed>.mcap`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Runs `irsbot run`.
pub fn run(_args: &RunArgs) -> anyhow::Result<()> {
    anyhow::bail!("irsbot run is not implemented yet")
}
