//! What the command line offers, as library functions: each takes plain options,
//! does the work, writes its files atomically and returns what it did.

use crate::error::{Error, Result};
use crate::io;
use crate::model::{Model, ModelFile};
use crate::report;
use crate::signal::noise;
use crate::sim::{self, driven::Drive, Settings};
use std::path::{Path, PathBuf};

/// Options of `frictionid simulate` (also its command-line arguments).
#[derive(Clone, Debug, Default, clap::Args)]
pub struct SimulateOptions {
    /// Model file (TOML, the formats of README.md).
    pub model: Option<PathBuf>,
    /// Built-in model instead of a file: `paper` (the paper's Fig. 10).
    #[arg(long)]
    pub preset: Option<String>,
    /// Length of the run [s] (default: the model's [simulation], else 20).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Output samples per second [Hz] (default: the model's, else 1000).
    #[arg(long)]
    pub rate: Option<f64>,
    /// Belt velocity [m/s] (overrides the model's `v_b`).
    #[arg(long = "v-b", allow_hyphen_values = true)]
    pub v_b: Option<f64>,
    /// Drive force of a driven-mass model: CSV with columns t [s] and u [N].
    #[arg(long)]
    pub drive: Option<PathBuf>,
    /// CSV of the run: t,x,phi then v,w,F,mode (mode = sgn(v_rel), 0 in stick).
    #[arg(short, long)]
    pub out: Option<PathBuf>,
    /// Figure (PNG) of time histories and phase planes; default: --out with .png.
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Do not draw the figure.
    #[arg(long)]
    pub no_plot: bool,
    /// Relative tolerance of the integrator (default 1e-10).
    #[arg(long)]
    pub rtol: Option<f64>,
    /// Gaussian sensor noise added to the written x [m] (a synthetic recording).
    #[arg(long, default_value_t = 0.0)]
    pub noise_x: f64,
    /// Gaussian sensor noise added to the written phi [rad].
    #[arg(long, default_value_t = 0.0)]
    pub noise_phi: f64,
    /// Seed of the noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Write only the measured columns t,x,phi (what a rig records).
    #[arg(long)]
    pub measured_only: bool,
}

/// What a simulation produced.
#[derive(Clone, Debug, serde::Serialize)]
pub struct SimulateSummary {
    pub kind: &'static str,
    pub duration: f64,
    pub samples: usize,
    pub stats: sim::Stats,
    pub stick_fraction: f64,
    pub written: Vec<PathBuf>,
}

/// Peak memory per output sample of `simulate`: the trajectory (seven doubles and the
/// integrator's events) and its CSV text (about 25 bytes a field), with a margin.
const SIMULATE_BYTES_PER_SAMPLE: f64 = 400.0;

/// Load the model a `simulate` run asks for.
pub fn load_model(opts: &SimulateOptions) -> Result<ModelFile> {
    match (&opts.model, &opts.preset) {
        (Some(_), Some(_)) => Err(Error::Usage("give a model file or --preset, not both".into())),
        (Some(p), None) => crate::io::model_file::read_model(p),
        (None, Some(name)) => crate::io::model_file::preset(name).ok_or_else(|| {
            Error::Usage(format!(
                "unknown preset `{name}` (known: {})",
                crate::io::model_file::PRESETS.join(", ")
            ))
        }),
        (None, None) => Err(Error::Usage("give a model file, or --preset paper".into())),
    }
}

