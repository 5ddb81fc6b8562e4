//! `irsbot radiomap`: build and fit the radio map.
use std::path::PathBuf;

/// Flags of `irsbot radiomap`.
#[derive(Debug, clap::Args)]
pub struct RadiomapArgs {
    /// The world file.
    pub world: PathBuf,
    /// Number of IRS elements M (overrides the world).
    #[arg(long, allow_hyphen_values = true)]
    pub irs_elements: Option<i64>,
    /// Build the map by Monte Carlo with N fading draws per cell instead of the exact mean.
    #[arg(long, allow_hyphen_values = true)]
    pub monte_carlo: Option<i64>,
    /// Draw the map with LOS shading and the obstacles to this PNG file.
    #[arg(long)]
    pub png: Option<PathBuf>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Runs `irsbot radiomap`.
pub fn run(_args: &RadiomapArgs) -> anyhow::Result<()> {
    anyhow::bail!("irsbot radiomap is not implemented yet")
}
