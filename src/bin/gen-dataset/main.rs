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
    after_long_help = EXAMPLES,
    max_term_width = 100,
    args_conflicts_with_subcommands = true
)]
struct Cli {
    #[command(flatten)]
    generate: generate::GenerateArgs,
    #[command(subcommand)]
    command: Option<Command>,
}

/// The examples of `gen-dataset --help` (tests/examples.rs runs each of them).
const EXAMPLES: &str = "\
Examples:
  gen-dataset --depth 8                                    # the built-in demo set into ./dataset
  gen-dataset -i meshes/ -i 'more/**/*.glb' -o out/        # files, folders (recursive) and globs
  gen-dataset -i scene.gltf --box -5,-5,-5,5,5,5 -o scene/ # one box for every shape, source units
  gen-dataset --pipeline pipelines/shapenet.toml -i /data/ShapeNetCore.v2 --depth 9
  gen-dataset check out/                                   # exit 0 clean, 1 with every problem listed";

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
    ignore_file_size_signal();
    let cli = Cli::try_parse().unwrap_or_else(|e| {
        let first = std::env::args_os().nth(1);
        if let Some(tip) = first
            .as_deref()
            .and_then(input_tip)
            .filter(|_| e.kind() == clap::error::ErrorKind::InvalidSubcommand)
        {
            eprint!("{e}");
            eprintln!("\n{tip}");
            std::process::exit(2);
        }
        e.exit()
    });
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

