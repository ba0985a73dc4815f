//! The `servocell` command line: parse, call the library, print.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

mod benchmark;
mod eye_in_hand;
mod run;
mod shard;

use clap::{Args, CommandFactory, Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};

use crate::camera::calibration::MiscalibrationType;
use crate::cancel::{self, CancelFlag};
use crate::experiment::grid::Grid;
use crate::experiment::params::{DEFAULT_SEED, Faulty, ParamError};
use crate::experiment::physics_sweep::{PhysicsSweep, PhysicsSweepParams};
use crate::experiment::report::{write_offset, write_physics, write_stereo};
use crate::experiment::stereo::{
    OffsetParams, OffsetSweep, PointPlant, RotationParams, RotationSweep, StereoSetup, TypeChoice,
};
use crate::output::OutDir;
use crate::render::{Renderer, save_png_atomic};
use crate::robot::inspect::InspectReport;
use crate::robot::load_urdf;
use crate::scenario::Scenario;
use crate::scenario::scene::{CellScene, CellViews};
use crate::servo::kim::KimLaw;
use crate::vision::{
    ColorClass, DetectReport, DetectorParams, RgbaView, TagFamily, detect_report, load_png,
    tag_report,
};

/// A robot workcell simulator with a visual-servoing loop, headless and
/// CPU-only. With no subcommand, runs the default job: the built-in
/// default scenario through the closed loop into `out/`.
#[derive(Parser)]
#[command(name = "servocell", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scenario through the closed loop (physics, rendering,
    /// detection, servo law, motors): writes DIR/frames/<camera>/NNNNNN.png,
    /// animation.gif, log.csv, features.csv, summary.json and plots.
    Run(run::RunArgs),
    /// Reproduce the papers' experiments: many trajectories under
    /// calibration errors.
    #[command(subcommand)]
    Sweep(Sweep),
    /// Detect coloured markers in a PNG and print them as JSON: per blob its
    /// colour, centroid [u, v] in pixels (u right, v down, the centre of the
    /// top-left pixel at (0, 0)), area, bounding box and flags, and per
    /// colour the marker status (measured, not seen, ambiguous, ...); with
    /// --tags, the AprilTags too.
    Detect(DetectArgs),
    /// Load a URDF and print JSON: its joints (name, type, axis, limits),
    /// the tip link, the tip's pose at the given joint values (`position`
    /// [x, y, z] in metres and `quaternion_xyzw`, in the root link's frame)
    /// and the 6×n geometric Jacobian of the tip link's origin (rows
    /// vx, vy, vz, ωx, ωy, ωz in the root frame; one column per joint value).
    Inspect(InspectArgs),
    /// Render the cell of a scenario (the built-in default when none is
    /// given) at its initial configuration, from all its cameras, headless:
    /// one PNG per camera, named after it (the default scenario's:
    /// stereo_left, stereo_right, wrist), in DIR.
    Render(RenderArgs),
    /// Merge the output folders of a sweep's shards (`sweep ... --shard
    /// K/N`) into the files the sweep writes when run in one process;
    /// refuses shards of different sweeps, a case given twice and missing
    /// cases.
    Report(shard::ReportArgs),
    /// Benchmark servo laws: a suite's standard tasks × perturbations ×
    /// laws, through the full loop (or kinematically), scored with the
    /// literature's metrics (success and its typed failure, time to
    /// converge, closest approach of a feature to the border, path against
    /// the straight line, retreat, rotation excursion, joint speed and
    /// limits, final TRUE error) into results.csv, results.json,
    /// summary.md, plots and a static index.html.
    Benchmark(benchmark::BenchmarkArgs),
}

#[derive(Args)]
struct RenderArgs {
    /// The scenario file (TOML; e.g. assets/stereo.toml), or a shipped
    /// scenario by name (default, stereo, wrist, two-pairs, iiwa-stereo,
    /// panda-wrist: the binary carries assets/NAME.toml); the built-in
    /// default scenario when left out.
    scenario: Option<PathBuf>,
    /// Override a scenario value, as `run --set` does, e.g. `--set
    /// arm.joints=[0,0,0,0,0,0]` (dotted keys, TOML values; repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE", allow_hyphen_values = true)]
    set: Vec<String>,
    /// Output folder.
    #[arg(long, default_value = "out/render")]
    out: PathBuf,
    /// Replace the outputs of an earlier run found in the output folder
    /// (without it, such a folder is refused).
    #[arg(long)]
    overwrite: bool,
}

