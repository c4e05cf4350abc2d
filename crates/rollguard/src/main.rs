//! `rollguard`: the command-line front end. Thin: argument parsing and
//! output; all logic lives in the library crates.
//!
//! Exit codes: 0 success (whatever the monitor's verdict), 1 runtime
//! failure, 2 bad arguments, a missing, unreadable or bad input file, or an
//! output that would overwrite an input or cannot be written.

#![deny(clippy::unwrap_used, clippy::expect_used)]

mod args;
mod assess;
mod build_info;
mod calibrate;
mod campaign;
mod campaign_status;
mod node;
mod output;
mod outputs;
mod replay;
mod settings_args;
mod simcheck;
mod sweep;

use std::process::ExitCode;

const USAGE: &str = "\
rollguard — runtime rollover monitor for skid-steer ground robots

USAGE:
    rollguard <COMMAND> [OPTIONS]

COMMANDS:
    campaign  Run a scenario's simulated trials in every monitor mode (the main job)
    sim       Run one simulated trial
    calibrate Fit beta, the turn gain and the error envelope from logs; write a platform file
    assess    Evaluate one monitor decision on a plane (see `rollguard assess --help`)
    node      Run the monitor as a ROS 2 node between autonomy and platform
    replay    Run the monitor over a recorded ROS 2 bag (MCAP) as if it had been in the loop
    simcheck  Hold the simulator to the real robot: statics, ride, kinematics
    help      Print this message

EXIT CODES:
    0  success (whatever the verdict)
    1  runtime failure (a failed write, the simulator or DDS failing)
    2  bad arguments; a missing, unreadable or invalid input file (platform,
       configuration, scenario, log, bag); an output that would overwrite an
       input or cannot be written
";

/// An error that maps to exit code 2 (the user's input), as opposed to a
/// runtime failure (exit code 1).
#[derive(Debug)]
pub struct UsageError(pub String);

impl std::fmt::Display for UsageError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for UsageError {}

fn main() -> ExitCode {
    // Die quietly on a closed pipe (`rollguard … | head`), like other Unix
    // tools, instead of panicking inside println!.
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of SIGPIPE before any other
    // thread exists has no preconditions.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let mut args = std::env::args_os().skip(1);
    let Some(command) = args.next() else {
        eprint!("{USAGE}");
        return ExitCode::from(2);
    };
    let rest: Vec<_> = args.collect();
    let result = match command.to_str() {
        Some("assess") => assess::run(rest),
        Some("campaign") => campaign::run(rest),
        Some("calibrate") => calibrate::run(rest),
        Some("sim") => campaign::run_sim(rest),
        Some("node") => node::run(rest),
        Some("replay") => replay::run(rest),
        Some("simcheck") => simcheck::run(rest),
        Some("help" | "--help" | "-h") => {
            print!("{USAGE}");
            Ok(())
        }
        Some("--version" | "-V") => {
            println!("{}", build_info::build_identity());
            Ok(())
        }
        _ => Err(UsageError(format!("unknown command {command:?}\n\n{USAGE}")).into()),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("rollguard: error: {}", message(&e));
            ExitCode::from(if is_usage(&e) { 2 } else { 1 })
        }
    }
}

/// Whether an error is the user's input (exit 2): a bad argument, or a
/// missing, unreadable or invalid input file.
fn is_usage(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.is::<UsageError>()
            || c.is::<rollguard_config::ConfigError>()
            || c.is::<rollguard_config::ReadError>()
            || c.is::<lexopt::Error>()
    })
}

/// The error and its causes on one line. A cause whose text the message
/// already holds is not repeated (many errors show their I/O error and also
/// return it as their source), and text from files is shown with its
/// control characters escaped, never as raw terminal escapes.
fn message(e: &anyhow::Error) -> String {
    let mut msg = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if msg.contains(&text) {
            continue;
        }
        if !msg.is_empty() {
            msg.push_str(": ");
        }
        msg.push_str(&text);
    }
    rollguard_config::files::printable(&msg)
}
