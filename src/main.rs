//! The `uavmec` command line: parses arguments, calls the library, prints.

use clap::{Parser, Subcommand};
use std::process::ExitCode;

mod cli;

/// uavmec: decentralised GAT-EPS-PPO for UAV-enabled MEC, in pure Rust.
#[derive(Parser)]
#[command(name = "uavmec", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Show the resolved configuration (defaults merged with a config file).
    Config(cli::config::Args),
    /// Run a heuristic policy in the simulator and print episode metrics.
    Simulate(cli::simulate::Args),
    /// PPO on CartPole-v1 (CleanRL settings): the sanity bed of our PPO.
    Cartpole(cli::cartpole::Args),
    /// Micro-benchmarks, reported under the names of the PyTorch peer in bench/.
    Bench(cli::bench::Args),
    /// Train a learner (GAT-EPS-PPO and baselines) and write a run directory.
    Train(cli::train::Args),
    /// Test a trained checkpoint (or a heuristic) on K episodes.
    Eval(cli::eval::Args),
    /// Reproduce the paper's figures (Fig. 6–15, robustness, reward scale): run points, merge.
    Reproduce(cli::reproduce::Args),
    /// Write a self-contained HTML page that plays traces (simulate/eval --trace) side by side.
    Replay(cli::replay::Args),
    /// Merge reproduce point files (e.g. from --shard workers) into figures and tables.
    Merge(cli::reproduce::MergeArgs),
    /// Recompute every number of a claims file (docs/claims.json) from the committed scores.csv files.
    Claims(cli::claims::Args),
}

/// True for the panic `println!` raises when stdout is a closed pipe (`| head`).
fn is_closed_pipe(payload: &(dyn std::any::Any + Send)) -> bool {
    let text = payload
        .downcast_ref::<String>()
        .map(String::as_str)
        .or_else(|| payload.downcast_ref::<&str>().copied())
        .unwrap_or("");
    text.starts_with("failed printing to std") && text.contains("Broken pipe")
}

fn dispatch(command: Command) -> Result<(), cli::CliError> {
    match command {
        Command::Config(a) => cli::config::run(a),
        Command::Simulate(a) => cli::simulate::run(a),
        Command::Bench(a) => cli::bench::run(a),
        Command::Cartpole(a) => cli::cartpole::run(a),
        Command::Train(a) => cli::train::run(a),
        Command::Eval(a) => cli::eval::run(a),
        Command::Reproduce(a) => cli::reproduce::run(a),
        Command::Merge(a) => cli::reproduce::run_merge(a),
        Command::Replay(a) => cli::replay::run(a),
        Command::Claims(a) => cli::claims::run(a),
    }
}

/// Exit codes (docs/RUNS.md): 0 ok (also when the reader closes stdout early),
/// 1 a failure while running, 2 bad input.
fn main() -> ExitCode {
    cli::alloc::keep_freed_memory();
    let cli = Cli::parse();
    // A closed stdout ends the command quietly: the panic of `println!` is not
    // printed, unwinding flushes and closes the files being written, exit 0.
    let hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        if !is_closed_pipe(info.payload()) {
            hook(info);
        }
    }));
    match std::panic::catch_unwind(move || dispatch(cli.command)) {
        Ok(Ok(())) => ExitCode::SUCCESS,
        Ok(Err(e)) => {
            eprintln!("error: {}", e.message);
            ExitCode::from(e.code)
        }
        Err(p) if is_closed_pipe(p.as_ref()) => ExitCode::SUCCESS,
        Err(p) => std::panic::resume_unwind(p),
    }
}
