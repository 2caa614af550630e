//! The plausibility limit follows the wall (issue 21, item 3): on the
//! compliant wall at 1e4 N/m, 10 N presses the tool 1 mm in (1.3 mm at the
//! transfer's peak), which the rigid wall's 1 mm bound
//! (`controller.max_constraint_error_m`) refused. The limit derived from
//! `[plant.contact]` (3 x 1 mm + 1 mm) lets every state through; one set
//! with `controller.max_penetration_m` refuses the deeper states and names
//! itself. Real processes in lockstep, own instances, no timing asserts.

mod support;

use support::*;

/// robust-case1 at 1e4 N/m from the wall itself (no gap, so that nothing
/// is off it but the penetration), the rigid wall's 1 mm bound, and a
/// single implausible state stopping the run.
const OVERLAY: &str = "[plant]\ninitial_gap_m = 0.0\n[plant.contact]\nstiffness_n_per_m = 1e4\n\
[controller]\nmax_constraint_error_m = 0.001\nimplausible_states_to_fault = 1\n";

fn run_args(config: &str) -> Vec<&str> {
    vec![
        "run",
        "--lockstep",
        "--json",
        "--preset",
        "robust-case1",
        "--config",
        config,
        "--duration",
        "3",
        "--from",
        "1",
    ]
}

#[test]
fn a_compliant_wall_at_1e4_n_per_m_is_entered_past_the_rigid_bound_and_accepted() {
    let _ipc = shared();
    let scratch = Scratch::new(&instance("depth-derived"));
    let config = scratch.write("wall.toml", OVERLAY);
    let run = run_ok(&scratch, "run", NNCOMP, &run_args(&config));
    let s = run.json();
    assert_eq!(u64_of(&s, "states_rejected_implausible"), 0, "{s}");
    assert_eq!(u64_of(&s, "contacts_made"), 1, "{s}");
    assert_eq!(u64_of(&s, "contacts_lost"), 0, "{s}");
    // The peak force is the peak depth times 1e4 N/m: past 1 mm, which the
    // rigid bound refuses.
    let peak = s["force_peak_n"].as_f64().expect("force_peak_n");
    assert!(peak > 10.5, "the tool went {:.2} mm deep only", peak / 10.0);
}

#[test]
fn a_configured_penetration_limit_refuses_a_deeper_state_and_names_itself() {
    let _ipc = shared();
    let scratch = Scratch::new(&instance("depth-configured"));
    let config = scratch.write(
        "wall.toml",
        &format!("{OVERLAY}max_penetration_m = 0.001\n"),
    );
    let mut run = Proc::spawn(&scratch, "run", NNCOMP, &run_args(&config));
    run.wait_for_code(1);
    let s = run.json();
    let error = s["error"].as_str().unwrap_or_default();
    assert!(
        error.contains("m into the wall, past controller.max_penetration_m = 0.001"),
        "{}",
        run.dump()
    );
}
