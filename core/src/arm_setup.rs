//! A `[robot] model = "urdf"` configuration made into its arm: the URDF's
//! chain (built-in or a file), its gravity and tool, the `[surface]`, the
//! start and the tool's orientation, at the joint count chosen once at load
//! (2 or 3 joints planar, 6 spatial). `nncomp sim`, `nncomp-plant` and
//! `nncomp-controller` build their arm here, so all three mean the same
//! robot by the same keys (docs/ROBOTS.md).

use nalgebra::SVector;

use crate::config_error::ConfigError;
use crate::model::chain::ChainDescription;
use crate::model::constrained_arm::{ConstrainedArm, ConstrainedArmError};
use crate::model::surface::SurfaceConfig;
use crate::settings::{RobotConfig, ToolOrientation};
use crate::trajectory::{PathShape, SineTrajectory};

/// A `[robot] model = "urdf"` configuration's error with its key.
fn bad(key: &'static str, value: impl std::fmt::Display, expected: String) -> ConfigError {
    ConfigError::OutOfRange {
        key,
        value: value.to_string(),
        expected,
    }
}

/// The chain of `[robot]` (`model = "urdf"`), with its gravity; errors name
/// the key. Set-up only.
pub fn urdf_chain(robot: &RobotConfig) -> Result<(ChainDescription, Vec<String>), ConfigError> {
    use crate::model::urdf::{UrdfModel, UrdfOptions};
    if robot.tool_link.is_empty() {
        return Err(bad(
            "robot.tool_link",
            "\"\"",
            "must name the link that carries the tool".into(),
        ));
    }
    let mut options = UrdfOptions::new(robot.tool_link.clone());
    if !robot.base_link.is_empty() {
        options = options.with_base_link(robot.base_link.clone());
    }
    options.tool_offset_m = robot.tool_offset_m;
    let g = robot.gravity_m_s2.unwrap_or([0.0, 0.0, -9.81]);
    if !g
        .iter()
        .chain(robot.tool_offset_m.iter())
        .all(|v| v.is_finite())
    {
        return Err(bad(
            "robot.gravity_m_s2",
            format!("{g:?}"),
            "and robot.tool_offset_m must be finite".into(),
        ));
    }
    options.gravity_m_s2 = g;
    let not_loaded = |why: String| {
        bad(
            "robot.urdf",
            format!("{:?}", robot.urdf),
            format!("does not load: {why}"),
        )
    };
    let model = match robot.urdf.strip_prefix(crate::cli::BUILTIN_ROBOT) {
        Some(name) => {
            let text = crate::cli::builtin_robot(name).ok_or_else(|| {
                not_loaded(format!(
                    "no robot `{name}` is built in (built in: {})",
                    crate::cli::builtin_robot_names()
                ))
            })?;
            UrdfModel::parse(text, &options)
        }
        None => UrdfModel::from_file(std::path::Path::new(&robot.urdf), &options),
    }
    .map_err(|e| not_loaded(e.to_string()))?;
    let names = model.joint_names();
    if robot.home_q_rad.len() != names.len() || !robot.home_q_rad.iter().all(|v| v.is_finite()) {
        return Err(bad(
            "robot.home_q_rad",
            format!("{:?}", robot.home_q_rad),
            format!(
                "must be {} finite joint values, one per joint from base to tool ({})",
                names.len(),
                names.join(", ")
            ),
        ));
    }
    Ok((model.description, names))
}

/// The movable joints of `[robot]`'s URDF chain, base to tool; errors name
/// the key. Set-up only.
pub fn urdf_joint_names(robot: &RobotConfig) -> Result<Vec<String>, ConfigError> {
    urdf_chain(robot).map(|(_, names)| names)
}

