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

/// Flattens a JSON value into `out` with dotted keys (objects), a list of
/// scalars as one cell (`;` between), other lists by `[i]`; `null`
/// becomes "".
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
        // A list of names (the failed invariants) is one cell, `;`
        // between them, so every row has the same columns.
        Value::Array(a) if a.iter().all(|x| !x.is_object() && !x.is_array()) => {
            let cell: Vec<String> = a
                .iter()
                .map(|x| x.as_str().map_or_else(|| x.to_string(), str::to_string))
                .collect();
            out.push((prefix.to_string(), cell.join(";")));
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

/// The row of a run: the point (with the deepest level the GRM used,
/// after clamping to what the volume allows), then the report, then the
/// quantiles of its tick times from `hist`.
pub fn row(
    x: &ExperimentFile,
    p: &Point,
    level: Option<u8>,
    report: &grm::rt::Report,
    hist: &grm::rt::stats::Histogram,
) -> Row {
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
            opt(level.map(|l| l.to_string())),
        ),
        ("point.gravity".to_string(), x.gravity.to_string()),
        (
            "point.trajectory".to_string(),
            opt(p.trajectory.as_ref().map(|t| t.file.clone())),
        ),
    ];
    let v = serde_json::to_value(report).expect("a report serialises");
    flatten("", &v, &mut cols);
    let q: Vec<String> = (0..QUANTILES)
        .map(|i| format!("{:.1}", hist.quantile(i as f64 / 100.0) as f64 / 1e3))
        .collect();
    cols.push(("cdf_us".to_string(), q.join(";")));
    Row { cols }
}

/// Writes `rows` to `path` (the first row's columns are the header; every
/// row has the same).
pub fn write(path: &Path, rows: &[Row]) -> anyhow::Result<()> {
    let mut w =
        csv::Writer::from_path(path).with_context(|| format!("cannot write {}", path.display()))?;
    // No rows (a shard with no points): an empty file.
    if let Some(first) = rows.first() {
        w.write_record(first.cols.iter().map(|(k, _)| k))?;
        for r in rows {
            anyhow::ensure!(
                r.cols.len() == first.cols.len()
                    && r.cols.iter().zip(&first.cols).all(|(a, b)| a.0 == b.0),
                "rows with different columns (point {})",
                r.get("point")
            );
            w.write_record(r.cols.iter().map(|(_, v)| v))?;
        }
    }
    w.flush()?;
    Ok(())
}

/// Reads a `results.csv` (an empty file: no rows).
pub fn read(path: &Path) -> anyhow::Result<Vec<Row>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    if text.is_empty() {
        return Ok(Vec::new());
    }
    let mut r = csv::Reader::from_reader(text.as_bytes());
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

/// What a largest size is found for: the model, the kind of volume, the
/// deepest level, the trajectory, the rate and the budget (every repeat
/// and size of them pooled).
pub fn holding_key(r: &Row) -> String {
    let kind = r.get("volume").split('-').next().unwrap_or("");
    let mut k = format!("{} {kind}", r.get("point.model"));
    if !r.get("point.max_level").is_empty() {
        k += &format!(" level ≤{}", r.get("point.max_level"));
    }
    let t = r.trajectory();
    if !t.is_empty() {
        k += &format!(" {t}");
    }
    k + &format!(" {} Hz {} µs", r.get("rate_hz"), r.get("budget_us"))
}

/// Per [`holding_key`]: the largest generated size that held (`None`: no
/// size did).
pub type Holding = (String, Option<u32>);

