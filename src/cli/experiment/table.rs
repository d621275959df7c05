//! The sweep's table: one row per run (the point, every field of the
//! report flattened with dots, and the run's tick-time quantiles), written
//! to and read from `results.csv`, and the summary made from it.

use std::path::Path;

use anyhow::Context;

use super::spec::{ExperimentFile, Point};

/// Quantiles of the tick time kept per run: 0 %, 1 %, …, 100 %.
pub const QUANTILES: usize = 101;

/// One run: its columns in order.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    pub cols: Vec<(String, String)>,
}

impl Row {
    /// The value of column `key` ("" if there is none).
    pub fn get(&self, key: &str) -> &str {
        self.cols
            .iter()
            .find(|(k, _)| k == key)
            .map_or("", |(_, v)| v.as_str())
    }

    /// Column `key` as a number, if it is one.
    pub fn num(&self, key: &str) -> Option<f64> {
        self.get(key).parse().ok()
    }

    /// The tick-time quantiles, µs (0 % to 100 %).
    pub fn cdf(&self) -> Vec<f64> {
        self.get("cdf_us")
            .split(';')
            .filter_map(|s| s.parse().ok())
            .collect()
    }

    /// The trajectory's file stem ("" with none).
    pub fn trajectory(&self) -> String {
        Path::new(self.get("point.trajectory"))
            .file_stem()
            .map_or(String::new(), |s| s.to_string_lossy().into_owned())
    }

    /// The volume, model and trajectory of a run.
    pub fn what(&self) -> String {
        let t = self.trajectory();
        let mut s = format!("{} {}", self.get("volume"), self.get("point.model"));
        if !t.is_empty() {
            s += &format!(" {t}");
        }
        s
    }

    /// The configuration a run measured, without its repeat: what plots
    /// group by.
    pub fn config(&self) -> String {
        let mut s = self.what();
        for (k, unit) in [("max_level", "≤"), ("rate", " Hz"), ("budget", " µs")] {
            let v = match k {
                "max_level" => self.get("point.max_level"),
                "rate" => self.get("rate_hz"),
                _ => self.get("budget_us"),
            };
            if !v.is_empty() {
                s += &if k == "max_level" {
                    format!(" level {unit}{v}")
                } else {
                    format!(" {v}{unit}")
                };
            }
        }
        s
    }
}

/// Flattens a JSON value into `out` with dotted keys (objects) and
/// `[i]` (arrays); `null` becomes "".
fn flatten(prefix: &str, v: &serde_json::Value, out: &mut Vec<(String, String)>) {
    use serde_json::Value;
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                let key = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                flatten(&key, x, out);
            }
        }
        Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                flatten(&format!("{prefix}[{i}]"), x, out);
            }
        }
        Value::Null => out.push((prefix.to_string(), String::new())),
        Value::String(s) => out.push((prefix.to_string(), s.clone())),
        other => out.push((prefix.to_string(), other.to_string())),
    }
}

/// The row of a run: the point, then the report, then the quantiles of
/// its tick times `totals` (ns, sorted).
pub fn row(x: &ExperimentFile, p: &Point, report: &grm::rt::Report, totals: &[u64]) -> Row {
    let opt = |v: Option<String>| v.unwrap_or_default();
    let mut cols = vec![
        ("experiment".to_string(), x.name.clone()),
        ("description".to_string(), x.description.clone()),
        ("point".to_string(), p.index.to_string()),
        ("repeat".to_string(), p.repeat.to_string()),
        ("volume".to_string(), p.volume.label()),
        (
            "size".to_string(),
            opt(p.volume.size().map(|n| n.to_string())),
        ),
        ("point.model".to_string(), p.model.name().to_string()),
        (
            "point.max_level".to_string(),
            opt(p.max_level.map(|l| l.to_string())),
        ),
        (
            "point.trajectory".to_string(),
            opt(p.trajectory.as_ref().map(|t| t.file.clone())),
        ),
    ];
    let v = serde_json::to_value(report).expect("a report serialises");
    flatten("", &v, &mut cols);
    let q: Vec<String> = (0..QUANTILES)
        .map(|i| {
            if totals.is_empty() {
                String::new()
            } else {
                let k = ((i as f64 / 100.0) * (totals.len() - 1) as f64).round() as usize;
                format!("{:.1}", totals[k] as f64 / 1e3)
            }
        })
        .collect();
    cols.push(("cdf_us".to_string(), q.join(";")));
    Row { cols }
}