#[derive(Args)]
struct InspectArgs {
    /// The URDF file. `package://` meshes are searched in
    /// SERVOCELL_PACKAGE_PATH, ROS_PACKAGE_PATH, then the URDF's folder and
    /// its ancestors.
    urdf: PathBuf,
    /// The tip link (default: the last link of the longest chain).
    #[arg(long)]
    tip: Option<String>,
    /// Values of the movable joints on the chain from the root to the tip,
    /// in that order, comma-separated (radians or metres; all zero when
    /// left out). Joints off the chain stay at zero.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    joints: Option<Vec<f64>>,
}

#[derive(Args)]
struct DetectArgs {
    /// The image (PNG: grey, RGB or RGBA, 8 or 16 bit).
    image: PathBuf,
    /// Colours to look for, comma-separated: named (red, orange, yellow,
    /// green, cyan, blue, purple, magenta) or explicit
    /// NAME:HMIN-HMAX:SMIN:VMIN (hue in degrees, wrapping through 0 when
    /// HMIN > HMAX; saturation and value in 0..1).
    /// At most 32 colours, each named once.
    #[arg(long, value_delimiter = ',', default_value = "red,green,blue")]
    colors: Vec<String>,
    /// Also find the AprilTags of this family (tag16h5, tag25h9, tag36h11,
    /// tagCircle21h7, tagStandard41h12) and list them under `tags`: id,
    /// corners and centre [u, v], bits corrected, decision margin.
    #[arg(long, value_name = "FAMILY")]
    tags: Option<TagFamily>,
    /// Run the detection N times in-process (1 to 10000) and add median_ms
    /// and p99_ms.
    #[arg(long, default_value_t = 1, value_parser = count::<1, 10_000>, allow_hyphen_values = true)]
    repeat: u64,
}

#[derive(Subcommand)]
enum Sweep {
    /// Kim's Section V: the four stereo laws under rotations of the believed
    /// cameras about their principal axes (the 21 types), in kinematic mode.
    /// Writes results.csv, summary.md, convergence.png and outward.png.
    Stereo(StereoArgs),
    /// Kim's Section V with errors of the believed camera CENTRES instead of
    /// their orientations. Writes offset_results.csv, summary.md and
    /// offset.png.
    StereoOffset(OffsetArgs),
    /// Malis's Section 4: the two runs of Figs. 3 and 4 (law (26) without
    /// and with path planning) and the Monte Carlo of five laws over
    /// calibration error levels, eye-in-hand, in kinematic mode. Writes
    /// results.csv, summary.md, success.png and the section4-* runs.
    /// (`sweep hybrid`, its old name, is read too.)
    #[command(alias = "hybrid")]
    EyeInHand(eye_in_hand::EyeInHandArgs),
}

/// Flags shared by the stereo sweeps.
#[derive(Args)]
struct CommonArgs {
    /// Start points per case, uniform in the 1 m ball about the target
    /// (1 to 1000000).
    #[arg(long, default_value_t = RotationSweep::DEFAULT_POINTS, value_parser = parse_points, allow_hyphen_values = true)]
    points: usize,
    /// Laws to run, comma-separated: global-newton, global-gradient,
    /// local-newton, local-gradient (all four by default; global-newton and
    /// local-newton in physics mode).
    #[arg(long, value_delimiter = ',', value_parser = parse_law)]
    laws: Option<Vec<KimLaw>>,
    /// Seed of the start points (the same points for every case), 0 to
    /// 2^64 - 1.
    #[arg(long, default_value_t = DEFAULT_SEED, value_parser = parse_seed, allow_hyphen_values = true)]
    seed: u64,
    /// RK4 integration step, seconds, 0.0001 to 0.1 (the loops settle in
    /// about a second: a coarser step integrates them wrongly).
    #[arg(long, default_value_t = PointPlant::DEFAULT.dt_s, value_parser = parse_dt, allow_hyphen_values = true)]
    dt: f64,
    /// Duration of a trajectory, seconds, up to 3600 and up to a million
    /// RK4 steps (t-max / dt).
    #[arg(long, default_value_t = PointPlant::DEFAULT.t_max_s, value_parser = parse_t_max, allow_hyphen_values = true)]
    t_max: f64,
    /// Cartesian speed limit of the gripper point, m/s, up to 1000 (none
    /// by default).
    #[arg(long, value_parser = parse_vmax, allow_hyphen_values = true)]
    vmax: Option<f64>,
    /// Focal length of both cameras, pixels, 1 to 100000 (the results do
    /// not depend on it: the gains are normalised).
    #[arg(long, default_value_t = RotationParams::DEFAULT_FOCAL_PX, value_parser = parse_focal, allow_hyphen_values = true)]
    focal: f64,
    /// Integrate every trajectory to the end instead of stopping once it is
    /// certified to converge (slower, same counts).
    #[arg(long)]
    no_early_exit: bool,
}

