//! A robot model from its URDF, at start-up (feature `urdf`): the file is
//! parsed by `urdf-rs`, the chain from the base link to the tool link is
//! cut out of the link tree, and [`AnyChain`] makes it fixed-size.
//!
//! What is read, and how:
//!
//! - **The chain**: the joints on the path from `base_link` down to
//!   `tool_link`. `revolute`, `continuous` and `prismatic` joints are the
//!   model's joints, in path order (base to tool), 2 to 7 of them; `fixed`
//!   joints on the path are merged into the body before them; `floating`,
//!   `planar` and `spherical` joints and `<mimic>` joints on the path are
//!   refused.
//! - **Everything welded to the chain** is part of the body it hangs from:
//!   links behind fixed joints, and links behind movable joints off the
//!   path (a gripper's fingers, the links past the tool link), which are
//!   *locked at `q = 0`* (Pinocchio's `buildReducedModel` at the neutral
//!   configuration) and listed in [`UrdfModel::locked_joints`].
//! - **Links that are not below `base_link`** (the base link's parent
//!   `world`, a mobile base) are not part of the model: the base is fixed.
//! - Each link's `<inertial>` (mass, centre of mass, the tensor in the
//!   `<inertial><origin>` frame) is read; `<visual>`, `<collision>` (and so
//!   meshes), `<limit>`, `<dynamics>` (damping, friction), `<calibration>`,
//!   `<safety_controller>` and transmissions are not.
//! - Axes are normalised (the URDF says they should be; a zero axis is an
//!   error).

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use nalgebra::{Matrix3, SVector, Vector3};
use serde::{Deserialize, Serialize};
use urdf_rs::JointType;

use super::chain::{
    AnyChain, ChainDescription, ChainError, ChainLink, ChainVisitor, JointKind, SerialChain,
    DEFAULT_GRAVITY_M_S2,
};
use super::spatial::{Placement, RigidInertia};

/// Which chain to cut out of a URDF, and what to add to it.
#[derive(Debug, Clone, PartialEq)]
pub struct UrdfOptions {
    /// The fixed base's link; `None`: the URDF's root link.
    pub base_link: Option<String>,
    /// The link that carries the tool.
    pub tool_link: String,
    /// The tool point in the tool link's frame, m (default: its origin).
    pub tool_offset_m: [f64; 3],
    /// Gravity in the base link's frame, m/s^2.
    pub gravity_m_s2: [f64; 3],
}

impl UrdfOptions {
    /// The chain from the root link to `tool_link`, tool point at the tool
    /// link's origin, gravity `(0, 0, -9.81)` m/s^2.
    pub fn new(tool_link: impl Into<String>) -> Self {
        Self {
            base_link: None,
            tool_link: tool_link.into(),
            tool_offset_m: [0.0; 3],
            gravity_m_s2: DEFAULT_GRAVITY_M_S2,
        }
    }

    /// The same with the base link `base_link`.
    pub fn with_base_link(mut self, base_link: impl Into<String>) -> Self {
        self.base_link = Some(base_link.into());
        self
    }
}

