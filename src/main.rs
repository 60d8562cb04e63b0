//! The `rbr` command line: a thin layer over the library's pipeline stages.

use clap::{Parser, Subcommand};
use rbr::cli::report;
use rbr::design::structures::{self, MAX_DOF, ZeroElements};
use rbr::error::InputError;
use rbr::{design, model};
use serde::Serialize;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "rbr",
    version,
    about = "Drive-train design of redundant-drive backlash-free robotic mechanisms"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// List structure-matrix patterns (C1-C4) for n joints and n+1 motors.
    Structures {
        /// Number of joints n (1 to 6).
        #[arg(long, value_parser = clap::value_parser!(u8).range(1..=MAX_DOF as i64))]
        dof: u8,
        /// Only patterns admissible (Axioms 1 and 2) for an M_p without zero elements,
        /// or with the zero elements given by --zero; ranked sparsest first.
        #[arg(long)]
        admissible: bool,
        /// An off-diagonal element of M_p that is zero, as `i,j` (1-based); repeatable.
        /// Implies --admissible.
        #[arg(long, value_name = "I,J")]
        zero: Vec<String>,
        /// Print the admissible labels for every set of zero elements as a Markdown
        /// table (the paper's Tables 3 and 4; n <= 3).
        #[arg(long, conflicts_with_all = ["admissible", "zero"])]
        table: bool,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Design the drive train of a model file: structure, signs, gear ratios.
    Design {
        /// Model file (TOML), e.g. models/chen-yao-3dof.toml.
        model: PathBuf,
        /// Print the design as JSON instead of the report.
        #[arg(long)]
        json: bool,
        /// Also lay out the gear train and write design.json, mechanism.urdf and
        /// summary.txt into this directory (replaced as a whole; nothing is written if
        /// any step fails).
        #[arg(short, long, value_name = "DIR")]
        output: Option<PathBuf>,
    },
    /// Design, lay out and simulate a model: every scenario, then the conditions and the
    /// verdict table. Exit 0 if every required verdict holds (the others are only reported:
    /// the model's [verify] table) and no run stops; 1 if one fails or a run stops; 2 on bad
    /// input; 3 if none fails but a required one is not applicable (the reason printed last).
    Verify {
        /// Model file (TOML); default: the paper's 3-dof example, models/chen-yao-3dof.toml.
        model: Option<PathBuf>,
        /// Print the whole verification as JSON: conditions, every run's figures and the
        /// verdicts (id, name, required, state, figure, bound, unit, detail, reason, runs,
        /// meshes); the schema: `rbr schema verify`.
        #[arg(long)]
        json: bool,
        /// Inject a fault into the plant (the controller is not told), repeatable: a
        /// negative control. motor-direction:K (motor K pushes the other way), no-preload
        /// (the null-space preload multiplier held at 0), preload:X (every motor's preload
        /// xX), backlash:X (every backlash xX).
        #[arg(long, value_name = "FAULT")]
        inject: Vec<String>,
        /// The plant of the tracking runs: `ideal` (the controller's own model) or
        /// `realistic` (gear-train friction, encoder quantization, one period of latency,
        /// a plant 5 % heavier than the model). Default: the model's `[plant]`, else ideal.
        #[arg(long, value_enum)]
        plant: Option<PlantProfile>,
        /// Also say why the RBR drive tracks as it does: rerun `reversal` with rigid meshes
        /// (x100 stiffness), with a constant null-space multiplier, and with the extra line's
        /// gears light, each against the conventional drive without backlash.
        #[arg(long)]
        explain: bool,
        #[command(flatten)]
        logs: LogArgs,
    },
    /// Print the JSON Schema of an output: `verify` (`rbr verify --json`, also `rbr
    /// simulate --json`) or `design` (`rbr design --json`). The schemas are generated from
    /// the output types; docs/schema/ holds them as committed.
    Schema {
        /// Which output.
        #[arg(value_enum)]
        output: SchemaOutput,
    },
    /// Simulate one scenario on an emitted mechanism (a directory from `rbr design -o`, or
    /// its mechanism.urdf) and print what it measured and the verdicts it supports.
    Simulate {
        /// Directory holding mechanism.urdf, or the URDF file.
        mechanism: PathBuf,
        /// The scenario to run.
        #[arg(long, value_enum)]
        scenario: rbr::verify::Scenario,
        /// Print what was measured and the verdicts as JSON (as `rbr verify --json`).
        #[arg(long)]
        json: bool,
        /// Inject a fault into the plant, as for `rbr verify`.
        #[arg(long, value_name = "FAULT")]
        inject: Vec<String>,
        /// The plant profile, as for `rbr verify`.
        #[arg(long, value_enum, default_value = "ideal")]
        plant: PlantProfile,
        #[command(flatten)]
        logs: LogArgs,
    },
}

