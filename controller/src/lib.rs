//! # nncomp-controller: the controller side
//!
//! ```text
//! control_law      eqs. (24)-(28), generic over the robot traits
//! compensator      the two-layer NN, eqs. (32), (38)-(41)
//! settings         [controller] and its validation
//! build            [controller] -> the five-bar's control law
//! tracking         error statistics of a run, constant space
//! filters          measurement low-pass, torque-rate limit, anti-windup
//! nominal_arm      a URDF arm's nominal bodies: scaled, or identified ([controller.nominal_links])
//! plausibility     which measurements the controller refuses to use
//! preflight        the desired path walked at load: reach, singularity, start, torque
//! controller_loop  lockstep and real-time loops over the transport
//! report, cli      (feature `cli`) tables, CSV, the nncomp-controller command line
//! ```
//!
//! The controller only ever sees the *nominal* dynamics of its preset and
//! the exact kinematics; the true dynamics belong to the plant side.
//! [`control_law::ControlLaw::update`] is the per-cycle path: fixed-size
//! nalgebra types, no allocation, no locks, no I/O.

pub mod build;
pub mod compensator;
pub mod control_law;
pub mod controller_loop;
pub mod cycle_law;
pub mod filters;
pub mod nominal_arm;
pub mod phases;
pub mod plausibility;
pub mod preflight;
pub mod settings;
pub mod tracking;

#[cfg(feature = "cli")]
pub mod cli;
#[cfg(feature = "cli")]
pub mod report;