/// Run `simulate`: integrate the model, write the CSV and the figure.
pub fn simulate(opts: &SimulateOptions, progress: impl FnMut(f64, f64)) -> Result<SimulateSummary> {
    let mf = load_model(opts)?;
    let spec = &mf.simulation;
    let duration = opts.duration.or(spec.duration).unwrap_or(20.0);
    let rate = opts.rate.or(spec.rate).unwrap_or(1000.0);
    if !(duration > 0.0 && duration.is_finite()) {
        return Err(Error::Usage(format!("--duration must be positive, got {duration}")));
    }
    if !(rate > 0.0 && rate.is_finite()) {
        return Err(Error::Usage(format!("--rate must be positive, got {rate}")));
    }
    // The run is held in memory (about 80 bytes a sample) and written as text.
    let samples = duration * rate;
    if samples > 2e7 {
        return Err(Error::Usage(format!(
            "{samples} output samples requested (duration {duration} s at {rate} Hz); the limit is 2e7"
        )));
    }
    if let Some(free) = io::available_memory() {
        let need = samples * SIMULATE_BYTES_PER_SAMPLE;
        if need > free as f64 {
            return Err(Error::Usage(format!(
                "{samples:.0} output samples need about {:.2} GB, more than the {:.2} GB this process can get \
                 (free memory and its address-space limit): shorten the run or lower the rate",
                need / 1e9,
                free as f64 / 1e9
            )));
        }
    }
    let mut settings = Settings::new();
    if let Some(r) = opts.rtol {
        settings = settings.with_rtol(r).map_err(Error::Usage)?;
    }
    let mut inputs: Vec<&Path> = Vec::new();
    if let Some(m) = &opts.model {
        inputs.push(m);
    }
    if let Some(d) = &opts.drive {
        inputs.push(d);
    }
    let plot_path = match (&opts.plot, &opts.out, opts.no_plot) {
        (_, _, true) => None,
        (Some(p), _, _) => Some(p.clone()),
        (None, Some(o), _) => Some(o.with_extension("png")),
        (None, None, _) => None,
    };
    for out in opts.out.iter().chain(plot_path.iter()) {
        io::check_not_input(out, &inputs)?;
        io::check_output(out)?;
    }
    let mut progress = progress;
    let mut written = Vec::new();
    match &mf.model {
        Model::Belt(m) => {
            let v_b = opts.v_b.or(spec.v_b).ok_or_else(|| {
                Error::Usage("the belt velocity is not set: give --v-b or `v_b` in [simulation]".into())
            })?;
            let run = sim::BeltRun {
                v_b,
                t0: 0.0,
                duration,
                rate: Some(rate),
                initial: spec.initial.clone().unwrap_or_default(),
            };
            let tr = sim::simulate_belt(m, &run, &settings, |t| progress(t, duration))
                .map_err(|e| named(opts, e))?;
            if let Some(out) = &opts.out {
                // Sensor noise on the measured channels only, from independent streams.
                let n = tr.t.len();
                let (nx, np) = (noise::gaussian(n, 2 * opts.seed + 1), noise::gaussian(n, 2 * opts.seed + 2));
                let x: Vec<f64> = (0..n).map(|i| tr.x[i] + opts.noise_x * nx[i]).collect();
                let phi: Vec<f64> = (0..n).map(|i| tr.phi[i] + opts.noise_phi * np[i]).collect();
                // A recording carries the resolution of its sensors, not of a double.
                let meas = |v: f64| if opts.measured_only { format!("{v:.10e}") } else { io::num(v) };
                let cols: [(&str, &dyn Fn(usize) -> String); 7] = [
                    ("t", &|i| io::num(tr.t[i])),
                    ("x", &|i| meas(x[i])),
                    ("phi", &|i| meas(phi[i])),
                    ("v", &|i| io::num(tr.v[i])),
                    ("w", &|i| io::num(tr.w[i])),
                    ("F", &|i| io::num(tr.f[i])),
                    ("mode", &|i| tr.mode[i].to_string()),
                ];
                let cols = if opts.measured_only { &cols[..3] } else { &cols[..] };
                io::write_atomic(out, io::csv_text(cols, n).as_bytes())?;
                written.push(out.clone());
            }
            if let Some(p) = &plot_path {
                // The presets are the paper's dimensionless form.
                let dimensionless = opts.preset.is_some();
                let title = match (&opts.model, &opts.preset) {
                    (Some(m), _) => format!("{} at v_b = {v_b} m/s", m.display()),
                    (None, preset) => {
                        format!("preset {} (dimensionless) at v_b = {v_b}", preset.as_deref().unwrap_or(""))
                    }
                };
                report::belt_run_figure(p, &tr, v_b, &title, dimensionless)?;
                written.push(p.clone());
            }
            Ok(SimulateSummary {
                kind: "belt",
                duration,
                samples: tr.t.len(),
                stick_fraction: fraction(&tr.mode),
                stats: tr.stats,
                written,
            })
        }
        Model::DrivenMass(m) => {
            let drive = match (&opts.drive, &spec.drive) {
                (Some(p), _) => read_drive(p)?,
                (None, Some(s)) => Drive::Sine(s.clone()),
                (None, None) => {
                    return Err(Error::Usage(
                        "a driven-mass model needs a drive: --drive FILE.csv (columns t, u) or [simulation.drive]".into(),
                    ))
                }
            };
            let q0 = spec.initial.as_ref().map_or(0.0, |i| i.x);
            let tr = sim::simulate_driven(
                m,
                drive,
                &sim::DrivenRun { t0: 0.0, duration, rate: Some(rate), q0 },
                &settings,
                |t| progress(t, duration),
            )
            .map_err(|e| named(opts, e))?;
            let cols: [(&str, &dyn Fn(usize) -> String); 6] = [
                ("t", &|i| io::num(tr.t[i])),
                ("q", &|i| io::num(tr.q[i])),
                ("qd", &|i| io::num(tr.qd[i])),
                ("u", &|i| io::num(tr.u[i])),
                ("F", &|i| io::num(tr.f[i])),
                ("mode", &|i| tr.mode[i].to_string()),
            ];
            let outputs = Outputs { csv: opts.out.as_ref(), plot: plot_path.as_ref(), written };
            outputs.finish("driven_mass", duration, &cols, &tr.mode, tr.stats.clone(), |p| {
                report::driven_run_figure(p, &tr)
            })
        }
        Model::SpringSlider(m) => {
            use crate::sim::slider::{simulate_slider, Levels, SliderRun};
            // From rest with the spring unstretched; each stick phase's breakaway drawn
            // from the model's scatter (seeded by --seed).
            let run = SliderRun { t0: 0.0, duration, rate: Some(rate), f0: 0.0, v0: 0.0 };
            let tr = simulate_slider(m, Levels::Drawn { seed: opts.seed }, &run, &settings)
                .map_err(|e| named(opts, e))?;
            let cols: [(&str, &dyn Fn(usize) -> String); 5] = [
                ("t", &|i| io::num(tr.t[i])),
                ("F_norm", &|i| io::num(tr.f[i])),
                ("x", &|i| io::num(tr.x[i])),
                ("v", &|i| io::num(tr.v[i])),
                ("mode", &|i| tr.phase[i].to_string()),
            ];
            let outputs = Outputs { csv: opts.out.as_ref(), plot: plot_path.as_ref(), written };
            outputs.finish("spring_slider", duration, &cols, &tr.phase, tr.stats.clone(), |p| {
                report::slider::run_figure(p, &tr)
            })
        }
    }
}

