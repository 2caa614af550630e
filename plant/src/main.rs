//! `nncomp-plant`: the plant process. See `nncomp::daemon::plant_main`.

use clap::Parser;

fn main() -> std::process::ExitCode {
    nncomp::daemon::plant_main(nncomp::daemon::PlantArgs::parse())
}
