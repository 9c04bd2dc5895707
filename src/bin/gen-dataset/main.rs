//! The `gen-dataset` command line: parses flags, calls the library, prints results, sets the exit code.

mod finalize;
mod generate;
mod plan;
mod status;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// Turn triangle meshes into 3PSDF training data: inside / outside / null labels with
/// signed distances at the corners of an adaptive octree, in sharded zstd Parquet.
///
/// With no input, labels the built-in demo set (closed, open, garment and sheet shapes).
///
/// Exit codes: 0 every shape done; 1 some shapes failed (listed in OUT/failures/);
/// 2 usage, configuration or output errors.
#[derive(Parser, Debug)]
#[command(
    name = "gen-dataset",
    version,
    about,
    long_about,
    max_term_width = 100,
    args_conflicts_with_subcommands = true
)]
struct Cli {
    #[command(flatten)]
    generate: generate::GenerateArgs,
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Label meshes into a dataset (the default when no verb is given).
    Run(generate::GenerateArgs),
    /// Enumerate the shapes once and write OUT/plan.json for a distributed run.
    Plan(plan::PlanArgs),
    /// Show which ranks are done, running or not started, shapes done and failed, points so far.
    Status(status::StatusArgs),
    /// Check that every rank is complete and write OUT/manifest.json.
    Finalize(finalize::FinalizeArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        None => generate::generate(cli.generate),
        Some(Command::Run(a)) => generate::generate(a),
        Some(Command::Plan(a)) => plan::plan(a),
        Some(Command::Status(a)) => status::status(a),
        Some(Command::Finalize(a)) => finalize::finalize(a),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("gen-dataset: error: {e:#}");
            ExitCode::from(2)
        }
    }
}