#[derive(Args)]
struct StereoArgs {
    #[command(flatten)]
    common: CommonArgs,
    /// Rotation angles START:STOP:STEP in degrees within [0, 90), STOP
    /// included, at most 1000 angles (default 0:30:2 kinematic, 3:11:4
    /// physics).
    #[arg(long, value_parser = parse_angles, allow_hyphen_values = true)]
    angles: Option<Grid>,
    /// Miscalibration types AXIS1/AXIS2, comma-separated (e.g.
    /// +x/-y,-y/+y), `all` for the 36 pairs, or `representatives` for the
    /// 21 mirror-distinct types (the default in kinematic mode; -y/+y in
    /// physics mode).
    #[arg(long, value_delimiter = ',', value_parser = parse_type, allow_hyphen_values = true)]
    types: Vec<TypeChoice>,
    /// Output folder.
    #[arg(long, default_value = "out/sweep-stereo")]
    out: PathBuf,
    /// Replace the outputs of an earlier run found in the output folder
    /// (without it, such a folder is refused).
    #[arg(long)]
    overwrite: bool,
    /// `kinematic`: the point integrates its command exactly (RK4), the
    /// paper's experiment. `physics`: a sample of it through the full loop
    /// (the arm in Rapier, rendered images, blob detection) next to the
    /// kinematic outcome from the same starts; writes
    /// physics_results.csv, summary.md and physics.png. Physics mode uses
    /// the built-in scenario (or --scenario), --starts and, by default,
    /// the type -y/+y and the laws global-newton and local-newton.
    #[arg(long, value_enum, default_value_t = SweepMode::Kinematic)]
    mode: SweepMode,
    /// Physics mode: start points reachable by the arm and in both views
    /// (1 to 1000).
    #[arg(long, default_value_t = PhysicsSweep::DEFAULT_STARTS, value_parser = parse_starts, allow_hyphen_values = true)]
    starts: usize,
    /// Physics mode: the scenario whose cell and loop settings are used.
    #[arg(long)]
    scenario: Option<PathBuf>,
    #[command(flatten)]
    shards: shard::ShardArgs,
}

/// How `sweep stereo` runs its trajectories.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum SweepMode {
    /// The gripper point integrates its command exactly.
    Kinematic,
    /// The full loop: arm, rendering, detection.
    Physics,
}

#[derive(Args)]
struct OffsetArgs {
    #[command(flatten)]
    common: CommonArgs,
    /// Offsets of each believed centre START:STOP:STEP in centimetres
    /// within [0, 100], at most 1000 offsets.
    #[arg(long, default_value_t = OffsetSweep::DEFAULT_OFFSETS_CM, value_parser = parse_offsets, allow_hyphen_values = true)]
    offsets: Grid,
    /// Random direction pairs (one per camera) per offset (1 to 1000).
    #[arg(long, default_value_t = OffsetSweep::DEFAULT_DIRECTIONS, value_parser = parse_directions, allow_hyphen_values = true)]
    directions: usize,
    /// Output folder.
    #[arg(long, default_value = "out/sweep-stereo-offset")]
    out: PathBuf,
    /// Replace the outputs of an earlier run found in the output folder
    /// (without it, such a folder is refused).
    #[arg(long)]
    overwrite: bool,
    #[command(flatten)]
    shards: shard::ShardArgs,
}

fn parse_law(text: &str) -> Result<KimLaw, String> {
    text.parse::<KimLaw>().map_err(|e| e.to_string())
}

