//! `irsbot probe`: links, LOS, SNR and rate at one point.
use super::CliError;
use irsbot::internals::fit::{fit_map, FitReport};
use irsbot::internals::geometry::Vec2;
use irsbot::internals::radio::{Link, LosClass, RadioEnv};
use irsbot::internals::radiomap::build_exact;
use irsbot::internals::world::{linear_to_db, World};

/// Flags of `irsbot probe`.
#[derive(Debug, clap::Args)]
pub struct ProbeArgs {
    /// The point X,Y (m).
    #[arg(long, allow_hyphen_values = true)]
    pub at: String,
    /// The world and `--irs-elements` (after `--at`, the order of the help).
    #[command(flatten)]
    pub world: super::WorldArgs<super::IrsOverride>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Runs `irsbot probe`.
pub fn run(args: &ProbeArgs) -> anyhow::Result<()> {
    let at = super::parse_point("--at", &args.at)?;
    let world = args.world.load()?;
    let q = Vec2::new(at[0], at[1]);
    if !world.in_room(q) {
        return Err(CliError::Usage {
            flag: "--at".into(),
            problem: format!(
                "({}, {}) is outside the room [0, {}] × [0, {}] m",
                q.x, q.y, world.room_m[0], world.room_m[1]
            ),
        }
        .into());
    }
    let env = RadioEnv::new(&world);
    let link = env.link(q);
    let snr = env.mean_snr(&link);
    let (t_irs, t_cross, t_direct) = env.mean_snr_terms(&link);
    let inside: Vec<usize> = world
        .obstacles
        .iter()
        .enumerate()
        .filter(|(_, o)| o.quad_form(q) < 1.0)
        .map(|(i, _)| i + 1)
        .collect();
    // The fitted model needs the map of the whole room.
    let fit = super::radiomap::with_spinner("building and fitting the radio map", || {
        fit_map(&world, &build_exact(&world), world.radio_map.fit_domain)
    });
    let snr_fit = fit.model.snr(link.d_i_m, link.d_a_m);
    let class = LosClass::of(link.los);
    let probe = Probe {
        world: &world,
        q,
        env,
        link,
        snr,
        t_irs,
        t_cross,
        t_direct,
        inside,
        fit,
        snr_fit,
        class,
    };
    if args.json {
        return super::print_json(&probe_json(&probe));
    }
    print_probe(&probe);
    Ok(())
}

/// What the probe found at one point.
struct Probe<'a> {
    world: &'a World,
    /// The point.
    q: Vec2,
    env: RadioEnv,
    link: Link,
    /// The exact mean SNR* and its IRS, cross and direct terms (linear).
    snr: f64,
    t_irs: f64,
    t_cross: f64,
    t_direct: f64,
    /// The obstacles (numbered from 1) whose true ellipse holds the point.
    inside: Vec<usize>,
    /// The fit of eq. snr_max_est to the whole room's map, and its SNR at the point.
    fit: FitReport,
    snr_fit: f64,
    class: LosClass,
}

/// The probe as the one JSON object of `--json`.
fn probe_json(p: &Probe) -> serde_json::Value {
    let Probe {
        world,
        q,
        ref env,
        ref link,
        snr,
        t_irs,
        t_cross,
        t_direct,
        ref inside,
        ref fit,
        snr_fit,
        class,
    } = *p;
    serde_json::json!({
        "world": world.name,
        "at_m": [q.x, q.y],
        "irs_elements": env.m,
        "los_ap": link.los.ap,
        "los_irs": link.los.irs,
        "class": class.name(),
        "inside_obstacles": inside,
        "free": irsbot::internals::plan::Problem::from_world(world).is_free(q),
        "distance_ap_m": link.d_a_m,
        "distance_irs_m": link.d_i_m,
        "exponent_ap": link.mu,
        "exponent_irs": link.nu,
        "snr_mean_db": linear_to_db(snr),
        "snr_irs_term_db": linear_to_db(t_irs),
        "snr_cross_term_db": linear_to_db(t_cross),
        "snr_direct_term_db": linear_to_db(t_direct),
        "irs_to_direct_ratio": (t_irs + t_cross) / t_direct,
        "snr_fit_db": linear_to_db(snr_fit),
        "fit_domain": super::radiomap::domain_name(fit.domain),
        "rate_mean_bps": env.rate_bps(snr),
        "rate_fit_bps": fit.model.rate_bps(link.d_i_m, link.d_a_m),
    })
}

/// The probe as text for a person.
fn print_probe(p: &Probe) {
    let Probe {
        world,
        q,
        ref env,
        ref link,
        snr,
        t_irs,
        t_cross,
        t_direct,
        ref inside,
        ref fit,
        snr_fit,
        class,
    } = *p;
    let yn = |b: bool| if b { "LOS" } else { "NLOS" };
    println!(
        "probe of {:?} at ({}, {}), M = {}: {}",
        world.name,
        q.x,
        q.y,
        env.m,
        class.name()
    );
    if !inside.is_empty() {
        println!("  note         inside obstacle(s) {inside:?}");
    } else if !irsbot::internals::plan::Problem::from_world(world).is_free(q) {
        println!(
            "  note         inside the inflated safety region (d_s = {})",
            world.planner.safety
        );
    }
    println!(
        "  robot→AP     {}, d_a = {:.3} m, exponent {}",
        yn(link.los.ap),
        link.d_a_m,
        link.mu
    );
    println!(
        "  robot→IRS    {}, d_i = {:.3} m, exponent {}",
        yn(link.los.irs),
        link.d_i_m,
        link.nu
    );
    println!(
        "  mean SNR*    {:.2} dB exact (IRS term {:.1} dB, cross {:.1} dB, direct {:.1} dB)",
        linear_to_db(snr),
        linear_to_db(t_irs),
        linear_to_db(t_cross),
        linear_to_db(t_direct)
    );
    println!(
        "  fitted SNR   {:.2} dB ({} domain fit)",
        linear_to_db(snr_fit),
        super::radiomap::domain_name(fit.domain)
    );
    println!(
        "  rate         {:.4} Gbit/s exact mean, {:.4} Gbit/s fitted model",
        env.rate_bps(snr) / 1e9,
        fit.model.rate_bps(link.d_i_m, link.d_a_m) / 1e9
    );
}
