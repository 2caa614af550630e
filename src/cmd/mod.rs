//! The subcommands of `nncomp`: their arguments (clap) and what each does
//! with them, grouped by what they serve. The work itself is in the library.

pub(crate) mod conform;
pub(crate) mod experiment;
pub(crate) mod identify;
pub(crate) mod model;
pub(crate) mod monitor;
pub(crate) mod sweep;
