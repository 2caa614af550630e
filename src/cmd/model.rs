//! `nncomp model`: a URDF robot's model at a joint state, to debug a URDF
//! and to compare with other libraries (docs/ROBOTS.md); with `--preset`,
//! the robot of an experiment, and with `--start` the configuration its
//! runs start from (what a foreign simulator needs to start where
//! nncomp-plant does: docs/BRIDGE.md).

use std::io::{BufRead, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::Args;
use serde::{Deserialize, Serialize};

use nncomp::experiment::Config;
use nncomp::model::chain::ChainDescription;
use nncomp::model::constrained_arm::{ConstrainedArm, ConstrainedArmError};
use nncomp::model::spatial::Placement;
use nncomp::model::urdf::{ModelQuantities, StateError, UrdfError, UrdfModel, UrdfOptions};
use nncomp::settings::{RobotConfig, RobotModel};
use nncomp_core::arm_setup::{with_arm, ArmVisitor};
use nncomp_core::cli as files;

#[derive(Args)]
pub(crate) struct ModelArgs {
    /// The robot's URDF file (meshes are not read).
    #[arg(long, required_unless_present = "preset")]
    urdf: Option<PathBuf>,
    /// The link whose frame carries the tool point: the chain's end.
    #[arg(long, required_unless_present = "preset")]
    tool_link: Option<String>,
    /// The fixed base: the chain's start and the frame of every result
    /// (default: the URDF's root link).
    #[arg(long)]
    base_link: Option<String>,
    /// The tool point in the tool link's frame, m: x,y,z (default: its origin).
    #[arg(long, value_parser = vector3, allow_hyphen_values = true)]
    tool_offset: Option<[f64; 3]>,
    /// The robot of an experiment instead (`[robot] model = "urdf"`): its
    /// URDF, base and tool links, tool offset and gravity.
    #[arg(long, conflicts_with_all = ["urdf", "tool_link", "base_link", "tool_offset", "gravity"])]
    preset: Option<String>,
    /// A TOML file layered over --preset.
    #[arg(long, requires = "preset")]
    config: Option<PathBuf>,
    /// Print where the experiment's runs start (the inverse kinematics
    /// from `[robot] home_q_rad`, then `[plant] initial_gap_m` off the
    /// surface) as one JSON object, instead of the model at --q.
    #[arg(long, requires = "preset", conflicts_with_all = ["q", "dq", "states", "json"])]
    start: bool,
    /// Joint positions, base to tool, rad (m for prismatic joints): a,b,...
    #[arg(
        long,
        value_delimiter = ',',
        allow_hyphen_values = true,
        required_unless_present_any = ["states", "start"]
    )]
    q: Vec<f64>,
    /// Joint velocities, rad/s or m/s: a,b,... (default: zeros).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    dq: Vec<f64>,
    /// Gravity in the base frame, m/s^2: x,y,z (default 0,0,-9.81).
    #[arg(long, value_parser = vector3, allow_hyphen_values = true)]
    gravity: Option<[f64; 3]>,
    /// Many states: a file (`-` for standard input) with one JSON object
    /// {"q": [...], "dq": [...]} per line; prints one JSON object per line.
    #[arg(long, conflicts_with_all = ["q", "dq", "json"])]
    states: Option<PathBuf>,
    /// Print one JSON object (the keys of docs/ROBOTS.md) instead of the table.
    #[arg(long)]
    json: bool,
}

fn vector3(text: &str) -> Result<[f64; 3], String> {
    let values: Vec<f64> = text
        .split(',')
        .map(|v| v.trim().parse::<f64>().map_err(|e| format!("`{v}`: {e}")))
        .collect::<Result<_, _>>()?;
    match values.as_slice() {
        [x, y, z] if values.iter().all(|v| v.is_finite()) => Ok([*x, *y, *z]),
        _ => Err(format!("expected three finite numbers x,y,z, got `{text}`")),
    }
}

/// `nncomp model`: loads the URDF, evaluates, prints. Exit 2 for a bad
/// argument, a URDF that gives no model or a bad state.
pub(crate) fn model(args: &ModelArgs) -> ExitCode {
    match run(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("nncomp model: {message}");
            ExitCode::from(2)
        }
    }
}

fn run(args: &ModelArgs) -> Result<(), String> {
    let model = match &args.preset {
        Some(name) => {
            let config = experiment_robot(name, args.config.as_deref())?;
            if args.start {
                return print_start(&config);
            }
            preset_model(&config.robot)?
        }
        None => file_model(args)?,
    };
    if let Some(states) = &args.states {
        return many_states(&model, states);
    }
    let dq = if args.dq.is_empty() {
        vec![0.0; model.joints.len()]
    } else {
        args.dq.clone()
    };
    let at = model.quantities(&args.q, &dq).map_err(|e| match e {
        StateError::WrongLength { what, .. } | StateError::NotFinite { what, .. } => {
            format!("--{what}: {e}")
        }
    })?;
    if args.json {
        println!("{}", serde_json::to_string(&at).map_err(|e| e.to_string())?);
    } else {
        print!("{}", table(&model, &args.q, &dq, &at));
    }
    Ok(())
}

