//! The `frictionid` command line: parse arguments, call the library, print, exit.

use clap::{Parser, Subcommand};
use frictionid::commands::{self, SimulateOptions};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "frictionid",
    version,
    about = "Identify, simulate and diagnose friction models of stick-slip rigs"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Simulate a model file (or a built-in preset) with exact stick-slip switching.
    Simulate {
        /// Model file (TOML, MODEL.md §4).
        model: Option<PathBuf>,
        /// Built-in model instead of a file: `paper` (the paper's Fig. 10).
        #[arg(long)]
        preset: Option<String>,
        /// Length of the run [s] (default: the model's [simulation], else 20).
        #[arg(long)]
        duration: Option<f64>,
        /// Output samples per second [Hz] (default: the model's, else 1000).
        #[arg(long)]
        rate: Option<f64>,
        /// Belt velocity [m/s] (overrides the model's `v_b`).
        #[arg(long = "v-b", allow_hyphen_values = true)]
        v_b: Option<f64>,
        /// Drive force of a driven-mass model: CSV with columns t [s] and u [N].
        #[arg(long)]
        drive: Option<PathBuf>,
        /// CSV of the run: t,x,phi then v,w,F,mode (mode = sgn(v_rel), 0 in stick).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Figure (PNG) of time histories and phase planes; default: --out with .png.
        #[arg(long)]
        plot: Option<PathBuf>,
        /// Do not draw the figure.
        #[arg(long)]
        no_plot: bool,
        /// Relative tolerance of the integrator (default 1e-10).
        #[arg(long)]
        rtol: Option<f64>,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Simulate { model, preset, duration, rate, v_b, drive, out, plot, no_plot, rtol } => {
            let opts =
                SimulateOptions { model, preset, duration, rate, v_b, drive, out, plot, no_plot, rtol };
            let bar = progress_bar();
            let r = commands::simulate(&opts, |t, total| {
                if let Some(b) = &bar {
                    b.set_length((total * 1000.0) as u64);
                    b.set_position((t * 1000.0) as u64);
                }
            });
            if let Some(b) = bar {
                b.finish_and_clear();
            }
            r.map(|s| {
                println!(
                    "simulated {} s ({} model): {} samples, {} steps ({} rejected), {} switchings, stick fraction {:.3}",
                    s.duration, s.kind, s.samples, s.stats.steps, s.stats.rejected, s.stats.switchings, s.stick_fraction
                );
                for w in &s.written {
                    println!("wrote {}", w.display());
                }
            })
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(match e {
                frictionid::Error::Usage(_) => 2,
                _ => 1,
            })
        }
    }
}

/// A progress bar on a terminal only, so logs and pipes stay clean.
fn progress_bar() -> Option<indicatif::ProgressBar> {
    if !std::io::stderr().is_terminal() {
        return None;
    }
    let b = indicatif::ProgressBar::new(1);
    b.set_style(
        indicatif::ProgressStyle::with_template("{bar:40} {percent:>3}% simulated, eta {eta}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    Some(b)
}