/// The outputs `rbr schema` describes.
#[derive(Clone, Copy, clap::ValueEnum)]
enum SchemaOutput {
    /// `rbr verify --json` and `rbr simulate --json`.
    Verify,
    /// `rbr design --json`.
    Design,
}

/// The plant profiles `--plant` offers.
#[derive(Clone, Copy, clap::ValueEnum)]
enum PlantProfile {
    /// The controller's own model.
    Ideal,
    /// Friction, encoders, latency and an inertia mismatch (see docs/physics.md).
    Realistic,
}

impl PlantProfile {
    fn plant(self) -> rbr::sim::Plant {
        match self {
            PlantProfile::Ideal => rbr::sim::Plant::ideal(),
            PlantProfile::Realistic => rbr::sim::Plant::realistic(),
        }
    }
}

/// Where runs are logged (MCAP, Rerun .rrd, PNG per run).
#[derive(clap::Args)]
struct LogArgs {
    /// Root of the run logs; files go to DIR/<model>/<run>.{mcap,rrd,png}.
    #[arg(long, value_name = "DIR", default_value = "logs")]
    log_dir: PathBuf,
    /// Write no logs.
    #[arg(long, conflicts_with = "log_dir")]
    no_log: bool,
    /// Record every N-th controller update (the controller runs at 5 kHz).
    #[arg(long, value_name = "N", default_value_t = rbr::logs::DEFAULT_EVERY,
          value_parser = clap::value_parser!(usize))]
    log_every: usize,
}

impl LogArgs {
    /// The log book for a model's runs, its directory checked writable before anything runs.
    fn book(&self, model: &str) -> Result<Option<rbr::logs::LogBook>, InputError> {
        if self.no_log {
            return Ok(None);
        }
        if self.log_every == 0 {
            return Err(InputError::new("0 is not a decimation")
                .field("--log-every")
                .fix("give N >= 1 (1 records every controller update)"));
        }
        let config = rbr::logs::LogConfig {
            dir: self.log_dir.clone(),
            every: self.log_every,
        };
        rbr::logs::LogBook::new(&config, model)
            .map(Some)
            .map_err(|e| {
                InputError::new(format!("cannot write the run logs: {e}"))
                    .field("--log-dir")
                    .fix("give a directory you can write to, or --no-log")
            })
    }
}

/// Close the logs with the outcome (the verdicts, or why the runs stopped) and list them.
fn close_logs(
    book: Option<rbr::logs::LogBook>,
    outcome: &Result<rbr::verify::Verification, String>,
) -> Result<Option<String>, Failure> {
    let Some(book) = book else { return Ok(None) };
    let dir = book.dir().to_path_buf();
    let verdicts = |run: &str| match outcome {
        Ok(v) => (
            serde_json::to_string_pretty(&rbr::verify::RunVerdicts::of(v, run))
                .expect("serializable"),
            report::run_verdicts(v, run),
        ),
        Err(e) => (
            serde_json::json!({ "run": run, "stopped": e }).to_string(),
            format!("{run}: run stopped: {e}\n"),
        ),
    };
    let written = book.finish(&verdicts).map_err(|e| {
        Failure::Verdict(format!(
            "error: writing the run logs in {}: {e}",
            dir.display()
        ))
    })?;
    Ok(Some(report::logs(&written)))
}

/// How a command ended.
enum Failure {
    /// Bad input: exit code 2.
    Input(InputError),
    /// A verdict failed or a run diverged: exit code 1.
    Verdict(String),
    /// No required verdict failed, but one was not shown (not applicable): exit code 3.
    NotShown(String),
}

impl From<InputError> for Failure {
    fn from(e: InputError) -> Self {
        Failure::Input(e)
    }
}