fn parse_type(text: &str) -> Result<TypeChoice, String> {
    text.parse::<TypeChoice>().map_err(|e| e.to_string())
}

/// A whole number in `MIN..=MAX` (clap names the flag around the message).
pub(crate) fn count<const MIN: u64, const MAX: u64>(text: &str) -> Result<u64, String> {
    match text.trim().parse::<u64>() {
        Ok(value) if (MIN..=MAX).contains(&value) => Ok(value),
        _ => Err(format!("not a whole number from {MIN} to {MAX}")),
    }
}

/// A seed: any whole number from 0 to 2^64 - 1.
pub(crate) fn parse_seed(text: &str) -> Result<u64, String> {
    text.trim()
        .parse::<u64>()
        .map_err(|_| format!("not a whole number from 0 to {}", u64::MAX))
}

/// What is wrong with one value of a flag, as clap shows it after the flag
/// and the text: the library's problem, led by the item when the value is
/// one of a list's.
pub(crate) fn value_problem(error: &ParamError) -> String {
    match &error.faulty {
        Faulty::Item(item) => format!("{item} is {}", error.problem),
        Faulty::Value(_) | Faulty::Whole => error.problem.to_string(),
    }
}

/// A sweep's count, within the bounds the library's `check` owns; a text
/// that is no whole number is refused as one above every count's bound.
pub(crate) fn sweep_count(
    text: &str,
    check: fn(usize) -> Result<usize, ParamError>,
) -> Result<usize, String> {
    check(text.trim().parse::<usize>().unwrap_or(usize::MAX)).map_err(|e| value_problem(&e))
}

/// A sweep's number, within the bounds the library's `check` owns; a text
/// that is no number is NaN, which no bound admits.
fn sweep_number(text: &str, check: fn(f64) -> Result<f64, ParamError>) -> Result<f64, String> {
    check(text.trim().parse::<f64>().unwrap_or(f64::NAN)).map_err(|e| value_problem(&e))
}

/// A library parameter as its flag: `t_max` is `--t-max`.
pub(crate) fn flag(param: &'static str) -> String {
    format!("--{}", param.replace('_', "-"))
}

/// A parameter error as the command line says it, naming flags.
pub(crate) fn flag_error(error: &ParamError) -> String {
    error.message_with(flag)
}

fn parse_points(text: &str) -> Result<usize, String> {
    sweep_count(text, RotationSweep::check_points)
}

fn parse_starts(text: &str) -> Result<usize, String> {
    sweep_count(text, PhysicsSweep::check_starts)
}

fn parse_directions(text: &str) -> Result<usize, String> {
    sweep_count(text, OffsetSweep::check_directions)
}

fn parse_dt(text: &str) -> Result<f64, String> {
    sweep_number(text, PointPlant::check_dt)
}

fn parse_t_max(text: &str) -> Result<f64, String> {
    sweep_number(text, PointPlant::check_t_max)
}

fn parse_vmax(text: &str) -> Result<f64, String> {
    sweep_number(text, PointPlant::check_vmax)
}

fn parse_focal(text: &str) -> Result<f64, String> {
    sweep_number(text, RotationParams::check_focal)
}

/// A `START:STOP:STEP` grid whose values the library's `check` admits.
fn parse_grid(text: &str, check: fn(&[f64]) -> Result<(), ParamError>) -> Result<Grid, String> {
    let grid = text.parse::<Grid>().map_err(|e| e.to_string())?;
    check(&grid.values()).map_err(|e| value_problem(&e))?;
    Ok(grid)
}

fn parse_angles(text: &str) -> Result<Grid, String> {
    parse_grid(text, RotationSweep::check_angles)
}

fn parse_offsets(text: &str) -> Result<Grid, String> {
    parse_grid(text, OffsetSweep::check_offsets)
}

/// An error unless `items` are distinct, naming `flag` and the repeat.
pub(crate) fn distinct<T: PartialEq + std::fmt::Display>(
    flag: &str,
    items: &[T],
) -> Result<(), String> {
    for (index, item) in items.iter().enumerate() {
        if items[..index].contains(item) {
            return Err(format!("{flag}: '{item}' is given twice"));
        }
    }
    Ok(())
}