/// The largest generated size that held zero misses, per [`holding_key`].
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
/// [`holding_key`], in first-seen order.
fn largest_by(rows: &[Row], ok: impl Fn(&Row) -> bool) -> Vec<Holding> {
    let sized: Vec<&Row> = rows.iter().filter(|r| !r.get("size").is_empty()).collect();
    let mut keys: Vec<String> = Vec::new();
    for r in &sized {
        let k = holding_key(r);
        if !keys.contains(&k) {
            keys.push(k);
        }
    }
    keys.into_iter()
        .map(|k| {
            let of: Vec<&Row> = sized
                .iter()
                .copied()
                .filter(|r| holding_key(r) == k)
                .collect();
            let mut sizes: Vec<u32> = of
                .iter()
                .filter_map(|r| r.get("size").parse().ok())
                .collect();
            sizes.sort_unstable();
            sizes.dedup();
            let holds = |n: u32| {
                of.iter()
                    .filter(|r| r.get("size") == n.to_string())
                    .all(|r| ok(r))
            };
            let best = sizes.iter().rev().copied().find(|&n| holds(n));
            (k, best)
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
        s += "Each phase's mean µs per tick / (elements, the mean of start and end, × mean substeps), averaged over the runs of each volume, model and trajectory (the paper's Table 1).\n\n";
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
        s += "| model, volume, level, trajectory, rate, budget | zero misses | p99 within budget |\n|---|---|---|\n";
        let size = |b: &Option<u32>| b.map_or("none held".to_string(), |n| n.to_string());
        for ((k, best), (_, q)) in largest.iter().zip(&p99) {
            s += &format!("| {k} | {} | {} |\n", size(best), size(q));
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

#[cfg(test)]
mod tests {
    use super::*;

    fn row(size: u32, model: &str, misses: u64, p99: f64) -> Row {
        let c = |k: &str, v: String| (k.to_string(), v);
        Row {
            cols: vec![
                c("volume", format!("sphere-{size}")),
                c("size", size.to_string()),
                c("point.model", model.into()),
                c("point.max_level", String::new()),
                c("point.trajectory", "cut.ron".into()),
                c("rate_hz", "1000.0".into()),
                c("budget_us", "800.0".into()),
                c("deadline_misses", misses.to_string()),
                c("tick_us.p99", p99.to_string()),
                c("elements_start", "100".into()),
                c("elements_end", "300".into()),
                c("substeps_mean", "2.0".into()),
                c("phases_us.elastic", "4.0".into()),
            ],
        }
    }

    #[test]
    fn the_largest_size_needs_every_repeat_and_ignores_smaller_ones() {
        let rows = vec![
            row(16, "grm", 3, 300.0),
            row(32, "grm", 0, 500.0),
            row(48, "grm", 0, 700.0),
            row(48, "grm", 1, 900.0), // a repeat that missed
            row(16, "voxel", 0, 400.0),
            row(32, "voxel", 9, 1200.0),
        ];
        let l = largest_holding(&rows);
        assert_eq!(
            l,
            vec![
                ("grm sphere cut 1000.0 Hz 800.0 µs".to_string(), Some(32)),
                ("voxel sphere cut 1000.0 Hz 800.0 µs".to_string(), Some(16)),
            ]
        );
        // By p99: 48's second repeat is over 800 µs.
        let q = largest_p99_within(&rows);
        assert_eq!((q[0].1, q[1].1), (Some(32), Some(16)));
        assert_eq!(largest_holding(&rows[..1])[0].1, None);
    }

    #[test]
    fn phase_ns_is_per_element_and_step() {
        // 4 µs a tick over 200 elements (the mean of 100 and 300) and 2
        // steps: 10 ns.
        let r = row(16, "grm", 0, 1.0);
        assert!((phase_ns(&r, "elastic") - 10.0).abs() < 1e-9);
        assert_eq!(phase_ns(&r, "update"), 0.0);
    }

    #[test]
    fn rows_survive_the_csv_with_commas_and_quotes() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("r.csv");
        let mut r = row(16, "grm", 0, 1.0);
        r.cols.push(("point".into(), "0".into()));
        r.cols.push(("cdf_us".into(), "1.0;2.0".into()));
        r.cols
            .push(("scheduling.summary".into(), "a, \"b\"; c".into()));
        write(&p, std::slice::from_ref(&r)).unwrap();
        assert_eq!(read(&p).unwrap(), vec![r]);
        write(&p, &[]).unwrap();
        assert!(read(&p).unwrap().is_empty());
    }
}
