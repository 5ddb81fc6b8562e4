//! `irsbot probe`: links, LOS, SNR and rate at one point.
use std::path::PathBuf;

/// Flags of `irsbot probe`.
#[derive(Debug, clap::Args)]
pub struct ProbeArgs {
    /// The world file.
    pub world: PathBuf,
    /// The point X,Y (m).
    #[arg(long, allow_hyphen_values = true)]
    pub at: String,
    /// Number of IRS elements M (overrides the world).
    #[arg(long, allow_hyphen_values = true)]
    pub irs_elements: Option<i64>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Runs `irsbot probe`.
pub fn run(_args: &ProbeArgs) -> anyhow::Result<()> {
    anyhow::bail!("irsbot probe is not implemented yet")
}
