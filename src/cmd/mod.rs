//! The subcommands of `nncomp`: their arguments (clap) and what each does
//! with them, grouped by what they serve. The work itself is in the library.

pub(crate) mod conform;
pub(crate) mod experiment;
pub(crate) mod identify;
pub(crate) mod model;
pub(crate) mod monitor;
pub(crate) mod sweep;

/// How a command failed, which decides its exit status: the one rule of
/// every program of the project (README, "exit status"): 0 after a clean
/// stop, 1 after a fault (the run went wrong), 2 for bad arguments or a
/// bad configuration (nothing was started).
#[derive(Debug)]
pub(crate) enum Failure {
    /// Bad arguments or configuration: exit status 2.
    Usage(String),
    /// The run failed: exit status 1.
    Fault(String),
}

impl From<String> for Failure {
    fn from(message: String) -> Self {
        Self::Fault(message)
    }
}