/// Runs `f` on the arm of `robot` against `surface`, built at its joint count: a planar arm
/// of 2 or 3 joints on the `[surface]` line, a spatial arm of 6 on the
/// plane; refuses other counts with the reason.
pub fn with_arm<R>(
    robot: &RobotConfig,
    surface: &SurfaceConfig,
    f: impl ArmVisitor<Output = R>,
) -> Result<(R, Vec<String>), ConfigError> {
    use crate::model::constrained_arm::ArmCase;
    let (d, names) = urdf_chain(robot)?;
    let plane = surface.plane()?;
    let home = &robot.home_q_rad;
    let arm_error =
        |e: ConstrainedArmError| bad("robot.urdf", format!("{:?}", robot.urdf), e.to_string());
    let orientation = robot.tool_orientation;
    let out = match d.links.len() {
        2 => f.visit(
            ConstrainedArm::<2, 1>::planar(&d, plane.planar()?, SVector::from_column_slice(home))
                .map_err(arm_error)?,
            &d,
        ),
        3 => f.visit(
            oriented(
                ConstrainedArm::<3, 2>::planar(
                    &d,
                    plane.planar()?,
                    SVector::from_column_slice(home),
                ),
                orientation,
            )
            .map_err(arm_error)?,
            &d,
        ),
        6 => f.visit(
            oriented(
                ConstrainedArm::<6, 5>::spatial(&d, plane, SVector::from_column_slice(home)),
                orientation,
            )
            .map_err(arm_error)?,
            &d,
        ),
        n => {
            let why = ArmCase::Spatial
                .task_dimension(n)
                .err()
                .map(|e| e.to_string())
                .unwrap_or_default();
            return Err(bad(
                "robot.urdf",
                format!("{:?}", robot.urdf),
                format!("has {n} movable joints on the chain; runs take 2 or 3 (planar) or 6 (spatial): {why}"),
            ));
        }
    };
    Ok((out, names))
}

/// `arm` holding the orientation `[robot] tool_orientation` asks for.
fn oriented<const N: usize, const P: usize>(
    arm: Result<ConstrainedArm<N, P>, ConstrainedArmError>,
    orientation: ToolOrientation,
) -> Result<ConstrainedArm<N, P>, ConstrainedArmError> {
    match orientation {
        ToolOrientation::Normal => arm?.facing_surface(),
        ToolOrientation::Home => arm,
    }
}

/// Code generic over the arm's sizes, run by [`with_arm`] at the joint
/// count of the URDF's chain.
pub trait ArmVisitor {
    /// What the code gives.
    type Output;
    /// Runs on `arm`, whose chain is `description`.
    fn visit<const N: usize, const P: usize>(
        self,
        arm: ConstrainedArm<N, P>,
        description: &ChainDescription,
    ) -> Self::Output;
}

/// Checks a `[robot] model = "urdf"` configuration's robot, surface and
/// path at load, the way both daemons and `nncomp sim` need them: the URDF
/// loads, its joint count suits the surface, the home gives a start, and
/// the path suits the arm (a circle needs a spatial arm; waypoints replace
/// the sine, not the circle). Gives the joint names, base to tool; errors
/// name the key. Set-up only.
pub fn check_arm(
    robot: &RobotConfig,
    surface: &SurfaceConfig,
    trajectory: &SineTrajectory,
) -> Result<Vec<String>, ConfigError> {
    if trajectory.waypoints_csv.is_some() && trajectory.path == PathShape::Circle {
        return Err(bad(
            "trajectory.waypoints_csv",
            format!(
                "{:?}",
                trajectory.waypoints_csv.as_deref().unwrap_or_default()
            ),
            "replaces the sine along the first free coordinate: not with path = \"circle\"".into(),
        ));
    }
    /// Builds the arm only.
    struct Build;
    impl ArmVisitor for Build {
        type Output = ();
        fn visit<const N: usize, const P: usize>(
            self,
            _arm: ConstrainedArm<N, P>,
            _description: &ChainDescription,
        ) {
        }
    }
    let ((), names) = with_arm(robot, surface, Build)?;
    // One constraint (the surface's normal): N - 1 free coordinates.
    trajectory.require_waypoint_columns(names.len() - 1)?;
    if trajectory.path == PathShape::Circle && names.len() < 6 {
        return Err(bad(
            "trajectory.path",
            "\"circle\"",
            "needs two in-plane coordinates: a spatial (6-joint) arm".into(),
        ));
    }
    Ok(names)
}