/// Claims a command's `--out` folder ([`OutDir::claim`]): created, locked
/// for the command's duration, refused when it holds another run's
/// outputs unless `overwrite`. Call it once the inputs are validated; the
/// claim removes the folder again if the command fails and it is empty.
pub(crate) fn claim_out(out: &Path, overwrite: bool) -> Result<OutDir, String> {
    OutDir::claim(out, crate::output::OUTPUTS, overwrite)
        .map_err(|e| format!("--out {}: {e}", out.display()))
}

/// The types `--types` names ([`TypeChoice::types`]), `default` when it
/// is not given.
fn chosen_types(
    choices: &[TypeChoice],
    default: Vec<MiscalibrationType>,
) -> Result<Vec<MiscalibrationType>, String> {
    if choices.is_empty() {
        Ok(default)
    } else {
        TypeChoice::types(choices).map_err(|e| flag_error(&e))
    }
}

/// Prints the library's warnings (a URDF's implausible inertia, a
/// scenario's deprecated spelling) on stderr, one line each; the
/// dependencies' own logs stay silent.
struct Warnings;

impl log::Log for Warnings {
    fn enabled(&self, metadata: &log::Metadata<'_>) -> bool {
        metadata.level() <= log::Level::Warn && metadata.target().starts_with("servocell")
    }

    fn log(&self, record: &log::Record<'_>) {
        if self.enabled(record.metadata()) {
            eprintln!("warning: {}", record.args());
        }
    }

    fn flush(&self) {}
}

/// A batch of full-loop runs (the benchmark, a physics sweep) renders
/// thousands of cycles of small perception windows, one run after the
/// other: handing each such frame to llvmpipe's worker threads and waiting
/// for them costs more than the threads save (a physics-sweep shard of 84
/// runs took 18.3-19.8 core-s with the rasteriser on the render thread
/// against 23.7 with a worker per core, and less wall time too). So unless the user
/// set `LP_NUM_THREADS`, such a process rasterises on its render thread.
fn rasterise_on_the_render_thread() {
    if std::env::var_os("LP_NUM_THREADS").is_none() {
        // SAFETY: called from `main` before the renderer or any worker
        // thread exists; the only other thread, the signal handler's,
        // waits on its pipe and never reads the environment.
        unsafe { std::env::set_var("LP_NUM_THREADS", "0") };
    }
}

/// Runs the command line.
pub fn main() -> ExitCode {
    // First thing: a signal from now on is handled (no half-written file).
    if let Err(message) = cancel::install() {
        eprintln!("error: {message}");
        return ExitCode::from(2);
    }
    if log::set_logger(&Warnings).is_ok() {
        log::set_max_level(log::LevelFilter::Warn);
    }
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(error) => return parse_error(&error),
    };
    if matches!(
        cli.command,
        None | Some(Command::Run(_) | Command::Sweep(_) | Command::Benchmark(_))
    ) {
        // The work polls the flag: a first signal stops it cleanly.
        if let Err(message) = CancelFlag::on_ctrl_c() {
            eprintln!("error: {message}");
            return ExitCode::from(2);
        }
    }
    let renders_in_batches = match &cli.command {
        Some(Command::Benchmark(_)) => true,
        Some(Command::Sweep(Sweep::Stereo(args))) => args.mode == SweepMode::Physics,
        _ => false,
    };
    if renders_in_batches {
        rasterise_on_the_render_thread();
    }
    let result = match cli.command {
        None => {
            eprintln!(
                "servocell: no subcommand given, running the default job: run --out out --overwrite (the built-in default scenario)"
            );
            run::run(run::RunArgs {
                scenario: None,
                out: PathBuf::from("out"),
                set: Vec::new(),
                overwrite: true,
                rerun: None,
            })
            .map(finish_interrupted)
        }
        Some(Command::Run(args)) => run::run(args).map(finish_interrupted),
        Some(Command::Sweep(Sweep::Stereo(args))) => sweep_stereo(args),
        Some(Command::Sweep(Sweep::StereoOffset(args))) => sweep_stereo_offset(args),
        Some(Command::Sweep(Sweep::EyeInHand(args))) => {
            if std::env::args().skip(1).take(2).eq(["sweep", "hybrid"]) {
                eprintln!(
                    "warning: sweep hybrid is deprecated (read as sweep eye-in-hand): write sweep eye-in-hand"
                );
            }
            eye_in_hand::sweep_eye_in_hand(args)
        }
        Some(Command::Detect(args)) => detect(args),
        Some(Command::Inspect(args)) => inspect(args),
        Some(Command::Render(args)) => render(args),
        Some(Command::Report(args)) => shard::report(args),
        Some(Command::Benchmark(args)) => benchmark::benchmark(args),
    };
    match result {
        // A signal that came while the outputs were written (the work was
        // whole by then) still makes it an interrupted command: 130,
        // whenever and however often the signals came.
        Ok(Finish::Done) if cancel::interrupted() => ExitCode::from(130),
        Ok(Finish::Done) => ExitCode::SUCCESS,
        Ok(Finish::Interrupted) => ExitCode::from(130),
        Err(message) => {
            eprintln!("error: {message}");
            ExitCode::from(2)
        }
    }
}

