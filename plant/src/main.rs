//! `nncomp-plant`: the plant process (a bin of the root package; see
//! `nncomp_plant::cli`).

fn main() -> std::process::ExitCode {
    nncomp_plant::cli::main()
}
