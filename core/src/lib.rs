//! # nncomp-core: what both sides of nncomp share
//!
//! The plant side (`nncomp-plant`, or a bridge to real hardware) and the
//! controller side (`nncomp-controller`) meet here and nowhere else. This
//! crate knows neither side: no integrator, no control law, no NN.
//!
//! ```text
//! model        robots behind traits; the five-bar, URDF chains, the surface (eqs. 1-9, 43-48)
//! task_space   Q, dQ/dt, Mbar, Cbar, gbar, E1/E2                  (eqs. 10-21)
//! trajectory   desired position and force over time; spline: waypoints (C2)
//! wire         repr(C) payloads, flags, names: the contract (docs/CONTRACT.md)
//! transport    iceoryx2 ports per role; the allocation-free service flavour
//! rt           clock, deadlines, histograms, process set-up, signals
//! settings     [run], [robot], the shared range checks
//! config_error ConfigError and `check`: every section's error, depending on nothing
//! random       the seeded generator (NN weights, sensor noise)
//! cli          (feature `cli`) experiment files, logging, common arguments
//! ```

pub mod config_error;
pub mod model;
pub mod plane_motion;
pub mod random;
pub mod rt;
pub mod settings;
pub mod spline;
pub mod task_space;
pub mod trajectory;
pub mod transport;
pub mod wire;

#[cfg(all(feature = "cli", feature = "urdf"))]
pub mod arm_setup;
#[cfg(feature = "cli")]
pub mod cli;
