//! Printing that survives a closed pipe: `gen-dataset status OUT | head -1` must not panic.
//!
//! `println!` panics when stdout is a pipe whose reader has gone (Rust ignores SIGPIPE, so
//! the write fails with EPIPE). A verb's output is a report of work already done: losing
//! it must change neither the work nor the exit code, so write errors are ignored.

use std::fmt;
use std::io::Write;

/// `println!` that ignores write errors (a closed pipe).
macro_rules! outln {
    ($($t:tt)*) => {
        $crate::out::line(&mut std::io::stdout().lock(), format_args!($($t)*))
    };
}

/// `eprintln!` that ignores write errors (a closed pipe).
macro_rules! errln {
    ($($t:tt)*) => {
        $crate::out::line(&mut std::io::stderr().lock(), format_args!($($t)*))
    };
}

/// Writes one line to `w`, ignoring errors.
pub fn line(w: &mut impl Write, args: fmt::Arguments) {
    let _ = w.write_fmt(args).and_then(|_| w.write_all(b"\n"));
}
