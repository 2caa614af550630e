//! A URDF arm's nominal model (`[robot] model = "urdf"`): the URDF's chain
//! with every body's mass and inertia times `controller.nominal_inertia_scale`,
//! then the bodies `[controller.nominal_links.<joint>]` names replaced by
//! their own values (what `nncomp identify` writes). The kinematics are
//! the URDF's either way: both sides know them exactly.

use std::collections::BTreeMap;

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use nncomp_core::config_error::ConfigError;
use nncomp_core::model::chain::ChainDescription;
use nncomp_core::model::spatial::RigidInertia;

/// One body of the nominal model in place of the URDF's: the body the
/// joint moves, everything welded to it included, in that joint's frame
/// (the URDF's child link frame), with the URDF's `<inertial>` numbers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkInertia {
    /// Mass, kg. Range > 0.
    pub mass_kg: f64,
    /// Centre of mass in the body's frame, m.
    pub com_m: [f64; 3],
    /// Rotational inertia about the centre of mass, in the body frame's
    /// axes: `[ixx, iyy, izz, ixy, ixz, iyz]`, kg m^2 (the URDF's
    /// `<inertia>` attributes, reordered).
    pub inertia_kg_m2: [f64; 6],
}

impl LinkInertia {
    /// The body as the chain stores it.
    pub fn rigid(&self) -> RigidInertia {
        let [xx, yy, zz, xy, xz, yz] = self.inertia_kg_m2;
        RigidInertia::from_centre_of_mass(
            self.mass_kg,
            Vector3::from(self.com_m),
            Matrix3::new(xx, xy, xz, xy, yy, yz, xz, yz, zz),
        )
    }

    /// The keys of a body (`None` for a body without mass, which has no
    /// centre of mass).
    pub fn of(body: &RigidInertia) -> Option<Self> {
        if body.mass.is_nan() || body.mass <= 0.0 {
            return None;
        }
        let c = body.first_moment / body.mass;
        let i = body.rotational - body.mass * (c.dot(&c) * Matrix3::identity() - c * c.transpose());
        Some(Self {
            mass_kg: body.mass,
            com_m: [c.x, c.y, c.z],
            inertia_kg_m2: [
                i[(0, 0)],
                i[(1, 1)],
                i[(2, 2)],
                i[(0, 1)],
                i[(0, 2)],
                i[(1, 2)],
            ],
        })
    }
}

/// The nominal chain of `description` (module docs): scaled by `scale`,
/// then the bodies of `links` replaced. A name that is not one of the
/// chain's joints, a mass that is not positive or a number that is not
/// finite is refused with the key. Set-up only.
pub fn nominal_chain(
    description: &ChainDescription,
    scale: f64,
    links: &BTreeMap<String, LinkInertia>,
) -> Result<ChainDescription, ConfigError> {
    let mut chain = description.with_inertia_scaled(scale);
    for (name, body) in links {
        let Some(link) = chain.links.iter_mut().find(|l| &l.name == name) else {
            let joints: Vec<&str> = description.links.iter().map(|l| l.name.as_str()).collect();
            return Err(ConfigError::OutOfRange {
                key: "controller.nominal_links",
                value: format!("`{name}`"),
                expected: format!(
                    "is not a movable joint of the chain: the bodies are named by their joints, \
                     base to tool: {}",
                    joints.join(", ")
                ),
            });
        };
        let finite = body
            .com_m
            .iter()
            .chain(body.inertia_kg_m2.iter())
            .all(|v| v.is_finite());
        if !(body.mass_kg > 0.0 && body.mass_kg.is_finite() && finite) {
            return Err(ConfigError::OutOfRange {
                key: "controller.nominal_links",
                value: format!(
                    "`{name}`: mass_kg = {}, com_m = {:?}, inertia_kg_m2 = {:?}",
                    body.mass_kg, body.com_m, body.inertia_kg_m2
                ),
                expected: "needs a mass > 0 and finite numbers".into(),
            });
        }
        link.inertia = body.rigid();
    }
    Ok(chain)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_body_round_trips_through_its_keys() {
        let body = LinkInertia {
            mass_kg: 2.5,
            com_m: [0.1, -0.02, 0.3],
            inertia_kg_m2: [0.02, 0.03, 0.015, 0.001, -0.002, 0.0005],
        };
        let back = LinkInertia::of(&body.rigid()).expect("has mass");
        assert!((back.mass_kg - body.mass_kg).abs() < 1e-15);
        for k in 0..3 {
            assert!((back.com_m[k] - body.com_m[k]).abs() < 1e-14);
        }
        for k in 0..6 {
            assert!((back.inertia_kg_m2[k] - body.inertia_kg_m2[k]).abs() < 1e-14);
        }
    }
}