/// The model of `--urdf` and its options.
fn file_model(args: &ModelArgs) -> Result<UrdfModel, String> {
    let urdf = args.urdf.as_ref().expect("clap: --urdf unless --preset");
    let options = UrdfOptions {
        base_link: args.base_link.clone(),
        tool_link: args
            .tool_link
            .clone()
            .expect("clap: --tool-link unless --preset"),
        tool_offset_m: args.tool_offset.unwrap_or([0.0; 3]),
        gravity_m_s2: args.gravity.unwrap_or(DEFAULT_GRAVITY_M_S2),
    };
    UrdfModel::from_file(urdf, &options).map_err(|e| format!("{}: {e}", argument_of(&e, urdf)))
}

/// Gravity when none is given, base frame, m/s^2.
const DEFAULT_GRAVITY_M_S2: [f64; 3] = [0.0, 0.0, -9.81];

/// The experiment `name` (with `overlay`), validated, for its URDF robot.
fn experiment_robot(name: &str, overlay: Option<&Path>) -> Result<Config, String> {
    let config = Config::layered(name, overlay).map_err(|e| format!("--preset {name}: {e}"))?;
    if config.robot.model != RobotModel::Urdf {
        return Err(format!(
            "--preset {name}: robot.model is not \"urdf\" (the five-bar has no URDF)"
        ));
    }
    Ok(config)
}

/// The model of an experiment's `[robot]` (built-in or a file).
fn preset_model(robot: &RobotConfig) -> Result<UrdfModel, String> {
    let mut options = UrdfOptions::new(robot.tool_link.clone());
    if !robot.base_link.is_empty() {
        options = options.with_base_link(robot.base_link.clone());
    }
    options.tool_offset_m = robot.tool_offset_m;
    options.gravity_m_s2 = robot.gravity_m_s2.unwrap_or(DEFAULT_GRAVITY_M_S2);
    let model = match robot.urdf.strip_prefix(files::BUILTIN_ROBOT) {
        Some(name) => UrdfModel::parse(
            files::builtin_robot(name).expect("validated with the experiment"),
            &options,
        ),
        None => UrdfModel::from_file(Path::new(&robot.urdf), &options),
    };
    model.map_err(|e| format!("robot.urdf {:?}: {e}", robot.urdf))
}

/// `--start`: the configuration nncomp-plant starts the experiment's arm
/// at, as one JSON object.
#[derive(Serialize)]
struct Start {
    /// The chain's movable joints, base to tool.
    joints: Vec<String>,
    /// `[robot] home_q_rad`, where the inverse kinematics starts from.
    home_q_rad: Vec<f64>,
    /// The start, rad (m): on the surface facing it as `[robot]
    /// tool_orientation` says, then `[plant] initial_gap_m` off it.
    start_q_rad: Vec<f64>,
    /// The tool point at the start, base frame, m.
    tool_position_m: [f64; 3],
    /// The tool link's axes at the start (columns), base frame.
    tool_rotation: [[f64; 3]; 3],
}

fn print_start(config: &Config) -> Result<(), String> {
    /// The arm's home moved off the surface as `ArmSim::new` moves it.
    struct StartOf(f64);
    impl ArmVisitor for StartOf {
        type Output = Result<(Vec<f64>, Placement), ConstrainedArmError>;
        fn visit<const N: usize, const P: usize>(
            self,
            arm: ConstrainedArm<N, P>,
            _description: &ChainDescription,
        ) -> Self::Output {
            let arm = arm.with_home_off_surface(self.0)?;
            let q = arm.home();
            Ok((q.iter().copied().collect(), arm.chain().tool_placement(&q)))
        }
    }
    let (start, joints) = with_arm(
        &config.robot,
        &config.surface,
        StartOf(config.plant.initial_gap_m),
    )
    .map_err(|e| e.to_string())?;
    let (start_q_rad, tool) = start.map_err(|e| format!("plant.initial_gap_m: {e}"))?;
    let r = tool.rotation;
    let start = Start {
        joints,
        home_q_rad: config.robot.home_q_rad.clone(),
        start_q_rad,
        tool_position_m: tool.translation.into(),
        tool_rotation: std::array::from_fn(|i| std::array::from_fn(|j| r[(i, j)])),
    };
    println!(
        "{}",
        serde_json::to_string(&start).map_err(|e| e.to_string())?
    );
    Ok(())
}

