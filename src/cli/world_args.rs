//! The world argument and the overrides of it, declared once and flattened into every
//! subcommand that reads a world: `WorldArgs<O>` is the world file with the override flags
//! `O` the subcommand offers (each flag is declared in one struct below, so its help text and
//! its parsing are the same wherever it appears).
use std::path::PathBuf;

use irsbot::internals::world::{Overrides, World};

/// The overrides of a world that a subcommand offers, as the library's [`Overrides`].
pub trait WorldOverrides {
    /// The overrides given on the command line (`None` for a flag not given or not offered).
    fn overrides(&self) -> Overrides;
}

/// The world file and the overrides `O` of it (`#[command(flatten)]` it into a subcommand).
#[derive(Debug, clap::Args)]
pub struct WorldArgs<O: clap::Args> {
    /// The world file.
    pub world: PathBuf,
    /// The overrides this subcommand offers.
    #[command(flatten)]
    pub overrides: O,
}

impl<O: clap::Args + WorldOverrides> WorldArgs<O> {
    /// Reads the world file and applies the overrides ([`super::load_world`]).
    pub fn load(&self) -> anyhow::Result<World> {
        super::load_world(&self.world, &self.overrides.overrides())
    }
}

/// No override: the world as written (`check`, `sweep`, `figures`).
#[derive(Debug, Clone, Copy, Default, clap::Args)]
pub struct NoOverrides {}

impl WorldOverrides for NoOverrides {
    fn overrides(&self) -> Overrides {
        Overrides::default()
    }
}

/// `--irs-elements` (`probe`, `radiomap`).
#[derive(Debug, Clone, Copy, Default, clap::Args)]
pub struct IrsOverride {
    /// Number of IRS elements M (overrides the world).
    #[arg(long, allow_hyphen_values = true)]
    pub irs_elements: Option<i64>,
}

impl WorldOverrides for IrsOverride {
    fn overrides(&self) -> Overrides {
        Overrides {
            irs_elements: self.irs_elements,
            ..Default::default()
        }
    }
}

/// `--irs-elements` and `--rmin-gbps`: what a plan depends on (`plan`).
#[derive(Debug, Clone, Copy, Default, clap::Args)]
pub struct PlanOverrides {
    /// `--irs-elements`.
    #[command(flatten)]
    pub irs: IrsOverride,
    /// Minimum average rate r_min in Gbit/s (overrides the world).
    #[arg(long, allow_hyphen_values = true)]
    pub rmin_gbps: Option<f64>,
}

impl WorldOverrides for PlanOverrides {
    fn overrides(&self) -> Overrides {
        Overrides {
            rate_min_gbps: self.rmin_gbps,
            ..self.irs.overrides()
        }
    }
}

/// `--irs-elements`, `--rmin-gbps` and `--seed`: what an episode depends on (`run`).
#[derive(Debug, Clone, Copy, Default, clap::Args)]
pub struct EpisodeOverrides {
    /// `--irs-elements` and `--rmin-gbps`.
    #[command(flatten)]
    pub plan: PlanOverrides,
    /// Seed of the fading draws (overrides the world).
    #[arg(long, allow_hyphen_values = true)]
    pub seed: Option<u64>,
}

impl WorldOverrides for EpisodeOverrides {
    fn overrides(&self) -> Overrides {
        Overrides {
            seed: self.seed,
            ..self.plan.overrides()
        }
    }
}
