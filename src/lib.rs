//! # nncomp: an on-line neural-network compensator for a constrained robot
//!
//! This crate implements the controller of *On-line Neural Network
//! Compensator for Constrained Robot Manipulators* for the paper's two-joint
//! five-bar robot pressing on a rigid wall, together with a plant simulator
//! that stands in for the robot.
//!
//! ## How the parts fit
//!
//! Data flows one way through the layers:
//!
//! ```text
//! model          M, C, g; Phi, J, Psi, P; inverse kinematics   (eqs. 1-9, 43-48)
//!   |-- plant        constrained integrator + force sensor     (eqs. 1, 6)
//!   `-- task_space   Q, dQ/dt, Mbar, Cbar, gbar, E1/E2          (eqs. 10-21)
//!         `-- control_law + compensator                         (eqs. 24-28, 32, 38-41)
//! trajectory     desired position and force over time
//! config         TOML schema, defaults, validation, presets
//! setup          config -> plant and control law for the five-bar
//! sim            the in-process sampled-data loop and its summary
//! report         summary table, CSV, figures
//! ```
//!
//! The plant only ever sees the *true* dynamics; the control law only ever
//! sees the *nominal* dynamics of its preset. Both share the exact kinematics.
//! The control law and the compensator are generic over a robot with `N`
//! joints, `M` constraints and `P = N - M` free coordinates, through the traits
//! of [`model`].
//!
//! ## Real-time discipline
//!
//! [`control_law::ControlLaw::update`] and [`plant::ConstrainedPlant::step`]
//! are the per-cycle paths: fixed-size nalgebra types, no allocation, no
//! locks, no I/O. `tests/allocation.rs` proves it with a counting allocator.

pub mod compensator;
pub mod config;
pub mod conform;
pub mod control_law;
pub mod controller_loop;
pub mod daemon;
pub mod launcher;
pub mod model;
pub mod plant;
pub mod plant_loop;
pub mod report;
pub mod rt;
pub mod setup;
pub mod sim;
pub mod task_space;
pub mod trajectory;
pub mod transport;
pub mod wire;
