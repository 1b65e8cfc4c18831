//! The `robobo-lab` command line.

use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};

/// Reward-shaping research on a simulated Robobo.
#[derive(Debug, Parser)]
#[command(name = "robobo-lab", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Measure a crate's hot paths; prints one `name value unit` line per figure (medians).
    Bench {
        /// Which crate to measure.
        target: BenchTarget,
        /// How many runs each median is taken over.
        #[arg(long, default_value_t = 5)]
        runs: usize,
    },
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum BenchTarget {
    Fsm,
    Sim,
    Agent,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("error: {error:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Bench { target, runs } => {
            let figures = match target {
                BenchTarget::Fsm => robobo_lab::bench::fsm::run(runs)?,
                BenchTarget::Sim => robobo_lab::bench::sim::run(runs)?,
                BenchTarget::Agent => robobo_lab::bench::agent::run(runs)?,
            };
            for figure in figures {
                println!("{figure}");
            }
        }
    }
    Ok(())
}