fn main() -> ExitCode {
    // A closed pipe (`rbr design MODEL | head`) ends the process quietly, as it does any
    // Unix filter, instead of a panic in the middle of printing.
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of SIGPIPE before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = Cli::parse();
    // Ctrl-C stops the runs at their next step; their logs are then closed and kept.
    let _ = ctrlc::set_handler(rbr::sim::interrupt);
    match run(cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure::Input(e)) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
        Err(Failure::Verdict(e)) => {
            eprintln!("{e}");
            ExitCode::from(1)
        }
        Err(Failure::NotShown(e)) => {
            eprintln!("{e}");
            ExitCode::from(3)
        }
    }
}

/// The paper's model: `models/chen-yao-3dof.toml` under the working directory, else under
/// the source tree rbr was built from.
fn default_model() -> Result<PathBuf, InputError> {
    let rel = PathBuf::from("models/chen-yao-3dof.toml");
    let built = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(&rel);
    [rel.clone(), built]
        .into_iter()
        .find(|p| p.is_file())
        .ok_or_else(|| {
            InputError::new("no model given and models/chen-yao-3dof.toml is not here")
                .fix("run from the rbr repository or give a model file: rbr verify MODEL.toml")
        })
}

/// Run `work` with its progress shown on stderr: every phase as a line with the wall time
/// since the start and, on a terminal, below them a bar of the simulation's time steps
/// taken against those planned so far (`sim::progress`: each scenario plans its runs when
/// it starts them), with the time left at the rate so far. Off a terminal (CI logs), the
/// lines and, every `RBR_PROGRESS_EVERY` seconds of the work (default 30), the share of the
/// planned steps taken.
fn with_progress<T>(work: impl FnOnce(&dyn Fn(&str)) -> T) -> T {
    use std::io::IsTerminal;
    let start = std::time::Instant::now();
    let stamp = move |line: &str| format!("[{:6.1} s] {line}", start.elapsed().as_secs_f64());
    if !std::io::stderr().is_terminal() {
        // Off a terminal (a CI log): a line per stage and, every `RBR_PROGRESS_EVERY`
        // seconds (default 30, at least 0.1) until the work ends (its end, or a panic
        // unwinding, drops `_done`), the share of the planned steps taken.
        const DEFAULT: std::time::Duration = std::time::Duration::from_secs(30);
        let every = match std::env::var("RBR_PROGRESS_EVERY") {
            Err(_) => DEFAULT,
            Ok(v) => match v
                .parse::<f64>()
                .ok()
                .filter(|x| *x >= 0.1)
                .and_then(|x| std::time::Duration::try_from_secs_f64(x).ok())
            {
                Some(d) => d,
                None => {
                    eprintln!(
                        "warning: RBR_PROGRESS_EVERY = {v:?} is not a number of seconds of at least 0.1; using 30"
                    );
                    DEFAULT
                }
            },
        };
        let (done, wait) = std::sync::mpsc::channel::<()>();
        return std::thread::scope(|s| {
            s.spawn(move || {
                while let Err(std::sync::mpsc::RecvTimeoutError::Timeout) = wait.recv_timeout(every)
                {
                    let (taken, planned) = rbr::sim::progress::steps();
                    if planned > 0 {
                        eprintln!(
                            "{}",
                            stamp(&format!(
                                "{:.0} % of the steps planned",
                                100.0 * taken.min(planned) as f64 / planned as f64
                            ))
                        );
                    }
                }
            });
            let _done = done;
            work(&|line| eprintln!("{}", stamp(line)))
        });
    }
    let bar = indicatif::ProgressBar::new(1).with_style(
        indicatif::ProgressStyle::with_template(
            "{elapsed:>4} [{bar:30}] {percent:>3} % of the steps planned, {eta} left: {wide_msg}",
        )
        .expect("a valid template")
        .progress_chars("=> "),
    );
    /// Stops the bar's updates when dropped: after the work, or while a panic unwinds
    /// (the scope then joins the updating thread before the panic goes on).
    struct Stop<'a>(&'a std::sync::atomic::AtomicBool);
    impl Drop for Stop<'_> {
        fn drop(&mut self) {
            self.0.store(true, std::sync::atomic::Ordering::Relaxed);
        }
    }
    let finished = std::sync::atomic::AtomicBool::new(false);
    let out = std::thread::scope(|s| {
        let _stop = Stop(&finished);
        s.spawn(|| {
            while !finished.load(std::sync::atomic::Ordering::Relaxed) {
                let (taken, planned) = rbr::sim::progress::steps();
                bar.set_length(planned.max(1));
                bar.set_position(taken.min(planned));
                std::thread::sleep(std::time::Duration::from_millis(100));
            }
        });
        work(&|line| {
            bar.println(stamp(line));
            bar.set_message(line.to_string());
        })
    });
    // The updating thread has ended with the scope: nothing draws after this.
    bar.finish_and_clear();
    out
}

