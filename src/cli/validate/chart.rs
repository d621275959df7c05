//! The chart of `grm validate --png`: the ratio (effective over
//! configured) of every case with one, a bar per model, on a log axis
//! with 1.0 marked; drawn with the experiment plots' plotters and resvg
//! (`experiment::plot::png`).

use std::path::Path;

use anyhow::Context;
use plotters::prelude::*;

use super::cases::{Outcome, Setup, mode_name};

const W: u32 = 1000;
const H: u32 = 600;

fn err<E: std::fmt::Debug>(e: E) -> anyhow::Error {
    anyhow::anyhow!("{e:?}")
}

const GRM: RGBColor = RGBColor(31, 119, 180);
const VOXEL: RGBColor = RGBColor(214, 39, 40);

/// A bar: the ratio and the step's cost over the bounded step's.
type Bar = (f64, f64);

/// Writes the chart of `out` to `path`.
pub fn write(path: &Path, setup: &Setup, out: &[Outcome]) -> anyhow::Result<()> {
    // Groups: (test, E) in first-seen order, each with its models'
    // ratios and their steps' cost over the bounded step's.
    let mut groups: Vec<(String, [Option<Bar>; 2])> = Vec::new();
    for o in out {
        let Some(r) = o.ratio.filter(|r| r.is_finite() && *r > 0.0) else {
            continue;
        };
        let r = (r, o.cost_over_bounded);
        let label = format!("{} {} kPa", o.test, o.e_pa / 1000.0);
        let k = usize::from(o.model == "voxel");
        match groups.iter_mut().find(|(l, _)| *l == label) {
            Some((_, v)) => v[k] = Some(r),
            None => {
                let mut v = [None; 2];
                v[k] = Some(r);
                groups.push((label, v));
            }
        }
    }
    let nus: Vec<String> = out
        .iter()
        .filter(|o| o.test == "poisson" && o.nu.is_some())
        .map(|o| {
            format!(
                "{} {} kPa {:.3}",
                o.model,
                o.e_pa / 1000.0,
                o.nu.unwrap_or(0.0)
            )
        })
        .collect();
    let ratios = groups
        .iter()
        .flat_map(|(_, v)| v.iter().flatten().map(|&(r, _)| r));
    let (lo, hi) = ratios.fold((1.0f64, 1.0f64), |(l, h), r| (l.min(r), h.max(r)));
    // From the decade below the smallest, so the log axis has its labels.
    let (lo, hi) = (10f64.powf((lo / 1.5).log10().floor()), hi * 2.0);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (W, H)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let caption = format!(
            "grm validate: effective / configured E ({}, {} Hz, 1 mm voxels)",
            mode_name(setup.mode),
            setup.rate_hz
        );
        let n = groups.len().max(1) as f64;
        let mut ch = ChartBuilder::on(&root)
            .caption(caption, ("sans-serif", 22))
            .margin(16)
            .x_label_area_size(56)
            .y_label_area_size(70)
            .build_cartesian_2d(-0.5f64..n - 0.5, (lo..hi).log_scale())
            .map_err(err)?;
        let labels: Vec<String> = groups.iter().map(|(l, _)| l.clone()).collect();
        ch.configure_mesh()
            .disable_x_mesh()
            .x_labels(groups.len().max(1))
            .x_label_formatter(&|x| {
                let i = x.round();
                if (x - i).abs() < 1e-6 && i >= 0.0 {
                    labels.get(i as usize).cloned().unwrap_or_default()
                } else {
                    String::new()
                }
            })
            .y_labels(12)
            .y_label_formatter(&|y| {
                let s = format!("{y:.4}");
                s.trim_end_matches('0').trim_end_matches('.').to_string()
            })
            .y_desc("ratio (log)")
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(err)?;
        for (k, (name, colour)) in [("grm", GRM), ("voxel", VOXEL)].into_iter().enumerate() {
            let bars = groups.iter().enumerate().filter_map(|(i, (_, v))| {
                let (r, _) = v[k]?;
                let x0 = i as f64 - 0.38 + 0.38 * k as f64;
                Some(Rectangle::new(
                    [(x0 + 0.02, lo), (x0 + 0.36, r)],
                    colour.filled(),
                ))
            });
            let values = groups.iter().enumerate().filter_map(|(i, (_, v))| {
                let (r, _) = v[k]?;
                let x = i as f64 - 0.36 + 0.38 * k as f64;
                Some(Text::new(
                    format!("{r:.3}"),
                    (x, r * 1.12),
                    ("sans-serif", 13),
                ))
            });
            ch.draw_series(values).map_err(err)?;
            let costs = groups.iter().enumerate().filter_map(|(i, (_, v))| {
                let (r, c) = v[k]?;
                let x = i as f64 - 0.36 + 0.38 * k as f64;
                Some(Text::new(
                    format!("{c:.1}×"),
                    (x, r * 1.4),
                    ("sans-serif", 11),
                ))
            });
            ch.draw_series(costs).map_err(err)?;
            ch.draw_series(bars)
                .map_err(err)?
                .label(name)
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 14, y + 5)], colour.filled())
                });
        }
        ch.draw_series(DashedLineSeries::new(
            [(-0.5, 1.0), (n - 0.5, 1.0)],
            8,
            5,
            BLACK.stroke_width(2),
        ))
        .map_err(err)?
        .label("1.0: the configured E")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 14, y)], BLACK.stroke_width(2)));
        ch.configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .draw()
            .map_err(err)?;
        root.draw(&Text::new(
            "n×: the step's wall time per element over the default bounded step's, \
             the same model and state, in this run (one thread)",
            (90, H as i32 - 30),
            ("sans-serif", 14),
        ))
        .map_err(err)?;
        if !nus.is_empty() {
            root.draw(&Text::new(
                format!("measured ν: {}", nus.join(", ")),
                (90, H as i32 - 14),
                ("sans-serif", 14),
            ))
            .map_err(err)?;
        }
        root.present().map_err(err)?;
    }
    super::super::experiment::plot::png(&svg, path)
        .with_context(|| format!("chart {}", path.display()))
}
