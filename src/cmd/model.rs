//! `nncomp model`: a URDF robot's model at a joint state, to debug a URDF
//! and to compare with other libraries (docs/ROBOTS.md).

use std::io::{BufRead, BufWriter, Write};
use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use serde::Deserialize;

use nncomp::model::urdf::{ModelQuantities, StateError, UrdfError, UrdfModel, UrdfOptions};

#[derive(Args)]
pub(crate) struct ModelArgs {
    /// The robot's URDF file (meshes are not read).
    #[arg(long)]
    urdf: PathBuf,
    /// The link whose frame carries the tool point: the chain's end.
    #[arg(long)]
    tool_link: String,
    /// The fixed base: the chain's start and the frame of every result
    /// (default: the URDF's root link).
    #[arg(long)]
    base_link: Option<String>,
    /// The tool point in the tool link's frame, m: x,y,z (default: its origin).
    #[arg(long, value_parser = vector3, allow_hyphen_values = true)]
    tool_offset: Option<[f64; 3]>,
    /// Joint positions, base to tool, rad (m for prismatic joints): a,b,...
    #[arg(
        long,
        value_delimiter = ',',
        allow_hyphen_values = true,
        required_unless_present = "states"
    )]
    q: Vec<f64>,
    /// Joint velocities, rad/s or m/s: a,b,... (default: zeros).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    dq: Vec<f64>,
    /// Gravity in the base frame, m/s^2: x,y,z.
    #[arg(long, value_parser = vector3, allow_hyphen_values = true, default_value = "0,0,-9.81")]
    gravity: [f64; 3],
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
    let options = UrdfOptions {
        base_link: args.base_link.clone(),
        tool_link: args.tool_link.clone(),
        tool_offset_m: args.tool_offset.unwrap_or([0.0; 3]),
        gravity_m_s2: args.gravity,
    };
    let model = UrdfModel::from_file(&args.urdf, &options)
        .map_err(|e| format!("{}: {e}", argument_of(&e, args)))?;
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

/// The command-line argument a load error is about.
fn argument_of(e: &UrdfError, args: &ModelArgs) -> String {
    match e {
        UrdfError::UnknownLink { role, .. } if *role == "base_link" => "--base-link".to_owned(),
        UrdfError::UnknownLink { .. } => "--tool-link".to_owned(),
        UrdfError::NotBelowBase { .. } | UrdfError::NoSingleRoot { .. } => {
            "--tool-link/--base-link".to_owned()
        }
        _ => format!("--urdf {}", args.urdf.display()),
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