/// Why a URDF gives no model.
#[derive(Debug, thiserror::Error)]
pub enum UrdfError {
    /// The file could not be read.
    #[error("cannot read URDF `{path}`: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// `urdf-rs` could not parse it.
    #[error("cannot parse URDF{}: {source}", in_file(path))]
    Parse {
        /// The file, if read from one.
        path: Option<PathBuf>,
        /// Why.
        #[source]
        source: urdf_rs::UrdfError,
    },
    /// Two links or two joints have the same name.
    #[error("the URDF has two {what} named `{name}`")]
    DuplicateName {
        /// `links` or `joints`.
        what: &'static str,
        /// The name.
        name: String,
    },
    /// The base or tool link asked for is not in the URDF.
    #[error("{role} `{name}` is not a link of the URDF; its links are: {known}")]
    UnknownLink {
        /// `base_link` or `tool_link`.
        role: &'static str,
        /// The name asked for.
        name: String,
        /// The URDF's links, comma-separated.
        known: String,
    },
    /// A joint names a link that is not in the URDF.
    #[error("joint `{joint}` names {end} link `{link}`, which is not in the URDF")]
    JointLinkMissing {
        /// The joint.
        joint: String,
        /// `parent` or `child`.
        end: &'static str,
        /// The link it names.
        link: String,
    },
    /// A link is the child of two joints: the links do not form a tree.
    #[error("link `{link}` is the child of two joints, `{first}` and `{second}`: not a tree")]
    TwoParents {
        /// The link.
        link: String,
        /// One joint.
        first: String,
        /// The other.
        second: String,
    },
    /// The joints form a loop.
    #[error("the joints above link `{link}` form a loop: not a tree")]
    Loop {
        /// A link on the loop.
        link: String,
    },
    /// No base link was given and the URDF has no single root.
    #[error("the URDF has {count} root links ({roots}); name the base with base_link")]
    NoSingleRoot {
        /// How many links have no parent joint.
        count: usize,
        /// Their names.
        roots: String,
    },
    /// The tool link is not below the base link (it is on another branch,
    /// or above it).
    #[error(
        "tool_link `{tool}` is not below base_link `{base}`: the path up from the tool \
         reaches `{reached}` without passing the base"
    )]
    NotBelowBase {
        /// The tool link.
        tool: String,
        /// The base link.
        base: String,
        /// Where the walk up from the tool ended (a root).
        reached: String,
    },
    /// A joint of a type the model does not support is on the chain, or
    /// welds a link to it.
    #[error(
        "joint `{joint}` is {kind}: only revolute, continuous, prismatic and fixed joints \
         are supported{}", if *on_chain { " on the chain" } else { " (it carries links below the base)" }
    )]
    UnsupportedJoint {
        /// The joint.
        joint: String,
        /// Its URDF type.
        kind: &'static str,
        /// Whether it is on the path from base to tool.
        on_chain: bool,
    },
    /// A joint on the chain mimics another.
    #[error("joint `{joint}` on the chain mimics `{mimics}`: coupled joints are not supported")]
    MimicOnChain {
        /// The joint.
        joint: String,
        /// The joint it follows.
        mimics: String,
    },
    /// A movable joint's axis is zero or not finite.
    #[error("joint `{joint}` has axis {axis:?}, which has no direction")]
    ZeroAxis {
        /// The joint.
        joint: String,
        /// Its `<axis xyz>`.
        axis: [f64; 3],
    },
    /// A link's inertial data are not finite or its mass is negative.
    #[error("link `{link}`: {what}")]
    BadInertia {
        /// The link.
        link: String,
        /// What is wrong.
        what: String,
    },
    /// The chain has too few or too many movable joints, or a number in it
    /// is invalid.
    #[error("chain from `{base}` to `{tool}`: {source}")]
    Chain {
        /// The base link.
        base: String,
        /// The tool link.
        tool: String,
        /// Why.
        #[source]
        source: ChainError,
    },
}

fn in_file(path: &Option<PathBuf>) -> String {
    path.as_ref()
        .map(|p| format!(" `{}`", p.display()))
        .unwrap_or_default()
}

/// A robot model loaded from a URDF: the chain, fixed-size at its joint
/// count, and the names that go with it.
#[derive(Debug, Clone)]
pub struct UrdfModel {
    /// The URDF's `<robot name>`.
    pub robot: String,
    /// The base link.
    pub base_link: String,
    /// The tool link.
    pub tool_link: String,
    /// The model's joints, base to tool, with their kinds.
    pub joints: Vec<(String, JointKind)>,
    /// Movable joints below the base that are off the chain, locked at 0,
    /// in the URDF's order.
    pub locked_joints: Vec<String>,
    /// The description the chain was built from.
    pub description: ChainDescription,
    /// The chain.
    pub chain: AnyChain,
}

impl UrdfModel {
    /// Loads `path`. Set-up only.
    pub fn from_file(path: &Path, options: &UrdfOptions) -> Result<Self, UrdfError> {
        let text = std::fs::read_to_string(path).map_err(|source| UrdfError::Read {
            path: path.to_owned(),
            source,
        })?;
        let robot = urdf_rs::read_from_string(&text).map_err(|source| UrdfError::Parse {
            path: Some(path.to_owned()),
            source,
        })?;
        Self::from_robot(&robot, options)
    }