/// Close the logs, print the verification (or why it stopped) and turn failing verdicts
/// into the exit status.
fn finish(
    v: Result<rbr::verify::Verification, String>,
    book: Option<rbr::logs::LogBook>,
    json: bool,
) -> Result<(), Failure> {
    let logs = close_logs(book, &v)?;
    let v = match v {
        Ok(v) => v,
        Err(e) => {
            if let Some(l) = logs {
                eprint!("{l}");
            }
            return Err(Failure::Verdict(format!("error: {e}")));
        }
    };
    if json {
        print_json(&v);
        if let Some(l) = &logs {
            eprint!("{l}");
        }
    } else {
        print!("{}", report::verification(&v));
        if let Some(l) = &logs {
            print!("\n{l}");
        }
    }
    if v.passed() {
        let unshown: Vec<String> = v
            .unshown()
            .iter()
            .map(|x| format!("{} [{}]: {}", x.name, x.id, x.reason))
            .collect();
        if unshown.is_empty() {
            return Ok(());
        }
        return Err(Failure::NotShown(format!(
            "required verdicts not shown (not applicable): {}",
            unshown.join("; ")
        )));
    }
    let failed: Vec<String> = v
        .verdicts
        .iter()
        .filter(|x| x.required && x.fails())
        .map(|x| format!("{} [{}]", x.name, x.id))
        .collect();
    let stopped = v.stopped_runs();
    let mut why = Vec::new();
    if !failed.is_empty() {
        why.push(format!("verdicts failing: {}", failed.join(", ")));
    }
    if !stopped.is_empty() {
        why.push(format!("runs stopped: {}", stopped.join("; ")));
    }
    Err(Failure::Verdict(why.join("\n")))
}

/// Read a model and its `[verify]` policy (checked for every command that reads a model);
/// what its URDF was accepted with goes to stderr as warnings.
fn load_model(path: &std::path::Path) -> Result<(model::Model, rbr::verify::Policy), InputError> {
    let m = model::load(path)?;
    let policy = rbr::verify::Policy::from_section(&m.verify, &m.path)?;
    for w in m.reading.iter().flat_map(|r| &r.warnings) {
        eprintln!("warning: {w}");
    }
    Ok((m, policy))
}

