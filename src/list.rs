//! `nncomp list`: the instances on this machine, from iceoryx2's node list.
//! Every role opens one node named `nncomp-<role>-<instance>` (the
//! transport's naming), so the list needs nothing from the processes
//! themselves and also shows the nodes of processes that died.

use std::collections::BTreeMap;

use iceoryx2::node::{Node, NodeState, NodeView};
use iceoryx2::prelude::CallbackProgression;
use serde::Serialize;

use crate::transport::Svc;

/// The roles a node of this project can have, longest first (so that
/// `state-monitor` is not read as `monitor`... of instance `state-...`).
const ROLES: [&str; 4] = ["state-monitor", "controller", "monitor", "plant"];

/// One node of an instance.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct NodeEntry {
    /// `plant`, `controller`, `monitor` or `state-monitor`.
    pub role: String,
    /// The process that created the node, if iceoryx2 can tell.
    pub pid: Option<i32>,
    /// Whether its process is alive (a dead one left its resources behind;
    /// the next node created cleans them up).
    pub alive: bool,
}

/// One instance and its nodes.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct InstanceEntry {
    /// The instance name (`nncomp/<instance>/...`).
    pub instance: String,
    /// Its nodes, by role.
    pub nodes: Vec<NodeEntry>,
}

/// `(role, instance)` of a node name `nncomp-<role>-<instance>`.
fn parse(name: &str) -> Option<(&'static str, &str)> {
    let rest = name.strip_prefix("nncomp-")?;
    ROLES.iter().find_map(|role| {
        rest.strip_prefix(role)
            .and_then(|r| r.strip_prefix('-'))
            .filter(|instance| !instance.is_empty())
            .map(|instance| (*role, instance))
    })
}

/// The instances with at least one node on this machine, by name.
pub fn instances() -> Vec<InstanceEntry> {
    let mut by_instance: BTreeMap<String, Vec<NodeEntry>> = BTreeMap::new();
    let config = crate::transport::iceoryx2_config();
    let _ = Node::<Svc>::list(config, |state| {
        let (view_name, id, alive) = match &state {
            NodeState::Alive(view) => (
                view.details().as_ref().map(|d| d.name().to_string()),
                *view.id(),
                true,
            ),
            NodeState::Dead(view) => (
                view.details().as_ref().map(|d| d.name().to_string()),
                *view.id(),
                false,
            ),
            _ => return CallbackProgression::Continue,
        };
        if let Some((role, instance)) = view_name.as_deref().and_then(parse) {
            by_instance
                .entry(instance.to_owned())
                .or_default()
                .push(NodeEntry {
                    role: role.to_owned(),
                    pid: id.pid::<Svc>().ok().map(|p| p.value()),
                    alive,
                });
        }
        CallbackProgression::Continue
    });
    by_instance
        .into_iter()
        .map(|(instance, mut nodes)| {
            nodes.sort_by(|a, b| a.role.cmp(&b.role).then(a.pid.cmp(&b.pid)));
            InstanceEntry { instance, nodes }
        })
        .collect()
}

/// The list as text: one line per instance.
pub fn text(entries: &[InstanceEntry]) -> String {
    if entries.is_empty() {
        return "no nncomp instance on this machine\n".to_owned();
    }
    let mut out = String::new();
    for e in entries {
        let nodes: Vec<String> = e
            .nodes
            .iter()
            .map(|n| {
                let pid = n.pid.map_or("?".to_owned(), |p| p.to_string());
                let state = if n.alive { "alive" } else { "dead" };
                format!("{} (pid {pid}, {state})", n.role)
            })
            .collect();
        out.push_str(&format!("{:<40} {}\n", e.instance, nodes.join(", ")));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn node_names_split_into_role_and_instance() {
        assert_eq!(parse("nncomp-plant-lab1"), Some(("plant", "lab1")));
        assert_eq!(
            parse("nncomp-state-monitor-run-1-2"),
            Some(("state-monitor", "run-1-2"))
        );
        assert_eq!(parse("nncomp-monitor-x"), Some(("monitor", "x")));
        assert_eq!(parse("nncomp-controller-"), None);
        assert_eq!(parse("other-plant-x"), None);
    }
}
