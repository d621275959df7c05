//! Experiment files (`configs/experiments/*.ron`) and the points of a
//! sweep. Every key is in `docs/experiments.md`.

use std::path::Path;

use anyhow::Context;
use serde::Deserialize;

/// The file, as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename = "Experiment")]
pub struct ExperimentFile {
    /// Names the summary's heading and the plots' titles.
    pub name: String,
    /// A line for the summary.
    #[serde(default)]
    pub description: String,
    /// `Real` (the figures) or `Virtual` (a dry run: deterministic, as fast
    /// as the machine goes).
    #[serde(default)]
    pub clock: Clock,
    /// Each run's length in the run's time (default: the trajectory's
    /// length and half a second, or 5 s with none).
    #[serde(default)]
    pub seconds: Option<f64>,
    /// Each run's length in ticks, instead of `seconds`.
    #[serde(default)]
    pub ticks: Option<u64>,
    /// Runs of each point.
    #[serde(default = "one")]
    pub repeats: u32,
    /// What is simulated: scene files, or a generated volume at several
    /// sizes.
    pub volumes: Vec<Volume>,
    /// `Grm`, `Voxel` (the full voxel model of the same volume) or both.
    #[serde(default = "grm_only")]
    pub models: Vec<Model>,
    /// The layout's deepest level (empty: each scene's own). Ignored by
    /// the voxel model, which is level 0 throughout.
    #[serde(default)]
    pub max_levels: Vec<u8>,
    /// Loop rates, Hz (empty: each scene's own).
    #[serde(default)]
    pub rates_hz: Vec<f64>,
    /// Deadline budgets per tick, µs (empty: each scene's own share of the
    /// period).
    #[serde(default)]
    pub budgets_us: Vec<f64>,
    /// Simulated seconds per real second (default: each scene's own; 1
    /// for generated volumes).
    #[serde(default)]
    pub time_scale: Option<f64>,
    /// The tool's paths (empty: no tool).
    #[serde(default)]
    pub trajectories: Vec<TrajectoryRef>,
    /// Gravity on (default) or off.
    #[serde(default = "yes")]
    pub gravity: bool,
}

fn one() -> u32 {
    1
}
fn yes() -> bool {
    true
}
fn grm_only() -> Vec<Model> {
    vec![Model::Grm]
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize)]
pub enum Clock {
    #[default]
    Real,
    Virtual,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
pub enum Model {
    Grm,
    Voxel,
}

impl Model {
    pub fn name(self) -> &'static str {
        match self {
            Model::Grm => "grm",
            Model::Voxel => "voxel",
        }
    }
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum Volume {
    /// A scene file (relative to the working directory, or absolute).
    Scene(String),
    /// A ball of tissue of each diameter (voxels of 1 mm), held at its
    /// lowest sixteenth (at least 4 voxels), like `sphere-64`.
    Sphere { sizes: Vec<u32> },
    /// A full cube of each edge (voxels of 1 mm), held at its bottom face.
    Cube { sizes: Vec<u32> },
}

/// A trajectory file, and the volume size its voxel positions were
/// written for: for a generated volume of size `n`, positions and a
/// capsule's length are scaled by `n / scale_from` (the blade's radius is
/// kept).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrajectoryRef {
    pub file: String,
    #[serde(default)]
    pub scale_from: Option<u32>,
}

/// One run of a sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct Point {
    /// Its place in the sweep, from 0 (the same on every shard).
    pub index: usize,
    pub volume: VolumeAt,
    pub model: Model,
    pub max_level: Option<u8>,
    pub rate_hz: Option<f64>,
    pub budget_us: Option<f64>,
    pub trajectory: Option<TrajectoryRef>,
    pub repeat: u32,
}

/// A volume of the sweep at one size.
#[derive(Debug, Clone, PartialEq)]
pub enum VolumeAt {
    Scene(String),
    Sphere(u32),
    Cube(u32),
}

impl VolumeAt {
    /// `sphere-32`, `cube-16`, or the scene file's stem.
    pub fn label(&self) -> String {
        match self {
            VolumeAt::Scene(f) => Path::new(f)
                .file_stem()
                .map_or(f.clone(), |s| s.to_string_lossy().into_owned()),
            VolumeAt::Sphere(n) => format!("sphere-{n}"),
            VolumeAt::Cube(n) => format!("cube-{n}"),
        }
    }

