//! # nncomp-plant: the plant side, and what a bridge author depends on
//!
//! ```text
//! bridge     the Bridge trait: configure, activate, read, write, deactivate
//! runtime    PlantRuntime, one module per rule of docs/CONTRACT.md:
//!            pairing, validation, watchdog (and hold stage), clocking,
//!            bridge_io (faults, state publication), counters
//! settings   [plant] and the runtime settings
//! sim        the simulated five-bar on its wall, as one bridge   (eqs. 1-6)
//! mock       a mirror bridge with fault injection
//! cli        (feature `cli`) the nncomp-plant command line
//! ```
//!
//! A bridge to real hardware implements [`bridge::Bridge`] and hands it to
//! [`runtime::PlantRuntime`] (see `examples/bridge_template.rs` and
//! docs/BRIDGE.md); with default features this crate pulls neither the
//! command line, the TOML files, the plotting, the NN nor the control law.
//! The plant side never sees the controller's nominal model.

pub mod bridge;
pub mod mock;
pub mod runtime;
pub mod settings;
pub mod sim;

#[cfg(feature = "cli")]
pub mod cli;
