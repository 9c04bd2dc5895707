//! The `gen-dataset` command line: parses flags, calls the library, prints results, sets the exit code.

#[macro_use]
mod out;

mod check;
mod eval;
mod finalize;
mod generate;
mod mesh;
mod plan;
mod preview;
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
    /// Validate a dataset (files, checksums, counts, label rules); exit 1 on any problem.
    Check(check::CheckArgs),
    /// Mesh one shape's labels (marching cubes over its surface cells) into OBJ or PLY.
    Mesh(mesh::MeshArgs),
    /// Accuracy of the meshes from the labels against the inputs (Chamfer, F-score, normals).
    Eval(eval::EvalArgs),
    /// PNG label slices and shaded renders of shapes, and an HTML report.
    Preview(preview::PreviewArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        None => generate::generate(cli.generate),
        Some(Command::Run(a)) => generate::generate(a),
        Some(Command::Plan(a)) => plan::plan(a),
        Some(Command::Status(a)) => status::status(a),
        Some(Command::Finalize(a)) => finalize::finalize(a),
        Some(Command::Check(a)) => check::run(a),
        Some(Command::Mesh(a)) => mesh::run(a),
        Some(Command::Eval(a)) => eval::run(a),
        Some(Command::Preview(a)) => preview::run(a),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            errln!("gen-dataset: error: {}", message(&e));
            ExitCode::from(2)
        }
    }
}

/// The error and its causes, each once: a cause whose text its parent already shows (an
/// error that prints its source) is not repeated.
fn message(e: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if out.contains(&text) {
            continue;
        }
        if !out.is_empty() {
            out.push_str(": ");
        }
        out.push_str(&text);
    }
    out
}