/// Reports a command line clap rejected; help and version go to stdout
/// with exit code 0, as clap prints them.
fn parse_error(error: &clap::Error) -> ExitCode {
    use clap::error::ErrorKind;
    if !error.use_stderr() {
        error.exit()
    }
    if matches!(
        error.kind(),
        ErrorKind::MissingSubcommand | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
    ) {
        // The command that needs a subcommand, from the words given.
        let mut command = Cli::command();
        command.build();
        let mut path = vec![command.get_name().to_owned()];
        for word in std::env::args().skip(1) {
            match command.find_subcommand(&word).cloned() {
                Some(sub) => {
                    path.push(sub.get_name().to_owned());
                    command = sub;
                }
                None => break,
            }
        }
        let choices: Vec<&str> = command
            .get_subcommands()
            .map(|c| c.get_name())
            .filter(|name| *name != "help")
            .collect();
        let path = path.join(" ");
        eprintln!(
            "error: '{path}' needs a subcommand: choose one of {}\n\n{}\nFor more information, try '{path} --help'.",
            choices.join(", "),
            command.render_usage()
        );
        return ExitCode::from(2);
    }
    // A bad flag or value: one line naming it (clap's first paragraph:
    // what is wrong and, on the lines after, which argument), exit code 2.
    let message = error.to_string();
    let first: Vec<&str> = message
        .lines()
        .take_while(|line| !line.trim().is_empty() && !line.starts_with("Usage:"))
        .map(str::trim)
        .collect();
    if first.is_empty() {
        eprintln!("error: invalid arguments");
    } else {
        eprintln!("{}", first.join(" "));
    }
    ExitCode::from(2)
}

/// The plant of the stereo sweeps' flags (checked with the sweep's
/// parameters).
fn plant_of(common: &CommonArgs) -> PointPlant {
    PointPlant {
        dt_s: common.dt,
        t_max_s: common.t_max,
        vmax_m_s: common.vmax,
    }
}

/// Section V's set-up with the focal length of `--focal`.
fn section_v(focal: f64) -> Result<StereoSetup, String> {
    StereoSetup::kim_section_v(focal).map_err(|e| format!("--focal {focal}: {e}"))
}

/// How a command ended when it did not fail: exit code 0, or 130 when
/// Ctrl-C cut it short (what it wrote is complete and says so).
enum Finish {
    Done,
    Interrupted,
}

