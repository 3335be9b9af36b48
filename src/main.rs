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
        Command::Validate(opts) => with_spinner(|p| commands::validate(&opts, p)).map(|w| {
            let s = &w.summary;
            println!(
                "NRMSE x {:.4}, v {:.4}; friction RMSE {:.4} N",
                s["base"]["nrmse_x"].as_f64().unwrap_or(f64::NAN),
                s["base"]["nrmse_v"].as_f64().unwrap_or(f64::NAN),
                s["base"]["friction_rmse"].as_f64().unwrap_or(f64::NAN)
            );
            println!("effect the recordings point to: {}", s["flagged_effect"].as_str().unwrap_or("none"));
            for f in &w.files {
                println!("wrote {}", f.display());
            }
        }),
        Command::Identify(opts) => with_spinner(|p| commands::identify(&opts, p)).map(|w| {
            let s = &w.summary;
            println!("stage: {}", s["stage"].as_str().unwrap_or(""));
            if let Some(p) = s["base"]["params"].as_object() {
                for (k, v) in p {
                    let se = s["base"]["stderr"][k]
                        .as_f64()
                        .map_or("not identified".to_string(), |e| format!("± {e:.3e}"));
                    println!("  {k:>7} = {:.6} {se}", v.as_f64().unwrap_or(f64::NAN));
                }
            }
            let num = |k: &str| s["base"][k].as_f64().unwrap_or(f64::NAN);
            if s["kind"] == "driven_mass" {
                println!(
                    "relative force error {:.3} %; closed loop: position fit {:.4} %, force error {:.2} %",
                    num("relative_force_error_percent"),
                    num("closed_loop_fit_percent"),
                    num("closed_loop_force_error_percent")
                );
            } else {
                println!(
                    "short-horizon NRMSE x {:.4}, v {:.4}; friction RMSE {:.4} N",
                    num("nrmse_x"),
                    num("nrmse_v"),
                    num("friction_rmse")
                );
            }
            if !s["diagnosis"].is_null() {
                println!("effect the model lacked: {}", s["selected_effect"].as_str().unwrap_or("none"));
            }
            for warn in s["warnings"].as_array().into_iter().flatten() {
                println!("warning: {}", warn.as_str().unwrap_or(""));
            }
            for f in &w.files {
                println!("wrote {}", f.display());
            }
        }),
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