/// Where a simulated run goes: its columns as CSV, its figure, and what is written so far.
struct Outputs<'a> {
    csv: Option<&'a PathBuf>,
    plot: Option<&'a PathBuf>,
    written: Vec<PathBuf>,
}

impl Outputs<'_> {
    /// Write the run's columns and figure, and summarise it.
    fn finish(
        mut self,
        kind: &'static str,
        duration: f64,
        cols: &[(&str, &dyn Fn(usize) -> String)],
        mode: &[i8],
        stats: sim::Stats,
        draw: impl FnOnce(&Path) -> Result<()>,
    ) -> Result<SimulateSummary> {
        if let Some(out) = self.csv {
            io::write_atomic(out, io::csv_text(cols, mode.len()).as_bytes())?;
            self.written.push(out.clone());
        }
        if let Some(p) = self.plot {
            draw(p)?;
            self.written.push(p.clone());
        }
        Ok(SimulateSummary {
            kind,
            duration,
            samples: mode.len(),
            stick_fraction: fraction(mode),
            stats,
            written: self.written,
        })
    }
}

/// A simulation that stopped, named by the model file that made it.
fn named(opts: &SimulateOptions, e: crate::error::SimError) -> Error {
    match &opts.model {
        Some(p) => Error::Input(crate::InputError {
            file: p.display().to_string(),
            line: None,
            field: None,
            message: e.to_string(),
        }),
        None => Error::Sim(e),
    }
}

/// Fraction of a run's samples in stick (mode 0).
fn fraction(mode: &[i8]) -> f64 {
    use crate::identify::validate::{sim_sticks, stick_fraction};
    stick_fraction(&sim_sticks(mode), mode.len())
}

/// A drive signal: CSV with columns `t` [s] and `u` [N], uniformly sampled.
pub fn read_drive(path: &Path) -> Result<Drive> {
    let table = io::read_table(path)?;
    let t = table.column("t")?;
    let u = table.column("u")?;
    if t.len() < 2 {
        return Err(Error::Input(crate::InputError {
            file: table.file.clone(),
            line: table.lines.first().copied(),
            field: Some("t".into()),
            message: "a drive needs at least two samples".into(),
        }));
    }
    let dt = (t[t.len() - 1] - t[0]) / (t.len() - 1) as f64;
    for i in 1..t.len() {
        let step = t[i] - t[i - 1];
        if !(step > 0.0) || (step - dt).abs() > 0.01 * dt {
            return Err(Error::Input(crate::InputError {
                file: table.file.clone(),
                line: Some(table.lines[i]),
                field: Some("t".into()),
                message: format!(
                    "the drive must be uniformly sampled: step {step} s where the mean step is {dt} s"
                ),
            }));
        }
    }
    Ok(Drive::Samples { t0: t[0], dt, u: u.to_vec() })
}

