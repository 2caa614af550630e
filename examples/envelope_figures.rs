//! Draws the envelope heat maps of docs/ROBUSTNESS.md from the shipped
//! sweeps (`sweeps/envelope-case*.toml`): the NN's gain (position error RMS
//! without the NN over with it, [30, 60] s) over trajectory frequency and
//! nominal model, for each robust preset. It runs the sweeps in-process on
//! all cores (a few seconds), or reads their output when given. Also the
//! NN's weight norm over 600 s under 0.2 N of force noise, with and
//! without the presets' sigma-modification.
//!
//! ```text
//! cargo run --release --example envelope_figures [-- OUT_DIR [CASE1.jsonl CASE2.jsonl]]
//! ```

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use nncomp::experiment::Config;
use nncomp::report::{plot_heatmap, plot_lines, Series, PALETTE};
use nncomp::sim::closed_loop_step;
use nncomp::sweep::{run_all, Sweep};
use serde_json::Value;

fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let out = PathBuf::from(
        args.first()
            .map_or("docs/figures/robustness", String::as_str),
    );
    std::fs::create_dir_all(&out).map_err(|e| e.to_string())?;
    for (i, case) in ["1", "2"].iter().enumerate() {
        let lines = match args.get(1 + i) {
            Some(path) => std::fs::read_to_string(path).map_err(|e| format!("{path}: {e}"))?,
            None => {
                let grid = Sweep::load(
                    &PathBuf::from(env!("CARGO_MANIFEST_DIR"))
                        .join(format!("sweeps/envelope-case{case}.toml")),
                )?;
                let file = std::env::temp_dir().join(format!(
                    "nncomp-envelope-{case}-{}.jsonl",
                    std::process::id()
                ));
                let _ = std::fs::remove_file(&file);
                let jobs = std::thread::available_parallelism().map_or(1, usize::from);
                run_all(&grid, &file, jobs, &AtomicBool::new(false), false)?;
                let text = std::fs::read_to_string(&file).map_err(|e| e.to_string())?;
                let _ = std::fs::remove_file(&file);
                text
            }
        };
        // (nominal label, frequency) -> [NN on, NN off] position error RMS.
        let mut cells: BTreeMap<(String, String), [Option<f64>; 2]> = BTreeMap::new();
        let (mut noms, mut freqs) = (Vec::new(), Vec::new());
        for line in lines.lines() {
            let v: Value = serde_json::from_str(line).map_err(|e| e.to_string())?;
            let p = &v["point"];
            let m11 = p["controller.nominal"]["m11"].as_f64().unwrap_or(f64::NAN);
            let nom = if (m11 - 1.747).abs() < 1e-9 {
                "true".to_owned()
            } else {
                format!("x{m11}")
            };
            let f = format!("{} Hz", p["trajectory"]["frequency_hz"]);
            if !noms.contains(&nom) {
                noms.push(nom.clone());
            }
            if !freqs.contains(&f) {
                freqs.push(f.clone());
            }
            let nn = p["controller.nn.enabled"].as_bool().unwrap_or(true);
            let e = v["summary"]["position_error_rms_m"].as_f64();
            cells.entry((nom, f)).or_insert([None; 2])[usize::from(!nn)] = e;
        }
        // Lines come in the order the points finished: sort the axes.
        let number = |label: &str| {
            label
                .trim_start_matches('x')
                .trim_end_matches(" Hz")
                .parse::<f64>()
                .unwrap_or(f64::INFINITY)
        };
        noms.sort_by(|a, b| number(a).total_cmp(&number(b)));
        freqs.sort_by(|a, b| number(a).total_cmp(&number(b)));
        let values: Vec<Vec<Option<f64>>> = noms
            .iter()
            .map(|n| {
                freqs
                    .iter()
                    .map(|f| match cells.get(&(n.clone(), f.clone())) {
                        Some([Some(on), Some(off)]) => Some(off / on),
                        _ => None,
                    })
                    .collect()
            })
            .collect();
        let path = out.join(format!("nn_gain_case{case}.svg"));
        plot_heatmap(
            &path,
            &format!("robust-case{case}: NN gain (error without / with the NN), [30, 60] s"),
            ("trajectory frequency", &freqs),
            ("nominal model", &noms),
            &values,
            (0.5, 30.0),
        )
        .map_err(|e| e.to_string())?;
        println!("{}", path.display());
    }

    // The weight norm once a second over 600 s under 0.2 N of force noise.
    let mut series = Vec::new();
    for (label, sigma_mod) in [
        ("sigma-mod 0.01 (the preset)", 0.01),
        ("the paper's update laws", 0.0),
    ] {
        let mut c = Config::preset("robust-case1").map_err(|e| e.to_string())?;
        c.plant.sensors.force_noise_sigma_n = 0.2;
        c.controller.nn.sigma_mod = sigma_mod;
        let (mut plant, mut law) = (c.sim_plant(), c.control_law());
        let mut points = Vec::new();
        for k in 0..600_000u64 {
            closed_loop_step(&c, &mut plant, &mut law).map_err(|e| e.to_string())?;
            if k % 1000 == 999 {
                points.push(((k + 1) as f64 * 1e-3, law.nn_weight_norm()));
            }
        }
        series.push((label, points));
    }
    let path = out.join("weight_norm_under_noise.svg");
    plot_lines(
        &path,
        "robust-case1, force noise 0.2 N: NN weight norm",
        "|W|",
        &series
            .into_iter()
            .enumerate()
            .map(|(i, (label, points))| Series {
                label,
                color: PALETTE[i],
                points,
            })
            .collect::<Vec<_>>(),
    )
    .map_err(|e| e.to_string())?;
    println!("{}", path.display());
    Ok(())
}
