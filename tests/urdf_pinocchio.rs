//! `nncomp model` against Pinocchio, the field's reference library, on the
//! UR5 and the Panda that PyPI's `example-robot-data` ships and on the
//! repo's tests/urdf/mixed_chain.urdf (continuous and prismatic joints, a
//! rotated base, locked side branches, a tool offset, a link and a joint
//! of one name): every quantity at 1000 random states per case, within
//! 1e-9 relative or 1e-12 absolute, element by element.
//!
//! The states go to `nncomp model --states FILE` and to
//! tests/python/pinocchio_model.py (Pinocchio's own calls: buildReducedModel,
//! crba, rnea, computeGeneralizedGravity, computeFrameJacobian and
//! getFrameClassicalAcceleration with LOCAL_WORLD_ALIGNED) at once; both
//! print one JSON object per state with the same keys. Each test prints
//! the worst errors per quantity (`cargo test --release --test
//! urdf_pinocchio -- --nocapture` shows them).
//!
//! Needs `python3` with `pin` and `example-robot-data` (the versions of
//! [`PIN_VERSION`], [`ROBOT_DATA_VERSION`]). Without them these tests fail,
//! unless `NNCOMP_SKIP_PINOCCHIO=1` is set, in which case they print that
//! they were skipped.

mod support;

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::sync::OnceLock;
use std::time::Instant;

use nncomp::model::urdf::ModelQuantities;
use nncomp_core::random::SplitMix64;
use serde_json::Value;
use support::{Scratch, NNCOMP};

/// The Pinocchio the agreement was measured with (docs/ROBOTS.md).
const PIN_VERSION: &str = "4.1.0";
/// The example-robot-data whose URDFs are compared.
const ROBOT_DATA_VERSION: &str = "6.0.0";
/// States per case.
const STATES: usize = 1000;
/// Pass when `|ours - theirs| <= ABSOLUTE` or `<= RELATIVE * |theirs|`.
const RELATIVE: f64 = 1e-9;
const ABSOLUTE: f64 = 1e-12;

fn script() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/python/pinocchio_model.py")
}

/// example-robot-data's robots/ directory, once Pinocchio answered; panics
/// with what to install when it does not; `None` when told to skip.
fn robots_dir(test: &str) -> Option<PathBuf> {
    if std::env::var("NNCOMP_SKIP_PINOCCHIO").as_deref() == Ok("1") {
        eprintln!("{test}: skipped (NNCOMP_SKIP_PINOCCHIO=1)");
        return None;
    }
    static PROBE: OnceLock<Result<PathBuf, String>> = OnceLock::new();
    let probe = PROBE.get_or_init(|| {
        let out = Command::new("python3")
            .arg(script())
            .arg("--robots-dir")
            .output()
            .map_err(|e| format!("cannot run python3: {e}"))?;
        if !out.status.success() {
            return Err(format!(
                "`python3 tests/python/pinocchio_model.py --robots-dir` failed: {}",
                String::from_utf8_lossy(&out.stderr).trim()
            ));
        }
        let v: Value = serde_json::from_slice(&out.stdout).map_err(|e| e.to_string())?;
        let (pin, data) = (&v["pin"], &v["example-robot-data"]);
        if pin != PIN_VERSION || data != ROBOT_DATA_VERSION {
            eprintln!(
                "note: python3 has pin {pin} and example-robot-data {data}; the agreement \
                 in docs/ROBOTS.md was measured with {PIN_VERSION} and {ROBOT_DATA_VERSION}"
            );
        }
        Ok(PathBuf::from(v["robots_dir"].as_str().unwrap_or_default()))
    });
    match probe {
        Ok(dir) => Some(dir.clone()),
        Err(problem) => panic!(
            "{test}: {problem}. Run `python3 -m pip install pin=={PIN_VERSION} \
             example-robot-data=={ROBOT_DATA_VERSION}` (or set NNCOMP_SKIP_PINOCCHIO=1 to \
             skip this test)"
        ),
    }
}

/// One chain to compare.
struct Case {
    name: &'static str,
    /// Under example-robot-data's robots/ (`true`) or this repo.
    shipped: bool,
    urdf: &'static str,
    base_link: &'static str,
    tool_link: &'static str,
    /// Extra arguments for both sides (tool offset, gravity).
    extra: &'static [&'static str],
    joints: &'static [&'static str],
}

