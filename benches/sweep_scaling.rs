//! `nncomp sweep` on all cores against one: the envelope grid of
//! robust-case1 (48 points of 60 s), run with 1 and with 2 worker threads,
//! three rounds, medians and their ratio (issue 12 asks for at most 0.6).
//!
//! ```text
//! cargo bench --bench sweep_scaling
//! ```

use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use nncomp::sweep::{run_all, Sweep};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let grid =
        Sweep::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("sweeps/envelope-case1.toml"))
            .expect("the shipped sweep");
    let dir = std::env::temp_dir().join(format!("nncomp-sweep-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let stop = AtomicBool::new(false);
    let cores = std::thread::available_parallelism().map_or(1, usize::from);
    let mut times: [Vec<f64>; 2] = [Vec::new(), Vec::new()];
    for round in 0..3 {
        for (slot, jobs) in [1usize, 2].iter().enumerate() {
            let out = dir.join(format!("r{round}-j{jobs}.jsonl"));
            let _ = std::fs::remove_file(&out);
            let t = Instant::now();
            let p = run_all(&grid, &out, *jobs, &stop, false).expect("sweep");
            times[slot].push(t.elapsed().as_secs_f64());
            assert_eq!(p.ran, grid.len());
        }
    }
    let (one, two) = (median(times[0].clone()), median(times[1].clone()));
    println!(
        "sweep_scaling: {} points of 60 s on a machine with {cores} cores: 1 thread {one:.2} s, 2 threads {two:.2} s (medians of 3); ratio {:.2}",
        grid.len(),
        two / one
    );
    let _ = std::fs::remove_dir_all(&dir);
}
