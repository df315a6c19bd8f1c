//! # vpp-cli: the VppWalker command line
//!
//! The `vpp` binary (`src/bin/vpp.rs`) and what it shares with `vpp-bridge`: the options of an
//! optimisation run ([`optimize`]), progress bars and lines ([`progress`]), the Python subprocess
//! that draws the figures of `vpp reproduce` ([`figures`]), and `vpp bench` ([`bench`]).
//! Command-line parsing, printing and subprocesses
//! live here so that the engine (`env-core`) stays a library that takes settings and returns
//! data: it depends on no argument parser and starts no process.

#![deny(missing_docs)]

pub mod bench;
pub mod figures;
pub mod integrator;
pub mod optimize;
pub mod progress;
pub mod study;

/// Lets a closed standard output end the process quietly, as it ends any other Unix tool.
///
/// The Rust runtime ignores `SIGPIPE`, so once a reader such as `vpp params | head -3` has
/// gone, the next `println!` fails with `EPIPE` and panics ("failed printing to stdout: Broken
/// pipe"). Restoring the signal's default action makes the write end the process with
/// `SIGPIPE` instead, which shells treat as the normal end of a pipeline. Both binaries call
/// this first in `main`; elsewhere than Unix it does nothing.
pub fn end_quietly_on_closed_stdout() {
    #[cfg(unix)]
    {
        // SAFETY: called at the top of `main`, before any other thread exists, with the
        // default action, which is a valid disposition for SIGPIPE.
        unsafe {
            libc::signal(libc::SIGPIPE, libc::SIG_DFL);
        }
    }
}
