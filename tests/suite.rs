//! Every integration test, in one binary: each `tests/NAME.rs` is the module `NAME` here
//! (`cargo test --release --test suite NAME::` runs one file's tests; `Cargo.toml` turns off
//! cargo's one binary per file with `autotests = false`, and `architecture.rs` checks that
//! every file is declared below). One binary compiles the shared helpers (`tests/common`) and
//! the generic code of the dependencies they instantiate (the Parquet readers, serde_json)
//! once, and links once, instead of 29 times (issue 40: the 29 binaries were the largest part
//! of the test command's compiling; docs/PERFORMANCE.md, "Set-up times"). The tests of all
//! files share the harness's threads and its process, so no test may change the process's
//! global state (its environment, working directory or signal handlers; counters such as
//! `read::footers_read_under` are kept per dataset folder for this). `scripts/test.sh` runs
//! the files that mostly wait (`slurm`, `takeover`) in a second process beside the rest.

mod architecture;
mod boxes;
mod broken_pipe;
mod card;
mod check;
mod check_footers;
mod check_labels;
mod cli;
mod common;
mod container;
mod distributed;
mod exact_edges;
mod examples;
mod labels;
mod layouts;
mod load;
mod marching;
mod memory;
mod normals;
mod orient;
mod predictions;
mod properties;
mod reliability;
mod rendered_views;
mod samples;
mod schema;
mod slurm;
mod takeover;
mod views;
mod winding;