/// Ignores SIGXFSZ, so that a write beyond the file-size limit (`ulimit -f`, RLIMIT_FSIZE)
/// fails with EFBIG ("File too large") and ends the run like any write error (exit 2, a
/// message naming the file, temporary files removed, the lock released) instead of killing
/// the process with no message (exit 153 from a shell) and leaving its lock and temporary
/// files behind.
fn ignore_file_size_signal() {
    #[cfg(unix)]
    // SAFETY: installs the SIG_IGN disposition for one signal, before any other thread
    // exists; no handler code runs.
    unsafe {
        libc::signal(libc::SIGXFSZ, libc::SIG_IGN);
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

/// For a first argument that is not a verb but looks like a mesh or a folder of them (a path
/// that exists, or a mesh file's extension): how to give it as an input.
fn input_tip(arg: &std::ffi::OsStr) -> Option<String> {
    let p = std::path::Path::new(arg);
    let mesh = p.extension().is_some_and(|x| {
        let x = x.to_string_lossy().to_ascii_lowercase();
        ["obj", "gltf", "glb", "ply"].contains(&x.as_str())
    });
    (mesh || p.exists()).then(|| {
        let shown = arg.to_string_lossy();
        format!(
            "tip: meshes are given with --input (-i), e.g. `gen-dataset --input {shown}`; \
             the first word may only be a verb (see `gen-dataset --help`)"
        )
    })
}

#[cfg(test)]
mod tests {
    //! Flag parsing, checked on the real command definition (every flag, also flags added
    //! later, without listing them here).
    use super::Cli;
    use clap::{Arg, Command, CommandFactory};

    /// The root command and every subcommand, built (so that value counts are known).
    fn commands() -> Vec<Command> {
        let mut root = Cli::command();
        root.build();
        let mut all = vec![root.clone()];
        all.extend(root.get_subcommands().cloned());
        all
    }

    /// A value that the flag's own parser accepts (its first possible value, a value of
    /// the flags with a syntax of their own, else "1").
    fn value_for(arg: &Arg) -> Option<String> {
        if !arg.get_action().takes_values() {
            return None;
        }
        if arg.get_id() == "samples" {
            return Some("near-surface:10:0.08/0.02:1/9".into());
        }
        if arg.get_id() == "view_maps" {
            return Some("rgb,depth".into());
        }
        if arg.get_id() == "lock_lease" {
            return Some("30".into());
        }
        let possible = arg.get_possible_values();
        Some(match possible.first() {
            Some(p) => p.get_name().to_string(),
            None => "1".to_string(),
        })
    }

    fn flag_name(arg: &Arg) -> Option<String> {
        arg.get_long()
            .map(|l| format!("--{l}"))
            .or_else(|| arg.get_short().map(|s| format!("-{s}")))
    }

    #[test]
    fn box_followed_by_every_other_flag_parses() {
        let mut checked = 0;
        for cmd in commands() {
            let Some(box_arg) = cmd.get_arguments().find(|a| a.get_id() == "box_") else {
                continue;
            };
            let conflicts: Vec<_> = cmd
                .get_arg_conflicts_with(box_arg)
                .iter()
                .map(|a| a.get_id().clone())
                .collect();
            let prefix: Vec<String> = if cmd.get_name() == "gen-dataset" {
                vec!["gen-dataset".into()]
            } else {
                vec!["gen-dataset".into(), cmd.get_name().to_string()]
            };
            for arg in cmd.get_arguments() {
                let id = arg.get_id();
                let conflicting = conflicts.contains(id)
                    || cmd
                        .get_arg_conflicts_with(arg)
                        .iter()
                        .any(|a| a.get_id() == "box_");
                if id == "box_" || id == "help" || id == "version" || conflicting {
                    continue;
                }
                let Some(flag) = flag_name(arg) else { continue };
                for box_value in ["-5,-5,-5,5,5,5", "-0.5,-1e-3,-2,0.5,1e3,2", "2"] {
                    let mut argv = prefix.clone();
                    argv.extend(["--box".to_string(), box_value.to_string(), flag.clone()]);
                    argv.extend(value_for(arg));
                    let m = Cli::command()
                        .try_get_matches_from(&argv)
                        .unwrap_or_else(|e| panic!("{argv:?} does not parse: {e}"));
                    let m = match m.subcommand() {
                        Some((_, sub)) => sub.clone(),
                        None => m,
                    };
                    let b = m
                        .get_one::<gen_dataset::run::config::List<f64>>("box_")
                        .unwrap_or_else(|| panic!("{argv:?}: --box lost its value"));
                    let want: Vec<f64> = box_value.split(',').map(|x| x.parse().unwrap()).collect();
                    assert_eq!(b.0, want, "{argv:?}");
                    assert!(
                        m.value_source(id.as_str()) == Some(clap::parser::ValueSource::CommandLine),
                        "{argv:?}: {flag} was not seen as given"
                    );
                    checked += 1;
                }
            }
        }
        // The generate flags at the top level and under `run`, and `plan`'s.
        assert!(checked > 60, "only {checked} combinations checked");
    }

    #[test]
    fn box_refuses_a_missing_list_and_wrong_counts() {
        for (argv, want) in [
            (vec!["gen-dataset", "--box", "--xyz"], "--xyz is a flag"),
            (vec!["gen-dataset", "--box", "1,2,3"], "six numbers"),
            (
                vec!["gen-dataset", "--box", "1,2,3,0,5,6"],
                "greater than its min",
            ),
            (vec!["gen-dataset", "--box", "1,x,3,4,5,6"], "item 2"),
        ] {
            let e = Cli::command().try_get_matches_from(&argv).unwrap_err();
            assert!(e.to_string().contains(want), "{argv:?}: {e}");
        }
    }

    /// The pattern every list-valued flag follows (see `config::List`): one value per
    /// occurrence, so no flag can take the arguments after its own.
    #[test]
    fn no_flag_takes_more_than_one_value() {
        for cmd in commands() {
            for arg in cmd.get_arguments().filter(|a| !a.is_positional()) {
                let n = arg.get_num_args().expect("built command");
                assert!(
                    n.max_values() <= 1,
                    "{} {:?} takes up to {} values per occurrence: make it one value (config::List)",
                    cmd.get_name(),
                    arg.get_id(),
                    n.max_values()
                );
            }
        }
    }
}
