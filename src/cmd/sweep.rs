//! `nncomp sweep`: grids of configurations through the in-process loop.

use std::path::PathBuf;

use clap::Args;

use nncomp::rt::signals;

#[derive(Args)]
pub(crate) struct SweepArgs {
    /// The sweep file (preset, [set], [grid]; see docs/ROBUSTNESS.md).
    grid: Option<PathBuf>,
    /// JSON-lines output: appended to, points already in it are skipped.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Worker threads; default: every core.
    #[arg(long)]
    jobs: Option<usize>,
    /// Run point K alone (a job-array task); its line goes to --out, or
    /// to standard output without it.
    #[arg(long)]
    index: Option<usize>,
    /// Join these pieces of one sweep into --out, one line per point in
    /// index order (with the sweep file as GRID, also report missing points).
    #[arg(long, num_args = 1..)]
    merge: Vec<PathBuf>,
    /// Print the number of points and exit.
    #[arg(long)]
    count: bool,
}

pub(crate) fn sweep(args: &SweepArgs) -> Result<(), String> {
    use nncomp::sweep::{self, Sweep};
    use std::io::IsTerminal;
    let grid = args.grid.as_deref().map(Sweep::load).transpose()?;
    if !args.merge.is_empty() {
        let out = args.out.as_deref().ok_or("--merge needs --out")?;
        let inputs: Vec<&std::path::Path> = args.merge.iter().map(PathBuf::as_path).collect();
        let (lines, missing) = sweep::merge(&inputs, out, grid.as_ref().map(Sweep::len))?;
        eprintln!("merged {lines} points into {}", out.display());
        if !missing.is_empty() {
            return Err(format!("{} points missing: {missing:?}", missing.len()));
        }
        return Ok(());
    }
    let grid = grid.ok_or("a sweep file is needed (nncomp sweep GRID.toml --out OUT.jsonl)")?;
    if args.count {
        println!("{}", grid.len());
        return Ok(());
    }
    let index = match args.index {
        Some(k) => Some(k),
        None => sweep::array_index()?,
    };
    if let Some(k) = index {
        if k >= grid.len() {
            return Err(format!(
                "point {k} does not exist: the grid has {} points (0 to {})",
                grid.len(),
                grid.len() - 1
            ));
        }
        let line = grid.run_point(k);
        match &args.out {
            Some(path) => {
                use std::io::Write;
                let mut f = std::fs::OpenOptions::new()
                    .create(true)
                    .append(true)
                    .open(path)
                    .map_err(|e| format!("{}: {e}", path.display()))?;
                writeln!(f, "{line}").map_err(|e| format!("{}: {e}", path.display()))?;
            }
            None => println!("{line}"),
        }
        return Ok(());
    }
    let out = args.out.as_deref().ok_or("a whole sweep needs --out")?;
    let jobs = args
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, usize::from));
    let stop = signals::install()?;
    let started = std::time::Instant::now();
    let p = sweep::run_all(&grid, out, jobs, &stop, std::io::stderr().is_terminal())?;
    eprintln!(
        "sweep: {} of {} points run, {} were done before, {:.1} s on {jobs} threads, into {}",
        p.ran,
        p.total,
        p.skipped,
        started.elapsed().as_secs_f64(),
        out.display()
    );
    if p.skipped + p.ran < p.total {
        return Err(format!(
            "interrupted: {} points left (run the same command again to resume)",
            p.total - p.skipped - p.ran
        ));
    }
    Ok(())
}