fn run(command: Command) -> Result<(), Failure> {
    match command {
        Command::Verify {
            model: path,
            json,
            inject,
            plant,
            explain,
            logs,
        } => {
            let path = match path {
                Some(p) => p,
                None => default_model()?,
            };
            let (m, policy) = load_model(&path)?;
            let faults = rbr::cli::inject::faults(&inject, m.dof() + 1)?;
            // --plant, else the model's [plant], else the ideal plant.
            let plant = plant.map_or_else(
                || m.plant.clone().unwrap_or_else(rbr::sim::Plant::ideal),
                PlantProfile::plant,
            );
            let d = design::design(&m)?;
            let book = logs.book(&m.name)?;
            let v = with_progress(|progress| {
                rbr::verify::verify(
                    &m,
                    &d,
                    &faults,
                    &plant,
                    &policy,
                    explain,
                    progress,
                    book.as_ref(),
                )
            });
            let v = match v {
                Err(rbr::verify::VerifyError::Input(e)) => return Err(Failure::Input(e)),
                Err(rbr::verify::VerifyError::Divergence(d)) => Err(format!("{d}")),
                Ok(v) => Ok(v),
            };
            finish(v, book, json)
        }
        Command::Simulate {
            mechanism,
            scenario,
            json,
            inject,
            plant,
            logs,
        } => {
            let file = if mechanism.is_dir() {
                mechanism.join("mechanism.urdf")
            } else {
                mechanism
            };
            let mech = rbr::train::mechanism::load(&file)?;
            let baseline = rbr::sim::Baseline::beside(&file, &mech)?;
            let faults = rbr::cli::inject::faults(&inject, mech.train.motors.len())?;
            let book = logs.book(&mech.name)?;
            let v = with_progress(|progress| {
                rbr::verify::simulate(
                    &mech,
                    &baseline,
                    scenario,
                    &faults,
                    &plant.plant(),
                    &rbr::verify::Policy::default(),
                    progress,
                    book.as_ref(),
                )
            })
            .map_err(|d| d.to_string());
            finish(v, book, json)
        }
        Command::Schema { output } => {
            print_json(&match output {
                SchemaOutput::Verify => schemars::schema_for!(rbr::verify::Verification),
                SchemaOutput::Design => schemars::schema_for!(rbr::design::Design),
            });
            Ok(())
        }
        Command::Structures {
            dof,
            admissible,
            zero,
            table,
            json,
        } => {
            let n = usize::from(dof);
            if table {
                if n > 3 {
                    return Err(InputError::new(format!(
                        "--table prints n <= 3; {n} joints give {} zero-element sets",
                        1u64 << (n * (n - 1) / 2)
                    ))
                    .field("--table")
                    .fix("use --admissible with --zero for larger n")
                    .into());
                }
                print!("{}", rbr::cli::tables::admissibility_table(n));
                return Ok(());
            }
            let zeros = parse_zeros(n, &zero)?;
            let list: Vec<_> = if admissible || !zero.is_empty() {
                structures::admissible(n, &zeros)
                    .into_iter()
                    .map(|(p, a)| (p, Some(a)))
                    .collect()
            } else {
                structures::enumerate(n)
                    .into_iter()
                    .map(|p| (p, None))
                    .collect()
            };
            if json {
                print_json(
                    &list
                        .iter()
                        .map(|(p, a)| PatternJson::new(p, *a))
                        .collect::<Vec<_>>(),
                );
            } else {
                print!("{}", report::structures(&list));
            }
            Ok(())
        }
        Command::Design {
            model: path,
            json,
            output,
        } => {
            let (m, _) = load_model(&path)?;
            let d = design::design(&m)?;
            let written = match &output {
                Some(dir) => Some(rbr::cli::output::write_design(dir, &m, &d)?),
                None => None,
            };
            if json {
                print_json(&d);
            } else {
                print!("{}", report::design(&d));
                if let Some(w) = &written {
                    println!("\n{}", w.summary_tail);
                }
            }
            if let Some(w) = written {
                eprintln!(
                    "wrote {}",
                    w.files
                        .iter()
                        .map(|f| f.display().to_string())
                        .collect::<Vec<_>>()
                        .join(", ")
                );
            }
            Ok(())
        }
    }
}

fn print_json<T: Serialize>(v: &T) {
    println!("{}", serde_json::to_string_pretty(v).expect("serializable"));
}

/// `--zero i,j` arguments (1-based) as zero elements.
fn parse_zeros(n: usize, args: &[String]) -> Result<ZeroElements, InputError> {
    let mut pairs = Vec::new();
    for a in args {
        let bad = || {
            InputError::new(format!(
                "`{a}` is not an off-diagonal element of a {n}x{n} M_p"
            ))
            .field("--zero")
            .fix(format!(
                "write two different joint numbers in 1..={n}, e.g. --zero 2,3"
            ))
        };
        let (i, j) = a.split_once(',').ok_or_else(bad)?;
        let (i, j): (usize, usize) = (
            i.trim().parse().map_err(|_| bad())?,
            j.trim().parse().map_err(|_| bad())?,
        );
        if i == j || !(1..=n).contains(&i) || !(1..=n).contains(&j) {
            return Err(bad());
        }
        pairs.push((i - 1, j - 1));
    }
    Ok(ZeroElements::new(pairs))
}

#[derive(Serialize)]
struct PatternJson {
    label: String,
    series: String,
    pattern: Vec<Vec<u8>>,
    nnz: usize,
    motor_joints: Vec<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    equations: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    free_parameters: Option<usize>,
}

impl PatternJson {
    fn new(p: &structures::StructurePattern, a: Option<structures::Admissibility>) -> Self {
        PatternJson {
            label: p.label.clone(),
            series: p.series(),
            pattern: p.rows(),
            nnz: p.nnz(),
            motor_joints: p.motor_joints(),
            equations: a.map(|a| a.equations),
            free_parameters: a.map(|a| a.free_parameters),
        }
    }
}