/// The command-line argument a load error is about.
fn argument_of(e: &UrdfError, urdf: &Path) -> String {
    match e {
        UrdfError::UnknownLink { role, .. } if *role == "base_link" => "--base-link".to_owned(),
        UrdfError::UnknownLink { .. } => "--tool-link".to_owned(),
        UrdfError::NotBelowBase { .. } | UrdfError::NoSingleRoot { .. } => {
            "--tool-link/--base-link".to_owned()
        }
        _ => format!("--urdf {}", urdf.display()),
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct State {
    q: Vec<f64>,
    #[serde(default)]
    dq: Option<Vec<f64>>,
}

/// `--states`: one JSON line out per line in.
fn many_states(model: &UrdfModel, path: &PathBuf) -> Result<(), String> {
    let name = path.display();
    let input: Box<dyn BufRead> = if path.as_os_str() == "-" {
        Box::new(std::io::stdin().lock())
    } else {
        let file = std::fs::File::open(path).map_err(|e| format!("--states {name}: {e}"))?;
        Box::new(std::io::BufReader::new(file))
    };
    let zeros = vec![0.0; model.joints.len()];
    let mut out = BufWriter::new(std::io::stdout().lock());
    for (i, line) in input.lines().enumerate() {
        let line = line.map_err(|e| format!("--states {name}: {e}"))?;
        if line.trim().is_empty() {
            continue;
        }
        let at_line = |e: &dyn std::fmt::Display| format!("--states {name} line {}: {e}", i + 1);
        let state: State = serde_json::from_str(&line).map_err(|e| at_line(&e))?;
        let at = model
            .quantities(&state.q, state.dq.as_deref().unwrap_or(&zeros))
            .map_err(|e| at_line(&e))?;
        serde_json::to_writer(&mut out, &at).map_err(|e| e.to_string())?;
        writeln!(out).map_err(|e| e.to_string())?;
    }
    out.flush().map_err(|e| e.to_string())
}

/// `x` for a table of 6 decimals: what would print as -0.000000 prints as
/// 0.000000 (the JSON keeps every bit).
fn shown(x: f64) -> f64 {
    if x.abs() < 5e-7 {
        0.0
    } else {
        x
    }
}

/// The readable form: the chain, then each quantity.
fn table(model: &UrdfModel, q: &[f64], dq: &[f64], at: &ModelQuantities) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let g = model.description.gravity_m_s2;
    let _ = writeln!(
        s,
        "robot `{}`: chain {} -> {}, {} joints; gravity ({}, {}, {}) m/s^2 in {}",
        model.robot,
        model.base_link,
        model.tool_link,
        model.joints.len(),
        g[0],
        g[1],
        g[2],
        model.base_link
    );
    if !model.locked_joints.is_empty() {
        let _ = writeln!(
            s,
            "locked at 0 (off the chain): {}",
            model.locked_joints.join(", ")
        );
    }
    let width = model
        .joints
        .iter()
        .map(|(n, _)| n.len())
        .max()
        .unwrap_or(5)
        .max(5);
    let _ = writeln!(
        s,
        "\n  {:<width$}  {:<10}  {:>12}  {:>12}  {:>12}  {:>12}",
        "joint", "kind", "q", "dq", "bias", "gravity"
    );
    for (i, (name, kind)) in model.joints.iter().enumerate() {
        let _ = writeln!(
            s,
            "  {name:<width$}  {:<10}  {:>12.6}  {:>12.6}  {:>12.6}  {:>12.6}",
            kind.urdf_name(),
            shown(q[i]),
            shown(dq[i]),
            shown(at.bias[i]),
            shown(at.gravity[i])
        );
    }
    let _ = writeln!(
        s,
        "  (bias = C(q, q') q' + g(q); N m, or N for prismatic joints)"
    );
    let matrix = |s: &mut String, title: &str, rows: &[Vec<f64>]| {
        let _ = writeln!(s, "\n{title}");
        for row in rows {
            let cells: Vec<String> = row.iter().map(|x| format!("{:>12.6}", shown(*x))).collect();
            let _ = writeln!(s, "  {}", cells.join(" "));
        }
    };
    matrix(&mut s, "mass_matrix M(q):", &at.mass_matrix);
    let p = at.tool_position_m;
    let _ = writeln!(
        s,
        "\ntool_position_m: ({:.6}, {:.6}, {:.6})",
        shown(p[0]),
        shown(p[1]),
        shown(p[2])
    );
    let rotation: Vec<Vec<f64>> = at.tool_rotation.iter().map(|r| r.to_vec()).collect();
    matrix(
        &mut s,
        "tool_rotation (the tool link's axes as columns):",
        &rotation,
    );
    matrix(
        &mut s,
        "jacobian (rows: vx vy vz of the tool point, wx wy wz; base axes):",
        &at.jacobian,
    );
    let cells: Vec<String> = at
        .jacobian_dot_qdot
        .iter()
        .map(|x| format!("{:.6}", shown(*x)))
        .collect();
    let _ = writeln!(
        s,
        "\njacobian_dot_qdot J'(q, q') q' (tool point's acceleration at q'' = 0): ({})",
        cells.join(", ")
    );
    s
}
