//! `nncomp model` on the command line: the JSON keys of issue 20 and
//! docs/ROBOTS.md, the table, the many-states mode, and bad arguments
//! (exit 2, the argument named). The numbers themselves are checked
//! against Pinocchio in tests/urdf_pinocchio.rs.

mod support;

use std::io::Write;
use std::process::{Command, Output, Stdio};

use serde_json::Value;
use support::NNCOMP;

const URDF: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/urdf/mixed_chain.urdf");

fn model(args: &[&str]) -> Output {
    Command::new(NNCOMP)
        .arg("model")
        .args(["--urdf", URDF])
        .args(args)
        .output()
        .expect("run nncomp model")
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn json_has_exactly_the_documented_keys_and_sizes() {
    let out = model(&[
        "--base-link",
        "base",
        "--tool-link",
        "tool",
        "--q",
        "0.1,-0.05,1.0,-0.4,2.5",
        "--dq",
        "0.3,0.1,-1,0.2,0.5",
        "--json",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let v: Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    let keys: Vec<&str> = v
        .as_object()
        .expect("an object")
        .keys()
        .map(String::as_str)
        .collect();
    let mut expected = vec![
        "joints",
        "mass_matrix",
        "bias",
        "gravity",
        "tool_position_m",
        "tool_rotation",
        "jacobian",
        "jacobian_dot_qdot",
    ];
    expected.sort_unstable();
    let mut sorted = keys.clone();
    sorted.sort_unstable();
    assert_eq!(sorted, expected);
    let len = |k: &str| v[k].as_array().expect(k).len();
    assert_eq!(
        v["joints"],
        serde_json::json!(["j1", "j2_slide", "j3_spin", "l3", "j5_spin"])
    );
    assert_eq!(
        (
            len("mass_matrix"),
            v["mass_matrix"][0].as_array().unwrap().len()
        ),
        (5, 5)
    );
    assert_eq!((len("bias"), len("gravity")), (5, 5));
    assert_eq!((len("tool_position_m"), len("tool_rotation")), (3, 3));
    assert_eq!(
        (len("jacobian"), v["jacobian"][0].as_array().unwrap().len()),
        (6, 5)
    );
    assert_eq!(len("jacobian_dot_qdot"), 6);
}

#[test]
fn the_table_names_the_chain_and_the_locked_joints() {
    // --dq defaults to zeros: then bias equals gravity.
    let out = model(&["--tool-link", "tool", "--q", "0,0,0,0,0"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("chain world -> tool, 5 joints"), "{text}");
    assert!(
        text.contains("locked at 0 (off the chain): side_joint, finger_joint"),
        "{text}"
    );
    for needle in [
        "j2_slide",
        "prismatic",
        "continuous",
        "mass_matrix",
        "jacobian_dot_qdot",
    ] {
        assert!(text.contains(needle), "{needle} missing:\n{text}");
    }
}

#[test]
fn many_states_give_one_line_each_equal_to_single_calls() {
    let single = model(&[
        "--tool-link",
        "tool",
        "--q",
        "0.1,0.2,0.3,0.4,0.5",
        "--dq",
        "1,0,0,0,-1",
        "--json",
    ]);
    assert!(single.status.success(), "{}", stderr(&single));
    let mut child = Command::new(NNCOMP)
        .args([
            "model",
            "--urdf",
            URDF,
            "--tool-link",
            "tool",
            "--states",
            "-",
        ])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start nncomp model");
    child
        .stdin
        .take()
        .expect("stdin")
        .write_all(b"{\"q\":[0.1,0.2,0.3,0.4,0.5],\"dq\":[1,0,0,0,-1]}\n\n{\"q\":[0,0,0,0,0]}\n")
        .expect("write states");
    let out = child.wait_with_output().expect("nncomp model");
    assert!(out.status.success(), "{}", stderr(&out));
    let text = String::from_utf8_lossy(&out.stdout);
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 2, "{text}");
    assert_eq!(lines[0], String::from_utf8_lossy(&single.stdout).trim_end());
}

#[test]
fn bad_arguments_exit_2_naming_the_argument() {
    let cases: [(&[&str], &[&str]); 7] = [
        (
            &["--tool-link", "tool", "--q", "0,0,0,0"],
            &["--q", "4 values", "5 joints", "j1, j2_slide"],
        ),
        (
            &["--tool-link", "tool", "--q", "0,0,0,0,0", "--dq", "1"],
            &["--dq", "1 values"],
        ),
        (
            &["--tool-link", "hand", "--q", "0,0"],
            &["--tool-link", "`hand`", "its links are: world, base"],
        ),
        (
            &["--base-link", "l5", "--tool-link", "l1", "--q", "0"],
            &["--tool-link/--base-link", "not below"],
        ),
        (
            &["--tool-link", "l1", "--q", "0"],
            &["1 movable joints (j1)", "2 to 7"],
        ),
        (
            &[
                "--tool-link",
                "tool",
                "--q",
                "0,0,0,0,0",
                "--gravity",
                "0,-9.81",
            ],
            &["--gravity", "x,y,z"],
        ),
        (
            &["--tool-link", "tool", "--q", "0,zero,0,0,0"],
            &["--q", "zero"],
        ),
    ];
    for (args, needles) in cases {
        let out = model(args);
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        for needle in needles {
            assert!(err.contains(needle), "{args:?}: `{needle}` not in: {err}");
        }
    }
    let missing = Command::new(NNCOMP)
        .args([
            "model",
            "--urdf",
            "/nonexistent.urdf",
            "--tool-link",
            "t",
            "--q",
            "0,0",
        ])
        .output()
        .expect("run");
    assert_eq!(missing.status.code(), Some(2));
    assert!(stderr(&missing).contains("--urdf /nonexistent.urdf: cannot read URDF"));
}