/// Writes `rows` to `path` (the first row's columns are the header; every
/// row has the same).
pub fn write(path: &Path, rows: &[Row]) -> anyhow::Result<()> {
    let mut w =
        csv::Writer::from_path(path).with_context(|| format!("cannot write {}", path.display()))?;
    if let Some(first) = rows.first() {
        w.write_record(first.cols.iter().map(|(k, _)| k))?;
        for r in rows {
            anyhow::ensure!(
                r.cols.len() == first.cols.len(),
                "rows with different columns (point {})",
                r.get("point")
            );
            w.write_record(r.cols.iter().map(|(_, v)| v))?;
        }
    }
    w.flush()?;
    Ok(())
}

/// Reads a `results.csv`.
pub fn read(path: &Path) -> anyhow::Result<Vec<Row>> {
    let mut r =
        csv::Reader::from_path(path).with_context(|| format!("cannot read {}", path.display()))?;
    let header: Vec<String> = r.headers()?.iter().map(String::from).collect();
    anyhow::ensure!(
        header.iter().any(|h| h == "point") && header.iter().any(|h| h == "cdf_us"),
        "{}: not an experiment's results.csv",
        path.display()
    );
    let mut rows = Vec::new();
    for rec in r.records() {
        let rec = rec.with_context(|| format!("{}", path.display()))?;
        rows.push(Row {
            cols: header
                .iter()
                .cloned()
                .zip(rec.iter().map(String::from))
                .collect(),
        });
    }
    Ok(rows)
}

/// Per model, rate and budget: the largest generated size that held, with
/// the fewest ticks any of its repeats ran (`None`: no size held).
pub type Holding = (String, String, String, Option<(u32, u64)>);

/// The largest generated size that held zero misses, per model and
/// (rate, budget), from the rows of generated volumes.
pub fn largest_holding(rows: &[Row]) -> Vec<Holding> {
    largest_by(rows, |r| r.num("deadline_misses") == Some(0.0))
}

/// The same, for a run whose 99th-percentile tick fits its budget: a
/// measure that a few ticks lost to the machine (a VM's stolen time) do
/// not decide.
pub fn largest_p99_within(rows: &[Row]) -> Vec<Holding> {
    largest_by(rows, |r| match (r.num("tick_us.p99"), r.num("budget_us")) {
        (Some(p), Some(b)) => p <= b,
        _ => false,
    })
}

/// The largest generated size whose every repeat satisfies `ok`, per
/// model and (rate, budget).
fn largest_by(rows: &[Row], ok: impl Fn(&Row) -> bool) -> Vec<Holding> {
    let mut keys: Vec<(String, String, String)> = Vec::new();
    for r in rows.iter().filter(|r| !r.get("size").is_empty()) {
        let k = (
            r.get("point.model").to_string(),
            r.get("rate_hz").to_string(),
            r.get("budget_us").to_string(),
        );
        if !keys.contains(&k) {
            keys.push(k);
        }
    }
    keys.into_iter()
        .map(|(m, rate, b)| {
            // Every repeat of a size must hold.
            let mut sizes: Vec<u32> = rows
                .iter()
                .filter(|r| {
                    r.get("point.model") == m && r.get("rate_hz") == rate && r.get("budget_us") == b
                })
                .filter_map(|r| r.get("size").parse().ok())
                .collect();
            sizes.sort_unstable();
            sizes.dedup();
            let holds = |n: u32| {
                let runs: Vec<&Row> = rows
                    .iter()
                    .filter(|r| {
                        r.get("point.model") == m
                            && r.get("rate_hz") == rate
                            && r.get("budget_us") == b
                            && r.get("size") == n.to_string()
                    })
                    .collect();
                let held = runs.iter().all(|r| ok(r));
                let ticks = runs
                    .iter()
                    .filter_map(|r| r.num("ticks"))
                    .fold(f64::INFINITY, f64::min);
                let ticks = if ticks.is_finite() { ticks as u64 } else { 0 };
                (held && !runs.is_empty(), ticks)
            };
            let best = sizes
                .iter()
                .rev()
                .find(|&&n| holds(n).0)
                .map(|&n| (n, holds(n).1));
            (m, rate, b, best)
        })
        .collect()
}

/// The five phases of §3.5, as report keys.
pub const PHASES: [&str; 5] = [
    "elastic",
    "reconstruction",
    "summation",
    "update",
    "collision",
];

