//! `wsnav-cli`: MCAP drives in, estimates and a report out. See `docs/cli.md`.
//!
//! This file parses the command line, dispatches to one `run(ctx, args)` per command in
//! `commands/`, and is the only place where an error becomes an exit code.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod commands;

use commands::{Context, InputError, UsageError};

/// Exit codes, shown by `--help`.
const EXIT_CODES: &str = "\
Exit codes:
  0  success
  1  runtime or data error (e.g. a sensor missing from the log, an output file not writable)
  2  usage or configuration error (bad option, unknown config key, bad outage window)
  3  an input file is unreadable, truncated or corrupt (what was computed before is written)";

#[derive(Parser, Debug)]
#[command(
    name = "wsnav-cli",
    version,
    about = "Vehicle position and heading from GNSS and ABS wheel speeds (Carlson, Gerdes, Powell)",
    after_help = EXIT_CODES
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// The built-in default: simulate the garage drive, run the filters through a GNSS outage,
    /// print the paper's table beside the paper's numbers.
    #[command(after_help = EXIT_CODES)]
    Demo(commands::demo::Args),
    /// Simulate a drive into a ROS 2 MCAP log (and its ground truth as CSV).
    #[command(after_help = EXIT_CODES)]
    Simulate(commands::simulate::Args),
    /// Run the filters over a ROS 2 MCAP log.
    #[command(after_help = EXIT_CODES)]
    Run(commands::run::Args),
    /// How far off the estimate gets after N seconds without GNSS, on this car: software outages
    /// of each length slid across a log, scored against the fixes they withheld (or a truth
    /// file), P50 / P80 / max per filter, and the filter to use.
    #[command(after_help = EXIT_CODES)]
    Sweep(commands::sweep::Args),
    /// Channels, message types, counts, rates, time span and sensor mapping of a log.
    #[command(after_help = EXIT_CODES)]
    Info(commands::info::Args),
}

/// The exit code of an error: the first classified cause in its chain.
fn exit_code(e: &anyhow::Error) -> u8 {
    for cause in e.chain() {
        if let Some(f) = cause.downcast_ref::<commands::fleet::FleetFailed>() {
            return f.code;
        }
        if cause.is::<UsageError>() || cause.is::<wsnav_io::config::ConfigError>() {
            return 2;
        }
        if let Some(e) = cause.downcast_ref::<wsnav_run::RunError>() {
            return e.class().exit_code();
        }
        if let Some(e) = cause.downcast_ref::<wsnav_run::output::OutputError>() {
            return if e.class() == wsnav_run::ErrorClass::Usage { 2 } else { 1 };
        }
        if cause.is::<InputError>() {
            return 3;
        }
        if let Some(err) = cause.downcast_ref::<wsnav_io::Error>() {
            return match err {
                wsnav_io::Error::NotMcap { .. }
                | wsnav_io::Error::Corrupt { .. }
                | wsnav_io::Error::Format { .. } => 3,
                wsnav_io::Error::Io { action, .. } if matches!(*action, "open" | "read" | "stat") => 3,
                wsnav_io::Error::AmbiguousSensor { .. }
                | wsnav_io::Error::UnknownTopic { .. }
                | wsnav_io::Error::UnsupportedChannel { .. }
                | wsnav_io::Error::Dbc { .. } => 2,
                _ => 1,
            };
        }
    }
    1
}

/// Die quietly on a closed stdout (`wsnav-cli info log.mcap | head`), as Unix tools do, instead
/// of Rust's default of ignoring SIGPIPE and panicking in `println!`.
#[cfg(unix)]
#[allow(unsafe_code)]
fn default_sigpipe() {
    // SAFETY: called once at the start of main, before any thread exists; restoring the default
    // disposition of SIGPIPE has no other effect on the program's state.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

fn main() -> ExitCode {
    #[cfg(unix)]
    default_sigpipe();
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => e.exit(), // 0 for --help/--version, 2 for usage errors
    };
    let ctx = Context::from_env();
    let result = match cli.command {
        Command::Demo(args) => commands::demo::run(ctx, &args),
        Command::Simulate(args) => commands::simulate::run(ctx, &args),
        Command::Run(args) => commands::run_or_fleet(ctx, &args),
        Command::Sweep(args) => commands::sweep::run(ctx, &args),
        Command::Info(args) => commands::info::run(ctx, &args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            let message = format!("{e:#}").replace('\n', " ");
            eprintln!("wsnav-cli: error: {message}");
            ExitCode::from(exit_code(&e))
        }
    }
}
