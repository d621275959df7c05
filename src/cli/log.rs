//! `grm log --csv FILE [--summary FILE.json]`: an external logger. It
//! subscribes to a loop's stats service and writes every record to CSV
//! (with the run it belongs to), survives the loop restarting (a new run
//! starts a new run number), reports records it missed, and writes a
//! summary at the end.

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use anyhow::Context;
use grm::ipc;
use grm::rt::stats::{Histogram, TickRecord};
use serde::Serialize;

#[derive(clap::Args)]
pub struct Args {
    /// Write the records here (CSV; columns: `run`, then the record's).
    #[arg(long)]
    csv: PathBuf,
    /// Write a summary here at the end (JSON).
    #[arg(long)]
    summary: Option<PathBuf>,
    /// The loop's services.
    #[command(flatten)]
    client: super::ClientArgs,
    /// Stop after this long.
    #[arg(long)]
    seconds: Option<f64>,
    /// Stop once no record has come for this long, after the first (0:
    /// wait for Ctrl-C or --seconds).
    #[arg(long, default_value_t = 0.0)]
    idle: f64,
}

#[derive(Debug, Serialize)]
struct Run {
    records: u64,
    first_tick: u64,
    last_tick: u64,
    /// Ticks between the first and the last that were not received.
    missed: u64,
    deadline_misses: u64,
}

#[derive(Debug, Serialize)]
struct Summary {
    prefix: String,
    records: u64,
    missed: u64,
    deadline_misses: u64,
    runs: Vec<Run>,
    tick_us_p50: f64,
    tick_us_p99: f64,
    tick_us_max: f64,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let (_, opts) = args.client.resolve()?;
    let node = ipc::node(&opts, "grm-log")?;
    let service = ipc::services::stats(&node, &opts.prefix)?;
    let stats = service
        .subscriber_builder()
        .create()
        .map_err(|e| anyhow::anyhow!("stats subscriber: {e:?}"))?;
    let f = std::fs::File::create(&args.csv)
        .with_context(|| format!("cannot create {}", args.csv.display()))?;
    // The csv writer buffers; it is flushed at the end.
    let mut w = csv::Writer::from_writer(f);
    w.write_record(std::iter::once("run").chain(TickRecord::CSV_HEADER.split(',')))?;
    let stop = super::output::stop_on_signals()?;
    eprintln!("log: {}/stats → {}", opts.prefix, args.csv.display());
    let t0 = Instant::now();
    let mut last_record = None::<Instant>;
    let mut runs: Vec<Run> = Vec::new();
    let mut hist = Histogram::new();
    loop {
        let mut got = false;
        while let Ok(Some(s)) = stats.receive() {
            got = true;
            let r: TickRecord = *s;
            // A tick at or before the last one: the loop started again.
            let new_run = runs.last().is_none_or(|run| r.tick <= run.last_tick);
            if new_run {
                if !runs.is_empty() {
                    eprintln!(
                        "log: tick {} after {}: the loop restarted, run {}",
                        r.tick,
                        runs.last().unwrap().last_tick,
                        runs.len()
                    );
                }
                runs.push(Run {
                    records: 0,
                    first_tick: r.tick,
                    last_tick: r.tick,
                    missed: 0,
                    deadline_misses: 0,
                });
            }
            let run = runs.last_mut().unwrap();
            if run.records > 0 && r.tick > run.last_tick + 1 {
                run.missed += r.tick - run.last_tick - 1;
            }
            run.records += 1;
            run.last_tick = r.tick;
            run.deadline_misses += r.miss as u64;
            hist.record(r.total_ns);
            let run_no = (runs.len() - 1).to_string();
            w.write_record(std::iter::once(run_no).chain(r.csv_fields()))?;
        }
        if got {
            last_record = Some(Instant::now());
        }
        let done = stop.load(Ordering::Relaxed)
            || args
                .seconds
                .is_some_and(|s| t0.elapsed().as_secs_f64() >= s)
            || (args.idle > 0.0
                && last_record.is_some_and(|t| t.elapsed().as_secs_f64() >= args.idle));
        if done {
            break;
        }
        if !got {
            std::thread::sleep(Duration::from_millis(1));
        }
    }
    w.flush()?;
    let records: u64 = runs.iter().map(|r| r.records).sum();
    let missed: u64 = runs.iter().map(|r| r.missed).sum();
    let summary = Summary {
        prefix: opts.prefix.clone(),
        records,
        missed,
        deadline_misses: runs.iter().map(|r| r.deadline_misses).sum(),
        tick_us_p50: hist.quantile(0.5) as f64 / 1e3,
        tick_us_p99: hist.quantile(0.99) as f64 / 1e3,
        tick_us_max: hist.max() as f64 / 1e3,
        runs,
    };
    say!(
        "log: {records} records in {} runs, {missed} missed, {} deadline misses",
        summary.runs.len(),
        summary.deadline_misses
    );
    if missed > 0 {
        eprintln!("log: missed {missed} records (the subscriber fell behind or joined mid-run)");
    }
    if let Some(p) = &args.summary {
        std::fs::write(p, serde_json::to_string_pretty(&summary)? + "\n")
            .with_context(|| format!("cannot write {}", p.display()))?;
    }
    Ok(ExitCode::SUCCESS)
}