/// Options of `frictionid identify` (also its command-line arguments).
#[derive(Clone, Debug, clap::Args)]
pub struct IdentifyOptions {
    /// Recordings of one rig (CSV, the formats of README.md); several fit jointly into one model.
    #[arg(required = true)]
    pub recordings: Vec<PathBuf>,
    /// The rig file (TOML): constants, channels, belt velocity per recording.
    #[arg(long)]
    pub rig: PathBuf,
    /// Report folder: model.toml, summary.json, report.md and the figures.
    #[arg(short, long)]
    pub out: PathBuf,
    /// `output-error` (default): refine through the simulator; `equation-error`: stop
    /// after the fit to the reconstructed force.
    #[arg(long, value_enum, default_value = "output-error")]
    pub method: MethodArg,
    /// Skip tracing the residual to an effect the model lacks.
    #[arg(long)]
    pub no_diagnose: bool,
    /// Work budget of a belt-rig identify, in simulations of every recording (at 300
    /// steps a period of the rig's fastest mode); past it identify stops with an error.
    #[arg(long, value_name = "PASSES", default_value_t = crate::pipeline::belt::PASSES, value_parser = positive)]
    pub budget: f64,
}

fn positive(s: &str) -> std::result::Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v > 0.0 && v.is_finite() => Ok(v),
        _ => Err(format!("expected a positive number, got `{s}`")),
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum MethodArg {
    EquationError,
    OutputError,
}

/// Stage the report folder `out` before any work: it must not be an input nor hold
/// one (the report replaces the folder whole).
fn stage_report(out: &Path, inputs: &[&Path]) -> Result<report::Folder> {
    io::check_not_input(out, inputs)?;
    if let Ok(o) = std::fs::canonicalize(out) {
        for i in inputs {
            if std::fs::canonicalize(i).is_ok_and(|i| i.starts_with(&o)) {
                return Err(Error::Usage(format!(
                    "--out {} holds the input {}; a report replaces its folder whole: give another folder",
                    out.display(),
                    i.display()
                )));
            }
        }
    }
    report::Folder::new(out)
}

/// Run `identify` and write its report.
pub fn identify(
    opts: &IdentifyOptions,
    progress: &mut dyn FnMut(&str),
) -> Result<crate::report::identify::Written> {
    io::check_distinct(&opts.recordings)?;
    let mut inputs: Vec<&Path> = opts.recordings.iter().map(|p| p.as_path()).collect();
    inputs.push(&opts.rig);
    let folder = stage_report(&opts.out, &inputs)?;
    let rig = match io::rig::read_any_rig(&opts.rig)? {
        io::rig::AnyRig::DrivenMass(rig) => {
            let id = crate::pipeline::driven::identify_driven(
                &opts.recordings,
                &rig,
                !opts.no_diagnose,
                progress,
            )?;
            progress("writing the report");
            return crate::report::driven::write(folder, &id);
        }
        io::rig::AnyRig::SpringSlider(rig) => {
            let id = crate::pipeline::slider::identify_slider(
                &opts.recordings,
                &rig,
                !opts.no_diagnose,
                progress,
            )?;
            progress("writing the report");
            return crate::report::slider::write(folder, &id);
        }
        io::rig::AnyRig::Belt(rig) => rig,
    };
    let stage = match opts.method {
        MethodArg::EquationError => crate::identify::Stage::EquationError,
        MethodArg::OutputError => crate::identify::Stage::OutputError,
    };
    let id = crate::pipeline::belt::identify_with(
        &crate::pipeline::belt::Options {
            recordings: opts.recordings.clone(),
            rig: opts.rig.clone(),
            stage,
            diagnose: !opts.no_diagnose,
            budget: Some(opts.budget),
        },
        rig,
        progress,
    )?;
    progress("mapping the model's stability over belt speeds");
    let maps = crate::pipeline::belt::stability(&id);
    progress("writing the report");
    crate::report::identify::write(folder, &id, &maps)
}

/// Options of `frictionid validate` (also its command-line arguments).
#[derive(Clone, Debug, clap::Args)]
pub struct ValidateOptions {
    /// The model file to score (as `identify` exports it).
    pub model: PathBuf,
    /// Recordings of the model's rig that it was not fitted to.
    #[arg(required = true)]
    pub recordings: Vec<PathBuf>,
    /// The rig file of the recordings.
    #[arg(long)]
    pub rig: PathBuf,
    /// Report folder: summary.json, report.md and the figures.
    #[arg(short, long)]
    pub out: PathBuf,
}

