//! `nncomp sweep` as its users run it: a whole sweep on all cores, single
//! points by `--index` or a job array's environment variable (as a Slurm
//! array or a Kubernetes Indexed Job runs them), `--merge` of the pieces,
//! and an interrupted sweep resumed without redoing points.

mod support;

use std::collections::BTreeMap;
use std::process::Command;

use support::{instance, run_ok, Proc, Scratch, NNCOMP};

/// 2 x 3 x 2 = 12 points of 0.3 s each.
const GRID: &str = "preset = \"tuned-case1\"\nwindow_from_s = 0.1\n[set]\nrun.duration_s = 0.3\n[grid]\n\"preset\" = [\"tuned-case1\", \"tuned-case2\"]\n\"trajectory.frequency_hz\" = [0.1, 0.25, 0.5]\n\"controller.nn.enabled\" = [true, false]\n";

/// The lines of a JSON-lines file by their index; each index once.
fn by_index(text: &str) -> BTreeMap<u64, String> {
    let mut out = BTreeMap::new();
    for line in text.lines() {
        let v: serde_json::Value = serde_json::from_str(line).expect("a JSON line");
        let k = v["index"].as_u64().expect("an index");
        assert!(out.insert(k, line.to_owned()).is_none(), "index {k} twice");
    }
    out
}

#[test]
fn index_runs_and_merged_pieces_equal_the_whole_sweep_bit_for_bit() {
    let scratch = Scratch::new(&instance("sweep-pieces"));
    let grid = scratch.write("grid.toml", GRID);
    let whole = scratch.path("whole.jsonl");
    let p = run_ok(
        &scratch,
        "whole",
        NNCOMP,
        &[
            "sweep",
            &grid,
            "--out",
            whole.to_str().unwrap(),
            "--jobs",
            "2",
        ],
    );
    assert!(p.stderr().contains("12 of 12 points run"), "{}", p.stderr());
    let whole = by_index(&std::fs::read_to_string(&whole).unwrap());
    assert_eq!(
        whole.keys().copied().collect::<Vec<_>>(),
        (0..12).collect::<Vec<_>>()
    );
    for line in whole.values() {
        let v: serde_json::Value = serde_json::from_str(line).unwrap();
        assert!(v["summary"]["position_error_rms_m"].is_number(), "{line}");
        assert_eq!(v["summary"]["cycles"], 300);
    }

    // Each point alone, as array tasks: by --index, and by the variables
    // of Slurm and Kubernetes, into pieces merged afterwards.
    let mut pieces = Vec::new();
    for k in 0..12u64 {
        let piece = scratch.path(&format!("piece-{}.jsonl", k % 3));
        let mut cmd = Command::new(NNCOMP);
        cmd.args(["sweep", &grid, "--out", piece.to_str().unwrap()]);
        match k % 3 {
            0 => {
                cmd.args(["--index", &k.to_string()]);
            }
            1 => {
                cmd.env("SLURM_ARRAY_TASK_ID", k.to_string());
            }
            _ => {
                cmd.env("JOB_COMPLETION_INDEX", k.to_string());
            }
        }
        Proc::start(&scratch, &format!("task-{k}"), &mut cmd).wait_for_code(0);
        pieces.push(piece);
    }
    let merged = scratch.path("merged.jsonl");
    let mut args = vec![
        "sweep".to_owned(),
        grid.clone(),
        "--out".into(),
        merged.to_str().unwrap().into(),
        "--merge".into(),
    ];
    for k in 0..3 {
        args.push(
            scratch
                .path(&format!("piece-{k}.jsonl"))
                .to_str()
                .unwrap()
                .to_owned(),
        );
    }
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    run_ok(&scratch, "merge", NNCOMP, &args);
    let text = std::fs::read_to_string(&merged).unwrap();
    assert_eq!(
        by_index(&text),
        whole,
        "the merged pieces are the whole sweep, line for line"
    );
    // In index order.
    let order: Vec<u64> = by_index(&text).keys().copied().collect();
    let written: Vec<u64> = text
        .lines()
        .map(|l| {
            serde_json::from_str::<serde_json::Value>(l).unwrap()["index"]
                .as_u64()
                .unwrap()
        })
        .collect();
    assert_eq!(written, order);

    // The Slurm array script of deploy/, as a task of an array runs it.
    let dir = scratch.path("slurm");
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/deploy/sweep/slurm-array.sh");
    let mut cmd = Command::new("bash");
    cmd.args([script, &grid, dir.to_str().unwrap()])
        .env("SLURM_ARRAY_TASK_ID", "5")
        .env("NNCOMP", NNCOMP);
    Proc::start(&scratch, "slurm-task", &mut cmd).wait_for_code(0);
    let line = std::fs::read_to_string(dir.join("point-5.jsonl")).unwrap();
    assert_eq!(line.trim_end(), whole[&5]);

    // A point that does not exist is refused, naming the grid's size.
    let mut p = Proc::spawn(
        &scratch,
        "too-far",
        NNCOMP,
        &["sweep", &grid, "--index", "12"],
    );
    p.wait_for_code(1);
    assert!(p.stderr().contains("12 points"), "{}", p.stderr());
}

#[test]
fn an_interrupted_sweep_resumes_without_redoing_points() {
    let scratch = Scratch::new(&instance("sweep-resume"));
    let grid = scratch.write("grid.toml", GRID);
    let out = scratch.path("out.jsonl");
    let out_s = out.to_str().unwrap();
    run_ok(&scratch, "first", NNCOMP, &["sweep", &grid, "--out", out_s]);
    let complete = by_index(&std::fs::read_to_string(&out).unwrap());
    // As if stopped after 7 points, in the middle of writing the 8th line.
    let kept: Vec<&String> = complete.values().take(7).collect();
    let mut torn: String = kept.iter().map(|l| format!("{l}\n")).collect();
    torn.push_str(&complete[&7][..40]);
    std::fs::write(&out, torn).unwrap();
    let p = run_ok(
        &scratch,
        "resume",
        NNCOMP,
        &["sweep", &grid, "--out", out_s],
    );
    assert!(
        p.stderr()
            .contains("5 of 12 points run, 7 were done before"),
        "{}",
        p.stderr()
    );
    let text = std::fs::read_to_string(&out).unwrap();
    let good: String = text
        .lines()
        .filter(|l| serde_json::from_str::<serde_json::Value>(l).is_ok())
        .map(|l| format!("{l}\n"))
        .collect();
    assert_eq!(
        by_index(&good),
        complete,
        "the same lines as an uninterrupted sweep"
    );
    // Nothing left: a third run does nothing.
    let p = run_ok(&scratch, "again", NNCOMP, &["sweep", &grid, "--out", out_s]);
    assert!(
        p.stderr()
            .contains("0 of 12 points run, 12 were done before"),
        "{}",
        p.stderr()
    );

    // Another sweep's output is not mixed in.
    let other = scratch.write("other.toml", &GRID.replace("0.3", "0.2"));
    let mut p = Proc::spawn(
        &scratch,
        "other",
        NNCOMP,
        &["sweep", &other, "--out", out_s],
    );
    p.wait_for_code(1);
    assert!(p.stderr().contains("another sweep"), "{}", p.stderr());
}