    /// The generated size, if it is one.
    pub fn size(&self) -> Option<u32> {
        match self {
            VolumeAt::Scene(_) => None,
            VolumeAt::Sphere(n) | VolumeAt::Cube(n) => Some(*n),
        }
    }
}

/// Reads and checks an experiment file.
pub fn load(path: &Path) -> anyhow::Result<ExperimentFile> {
    let src = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read the experiment {}", path.display()))?;
    parse(&src, path)
}

/// Parses and checks experiment text (`file` names it in errors).
pub fn parse(src: &str, file: &Path) -> anyhow::Result<ExperimentFile> {
    let opts =
        ron::Options::default().with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME);
    let mut de = ron::Deserializer::from_str_with_options(src, &opts)
        .map_err(|e| anyhow::anyhow!("{}:{}: {}", file.display(), e.span.start, e.code))?;
    let x: ExperimentFile = match serde_path_to_error::deserialize(&mut de) {
        Ok(x) => x,
        Err(e) => {
            let path = e.path().to_string();
            let code = e.into_inner();
            let err = de.span_error(code);
            anyhow::bail!(
                "{}:{}: {}{}",
                file.display(),
                err.span.start,
                if path == "." || path.is_empty() {
                    String::new()
                } else {
                    format!("`{path}`: ")
                },
                err.code
            );
        }
    };
    check(&x).with_context(|| format!("{}", file.display()))?;
    Ok(x)
}

fn check(x: &ExperimentFile) -> anyhow::Result<()> {
    anyhow::ensure!(
        !x.name.is_empty()
            && x.name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_'),
        "`name`: letters, digits, `-` and `_` only, got `{}`",
        x.name
    );
    anyhow::ensure!(!x.volumes.is_empty(), "`volumes`: at least one");
    anyhow::ensure!(!x.models.is_empty(), "`models`: at least one");
    anyhow::ensure!((1..=1000).contains(&x.repeats), "`repeats`: in 1..=1000");
    if let Some(s) = x.seconds {
        anyhow::ensure!(
            s.is_finite() && s > 0.0 && s <= 86_400.0,
            "`seconds`: in (0, 86400], got {s}"
        );
    }
    anyhow::ensure!(
        !(x.seconds.is_some() && x.ticks.is_some()),
        "`seconds` and `ticks`: give one"
    );
    if let Some(t) = x.ticks {
        anyhow::ensure!(t > 0, "`ticks`: at least 1");
    }
    for v in &x.volumes {
        if let Volume::Sphere { sizes } | Volume::Cube { sizes } = v {
            anyhow::ensure!(!sizes.is_empty(), "`volumes`: a size list is empty");
            for &n in sizes {
                anyhow::ensure!(
                    (4..=512).contains(&n),
                    "`volumes`: size {n} is not in 4..=512 voxels"
                );
            }
        }
    }
    for &l in &x.max_levels {
        anyhow::ensure!(l <= 7, "`max_levels`: {l} is above 7");
    }
    for &r in &x.rates_hz {
        anyhow::ensure!(
            r.is_finite() && r > 0.0 && r <= 100_000.0,
            "`rates_hz`: {r} is not in (0, 100000]"
        );
    }
    for &b in &x.budgets_us {
        anyhow::ensure!(b.is_finite() && b > 0.0, "`budgets_us`: {b} is not above 0");
    }
    if let Some(s) = x.time_scale {
        anyhow::ensure!(
            s.is_finite() && s > 0.0 && s <= 1000.0,
            "`time_scale`: in (0, 1000], got {s}"
        );
    }
    for t in &x.trajectories {
        if let Some(n) = t.scale_from {
            anyhow::ensure!(n > 0, "`trajectories`: `scale_from` must be above 0");
        }
    }
    Ok(())
}