    /// Loads a URDF document. Set-up only.
    pub fn parse(urdf: &str, options: &UrdfOptions) -> Result<Self, UrdfError> {
        let robot = urdf_rs::read_from_string(urdf)
            .map_err(|source| UrdfError::Parse { path: None, source })?;
        Self::from_robot(&robot, options)
    }

    /// The model of a parsed URDF. Set-up only.
    pub fn from_robot(robot: &urdf_rs::Robot, options: &UrdfOptions) -> Result<Self, UrdfError> {
        let tree = Tree::new(robot)?;
        let base = match &options.base_link {
            Some(name) => tree.link_index("base_link", name)?,
            None => tree.single_root()?,
        };
        let tool = tree.link_index("tool_link", &options.tool_link)?;
        let path = tree.path(base, tool)?;
        let on_path: Vec<bool> = {
            let mut v = vec![false; robot.joints.len()];
            for &j in &path {
                v[j] = true;
            }
            v
        };

        // Segment of every link below the base: 0 is the base (fixed),
        // k >= 1 the body moved by the k-th movable joint of the path; and
        // the link's frame in its segment's frame.
        let mut segment = vec![usize::MAX; robot.links.len()];
        let mut in_segment = vec![Placement::IDENTITY; robot.links.len()];
        let mut movable: Vec<usize> = Vec::new();
        let mut locked: Vec<usize> = Vec::new();
        segment[base] = 0;
        let mut stack = vec![base];
        while let Some(link) = stack.pop() {
            for &j in &tree.children[link] {
                let joint = &robot.joints[j];
                let child = tree.child[j];
                let kind = joint_kind(joint, on_path[j])?;
                let origin = Placement::from_xyz_rpy(*joint.origin.xyz, *joint.origin.rpy);
                if on_path[j] && kind.is_some() {
                    if let Some(mimic) = &joint.mimic {
                        return Err(UrdfError::MimicOnChain {
                            joint: joint.name.clone(),
                            mimics: mimic.joint.clone(),
                        });
                    }
                    movable.push(j);
                    segment[child] = movable.len();
                    in_segment[child] = Placement::IDENTITY;
                } else {
                    if kind.is_some() {
                        locked.push(j);
                    }
                    segment[child] = segment[link];
                    in_segment[child] = in_segment[link].compose(&origin);
                }
                stack.push(child);
            }
        }

        let mut inertias = vec![RigidInertia::ZERO; movable.len() + 1];
        for (l, link) in robot.links.iter().enumerate() {
            if segment[l] == usize::MAX {
                continue;
            }
            let inertia = link_inertia(link)?;
            inertias[segment[l]] += in_segment[l].inertia_to_parent(&inertia);
        }

        let mut links = Vec::with_capacity(movable.len());
        for (k, &j) in movable.iter().enumerate() {
            let joint = &robot.joints[j];
            let parent = tree.parent[j];
            let origin = in_segment[parent].compose(&Placement::from_xyz_rpy(
                *joint.origin.xyz,
                *joint.origin.rpy,
            ));
            let axis = Vector3::from(*joint.axis.xyz);
            let norm = axis.norm();
            if !norm.is_finite() || norm == 0.0 {
                return Err(UrdfError::ZeroAxis {
                    joint: joint.name.clone(),
                    axis: *joint.axis.xyz,
                });
            }
            links.push(ChainLink {
                name: joint.name.clone(),
                kind: joint_kind(joint, true)?.expect("movable joints have a kind"),
                origin,
                axis: axis / norm,
                inertia: inertias[k + 1],
            });
        }
        let tool_frame = in_segment[tool].compose(&Placement::from_translation(Vector3::from(
            options.tool_offset_m,
        )));
        let description = ChainDescription {
            links,
            tool: tool_frame,
            gravity_m_s2: Vector3::from(options.gravity_m_s2),
        };
        let base_name = robot.links[base].name.clone();
        let tool_name = robot.links[tool].name.clone();
        let chain = AnyChain::new(&description).map_err(|source| UrdfError::Chain {
            base: base_name.clone(),
            tool: tool_name.clone(),
            source,
        })?;
        Ok(Self {
            robot: robot.name.clone(),
            base_link: base_name,
            tool_link: tool_name,
            joints: description
                .links
                .iter()
                .map(|l| (l.name.clone(), l.kind))
                .collect(),
            locked_joints: {
                locked.sort_unstable();
                locked
                    .iter()
                    .map(|&j| robot.joints[j].name.clone())
                    .collect()
            },
            description,
            chain,
        })
    }

