//! The `frictionid` command line: parse arguments, call the library, print, exit.

use clap::{Parser, Subcommand};
use frictionid::commands::{self, IdentifyOptions, SimulateOptions, ValidateOptions};
use std::io::IsTerminal;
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
    Simulate(SimulateOptions),
    /// Identify a friction model from recordings of one rig, validate it by simulation,
    /// and write a report.
    Identify(IdentifyOptions),
    /// Score a model file on recordings it was not fitted to: the same errors and
    /// residual tests as identify, nothing fitted.
    Validate(ValidateOptions),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Simulate(opts) => {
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
        Command::Validate(opts) => with_spinner(|p| commands::validate(&opts, p)).map(|w| print(&w)),
        Command::Identify(opts) => with_spinner(|p| commands::identify(&opts, p)).map(|w| print(&w)),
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

/// The result's lines and the files written.
fn print(w: &frictionid::report::identify::Written) {
    for line in &w.lines {
        println!("{line}");
    }
    for f in &w.files {
        println!("wrote {}", f.display());
    }
}

/// Run `f` with a spinner naming its stage on a terminal, else the stages on stderr.
fn with_spinner<T>(f: impl FnOnce(&mut dyn FnMut(&str)) -> T) -> T {
    let bar = spinner();
    let r = f(&mut |stage: &str| {
        if let Some(b) = &bar {
            b.set_message(stage.to_string());
        } else {
            eprintln!("{stage}");
        }
    });
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    r
}

/// A spinner naming the stage, on a terminal only.
fn spinner() -> Option<indicatif::ProgressBar> {
    if !std::io::stderr().is_terminal() {
        return None;
    }
    let b = indicatif::ProgressBar::new_spinner();
    b.enable_steady_tick(std::time::Duration::from_millis(120));
    Some(b)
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