/// The worst errors of one quantity over all states.
#[derive(Default)]
struct Worst {
    /// max |ours - theirs| over every element.
    absolute: f64,
    /// max over states of ||ours - theirs||_inf / ||theirs||_inf.
    relative: f64,
    /// Elements outside the tolerance, with where.
    failures: Vec<String>,
}

fn numbers(v: &Value, out: &mut Vec<f64>) {
    match v {
        Value::Array(items) => items.iter().for_each(|x| numbers(x, out)),
        Value::Number(n) => out.push(n.as_f64().expect("a number")),
        other => panic!("not a number: {other}"),
    }
}

fn compare(case: &Case) {
    let Some(robots) = robots_dir(case.name) else {
        return;
    };
    let started = Instant::now();
    let urdf = if case.shipped {
        robots.join(case.urdf)
    } else {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(case.urdf)
    };
    let scratch = Scratch::new(&format!(
        "urdf-pinocchio-{}-{}",
        case.name,
        std::process::id()
    ));
    let n = case.joints.len();
    let mut rng = SplitMix64(0x5eed ^ n as u64);
    let mut states = String::new();
    for _ in 0..STATES {
        let draw = |rng: &mut SplitMix64, half: f64| -> Vec<f64> {
            (0..n)
                .map(|_| (2.0 * rng.next_unit() - 1.0) * half)
                .collect()
        };
        let q = draw(&mut rng, std::f64::consts::PI);
        let dq = draw(&mut rng, 3.0);
        states.push_str(&serde_json::json!({ "q": q, "dq": dq }).to_string());
        states.push('\n');
    }
    let states = scratch.write("states.jsonl", &states);
    let common = |c: &mut Command| {
        c.arg("--urdf")
            .arg(&urdf)
            .args(["--base-link", case.base_link, "--tool-link", case.tool_link])
            .args(case.extra)
            .args(["--states", &states])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
    };
    let mut ours = Command::new(NNCOMP);
    ours.arg("model");
    common(&mut ours);
    let mut theirs = Command::new("python3");
    theirs.arg(script());
    common(&mut theirs);
    let ours = ours.spawn().expect("start nncomp model");
    let theirs = theirs.spawn().expect("start the Pinocchio script");
    let (ours, theirs) = (
        ours.wait_with_output().expect("nncomp model"),
        theirs.wait_with_output().expect("the Pinocchio script"),
    );
    for (who, out) in [("nncomp model", &ours), ("pinocchio_model.py", &theirs)] {
        assert!(
            out.status.success(),
            "{}: {who} failed: {}",
            case.name,
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let ours: Vec<&str> = std::str::from_utf8(&ours.stdout)
        .expect("utf-8")
        .lines()
        .collect();
    let theirs: Vec<&str> = std::str::from_utf8(&theirs.stdout)
        .expect("utf-8")
        .lines()
        .collect();
    assert_eq!(ours.len(), STATES, "{}: nncomp model's lines", case.name);
    assert_eq!(theirs.len(), STATES, "{}: Pinocchio's lines", case.name);

    let mut worst: BTreeMap<String, Worst> = BTreeMap::new();
    for (s, (a, b)) in ours.iter().zip(&theirs).enumerate() {
        // Both sides print exactly the keys of `nncomp model --json`.
        let parsed_a: ModelQuantities = serde_json::from_str(a).expect("nncomp's keys");
        let parsed_b: ModelQuantities = serde_json::from_str(b).expect("Pinocchio's keys");
        assert_eq!(
            parsed_a.joints, case.joints,
            "{}: nncomp's joints",
            case.name
        );
        assert_eq!(
            parsed_b.joints, case.joints,
            "{}: Pinocchio's joints",
            case.name
        );
        let (a, b): (Value, Value) = (
            serde_json::from_str(a).expect("JSON"),
            serde_json::from_str(b).expect("JSON"),
        );
        for (key, value) in a.as_object().expect("an object") {
            if key == "joints" {
                continue;
            }
            let (mut x, mut y) = (Vec::new(), Vec::new());
            numbers(value, &mut x);
            numbers(&b[key], &mut y);
            assert_eq!(x.len(), y.len(), "{}: {key} sizes", case.name);
            let w = worst.entry(key.clone()).or_default();
            let scale = y.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
            let mut largest = 0.0_f64;
            for (i, (xi, yi)) in x.iter().zip(&y).enumerate() {
                let e = (xi - yi).abs();
                largest = largest.max(e);
                if !(e <= ABSOLUTE || e <= RELATIVE * yi.abs()) {
                    w.failures.push(format!(
                        "state {s}, element {i}: nncomp {xi:e}, Pinocchio {yi:e}"
                    ));
                }
            }
            w.absolute = w.absolute.max(largest);
            if scale > 0.0 {
                w.relative = w.relative.max(largest / scale);
            }
        }
    }
    let elapsed = started.elapsed().as_secs_f64();
    let mut report = format!(
        "{}: {} joints, {STATES} states, {elapsed:.2} s; worst |nncomp - Pinocchio| per quantity \
         (absolute; relative = max over states of max|diff| / max|Pinocchio|):\n",
        case.name, n
    );
    for (key, w) in &worst {
        report.push_str(&format!(
            "  {key:<18} {:>9.2e} abs  {:>9.2e} rel\n",
            w.absolute, w.relative
        ));
    }
    println!("{report}");
    let failures: Vec<String> = worst
        .iter()
        .flat_map(|(k, w)| w.failures.iter().take(3).map(move |f| format!("{k}: {f}")))
        .collect();
    assert!(
        failures.is_empty(),
        "{report}outside {RELATIVE:e} relative and {ABSOLUTE:e} absolute:\n{}",
        failures.join("\n")
    );
}

#[test]
fn ur5_to_tool0_agrees_with_pinocchio() {
    compare(&Case {
        name: "ur5",
        shipped: true,
        urdf: "ur_description/urdf/ur5_robot.urdf",
        base_link: "base_link",
        tool_link: "tool0",
        extra: &[],
        joints: &[
            "shoulder_pan_joint",
            "shoulder_lift_joint",
            "elbow_joint",
            "wrist_1_joint",
            "wrist_2_joint",
            "wrist_3_joint",
        ],
    });
}

#[test]
fn panda_to_its_tcp_without_fingers_agrees_with_pinocchio() {
    // The tool point 0.1034 m out of panda_hand (the URDF's panda_hand_tcp),
    // the two finger joints locked.
    compare(&Case {
        name: "panda",
        shipped: true,
        urdf: "panda_description/urdf/panda.urdf",
        base_link: "panda_link0",
        tool_link: "panda_hand",
        extra: &["--tool-offset", "0,0,0.1034"],
        joints: &[
            "panda_joint1",
            "panda_joint2",
            "panda_joint3",
            "panda_joint4",
            "panda_joint5",
            "panda_joint6",
            "panda_joint7",
        ],
    });
}

#[test]
fn ur5_from_its_shoulder_with_tilted_gravity_agrees_with_pinocchio() {
    // A base that is not the root: the joint above it is not in the model.
    compare(&Case {
        name: "ur5-shoulder",
        shipped: true,
        urdf: "ur_description/urdf/ur5_robot.urdf",
        base_link: "shoulder_link",
        tool_link: "wrist_3_link",
        extra: &["--gravity", "1.5,-2.0,-9.3"],
        joints: &[
            "shoulder_lift_joint",
            "elbow_joint",
            "wrist_1_joint",
            "wrist_2_joint",
            "wrist_3_joint",
        ],
    });
}

#[test]
fn mixed_chain_agrees_with_pinocchio() {
    compare(&Case {
        name: "mixed-chain",
        shipped: false,
        urdf: "tests/urdf/mixed_chain.urdf",
        base_link: "base",
        tool_link: "tool",
        extra: &[
            "--tool-offset",
            "0.01,-0.02,0.05",
            "--gravity",
            "0.3,0.4,-9.7",
        ],
        joints: &["j1", "j2_slide", "j3_spin", "l3", "j5_spin"],
    });
}

#[test]
fn mixed_chain_to_a_link_named_like_a_joint_agrees_with_pinocchio() {
    // Tool link `l3`, whose child joint is also called `l3`: the link's
    // frame, not the joint's; everything past it is welded to it.
    compare(&Case {
        name: "mixed-chain-l3",
        shipped: false,
        urdf: "tests/urdf/mixed_chain.urdf",
        base_link: "world",
        tool_link: "l3",
        extra: &[],
        joints: &["j1", "j2_slide", "j3_spin"],
    });
}