/// ns per element and model step of phase `p` in run `r`.
pub fn phase_ns(r: &Row, p: &str) -> f64 {
    let elements =
        0.5 * (r.num("elements_start").unwrap_or(0.0) + r.num("elements_end").unwrap_or(0.0));
    let steps = r.num("substeps_mean").unwrap_or(1.0).max(1e-9);
    let us = r.num(&format!("phases_us.{p}")).unwrap_or(0.0);
    if elements > 0.0 {
        us * 1e3 / (elements * steps)
    } else {
        0.0
    }
}

/// Per volume, model and trajectory (in first-seen order): the runs and
/// the mean ns per element-step of each phase.
pub fn phase_table(rows: &[Row]) -> Vec<(String, usize, [f64; 5])> {
    let mut keys: Vec<String> = Vec::new();
    for r in rows {
        if !keys.contains(&r.what()) {
            keys.push(r.what());
        }
    }
    keys.into_iter()
        .map(|k| {
            let rs: Vec<&Row> = rows.iter().filter(|r| r.what() == k).collect();
            let v =
                PHASES.map(|p| rs.iter().map(|r| phase_ns(r, p)).sum::<f64>() / rs.len() as f64);
            (k, rs.len(), v)
        })
        .collect()
}

/// `summary.md`: the runs, the largest volumes holding the rate, the
/// plots.
pub fn summary(name: &str, description: &str, rows: &[Row], pngs: &[String]) -> String {
    let mut s = format!("# Experiment `{name}`\n\n");
    if !description.is_empty() {
        s += &format!("{description}\n\n");
    }
    if let Some(r) = rows.first() {
        s += &format!(
            "{} runs on the {} clock; {}.\n\n",
            rows.len(),
            r.get("clock"),
            r.get("scheduling.summary")
        );
    }
    s += "| point | volume | model | max level | trajectory | rate Hz | budget µs | ticks | misses | miss % | p50 µs | p99 µs | max µs | elements |\n";
    s += "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
    for r in rows {
        let ticks = r.num("ticks").unwrap_or(0.0);
        let misses = r.num("deadline_misses").unwrap_or(0.0);
        let pct = if ticks > 0.0 {
            100.0 * misses / ticks
        } else {
            0.0
        };
        let level = if r.get("point.model") == "voxel" {
            "0".to_string()
        } else if r.get("point.max_level").is_empty() {
            "scene's".to_string()
        } else {
            r.get("point.max_level").to_string()
        };
        s += &format!(
            "| {}{} | {} | {} | {} | {} | {} | {} | {} | {} | {:.1} | {} | {} | {} | {} → {} |\n",
            r.get("point"),
            if r.get("repeat") == "0" {
                String::new()
            } else {
                format!(" #{}", r.get("repeat"))
            },
            r.get("volume"),
            r.get("point.model"),
            level,
            r.trajectory(),
            r.get("rate_hz"),
            r.get("budget_us"),
            r.get("ticks"),
            r.get("deadline_misses"),
            pct,
            r.get("tick_us.p50"),
            r.get("tick_us.p99"),
            r.get("tick_us.max"),
            r.get("elements_start"),
            r.get("elements_end"),
        );
    }
    let phases = phase_table(rows);
    if !phases.is_empty() {
        s += "\n## ns per element and model step, by phase\n\n";
        s += "Each phase's mean µs per tick / (mean elements × mean substeps), averaged over repeats (the paper's Table 1).\n\n";
        s += "| volume, model, trajectory | runs | (a) elastic | (b) reconstruction | (c) summation | (d) update | (e) collision | total |\n|---|---|---|---|---|---|---|---|\n";
        for (k, n, v) in &phases {
            s += &format!(
                "| {k} | {n} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} |\n",
                v[0],
                v[1],
                v[2],
                v[3],
                v[4],
                v.iter().sum::<f64>()
            );
        }
    }
    let largest = largest_holding(rows);
    let p99 = largest_p99_within(rows);
    if !largest.is_empty() {
        s += "\n## The largest volume that holds the rate\n\n";
        s += "The largest generated size (voxels across) with zero deadline misses in every repeat, and with every repeat's 99th-percentile tick within the budget.\n\n";
        s += "| model | rate Hz | budget µs | zero misses | p99 within budget |\n|---|---|---|---|---|\n";
        let size = |b: &Option<(u32, u64)>| {
            b.map_or("none of those run".to_string(), |(n, _)| n.to_string())
        };
        for ((m, rate, b, best), (_, _, _, q)) in largest.iter().zip(&p99) {
            s += &format!("| {m} | {rate} | {b} | {} | {} |\n", size(best), size(q));
        }
    }
    if !pngs.is_empty() {
        s += "\n## Plots\n\n";
        for p in pngs {
            s += &format!("![{p}]({p})\n\n");
        }
    }
    s
}