/// A progress bar of `len` steps called `unit`, labelled `what`.
fn progress_bar(len: u64, what: &str, unit: &str) -> ProgressBar {
    let bar = ProgressBar::new(len);
    bar.set_style(
        ProgressStyle::with_template(&format!(
            "{{msg}} [{{bar:40}}] {{pos}}/{{len}} {unit}, {{elapsed}} elapsed, ETA {{eta}}"
        ))
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    bar.set_message(what.to_owned());
    bar
}

/// `Interrupted` when Ctrl-C cut the command short.
fn finish_interrupted(interrupted: bool) -> Finish {
    if interrupted {
        Finish::Interrupted
    } else {
        Finish::Done
    }
}

fn sweep_stereo(args: StereoArgs) -> Result<Finish, String> {
    if args.mode == SweepMode::Physics {
        return sweep_stereo_physics(args);
    }
    let defaults = RotationSweep::default();
    let params = RotationParams {
        sweep: RotationSweep {
            laws: args.common.laws.clone().unwrap_or(defaults.laws),
            types: chosen_types(&args.types, defaults.types)?,
            angles_deg: args
                .angles
                .map_or(defaults.angles_deg, |grid| grid.values()),
            points: args.common.points,
            seed: args.common.seed,
            plant: plant_of(&args.common),
            early_exit: !args.common.no_early_exit,
        },
        focal_px: args.common.focal,
    };
    params.validate().map_err(|e| flag_error(&e))?;
    let task = section_v(params.focal_px)?;
    let sweep = &params.sweep;
    let cases = (RotationSweep::NAME, &params, sweep.case_count());
    shard::SweepCommand::claim(
        "sweep stereo",
        cases,
        &args.out,
        args.overwrite,
        &args.shards,
    )?
    .run(
        ("cases", 1),
        |shard, progress, cancel| {
            sweep
                .run_shard(&task, shard, progress, cancel)
                .map_err(|e| e.to_string())
        },
        |done, skipped, timing| write_stereo(&args.out, &params, done, skipped, timing),
    )
}

fn sweep_stereo_physics(args: StereoArgs) -> Result<Finish, String> {
    let defaults = PhysicsSweep::default();
    let sweep = PhysicsSweep {
        laws: args.common.laws.clone().unwrap_or(defaults.laws),
        types: chosen_types(&args.types, defaults.types)?,
        angles_deg: args
            .angles
            .map_or(defaults.angles_deg, |grid| grid.values()),
        starts: args.starts,
        seed: args.common.seed,
        plant: plant_of(&args.common),
    };
    sweep.validate().map_err(|e| flag_error(&e))?;
    let scenario =
        Scenario::load_with_overrides(args.scenario.as_deref(), &[]).map_err(|e| e.to_string())?;
    PhysicsSweep::check_markers(&scenario).map_err(|e| e.to_string())?;
    let params = PhysicsSweepParams::new(&sweep, &scenario).map_err(|e| e.to_string())?;
    let cases = (PhysicsSweep::NAME, &params, sweep.run_count());
    let what = "sweep stereo --mode physics";
    let command = shard::SweepCommand::claim(what, cases, &args.out, args.overwrite, &args.shards)?;
    let renderer = std::sync::Arc::new(Renderer::new().map_err(|e| e.to_string())?);
    command.run(
        ("runs", 1),
        |shard, progress, cancel| {
            sweep
                .run_shard(
                    &scenario,
                    args.scenario.as_deref(),
                    renderer,
                    shard,
                    progress,
                    cancel,
                )
                .map_err(|e| e.to_string())
        },
        |done, skipped, timing| write_physics(&args.out, &params, done, skipped, timing),
    )
}

fn sweep_stereo_offset(args: OffsetArgs) -> Result<Finish, String> {
    let defaults = OffsetSweep::default();
    let params = OffsetParams {
        sweep: OffsetSweep {
            laws: args.common.laws.clone().unwrap_or(defaults.laws),
            offsets_cm: args.offsets.values(),
            directions: args.directions,
            points: args.common.points,
            seed: args.common.seed,
            plant: plant_of(&args.common),
            early_exit: !args.common.no_early_exit,
        },
        focal_px: args.common.focal,
    };
    params.validate().map_err(|e| flag_error(&e))?;
    let task = section_v(params.focal_px)?;
    let sweep = &params.sweep;
    let cases = (OffsetSweep::NAME, &params, sweep.case_count());
    let what = "sweep stereo-offset";
    shard::SweepCommand::claim(what, cases, &args.out, args.overwrite, &args.shards)?.run(
        ("cases", 1),
        |shard, progress, cancel| {
            sweep
                .run_shard(&task, shard, progress, cancel)
                .map_err(|e| e.to_string())
        },
        |done, skipped, timing| write_offset(&args.out, &params, done, skipped, timing),
    )
}

fn detect(args: DetectArgs) -> Result<Finish, String> {
    let classes = ColorClass::parse_list(&args.colors.join(","))
        .map_err(|e| format!("--colors {}: {e}", args.colors.join(",")))?;
    if classes.len() > 32 {
        return Err(format!(
            "--colors: {} colours given, at most 32 allowed",
            classes.len()
        ));
    }
    let names: Vec<&str> = classes.iter().map(|c| c.name.as_str()).collect();
    distinct("--colors", &names)?;
    let image = load_png(&args.image).map_err(|e| format!("{}: {e}", args.image.display()))?;
    let report = detect_report(
        &RgbaView::from(&image),
        &classes,
        &DetectorParams::default(),
        args.repeat as usize,
    )
    .map_err(|e| format!("{}: {e}", args.image.display()))?;
    let report = DetectReport {
        tags: args
            .tags
            .map(|family| tag_report(&RgbaView::from(&image), family))
            .transpose()
            .map_err(|e| format!("--tags: {e}"))?,
        ..report
    };
    print_json(&report).map(|()| Finish::Done)
}

/// Prints a value as pretty JSON on stdout; a closed pipe (`| head`) is not
/// an error.
fn print_json(value: &impl serde::Serialize) -> Result<(), String> {
    use std::io::Write;
    let json = serde_json::to_string_pretty(value).map_err(|e| e.to_string())?;
    match writeln!(std::io::stdout().lock(), "{json}") {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(format!("stdout: {e}")),
        _ => Ok(()),
    }
}

fn inspect(args: InspectArgs) -> Result<Finish, String> {
    let model = load_urdf(&args.urdf).map_err(|e| e.to_string())?;
    let tip = match &args.tip {
        Some(name) => model
            .link_id(name)
            .map_err(|e| format!("--tip {name}: {e}"))?,
        None => model.deepest_link(),
    };
    let chain = model.chain_configuration(tip);
    let mut q = vec![0.0; model.dof()];
    if let Some(values) = &args.joints {
        if values.len() != chain.len() {
            return Err(format!(
                "--joints: the chain to '{}' has {} movable joints ({}), got {} values",
                model.link(tip).name,
                chain.len(),
                chain
                    .iter()
                    .map(|&i| model.joint(model.configuration_joints[i]).name.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
                values.len()
            ));
        }
        if let Some((at, value)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(format!(
                "--joints: value {} ({value}, joint '{}') is not a finite number",
                at + 1,
                model.joint(model.configuration_joints[chain[at]]).name
            ));
        }
        for (&index, &value) in chain.iter().zip(values) {
            q[index] = value;
        }
    }
    let report = InspectReport::new(&model, tip, &chain, &q).map_err(|e| e.to_string())?;
    let mut json = serde_json::to_value(&report).map_err(|e| e.to_string())?;
    if let Some(object) = json.as_object_mut() {
        // The URDF's plausibility warnings, each naming its link.
        let warnings = model
            .warnings()
            .iter()
            .map(|warning| {
                let mut value = serde_json::to_value(warning).unwrap_or_default();
                if let Some(fields) = value.as_object_mut() {
                    fields.insert("message".to_owned(), warning.to_string().into());
                }
                value
            })
            .collect();
        object.insert("warnings".to_owned(), serde_json::Value::Array(warnings));
    }
    print_json(&json).map(|()| Finish::Done)
}

fn render(args: RenderArgs) -> Result<Finish, String> {
    let scenario = Scenario::load_with_overrides(args.scenario.as_deref(), &args.set)
        .map_err(|e| e.to_string())?;
    let cell = scenario
        .cell(args.scenario.as_deref())
        .map_err(|e| e.to_string())?;
    // The scenario is good: the folder is claimed (and removed again if
    // the rendering fails while it is still empty).
    let _out = claim_out(&args.out, args.overwrite)?;
    let poses = cell
        .robot
        .forward_kinematics(&cell.initial_joints, &cell.world_from_base)
        .map_err(|e| e.to_string())?;
    let renderer = Renderer::new().map_err(|e| e.to_string())?;
    let info = renderer.adapter_info();
    eprintln!(
        "render: adapter {} ({:?}, {:?})",
        info.name, info.device_type, info.backend
    );
    let scene = CellScene::new(&renderer, &scenario, &cell, &poses.world_from_link)
        .map_err(|e| e.to_string())?;
    let mut views =
        CellViews::new(&renderer, &cell, &poses.world_from_link).map_err(|e| e.to_string())?;
    renderer
        .render(&scene.scene, &mut views.views)
        .map_err(|e| e.to_string())?;
    for id in views.views.ids() {
        let path = args.out.join(format!("{}.png", views.views.name(id)));
        save_png_atomic(views.views.frame(id), &path)
            .map_err(|e| format!("--out {}: {e}", args.out.display()))?;
        println!("{}", path.display());
    }
    Ok(Finish::Done)
}
