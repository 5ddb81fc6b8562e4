//! Progress of a long plan or replan on stderr (`--progress`), and the [`Watch`] that carries it
//! and the signal handler's token into the planner.
//!
//! Nothing is shown during the command's first second ([`QUIET_S`]): plans that take less print
//! nothing, so outputs and tests stay as they were; after it, every report is shown (those of
//! `run`'s replans too). After it, `auto` (the default) draws one spinner
//! line on stderr when stderr is a terminal and nothing otherwise; `lines` prints one plain
//! line per report (stage or SCO iteration) wherever stderr goes (logs, tests); `off` shows
//! nothing. Stdout is never written, so `--json` stays one JSON document.
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use irsbot::internals::cancel::{Progress, Watch};
use irsbot::CancelToken;

/// Seconds of silence before the first progress report is shown.
pub const QUIET_S: f64 = 1.0;

/// `--progress`: how a plan over one second shows its progress on stderr.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum ProgressArg {
    /// A spinner line on stderr when it is a terminal; nothing otherwise.
    #[default]
    Auto,
    /// One plain line per stage or SCO iteration on stderr, terminal or not.
    Lines,
    /// Nothing.
    Off,
}

/// What the sink keeps between reports.
struct State {
    started: Instant,
    /// The spinner, once drawn.
    bar: Option<indicatif::ProgressBar>,
}

/// The progress display of one command: the [`Watch`] to hand to the planner, and
/// [`Display::finish`] to clear it before the result is printed.
pub struct Display {
    state: Arc<Mutex<State>>,
    /// The watch: the signal handler's token and, unless nothing will be shown, the sink.
    pub watch: Watch,
}

/// One report as a line for a person.
fn describe(p: &Progress, elapsed_s: f64) -> String {
    let mut s = format!("plan: {}", p.stage);
    if p.iteration > 0 {
        s += &format!(" iteration {}", p.iteration);
    }
    if let Some(e) = p.energy_j {
        s += &format!(", energy {e:.2} J");
    }
    if let Some(r) = p.score_bps {
        s += &format!(", QoS score {:.4} Gbit/s", r / 1e9);
    }
    s + &format!(" ({elapsed_s:.1} s)")
}

impl Display {
    /// The display of `mode` for a command that plans, cancelled by `cancel`.
    pub fn new(mode: ProgressArg, cancel: CancelToken) -> Display {
        use std::io::IsTerminal;
        let state = Arc::new(Mutex::new(State {
            started: Instant::now(),
            bar: None,
        }));
        let shown = match mode {
            ProgressArg::Auto => std::io::stderr().is_terminal(),
            ProgressArg::Lines => true,
            ProgressArg::Off => false,
        };
        let sink = shown.then(|| {
            let state = Arc::clone(&state);
            let sink: irsbot::internals::cancel::ProgressSink =
                Arc::new(move |p: &Progress| show(&state, mode, p));
            sink
        });
        Display {
            state,
            watch: Watch { cancel, sink },
        }
    }

    /// Clears the spinner, if one was drawn.
    pub fn finish(&self) {
        let st = self
            .state
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        if let Some(bar) = &st.bar {
            bar.finish_and_clear();
        }
    }
}

/// Shows one report (after the first [`QUIET_S`]).
fn show(state: &Mutex<State>, mode: ProgressArg, p: &Progress) {
    let mut st = state
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    let elapsed = st.started.elapsed().as_secs_f64();
    if elapsed < QUIET_S {
        return;
    }
    let line = describe(p, elapsed);
    match mode {
        ProgressArg::Lines => eprintln!("{line}"),
        ProgressArg::Auto => {
            let bar = st.bar.get_or_insert_with(|| {
                let bar = indicatif::ProgressBar::new_spinner();
                bar.enable_steady_tick(Duration::from_millis(120));
                bar
            });
            bar.set_message(line);
        }
        ProgressArg::Off => {}
    }
}
