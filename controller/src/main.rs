//! `nncomp-controller`: the controller process (a bin of the root package;
//! see `nncomp_controller::cli`).

fn main() -> std::process::ExitCode {
    nncomp_controller::cli::main()
}