impl ExperimentFile {
    /// Every point, in sweep order: volume and size, then maximum level,
    /// model, rate, budget, trajectory, repeat. A voxel-model point has
    /// no maximum level, so it is not repeated per level.
    pub fn points(&self) -> Vec<Point> {
        let mut out = Vec::new();
        let sizes: Vec<VolumeAt> = self
            .volumes
            .iter()
            .flat_map(|v| match v {
                Volume::Scene(f) => vec![VolumeAt::Scene(f.clone())],
                Volume::Sphere { sizes } => sizes.iter().map(|&n| VolumeAt::Sphere(n)).collect(),
                Volume::Cube { sizes } => sizes.iter().map(|&n| VolumeAt::Cube(n)).collect(),
            })
            .collect();
        let opt = |v: &[f64]| -> Vec<Option<f64>> {
            if v.is_empty() {
                vec![None]
            } else {
                v.iter().map(|&x| Some(x)).collect()
            }
        };
        let levels: Vec<Option<u8>> = if self.max_levels.is_empty() {
            vec![None]
        } else {
            self.max_levels.iter().map(|&l| Some(l)).collect()
        };
        let trajs: Vec<Option<TrajectoryRef>> = if self.trajectories.is_empty() {
            vec![None]
        } else {
            self.trajectories.iter().cloned().map(Some).collect()
        };
        for v in &sizes {
            for (li, &l) in levels.iter().enumerate() {
                for &m in &self.models {
                    if m == Model::Voxel && li > 0 {
                        continue;
                    }
                    for r in opt(&self.rates_hz) {
                        for b in opt(&self.budgets_us) {
                            for t in &trajs {
                                for k in 0..self.repeats {
                                    out.push(Point {
                                        index: out.len(),
                                        volume: v.clone(),
                                        model: m,
                                        max_level: if m == Model::Voxel { None } else { l },
                                        rate_hz: r,
                                        budget_us: b,
                                        trajectory: t.clone(),
                                        repeat: k,
                                    });
                                }
                            }
                        }
                    }
                }
            }
        }
        out
    }
}

/// `i/N` (1-based): the shard that runs points `i − 1`, `i − 1 + N`, ….
pub fn parse_shard(s: &str) -> anyhow::Result<(usize, usize)> {
    let (i, n) = s
        .split_once('/')
        .with_context(|| format!("--shard `{s}`: expected i/N, e.g. 2/4"))?;
    let (i, n): (usize, usize) = (
        i.trim()
            .parse()
            .with_context(|| format!("--shard `{s}`: `{i}` is not a number"))?,
        n.trim()
            .parse()
            .with_context(|| format!("--shard `{s}`: `{n}` is not a number"))?,
    );
    anyhow::ensure!(
        n >= 1 && (1..=n).contains(&i),
        "--shard `{s}`: i must be in 1..=N"
    );
    Ok((i, n))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn points_expand_in_order_and_voxel_points_ignore_levels() {
        let x = parse(
            r#"Experiment(
                name: "t",
                volumes: [Sphere(sizes: [8, 12]), Scene("configs/scenes/cube-32.ron")],
                models: [Grm, Voxel],
                max_levels: [1, 2],
                budgets_us: [500, 800],
                repeats: 2,
            )"#,
            Path::new("t.ron"),
        )
        .unwrap();
        let p = x.points();
        // 3 volumes × (2 levels GRM + 1 voxel) × 2 budgets × 2 repeats.
        assert_eq!(p.len(), 3 * 3 * 2 * 2);
        assert!(p.iter().enumerate().all(|(i, q)| q.index == i));
        assert_eq!(p[0].volume, VolumeAt::Sphere(8));
        assert_eq!(
            (p[0].max_level, p[0].budget_us, p[0].repeat),
            (Some(1), Some(500.0), 0)
        );
        assert_eq!((p[1].repeat, p[2].budget_us), (1, Some(800.0)));
        assert_eq!((p[4].model, p[4].max_level), (Model::Voxel, None));
        assert_eq!((p[8].model, p[8].max_level), (Model::Grm, Some(2)));
        assert_eq!(p[12].volume, VolumeAt::Sphere(12));
        assert_eq!(p[35].volume.label(), "cube-32");
    }

    #[test]
    fn bad_files_say_where_and_what() {
        let e = |src: &str| format!("{:#}", parse(src, Path::new("x.ron")).unwrap_err());
        assert!(e("Experiment(name: \"a b\", volumes: [Cube(sizes: [8])])").contains("`name`"));
        assert!(e("Experiment(name: \"a\", volumes: [])").contains("`volumes`"));
        assert!(e("Experiment(name: \"a\", volumes: [Cube(sizes: [2])])").contains("size 2"));
        assert!(
            e("Experiment(name: \"a\", volumes: [Cube(sizes: [8])], budget: 3)").contains("budget")
        );
        assert!(
            e("Experiment(name: \"a\", volumes: [Cube(sizes: [8])], rates_hz: [0])")
                .contains("`rates_hz`")
        );
        assert_eq!(parse_shard("2/4").unwrap(), (2, 4));
        assert!(
            parse_shard("0/4").is_err() && parse_shard("5/4").is_err() && parse_shard("x").is_err()
        );
    }
}