    /// The joints' names, base to tool.
    pub fn joint_names(&self) -> Vec<String> {
        self.joints.iter().map(|(n, _)| n.clone()).collect()
    }

    /// Every quantity at one state, as plain numbers (for tools: `nncomp
    /// model`; it allocates). `q` and `dq` must have one value per joint.
    pub fn quantities(&self, q: &[f64], dq: &[f64]) -> Result<ModelQuantities, StateError> {
        let n = self.joints.len();
        for (what, values) in [("q", q), ("dq", dq)] {
            if values.len() != n {
                return Err(StateError::WrongLength {
                    what,
                    found: values.len(),
                    expected: n,
                    joints: self.joint_names().join(", "),
                });
            }
            if let Some(i) = values.iter().position(|x| !x.is_finite()) {
                return Err(StateError::NotFinite {
                    what,
                    joint: self.joints[i].0.clone(),
                });
            }
        }
        Ok(self.chain.visit(Evaluate {
            q,
            dq,
            joints: self.joint_names(),
        }))
    }
}

/// Why a state was refused by [`UrdfModel::quantities`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StateError {
    /// `q` or `dq` has the wrong number of values.
    #[error("{what} has {found} values; the chain has {expected} joints ({joints})")]
    WrongLength {
        /// `q` or `dq`.
        what: &'static str,
        /// How many were given.
        found: usize,
        /// The joint count.
        expected: usize,
        /// The joints, comma-separated.
        joints: String,
    },
    /// A value is NaN or infinite.
    #[error("{what} of joint `{joint}` is not finite")]
    NotFinite {
        /// `q` or `dq`.
        what: &'static str,
        /// The joint.
        joint: String,
    },
}

/// One state's quantities as plain numbers, in the base frame: the JSON
/// object of `nncomp model --json`, key for key (docs/ROBOTS.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelQuantities {
    /// The joints' names, base to tool.
    pub joints: Vec<String>,
    /// `M(q)`: N rows of N.
    pub mass_matrix: Vec<Vec<f64>>,
    /// `C(q, q') q' + g(q)`: N.
    pub bias: Vec<f64>,
    /// `g(q)`: N.
    pub gravity: Vec<f64>,
    /// The tool point, m.
    pub tool_position_m: [f64; 3],
    /// The tool link's rotation: 3 rows of 3 (its axes are the columns).
    pub tool_rotation: [[f64; 3]; 3],
    /// The tool point's Jacobian: 6 rows (linear x, y, z, then angular) of N.
    pub jacobian: Vec<Vec<f64>>,
    /// `J'(q, q') q'`: 6, the rows of `jacobian`.
    pub jacobian_dot_qdot: [f64; 6],
}

struct Evaluate<'a> {
    q: &'a [f64],
    dq: &'a [f64],
    joints: Vec<String>,
}

impl ChainVisitor for Evaluate<'_> {
    type Output = ModelQuantities;

    fn visit<const N: usize>(self, chain: &SerialChain<N>) -> ModelQuantities {
        let q = SVector::<f64, N>::from_column_slice(self.q);
        let dq = SVector::<f64, N>::from_column_slice(self.dq);
        let at = chain.evaluate(&q, &dq);
        let rows = |m: &dyn Fn(usize, usize) -> f64, r: usize| -> Vec<Vec<f64>> {
            (0..r).map(|i| (0..N).map(|j| m(i, j)).collect()).collect()
        };
        let r = at.tool.rotation;
        ModelQuantities {
            joints: self.joints,
            mass_matrix: rows(&|i, j| at.mass_matrix[(i, j)], N),
            bias: at.bias.iter().copied().collect(),
            gravity: at.gravity.iter().copied().collect(),
            tool_position_m: at.tool.translation.into(),
            tool_rotation: std::array::from_fn(|i| std::array::from_fn(|j| r[(i, j)])),
            jacobian: rows(&|i, j| at.jacobian[(i, j)], 6),
            jacobian_dot_qdot: at.jacobian_dot_qdot.into(),
        }
    }
}

