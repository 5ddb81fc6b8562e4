//! `irsbot plan`: plan a trajectory.
use std::path::PathBuf;

/// Flags of `irsbot plan`.
#[derive(Debug, clap::Args)]
pub struct PlanArgs {
    /// The world file.
    pub world: PathBuf,
    /// Number of IRS elements M (overrides the world).
    #[arg(long, allow_hyphen_values = true)]
    pub irs_elements: Option<i64>,
    /// Minimum average rate r_min in Gbit/s (overrides the world).
    #[arg(long, allow_hyphen_values = true)]
    pub rmin_gbps: Option<f64>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Runs `irsbot plan`.
pub fn run(_args: &PlanArgs) -> anyhow::Result<()> {
    anyhow::bail!("irsbot plan is not implemented yet")
}