/// Run `validate` and write its report.
pub fn validate(
    opts: &ValidateOptions,
    progress: &mut dyn FnMut(&str),
) -> Result<crate::report::identify::Written> {
    let mut inputs: Vec<&Path> = opts.recordings.iter().map(|p| p.as_path()).collect();
    inputs.push(&opts.rig);
    inputs.push(&opts.model);
    io::check_distinct(&opts.recordings)?;
    let folder = stage_report(&opts.out, &inputs)?;
    let mf = crate::io::model_file::read_model(&opts.model)?;
    if let Model::SpringSlider(m) = &mf.model {
        let rig = match io::rig::read_any_rig(&opts.rig)? {
            io::rig::AnyRig::SpringSlider(r) => r,
            other => {
                return Err(Error::Usage(format!(
                    "the model file {} is of kind `spring_slider` but the rig file {} is of kind `{}`: a model is \
                     scored on recordings of its own rig kind",
                    opts.model.display(),
                    opts.rig.display(),
                    other.kind()
                )))
            }
        };
        let runs = crate::pipeline::slider::validate_slider(m, &opts.recordings, &rig, progress)?;
        progress("writing the report");
        return report::slider::write_validation(folder, &runs, &opts.model);
    }
    let scored = crate::pipeline::validate::score(&mf, &opts.model, &opts.recordings, &opts.rig, progress)?;
    progress("writing the report");
    report::validate::write(folder, &scored, &opts.model)
}

/// Options of `frictionid sweep` (also its command-line arguments).
#[derive(Clone, Debug, clap::Args)]
pub struct SweepOptions {
    /// The model file to map (belt rig or spring-block slider).
    pub model: PathBuf,
    /// A constant and its grid, NAME=LO:HI:N: `v_b` (belt) or `V` (slider), or any
    /// constant of the model file by its name (`mu0`, `k1`, `c2`, `Ts_p`, `gamma`,
    /// `dwell_time.tau`). Twice for a two-constant map.
    #[arg(long, required = true, value_name = "NAME=LO:HI:N")]
    pub vary: Vec<String>,
    /// Report folder: sweep.csv, summary.json, report.md and the figure.
    #[arg(short, long)]
    pub out: PathBuf,
    /// The longest run a point may take before it is called unsettled [s].
    #[arg(long, default_value_t = 60.0, value_parser = positive)]
    pub duration: f64,
    /// Relative tolerance of the integrator (default 1e-10).
    #[arg(long)]
    pub rtol: Option<f64>,
}

/// Run `sweep` and write its report.
pub fn sweep(
    opts: &SweepOptions,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<crate::report::identify::Written> {
    use crate::sweep::{self as sw, Axis, Settle};
    if opts.vary.len() > 2 {
        return Err(Error::Usage("--vary at most twice: a sweep maps one or two constants".into()));
    }
    let axes = opts
        .vary
        .iter()
        .map(|s| Axis::parse(s))
        .collect::<std::result::Result<Vec<_>, _>>()
        .map_err(Error::Usage)?;
    let folder = stage_report(&opts.out, &[&opts.model])?;
    let mf = crate::io::model_file::read_model(&opts.model)?;
    let mut settings = Settings::new();
    if let Some(r) = opts.rtol {
        settings = settings.with_rtol(r).map_err(Error::Usage)?;
    }
    let how = Settle { t_max: opts.duration, tol: 1e-4 };
    let in_file = |e: String| {
        Error::Input(crate::InputError {
            file: opts.model.display().to_string(),
            line: None,
            field: None,
            message: e,
        })
    };
    let map = match &mf.model {
        Model::Belt(m) => {
            let varied = axes.iter().any(|a| a.name == "v_b");
            let v_b = match mf.simulation.v_b {
                Some(v) => v,
                None if varied => 0.0,
                None => {
                    return Err(Error::Usage(
                        "the model file sets no belt velocity ([simulation] v_b): vary v_b or set it".into(),
                    ))
                }
            };
            let rig = sw::belt::BeltPoint {
                model: m.clone(),
                v_b,
                initial: mf.simulation.initial.clone().unwrap_or_default(),
                settings,
            };
            sw::sweep(&rig, &axes, &how, progress)
        }
        Model::SpringSlider(m) => {
            sw::sweep(&sw::slider::SliderPoint::new(m, settings), &axes, &how, progress)
        }
        Model::DrivenMass(_) => {
            return Err(Error::Usage(format!(
                "{} is a driven-mass model: its motion is what the measured drive force makes it, with no \
                 operating point of its own to map; sweep maps belt-rig and spring-slider models",
                opts.model.display()
            )))
        }
    }
    .map_err(in_file)?;
    report::sweep::write(folder, &map, &opts.model)
}