/// The model's kind of a joint: `Some` for a movable one, `None` for a
/// fixed one, an error for the types not supported.
fn joint_kind(joint: &urdf_rs::Joint, on_chain: bool) -> Result<Option<JointKind>, UrdfError> {
    let unsupported = |kind| UrdfError::UnsupportedJoint {
        joint: joint.name.clone(),
        kind,
        on_chain,
    };
    match joint.joint_type {
        JointType::Revolute => Ok(Some(JointKind::Revolute)),
        JointType::Continuous => Ok(Some(JointKind::Continuous)),
        JointType::Prismatic => Ok(Some(JointKind::Prismatic)),
        JointType::Fixed => Ok(None),
        JointType::Floating => Err(unsupported("floating")),
        JointType::Planar => Err(unsupported("planar")),
        JointType::Spherical => Err(unsupported("spherical")),
    }
}

/// A link's `<inertial>` as a spatial inertia in the link's frame.
fn link_inertia(link: &urdf_rs::Link) -> Result<RigidInertia, UrdfError> {
    let inertial = &link.inertial;
    let t = &inertial.inertia;
    let m = inertial.mass.value;
    let tensor = Matrix3::new(
        t.ixx, t.ixy, t.ixz, //
        t.ixy, t.iyy, t.iyz, //
        t.ixz, t.iyz, t.izz,
    );
    let frame = Placement::from_xyz_rpy(*inertial.origin.xyz, *inertial.origin.rpy);
    let bad = |what: &str| UrdfError::BadInertia {
        link: link.name.clone(),
        what: what.to_owned(),
    };
    if !m.is_finite() || m < 0.0 {
        return Err(bad(&format!("mass {m} is negative or not finite")));
    }
    if !tensor.iter().all(|x| x.is_finite())
        || !frame
            .rotation
            .iter()
            .chain(frame.translation.iter())
            .all(|x| x.is_finite())
    {
        return Err(bad("the inertia tensor or its origin is not finite"));
    }
    let rotated = frame.rotation * tensor * frame.rotation.transpose();
    Ok(RigidInertia::from_centre_of_mass(
        m,
        frame.translation,
        rotated,
    ))
}

/// The link tree of a URDF, by index.
struct Tree<'a> {
    robot: &'a urdf_rs::Robot,
    links: HashMap<&'a str, usize>,
    /// Per joint: parent and child link.
    parent: Vec<usize>,
    child: Vec<usize>,
    /// Per link: the joint above it, and the joints below it.
    parent_joint: Vec<Option<usize>>,
    children: Vec<Vec<usize>>,
}

