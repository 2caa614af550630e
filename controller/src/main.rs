//! `nncomp-controller`: the controller process. See
//! `nncomp::daemon::controller_main`.

use clap::Parser;

fn main() -> std::process::ExitCode {
    nncomp::daemon::controller_main(nncomp::daemon::ControllerArgs::parse())
}
