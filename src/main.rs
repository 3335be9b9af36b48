//! The `frictionid` command line: parse arguments, call the library, print, exit.

use clap::{CommandFactory, Parser, Subcommand};
use frictionid::commands::{self, IdentifyOptions, SimulateOptions, SweepOptions, ValidateOptions};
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
    /// Print nothing but errors: no progress, no result lines, no warnings.
    #[arg(short, long, global = true, conflicts_with = "verbose")]
    quiet: bool,
    /// Print each stage on stderr with the time since the start (also on a terminal).
    #[arg(short, long, global = true)]
    verbose: bool,
    /// Print the result as JSON on stdout (identify and validate: their summary.json;
    /// simulate: its statistics) instead of the result lines.
    #[arg(long, global = true)]
    json: bool,
}

#[derive(Subcommand)]
enum Command {
    /// Simulate a model file (or a built-in preset) with exact stick-slip switching.
    #[command(after_help = "Examples:
  frictionid simulate --preset paper -o run.csv
  frictionid simulate fixtures/models/si_pos.toml --duration 60 --rate 2000 -o run.csv --plot run.png
  frictionid simulate fixtures/models/si_pos.toml --noise-x 1e-5 --noise-phi 1e-4 --measured-only -o rec.csv
  frictionid simulate fixtures/models/driven_sine.toml --drive u.csv -o run.csv

Exit codes: 0 done, 1 bad input or a failed run, 2 bad usage.")]
    Simulate(SimulateOptions),
    /// Identify a friction model from recordings of one rig, validate it by simulation,
    /// and write a report.
    #[command(after_help = "Examples:
  frictionid identify fixtures/models/si_pos_noisy.csv fixtures/models/si_neg_noisy.csv --rig fixtures/models/si_rig.toml -o reports/si
  frictionid identify rec.csv --rig rig.toml -o out --method equation-error --no-diagnose
  frictionid identify fixtures/emps/emps_estimation.csv --rig fixtures/emps/emps_rig.toml -o reports/emps --json

Exit codes: 0 done, 1 bad input or a failed run, 2 bad usage.")]
    Identify(IdentifyOptions),
    /// Score a model file on recordings it was not fitted to: the same errors and
    /// residual tests as identify, nothing fitted.
    #[command(after_help = "Example:
  frictionid validate reports/si/model.toml new_run.csv --rig fixtures/models/si_rig.toml -o reports/new_run

Exit codes: 0 done, 1 bad input or a failed run, 2 bad usage.")]
    Validate(ValidateOptions),
    /// Map where a model stick-slips, oscillates or slides steadily over one or two of
    /// its constants: each point run to its attractor, up and down the grid, beside the
    /// linear stability of steady sliding.
    #[command(after_help = "Examples:
  frictionid sweep fixtures/models/si_damped.toml --vary v_b=0.05:1.0:60 -o reports/sweep_si
  frictionid sweep fixtures/models/si_damped.toml --vary v_b=0.1:1.0:30 --vary c2=2:14:13 -o map
  frictionid sweep reports/slider/k168_v1100/model.toml --vary V=1e-4:5e-3:40 -o slider_map

Exit codes: 0 done, 1 bad input or a failed run, 2 bad usage.")]
    Sweep(SweepOptions),
    /// Print a shell's completion script for frictionid.
    #[command(after_help = "Examples:
  frictionid completions bash > ~/.local/share/bash-completion/completions/frictionid
  frictionid completions zsh > ~/.zfunc/_frictionid
  frictionid completions fish > ~/.config/fish/completions/frictionid.fish")]
    Completions {
        /// bash, zsh, fish, elvish or powershell.
        shell: clap_complete::Shell,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let out = Output { quiet: cli.quiet, json: cli.json, verbose: cli.verbose };
    let result = match cli.command {
        Command::Simulate(opts) => {
            let bar = if out.quiet { None } else { progress_bar() };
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
                if out.json {
                    println!("{}", serde_json::to_string_pretty(&s).expect("json"));
                } else if !out.quiet {
                    println!(
                        "simulated {} s ({} model): {} samples, {} steps ({} rejected), {} switchings, stick fraction {:.3}",
                        s.duration, s.kind, s.samples, s.stats.steps, s.stats.rejected, s.stats.switchings, s.stick_fraction
                    );
                    for w in &s.written {
                        println!("wrote {}", w.display());
                    }
                }
            })
        }
        Command::Validate(opts) => {
            with_spinner(&out, |p| commands::validate(&opts, p)).map(|w| out.print(&w))
        }
        Command::Completions { shell } => {
            clap_complete::generate(shell, &mut Cli::command(), "frictionid", &mut std::io::stdout());
            Ok(())
        }
        Command::Sweep(opts) => {
            let bar = if out.quiet { None } else { progress_bar() };
            let r = commands::sweep(&opts, &|done, total| {
                if let Some(b) = &bar {
                    b.set_length(total as u64);
                    b.set_position(done as u64);
                }
            });
            if let Some(b) = bar {
                b.finish_and_clear();
            }
            r.map(|w| out.print(&w))
        }
        Command::Identify(opts) => {
            with_spinner(&out, |p| commands::identify(&opts, p)).map(|w| out.print(&w))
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

/// What the command line prints besides errors.
struct Output {
    quiet: bool,
    json: bool,
    verbose: bool,
}

impl Output {
    /// The result (its lines and the files written, or its summary as JSON) on stdout,
    /// the warnings on stderr.
    fn print(&self, w: &frictionid::report::identify::Written) {
        if self.json {
            println!("{}", serde_json::to_string_pretty(&w.summary).expect("json"));
        } else if !self.quiet {
            for line in &w.lines {
                println!("{line}");
            }
            for f in &w.files {
                println!("wrote {}", f.display());
            }
        }
        if !self.quiet {
            for warning in &w.warnings {
                eprintln!("warning: {warning}");
            }
        }
    }
}

/// Run `f` with a spinner naming its stage on a terminal, else the stages on stderr;
/// quiet: neither; verbose: the stages on stderr with the time since the start.
fn with_spinner<T>(out: &Output, f: impl FnOnce(&mut dyn FnMut(&str)) -> T) -> T {
    let bar = if out.quiet || out.verbose { None } else { spinner() };
    let start = std::time::Instant::now();
    // On a terminal the line names the stage and, while a fit runs, its iteration, its
    // cost and the stage's time, refreshed by a watcher thread.
    let stage = std::sync::Arc::new(std::sync::Mutex::new((String::new(), std::time::Instant::now())));
    let done = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let watcher = bar.clone().map(|b| {
        let (stage, done) = (stage.clone(), done.clone());
        std::thread::spawn(move || {
            while !done.load(std::sync::atomic::Ordering::Relaxed) {
                if let Ok(s) = stage.lock() {
                    let fit = frictionid::solver::progress::last().map_or(String::new(), |p| {
                        format!(": iteration {}, cost {:.4} per sample", p.iteration, p.cost_per_sample)
                    });
                    b.set_message(format!("{}{fit} ({:.0} s)", s.0, s.1.elapsed().as_secs_f64()));
                }
                std::thread::sleep(std::time::Duration::from_millis(200));
            }
        })
    });
    let r = f(&mut |name: &str| {
        let fit = frictionid::solver::progress::last();
        frictionid::solver::progress::clear();
        if let Ok(mut s) = stage.lock() {
            *s = (name.to_string(), std::time::Instant::now());
        }
        if bar.is_none() && out.verbose {
            if let Some(p) = fit {
                eprintln!(
                    "          (its last fit step: iteration {}, cost {:.4} per sample)",
                    p.iteration, p.cost_per_sample
                );
            }
            eprintln!("[{:7.2} s] {name}", start.elapsed().as_secs_f64());
        } else if bar.is_none() && !out.quiet {
            eprintln!("{name}");
        }
    });
    done.store(true, std::sync::atomic::Ordering::Relaxed);
    if let Some(w) = watcher {
        let _ = w.join();
    }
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