impl<'a> Tree<'a> {
    fn new(robot: &'a urdf_rs::Robot) -> Result<Self, UrdfError> {
        let mut links = HashMap::new();
        for (i, link) in robot.links.iter().enumerate() {
            if links.insert(link.name.as_str(), i).is_some() {
                return Err(UrdfError::DuplicateName {
                    what: "links",
                    name: link.name.clone(),
                });
            }
        }
        let mut joint_names = HashMap::new();
        let mut parent = Vec::with_capacity(robot.joints.len());
        let mut child = Vec::with_capacity(robot.joints.len());
        let mut parent_joint: Vec<Option<usize>> = vec![None; robot.links.len()];
        let mut children = vec![Vec::new(); robot.links.len()];
        for (j, joint) in robot.joints.iter().enumerate() {
            if joint_names.insert(joint.name.as_str(), j).is_some() {
                return Err(UrdfError::DuplicateName {
                    what: "joints",
                    name: joint.name.clone(),
                });
            }
            let find = |end: &'static str, name: &str| {
                links
                    .get(name)
                    .copied()
                    .ok_or_else(|| UrdfError::JointLinkMissing {
                        joint: joint.name.clone(),
                        end,
                        link: name.to_owned(),
                    })
            };
            let p = find("parent", &joint.parent.link)?;
            let c = find("child", &joint.child.link)?;
            if let Some(first) = parent_joint[c] {
                return Err(UrdfError::TwoParents {
                    link: joint.child.link.clone(),
                    first: robot.joints[first].name.clone(),
                    second: joint.name.clone(),
                });
            }
            parent_joint[c] = Some(j);
            children[p].push(j);
            parent.push(p);
            child.push(c);
        }
        let tree = Self {
            robot,
            links,
            parent,
            child,
            parent_joint,
            children,
        };
        for l in 0..robot.links.len() {
            tree.root_of(l)?;
        }
        Ok(tree)
    }

    fn link_index(&self, role: &'static str, name: &str) -> Result<usize, UrdfError> {
        self.links
            .get(name)
            .copied()
            .ok_or_else(|| UrdfError::UnknownLink {
                role,
                name: name.to_owned(),
                known: if self.robot.links.is_empty() {
                    "(none)".to_owned()
                } else {
                    self.robot
                        .links
                        .iter()
                        .map(|l| l.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                },
            })
    }

    /// The root above `link`, or the loop error.
    fn root_of(&self, link: usize) -> Result<usize, UrdfError> {
        let mut l = link;
        for _ in 0..=self.parent.len() {
            match self.parent_joint[l] {
                None => return Ok(l),
                Some(j) => l = self.parent[j],
            }
        }
        Err(UrdfError::Loop {
            link: self.robot.links[link].name.clone(),
        })
    }

    fn single_root(&self) -> Result<usize, UrdfError> {
        let roots: Vec<usize> = (0..self.robot.links.len())
            .filter(|&l| self.parent_joint[l].is_none())
            .collect();
        match roots.as_slice() {
            [root] => Ok(*root),
            _ => Err(UrdfError::NoSingleRoot {
                count: roots.len(),
                roots: roots
                    .iter()
                    .map(|&l| self.robot.links[l].name.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
            }),
        }
    }

    /// The joints from `base` down to `tool`, in that order.
    fn path(&self, base: usize, tool: usize) -> Result<Vec<usize>, UrdfError> {
        let mut joints = Vec::new();
        let mut l = tool;
        while l != base {
            match self.parent_joint[l] {
                Some(j) => {
                    joints.push(j);
                    l = self.parent[j];
                }
                None => {
                    return Err(UrdfError::NotBelowBase {
                        tool: self.robot.links[tool].name.clone(),
                        base: self.robot.links[base].name.clone(),
                        reached: self.robot.links[l].name.clone(),
                    })
                }
            }
        }
        joints.reverse();
        Ok(joints)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::chain::SerialChain;
    use crate::model::dynamics::tests::FIVE_BAR_AS_SERIAL;
    use crate::random::SplitMix64;

    /// The planar arm of the dynamics tests as a URDF, with what a real
    /// file has around it: a `world` root, a fixed joint on the chain, a
    /// tool link behind a fixed joint, a gripper finger off the chain (a
    /// massless prismatic joint: locked at 0), inertial origins.
    fn planar_urdf() -> String {
        let a = &FIVE_BAR_AS_SERIAL;
        format!(
            r#"<robot name="planar2">
  <link name="world"/>
  <link name="base_link"/>
  <link name="upper">
    <inertial><origin xyz="{lc1} 0 0"/><mass value="{m1}"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="{i1}"/></inertial>
  </link>
  <link name="upper_cover">
  </link>
  <link name="fore">
    <inertial><origin xyz="{lc2} 0 0"/><mass value="{m2}"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="{i2}"/></inertial>
  </link>
  <link name="tool"/>
  <link name="finger"/>
  <joint name="world_joint" type="fixed"><parent link="world"/><child link="base_link"/></joint>
  <joint name="shoulder" type="revolute"><parent link="base_link"/><child link="upper"/>
    <axis xyz="0 0 2"/><limit lower="-1" upper="1" effort="10" velocity="1"/></joint>
  <joint name="cover" type="fixed"><parent link="upper"/><child link="upper_cover"/>
    <origin xyz="{half} 0 0"/></joint>
  <joint name="elbow" type="continuous"><parent link="upper_cover"/><child link="fore"/>
    <origin xyz="{half} 0 0"/><axis xyz="0 0 1"/></joint>
  <joint name="tool_joint" type="fixed"><parent link="fore"/><child link="tool"/>
    <origin xyz="{l2} 0 0" rpy="0 0 0"/></joint>
  <joint name="finger_joint" type="prismatic"><parent link="tool"/><child link="finger"/>
    <axis xyz="0 1 0"/><limit lower="0" upper="0.04" effort="10" velocity="1"/></joint>
</robot>"#,
            lc1 = a.lc[0],
            m1 = a.m[0],
            i1 = a.izz[0],
            lc2 = a.lc[1],
            m2 = a.m[1],
            i2 = a.izz[1],
            half = a.l1 / 2.0,
            l2 = a.l2,
        )
    }

    fn options(tool: &str) -> UrdfOptions {
        UrdfOptions {
            gravity_m_s2: [0.0, -FIVE_BAR_AS_SERIAL.g, 0.0],
            ..UrdfOptions::new(tool)
        }
    }

    #[test]
    fn the_planar_urdf_gives_the_hand_built_chain() {
        let model = UrdfModel::parse(&planar_urdf(), &options("tool")).expect("loads");
        assert_eq!(model.base_link, "world");
        assert_eq!(model.joint_names(), ["shoulder", "elbow"]);
        assert_eq!(model.joints[1].1, JointKind::Continuous);
        assert_eq!(model.locked_joints, ["finger_joint"]);
        let AnyChain::J2(ours) = model.chain else {
            panic!("two joints")
        };
        let hand = SerialChain::<2>::new(&FIVE_BAR_AS_SERIAL.description()).expect("valid");
        let mut rng = SplitMix64(5);
        for _ in 0..100 {
            let q = nalgebra::Vector2::from_fn(|_, _| rng.next_unit() * 6.0 - 3.0);
            let dq = nalgebra::Vector2::from_fn(|_, _| rng.next_unit() * 4.0 - 2.0);
            let (a, b) = (ours.evaluate(&q, &dq), hand.evaluate(&q, &dq));
            assert!((a.mass_matrix - b.mass_matrix).amax() < 1e-14);
            assert!((a.bias - b.bias).amax() < 1e-13);
            assert!((a.tool.translation - b.tool.translation).amax() < 1e-15);
            assert!((a.jacobian - b.jacobian).amax() < 1e-15);
            assert!((a.jacobian_dot_qdot - b.jacobian_dot_qdot).amax() < 1e-13);
        }
    }

    #[test]
    fn quantities_check_the_state_and_name_the_joints() {
        let model = UrdfModel::parse(&planar_urdf(), &options("tool")).expect("loads");
        let at = model.quantities(&[0.1, 0.2], &[0.0, 1.0]).expect("valid");
        assert_eq!(at.joints, ["shoulder", "elbow"]);
        assert_eq!(at.mass_matrix.len(), 2);
        assert_eq!(at.jacobian.len(), 6);
        let err = model.quantities(&[0.1], &[0.0, 1.0]).unwrap_err();
        assert_eq!(
            err.to_string(),
            "q has 1 values; the chain has 2 joints (shoulder, elbow)"
        );
        let err = model.quantities(&[0.1, 0.2], &[0.0, f64::NAN]).unwrap_err();
        assert_eq!(err.to_string(), "dq of joint `elbow` is not finite");
    }

    #[test]
    fn a_tool_offset_moves_the_tool_point_in_the_tool_frame() {
        let plain = UrdfModel::parse(&planar_urdf(), &options("fore")).expect("loads");
        let offset = UrdfOptions {
            tool_offset_m: [FIVE_BAR_AS_SERIAL.l2, 0.0, 0.0],
            ..options("fore")
        };
        let shifted = UrdfModel::parse(&planar_urdf(), &offset).expect("loads");
        let tool = UrdfModel::parse(&planar_urdf(), &options("tool")).expect("loads");
        let (q, dq) = ([0.3, -0.8], [0.5, 0.7]);
        let a = shifted.quantities(&q, &dq).expect("valid");
        let b = tool.quantities(&q, &dq).expect("valid");
        let c = plain.quantities(&q, &dq).expect("valid");
        for k in 0..3 {
            assert!((a.tool_position_m[k] - b.tool_position_m[k]).abs() < 1e-15);
        }
        assert!((a.tool_position_m[0] - c.tool_position_m[0]).abs() > 0.1);
        assert_eq!(a.mass_matrix, b.mass_matrix);
    }

    fn error(urdf: &str, options: &UrdfOptions) -> String {
        UrdfModel::parse(urdf, options)
            .expect_err("must be refused")
            .to_string()
    }

    #[test]
    fn errors_name_the_link_or_joint() {
        let urdf = planar_urdf();
        let e = error(&urdf, &options("hand"));
        assert!(
            e.starts_with(
                "tool_link `hand` is not a link of the URDF; its links are: world, base_link"
            ),
            "{e}"
        );
        let e = error(&urdf, &options("tool").with_base_link("base"));
        assert!(e.starts_with("base_link `base` is not a link"), "{e}");
        // The tool on another branch than the base.
        let e = error(&urdf, &options("upper").with_base_link("fore"));
        assert_eq!(
            e,
            "tool_link `upper` is not below base_link `fore`: the path up from the tool \
             reaches `world` without passing the base"
        );
        // One movable joint.
        let e = error(&urdf, &options("upper"));
        assert_eq!(
            e,
            "chain from `world` to `upper`: the chain has 1 movable joints (shoulder); \
             2 to 7 are supported"
        );
        // A joint type not supported, on the chain.
        let planar = urdf.replace(
            r#"name="elbow" type="continuous""#,
            r#"name="elbow" type="floating""#,
        );
        let e = error(&planar, &options("tool"));
        assert!(
            e.starts_with("joint `elbow` is floating: only revolute"),
            "{e}"
        );
        assert!(e.ends_with("on the chain"), "{e}");
        // ... and off it.
        let planar = urdf.replace(r#"type="prismatic""#, r#"type="planar""#);
        let e = error(&planar, &options("tool"));
        assert!(e.starts_with("joint `finger_joint` is planar"), "{e}");
        // A link with two parents.
        let two = urdf.replace(
            "</robot>",
            r#"<joint name="again" type="fixed"><parent link="world"/><child link="fore"/></joint></robot>"#,
        );
        assert_eq!(
            error(&two, &options("tool")),
            "link `fore` is the child of two joints, `elbow` and `again`: not a tree"
        );
        // A joint naming a missing link.
        let missing = urdf.replace(r#"<child link="finger"/>"#, r#"<child link="fingr"/>"#);
        assert_eq!(
            error(&missing, &options("tool")),
            "joint `finger_joint` names child link `fingr`, which is not in the URDF"
        );
        // A zero axis.
        let zero = urdf.replace(r#"<axis xyz="0 0 2"/>"#, r#"<axis xyz="0 0 0"/>"#);
        assert!(
            error(&zero, &options("tool")).starts_with("joint `shoulder` has axis [0.0, 0.0, 0.0]")
        );
        // A mimic joint on the chain.
        let mimic = urdf.replace(
            r#"<origin xyz="0.2 0 0"/><axis xyz="0 0 1"/>"#,
            r#"<origin xyz="0.2 0 0"/><axis xyz="0 0 1"/><mimic joint="shoulder"/>"#,
        );
        assert_eq!(
            error(&mimic, &options("tool")),
            "joint `elbow` on the chain mimics `shoulder`: coupled joints are not supported"
        );
        // A negative mass.
        let negative = urdf.replace(r#"<mass value="3"/>"#, r#"<mass value="-3"/>"#);
        assert_eq!(
            error(&negative, &options("tool")),
            "link `upper`: mass -3 is negative or not finite"
        );
        // Two roots.
        let roots = urdf.replace(
            r#"<link name="finger"/>"#,
            r#"<link name="finger"/><link name="stray"/>"#,
        );
        assert_eq!(
            error(&roots, &options("tool")),
            "the URDF has 2 root links (world, stray); name the base with base_link"
        );
        // A loop (every link of it has one parent).
        let looped = urdf.replace(
            "</robot>",
            r#"<link name="a"/><link name="b"/>
               <joint name="ab" type="fixed"><parent link="a"/><child link="b"/></joint>
               <joint name="ba" type="fixed"><parent link="b"/><child link="a"/></joint></robot>"#,
        );
        assert!(error(&looped, &options("tool")).ends_with("form a loop: not a tree"));
        // Two joints of one name.
        let twice = urdf.replace(r#"name="cover""#, r#"name="shoulder""#);
        assert_eq!(
            error(&twice, &options("tool")),
            "the URDF has two joints named `shoulder`"
        );
        // Not a URDF.
        assert!(error("<robot", &options("tool")).starts_with("cannot parse URDF: "));
    }
}
