//! # nncomp: an on-line neural-network compensator for a constrained robot
//!
//! This is the tool on top of the workspace. It implements nothing of the
//! paper itself; it composes the two sides:
//!
//! ```text
//! nncomp-core        model, task space, trajectory, wire, transport, rt   (eqs. 1-21, 43-48)
//!   |-- nncomp-plant       Bridge trait, PlantRuntime, sim and mock bridges (eqs. 1-6)
//!   `-- nncomp-controller  control law, NN, controller loop                 (eqs. 24-41)
//! nncomp (this crate)
//!   experiment   one file = run + robot + plant + controller + trajectory, validated together
//!   sim          the in-process sampled-data loop (plant and law, no transport)
//!   launcher     `nncomp run`: the two daemons as child processes
//!   conform      `nncomp conform`: checks any plant side against the contract
//!   identify     `nncomp identify`: the five-bar's model fitted from a running plant
//!   list         `nncomp list`: the instances on this machine
//!   report       tables, CSV, figures
//! ```
//!
//! The plant only ever sees the *true* dynamics; the control law only ever
//! sees the *nominal* dynamics of its preset. Both share the exact
//! kinematics. The shared crates are re-exported under their old paths
//! (`nncomp::wire`, `nncomp::transport`, ...) for the tests and tools.

pub mod arm_loop;
pub mod conform;
pub mod experiment;
pub mod identify;
pub mod launcher;
pub mod list;
pub mod recording;
#[cfg(feature = "zenoh")]
pub mod relay;
pub mod report;
pub mod sim;
pub mod sweep;
pub mod watch;

pub use nncomp_controller as controller;
pub use nncomp_core::{model, plane_motion, rt, settings, task_space, trajectory, transport, wire};
pub use nncomp_plant as plant;
