//! Pipeline files (TOML) and their merge with command-line flags into one resolved plan.
//!
//! Precedence: a flag given on the command line, else the pipeline file's value, else
//! the built-in default. Unknown keys in a pipeline file are errors naming the key and
//! the file.

use crate::dataset::params::Params;
use crate::dataset::schema::LABEL_SEMANTICS;
use crate::field::label::Closest;
use crate::field::samples::SampleSpec;
use crate::mesh::normalise::{DEFAULT_MARGIN, Normalisation};
use crate::orient::{OrientMode, OrientParams};
use crate::run::defaults::{DEFAULT_SHARD_SIZE, DEFAULT_ZSTD_LEVEL};
use crate::run::driver::RunOptions;
use crate::run::progress::ProgressMode;
use crate::run::source::SourceSpec;
use crate::run::source::front3d::{FrontOptions, FrontUnit};
use crate::run::source::mgn::{MgnOptions, MgnUnit};
use crate::run::source::shapenet::ShapeNetOptions;
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// A pipeline file.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PipelineFile {
    /// What to read.
    #[serde(default)]
    pub source: SourceSection,
    /// Octree settings.
    #[serde(default)]
    pub octree: OctreeSection,
    /// Orientation settings.
    #[serde(default)]
    pub orient: OrientSection,
    /// Normalisation settings.
    #[serde(default)]
    pub normalise: NormaliseSection,
    /// Labelling settings.
    #[serde(default)]
    pub label: LabelSection,
    /// Surface point clouds and query samples.
    #[serde(default)]
    pub samples: SamplesSection,
    /// Rendered views (`[views]`: `count`, `size`, `maps`, `supersample`, `[views.cameras]`);
    /// absent: none.
    #[serde(default)]
    pub views: Option<crate::views::ViewParams>,
    /// Output settings.
    #[serde(default)]
    pub output: OutputSection,
    /// Execution settings.
    #[serde(default)]
    pub run: RunSection,
}

/// `[source]`: the layout and its options (each option belongs to the kinds named).
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SourceSection {
    /// `demo`, `files`, `shapenet`, `mgn` or `3d-front`.
    pub kind: Option<SourceKind>,
    /// Files, folders or globs (files), or dataset roots; relative paths are relative to
    /// the pipeline file.
    pub inputs: Option<Vec<String>>,
    /// shapenet: only these synsets.
    pub synsets: Option<Vec<String>>,
    /// shapenet: an id list or the official split CSV.
    pub ids_file: Option<String>,
    /// shapenet: the split to keep from the split CSV.
    pub split: Option<String>,
    /// mgn: `garment` or `subject`; 3d-front: `scene` or `room`.
    pub unit: Option<String>,
    /// mgn: garment classes to keep.
    pub garments: Option<Vec<String>>,
    /// mgn: include body meshes.
    pub include_body: Option<bool>,
    /// 3d-front: the 3D-FUTURE model folder.
    pub models: Option<String>,
    /// 3d-front: architecture mesh types to keep.
    pub mesh_types: Option<Vec<String>>,
    /// 3d-front: fail scenes with missing models.
    pub strict: Option<bool>,
    /// 3d-front: the 3D-FRONT-texture folder (floor and wall textures).
    pub textures: Option<String>,
}

/// Source kinds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum SourceKind {
    /// The built-in demo set.
    Demo,
    /// Mesh files, folders and globs.
    Files,
    /// ShapeNetCore v1 or v2 trees.
    Shapenet,
    /// Multi-Garment Net subject folders.
    Mgn,
    /// 3D-FRONT scene JSON files with the 3D-FUTURE model folder.
    #[serde(rename = "3d-front")]
    #[value(name = "3d-front")]
    Front3d,
}

/// `[octree]`.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OctreeSection {
    /// Maximum depth.
    pub depth: Option<u8>,
}

/// `[orient]`: visibility re-orientation (defaults in [`OrientParams::default`]).
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OrientSection {
    /// `visibility` or `none`.
    pub mode: Option<OrientMode>,
    /// Plain files are scenes (the observer is inside).
    pub scene: Option<bool>,
    /// Rays from each side of each sampled face.
    pub rays_per_side: Option<u32>,
    /// Faces of one part that cast rays, at most.
    pub samples_per_part: Option<u32>,
    /// Candidate viewpoints of a scene.
    pub viewpoints: Option<u32>,
    /// Rays per viewpoint.
    pub viewpoint_rays: Option<u32>,
    /// The lead a side needs to decide a part (share of the rays that count).
    pub margin: Option<f64>,
}

/// `[normalise]`.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NormaliseSection {
    /// `fit` or `box`.
    pub mode: Option<NormaliseMode>,
    /// Margin for `fit`.
    pub margin: Option<f64>,
    /// `[xmin, ymin, zmin, xmax, ymax, zmax]` for `box`.
    #[serde(rename = "box")]
    pub box_: Option<Vec<f64>>,
    /// Keep a shape with no surface cell (all corners null) with a warning instead of
    /// failing it.
    pub allow_empty: Option<bool>,
}

/// Normalisation modes in pipeline files.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum NormaliseMode {
    /// Fit each shape.
    Fit,
    /// One fixed box.
    Box,
}

/// `[label]`.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LabelSection {
    /// `local` or `global`.
    pub closest: Option<Closest>,
}

/// `[samples]`: the per-shape tables `surface/` and `samples/`.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SamplesSection {
    /// Sizes of the surface point clouds, e.g. `[300, 3000, 10000]`.
    pub surface_points: Option<Vec<u32>>,
    /// Query point sets, e.g. `["near-surface:100000:0.08/0.02/0.003:1/49/50"]`.
    pub sets: Option<Vec<String>>,
}

/// `[output]`.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSection {
    /// Dataset directory (relative to the working directory).
    pub dir: Option<PathBuf>,
    /// Write `x`, `y`, `z`.
    pub xyz: Option<bool>,
    /// zstd level.
    pub zstd_level: Option<i32>,
    /// Shard size bound, e.g. `"256MiB"` or a byte count.
    pub shard_size: Option<SizeValue>,
}

/// A size given as a number of bytes or a string with a unit.
#[derive(Clone, Debug, Deserialize)]
#[serde(untagged)]
pub enum SizeValue {
    /// Bytes.
    Bytes(u64),
    /// With a unit: `B`, `KB`, `MB`, `GB`, `KiB`, `MiB`, `GiB`.
    Text(String),
}

/// `[run]`.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSection {
    /// Worker threads, 0 for all cores.
    pub threads: Option<usize>,
    /// Shapes in flight at once, 0 for threads + 1.
    pub in_flight: Option<usize>,
    /// Memory bound of the shapes in flight, e.g. `"8GiB"` or a byte count.
    pub max_memory: Option<SizeValue>,
}

/// Errors of configuration.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The pipeline file cannot be read.
    #[error("{path}: cannot read pipeline file: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The pipeline file is not valid (syntax, unknown key, wrong type).
    #[error("{path}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// What toml said, with line and column.
        message: String,
    },
    /// A value is out of range or inconsistent.
    #[error("{0}")]
    Invalid(String),
}

/// Reads and parses a pipeline file.
pub fn read_pipeline(path: &Path) -> Result<PipelineFile, ConfigError> {
    let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    parse_pipeline(&text, path)
}

/// Parses pipeline text; `path` is used in messages.
pub fn parse_pipeline(text: &str, path: &Path) -> Result<PipelineFile, ConfigError> {
    toml::from_str(text).map_err(|e| ConfigError::Parse {
        path: path.to_path_buf(),
        message: e.to_string().trim_end().to_string(),
    })
}

/// Parses `"256MiB"`, `"1.5GB"`, `"1000"`.
pub fn parse_size(s: &str) -> Result<u64, ConfigError> {
    let t = s.trim();
    let split = t
        .find(|c: char| !(c.is_ascii_digit() || c == '.'))
        .unwrap_or(t.len());
    let (num, unit) = t.split_at(split);
    let n: f64 = num.parse().map_err(|_| {
        ConfigError::Invalid(format!(
            "size {s:?}: expected a number and a unit like 256MiB"
        ))
    })?;
    let mult: f64 = match unit.trim().to_ascii_lowercase().as_str() {
        "" | "b" => 1.0,
        "kb" | "k" => 1e3,
        "mb" | "m" => 1e6,
        "gb" | "g" => 1e9,
        "kib" => 1024.0,
        "mib" => 1024.0 * 1024.0,
        "gib" => 1024.0 * 1024.0 * 1024.0,
        other => {
            return Err(ConfigError::Invalid(format!(
                "size {s:?}: unknown unit {other:?} (use B, KB, MB, GB, KiB, MiB or GiB)"
            )));
        }
    };
    let v = n * mult;
    if v.is_nan() || v < 1.0 {
        return Err(ConfigError::Invalid(format!(
            "size {s:?} must be at least 1 byte"
        )));
    }
    Ok(v as u64)
}

/// Parses a memory bound (`--max-memory`, `[run] max_memory`): a size as [`parse_size`]
/// takes it, at least 1 MB; `what` names the setting in errors.
pub fn parse_memory(s: &str, what: &str) -> Result<u64, ConfigError> {
    let v = parse_size(s).map_err(|e| ConfigError::Invalid(format!("{what}: {e}")))?;
    if v < 1_000_000 {
        return Err(ConfigError::Invalid(format!(
            "{what}: {s:?} is less than 1 MB; give the memory the run may use, e.g. 2G or 500M"
        )));
    }
    Ok(v)
}

/// Parses `--box`: six numbers `xmin,ymin,zmin,xmax,ymax,zmax`, or one number `s`
/// for the box `[-s, s]^3`. Every number must be finite and every side positive and
/// finite (a side of `1e308 - -1e308` overflows): an infinite box cannot be written into
/// the manifest (JSON has no infinity) nor map a mesh into the cube.
pub fn parse_box(values: &[f64]) -> Result<Normalisation, ConfigError> {
    let invalid = |why: String| Err(ConfigError::Invalid(format!("box {values:?}: {why}")));
    if let Some(v) = values.iter().find(|v| !v.is_finite()) {
        return invalid(format!("{v} is not a finite number"));
    }
    let (min, max) = match values {
        [s] if *s > 0.0 => ([-s; 3], [*s; 3]),
        [s] => return invalid(format!("the half-size {s} must be greater than 0")),
        [a, b, c, d, e, f] => ([*a, *b, *c], [*d, *e, *f]),
        _ => {
            return invalid(
                "give six numbers xmin,ymin,zmin,xmax,ymax,zmax or one half-size".into(),
            );
        }
    };
    if (0..3).any(|i| max[i] <= min[i]) {
        return invalid("each max must be greater than its min".into());
    }
    if (0..3).any(|i| !(max[i] - min[i]).is_finite()) {
        return invalid("its sides overflow (max - min is not a finite number)".into());
    }
    Ok(Normalisation::Box { min, max })
}

/// The value of a list-valued flag: **one** command-line argument holding the items
/// separated by commas, e.g. `--box -5,-5,-5,5,5,5`.
///
/// Every list-valued flag follows one pattern so that it never swallows the flags after
/// it: a single value per occurrence (clap's default for `Option<List<T>>`; never
/// `num_args = 1..`), parsed by this type's [`FromStr`](std::str::FromStr) or by a
/// function that calls it (see [`box_flag`]). A flag whose items may be negative numbers
/// also sets `allow_hyphen_values = true`; a value that is really the next flag (the list
/// was left out) is then refused with a message saying so, not taken as the list.
/// For example: `#[arg(long, value_name = "N,N,...", allow_hyphen_values = true)]
/// samples: Option<List<u64>>`.
#[derive(Clone, Debug, PartialEq)]
pub struct List<T>(pub Vec<T>);

impl<T> std::str::FromStr for List<T>
where
    T: std::str::FromStr,
    T::Err: std::fmt::Display,
{
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        let looks_like_flag = s.starts_with("--")
            || (s.starts_with('-') && s[1..].starts_with(|c: char| c.is_ascii_alphabetic()));
        if s.trim().is_empty() {
            return Err("expected a comma-separated list, got nothing".into());
        }
        let items: Result<Vec<T>, String> = s
            .split(',')
            .enumerate()
            .map(|(n, item)| {
                item.trim()
                    .parse::<T>()
                    .map_err(|e| format!("item {} ({:?}) of {s:?}: {e}", n + 1, item.trim()))
            })
            .collect();
        match items {
            Ok(v) => Ok(List(v)),
            Err(_) if looks_like_flag => Err(format!(
                "{s} is a flag, not a list: give the comma-separated list right after the flag"
            )),
            Err(e) => Err(e),
        }
    }
}

/// The value parser of `--box`: `S` or `xmin,ymin,zmin,xmax,ymax,zmax` in one argument
/// (negative numbers included), checked as [`parse_box`] checks it.
pub fn box_flag(s: &str) -> Result<List<f64>, String> {
    let list: List<f64> = s.parse()?;
    parse_box(&list.0).map_err(|e| e.to_string())?;
    Ok(list)
}

/// Values from the command line; `None` means "not given".
#[derive(Clone, Debug, Default)]
pub struct Overrides {
    /// `--pipeline`.
    pub pipeline: Option<PathBuf>,
    /// `--input` (repeatable).
    pub inputs: Vec<String>,
    /// `--source`.
    pub source: Option<SourceKind>,
    /// `--models`.
    pub models: Option<String>,
    /// `--textures`.
    pub textures: Option<String>,
    /// `--unit`.
    pub unit: Option<String>,
    /// `--strict`.
    pub strict: bool,
    /// `--synset` (repeatable).
    pub synsets: Vec<String>,
    /// `--ids`.
    pub ids_file: Option<String>,
    /// `--split`.
    pub split: Option<String>,
    /// `--include-body`.
    pub include_body: bool,
    /// `--output`.
    pub output: Option<PathBuf>,
    /// `--depth`.
    pub depth: Option<u8>,
    /// `--margin`.
    pub margin: Option<f64>,
    /// `--box`.
    pub box_: Option<Vec<f64>>,
    /// `--closest`.
    pub closest: Option<Closest>,
    /// `--orient`.
    pub orient: Option<OrientMode>,
    /// `--scene`.
    pub scene: bool,
    /// `--xyz`.
    pub xyz: bool,
    /// `--allow-empty`.
    pub allow_empty: bool,
    /// `--surface-points`.
    pub surface_points: Option<Vec<u32>>,
    /// `--samples` (repeatable).
    pub samples: Vec<SampleSpec>,
    /// `--views` and the other `--view-*` flags, resolved by the binary over the pipeline
    /// file's `[views]` (`count` 0: none).
    pub views: Option<crate::views::ViewParams>,
    /// `--threads`.
    pub threads: Option<usize>,
    /// `--in-flight`.
    pub in_flight: Option<usize>,
    /// `--max-memory`.
    pub max_memory: Option<String>,
    /// `--zstd-level`.
    pub zstd_level: Option<i32>,
    /// `--shard-size`.
    pub shard_size: Option<String>,
    /// `--overwrite`.
    pub overwrite: bool,
    /// `--progress`.
    pub progress: ProgressMode,
}

impl Overrides {
    /// True when the row-affecting parameters were given (a pipeline file or a flag such
    /// as `--depth`), so that they must match a plan's; otherwise a planned worker takes
    /// the plan's parameters.
    pub fn sets_params(&self) -> bool {
        self.pipeline.is_some()
            || self.depth.is_some()
            || self.margin.is_some()
            || self.box_.is_some()
            || self.closest.is_some()
            || self.orient.is_some()
            || self.scene
            || self.xyz
            || self.allow_empty
            || self.surface_points.is_some()
            || !self.samples.is_empty()
            || self.views.is_some()
    }
}

/// The resolved plan of a generate run.
#[derive(Clone, Debug)]
pub struct Resolved {
    /// What to read.
    pub inputs: SourceSpec,
    /// How to run.
    pub run: RunOptions,
}

/// Merges flags over the pipeline file over defaults.
pub fn resolve(o: &Overrides) -> Result<Resolved, ConfigError> {
    let (file, base) = match &o.pipeline {
        Some(p) => (
            read_pipeline(p)?,
            p.parent().map(Path::to_path_buf).unwrap_or_default(),
        ),
        None => (PipelineFile::default(), PathBuf::new()),
    };
    let inputs = resolve_source(o, &file, &base)?;
    let params = resolve_params(o, &file)?;
    let max_memory = match (&o.max_memory, &file.run.max_memory) {
        (Some(s), _) => parse_memory(s, "--max-memory")?,
        (None, Some(SizeValue::Text(s))) => parse_memory(s, "[run] max_memory")?,
        (None, Some(SizeValue::Bytes(b))) => parse_memory(&b.to_string(), "[run] max_memory")?,
        (None, None) => 0,
    };
    let shard_size = match (&o.shard_size, &file.output.shard_size) {
        (Some(s), _) => parse_size(s)?,
        (None, Some(SizeValue::Text(s))) => parse_size(s)?,
        (None, Some(SizeValue::Bytes(b))) => *b,
        (None, None) => DEFAULT_SHARD_SIZE,
    };
    let zstd_level = o
        .zstd_level
        .or(file.output.zstd_level)
        .unwrap_or(DEFAULT_ZSTD_LEVEL);
    if !(1..=22).contains(&zstd_level) {
        return Err(ConfigError::Invalid(format!(
            "zstd level {zstd_level} is outside 1..=22"
        )));
    }
    let run = RunOptions {
        params,
        output: o
            .output
            .clone()
            .or(file.output.dir)
            .unwrap_or_else(|| PathBuf::from("dataset")),
        rank: 0,
        world: 1,
        threads: o.threads.or(file.run.threads).unwrap_or(0),
        zstd_level,
        shard_size,
        in_flight: o.in_flight.or(file.run.in_flight).unwrap_or(0),
        max_memory,
        progress: o.progress,
        overwrite: o.overwrite,
        lock_lease: crate::run::lock::DEFAULT_LEASE,
        planned: None,
    };
    Ok(Resolved { inputs, run })
}

/// The row-affecting parameters: flags over the pipeline file over defaults, checked as
/// [`resolve`] checks them (the same messages). [`PipelineFile::default`] gives the flags
/// alone, as for a mesh labelled in memory.
pub fn resolve_params(o: &Overrides, file: &PipelineFile) -> Result<Params, ConfigError> {
    let depth = o.depth.or(file.octree.depth).unwrap_or(8);
    if !(1..=crate::field::octree::MAX_DEPTH).contains(&depth) {
        return Err(ConfigError::Invalid(format!(
            "depth {depth} is outside 1..={}",
            crate::field::octree::MAX_DEPTH
        )));
    }
    let normalisation = if let Some(b) = &o.box_ {
        parse_box(b)?
    } else if o.margin.is_some() {
        Normalisation::Fit {
            margin: o.margin.unwrap_or(DEFAULT_MARGIN),
        }
    } else {
        match file.normalise.mode {
            Some(NormaliseMode::Box) => {
                parse_box(file.normalise.box_.as_deref().ok_or_else(|| {
                    ConfigError::Invalid("[normalise] mode = \"box\" needs box = [...]".into())
                })?)?
            }
            _ => Normalisation::Fit {
                margin: file.normalise.margin.unwrap_or(DEFAULT_MARGIN),
            },
        }
    };
    if let Normalisation::Fit { margin } = normalisation
        && !(0.0..0.5).contains(&margin)
    {
        return Err(ConfigError::Invalid(format!(
            "margin {margin} is outside [0, 0.5)"
        )));
    }
    let d = OrientParams::default();
    let os = &file.orient;
    let orientation = OrientParams {
        mode: o.orient.or(os.mode).unwrap_or(d.mode),
        scene: o.scene || os.scene.unwrap_or(d.scene),
        rays_per_side: os.rays_per_side.unwrap_or(d.rays_per_side),
        samples_per_part: os.samples_per_part.unwrap_or(d.samples_per_part),
        viewpoints: os.viewpoints.unwrap_or(d.viewpoints),
        viewpoint_rays: os.viewpoint_rays.unwrap_or(d.viewpoint_rays),
        margin: os.margin.unwrap_or(d.margin),
    };
    if orientation.mode == OrientMode::Visibility
        && (orientation.rays_per_side == 0
            || orientation.samples_per_part == 0
            || !(0.0..1.0).contains(&orientation.margin))
    {
        return Err(ConfigError::Invalid(
            "[orient] rays_per_side and samples_per_part must be at least 1 and margin in [0, 1) (or mode = \"none\")".into(),
        ));
    }
    let params = Params {
        depth,
        orientation,
        normalisation,
        closest: o.closest.or(file.label.closest).unwrap_or(Closest::Local),
        xyz: o.xyz || file.output.xyz.unwrap_or(false),
        label_semantics: LABEL_SEMANTICS.to_string(),
        allow_empty: o.allow_empty || file.normalise.allow_empty.unwrap_or(false),
        surface_points: surface_points(o, &file.samples)?,
        samples: sample_sets(o, &file.samples)?,
        views: views(o, file)?,
    };
    Ok(params)
}

/// `--views` over `[views]`: checked; none when absent or `count` is 0.
fn views(
    o: &Overrides,
    file: &PipelineFile,
) -> Result<Option<crate::views::ViewParams>, ConfigError> {
    let v = o.views.clone().or_else(|| file.views.clone());
    match v {
        Some(v) if v.count > 0 => {
            v.validate().map_err(ConfigError::Invalid)?;
            Ok(Some(v))
        }
        _ => Ok(None),
    }
}

/// `--surface-points` over `[samples] surface_points`: sorted, each size once.
fn surface_points(o: &Overrides, file: &SamplesSection) -> Result<Vec<u32>, ConfigError> {
    let mut v = o
        .surface_points
        .clone()
        .or(file.surface_points.clone())
        .unwrap_or_default();
    let max = crate::field::samples::MAX_POINTS;
    if let Some(bad) = v.iter().find(|&&n| n == 0 || n as u64 > max) {
        return Err(ConfigError::Invalid(format!(
            "surface point set {bad} is outside 1..={max}"
        )));
    }
    v.sort_unstable();
    v.dedup();
    Ok(v)
}

/// `--samples` (all occurrences) over `[samples] sets`, in the order given; a set given
/// twice is an error.
fn sample_sets(o: &Overrides, file: &SamplesSection) -> Result<Vec<SampleSpec>, ConfigError> {
    let sets: Vec<SampleSpec> = if !o.samples.is_empty() {
        o.samples.clone()
    } else {
        file.sets
            .iter()
            .flatten()
            .map(|s| {
                s.parse()
                    .map_err(|e| ConfigError::Invalid(format!("[samples] sets: {e}")))
            })
            .collect::<Result<_, _>>()?
    };
    for (n, s) in sets.iter().enumerate() {
        if sets[..n].contains(s) {
            return Err(ConfigError::Invalid(format!(
                "sample set {s} is given twice"
            )));
        }
    }
    Ok(sets)
}

fn resolve_source(
    o: &Overrides,
    file: &PipelineFile,
    base: &Path,
) -> Result<SourceSpec, ConfigError> {
    let src = &file.source;
    let rel = |s: &str| -> String {
        if Path::new(s).is_absolute() {
            s.to_string()
        } else {
            base.join(s).to_string_lossy().into_owned()
        }
    };
    let inputs: Vec<String> = if !o.inputs.is_empty() {
        o.inputs.clone()
    } else {
        src.inputs.iter().flatten().map(|s| rel(s)).collect()
    };
    let kind = o.source.or(src.kind).unwrap_or(if inputs.is_empty() {
        SourceKind::Demo
    } else {
        SourceKind::Files
    });
    let name = kind_name(kind);
    check_kind_options(o, src, kind)?;
    let roots = || -> Result<Vec<PathBuf>, ConfigError> {
        if inputs.is_empty() {
            return Err(ConfigError::Invalid(format!(
                "source kind {name} needs inputs: give --input PATH or [source] inputs"
            )));
        }
        Ok(inputs.iter().map(PathBuf::from).collect())
    };
    let unit = o.unit.clone().or(src.unit.clone());
    Ok(match kind {
        SourceKind::Demo => {
            if !inputs.is_empty() {
                return Err(ConfigError::Invalid(
                    "source kind demo takes no inputs".into(),
                ));
            }
            SourceSpec::Demo
        }
        SourceKind::Files => SourceSpec::Files(
            roots()?
                .iter()
                .map(|p| p.to_string_lossy().into_owned())
                .collect(),
        ),
        SourceKind::Shapenet => SourceSpec::ShapeNet(
            roots()?,
            ShapeNetOptions {
                synsets: if o.synsets.is_empty() {
                    src.synsets.clone().unwrap_or_default()
                } else {
                    o.synsets.clone()
                },
                ids_file: o
                    .ids_file
                    .clone()
                    .or(src.ids_file.as_deref().map(rel))
                    .map(PathBuf::from),
                split: o.split.clone().or(src.split.clone()),
            },
        ),
        SourceKind::Mgn => SourceSpec::Mgn(roots()?, mgn_options(o, src, unit.as_deref())?),
        SourceKind::Front3d => {
            let models = o.models.clone().or(src.models.as_deref().map(rel));
            let textures = o.textures.clone().or(src.textures.as_deref().map(rel));
            let mut opts = front_options(o, src, unit.as_deref(), models)?;
            opts.textures = textures.map(PathBuf::from);
            SourceSpec::Front3d(roots()?, opts)
        }
    })
}

/// The name of a source kind, as pipeline files and `--source` spell it.
fn kind_name(kind: SourceKind) -> &'static str {
    match kind {
        SourceKind::Demo => "demo",
        SourceKind::Files => "files",
        SourceKind::Shapenet => "shapenet",
        SourceKind::Mgn => "mgn",
        SourceKind::Front3d => "3d-front",
    }
}

/// Options given for another kind are errors, not silently ignored.
fn check_kind_options(
    o: &Overrides,
    src: &SourceSection,
    kind: SourceKind,
) -> Result<(), ConfigError> {
    use SourceKind::*;
    let given = |flag: bool, key: &str, kinds: &[SourceKind]| -> Result<(), ConfigError> {
        if flag && !kinds.contains(&kind) {
            return Err(ConfigError::Invalid(format!(
                "source option {key} does not apply to source kind {}",
                kind_name(kind)
            )));
        }
        Ok(())
    };
    given(
        src.synsets.is_some() || !o.synsets.is_empty(),
        "synsets",
        &[Shapenet],
    )?;
    given(
        src.ids_file.is_some() || o.ids_file.is_some(),
        "ids_file",
        &[Shapenet],
    )?;
    given(
        src.split.is_some() || o.split.is_some(),
        "split",
        &[Shapenet],
    )?;
    given(
        src.unit.is_some() || o.unit.is_some(),
        "unit",
        &[Mgn, Front3d],
    )?;
    given(src.garments.is_some(), "garments", &[Mgn])?;
    given(
        src.include_body.is_some() || o.include_body,
        "include_body",
        &[Mgn],
    )?;
    given(
        src.models.is_some() || o.models.is_some(),
        "models",
        &[Front3d],
    )?;
    given(src.mesh_types.is_some(), "mesh_types", &[Front3d])?;
    given(
        src.textures.is_some() || o.textures.is_some(),
        "textures",
        &[Front3d],
    )?;
    given(src.strict.is_some() || o.strict, "strict", &[Front3d])
}

/// MGN options: the unit (garment or subject), garments and bodies.
fn mgn_options(
    o: &Overrides,
    src: &SourceSection,
    unit: Option<&str>,
) -> Result<MgnOptions, ConfigError> {
    Ok(MgnOptions {
        unit: match unit {
            None | Some("garment") => MgnUnit::Garment,
            Some("subject") => MgnUnit::Subject,
            Some(u) => {
                return Err(ConfigError::Invalid(format!(
                    "mgn unit {u:?}: expected \"garment\" or \"subject\""
                )));
            }
        },
        garments: src.garments.clone().unwrap_or_default(),
        include_body: o.include_body || src.include_body.unwrap_or(false),
    })
}

/// 3D-FRONT options: the model folder (required), the unit (scene or room), mesh types.
fn front_options(
    o: &Overrides,
    src: &SourceSection,
    unit: Option<&str>,
    models: Option<String>,
) -> Result<FrontOptions, ConfigError> {
    Ok(FrontOptions {
        models: models.map(PathBuf::from).ok_or_else(|| {
            ConfigError::Invalid(
                "source kind 3d-front needs the 3D-FUTURE model folder: give --models DIR or [source] models".into(),
            )
        })?,
        unit: match unit {
            None | Some("scene") => FrontUnit::Scene,
            Some("room") => FrontUnit::Room,
            Some(u) => {
                return Err(ConfigError::Invalid(format!(
                    "3d-front unit {u:?}: expected \"scene\" or \"room\""
                )));
            }
        },
        mesh_types: src.mesh_types.clone().unwrap_or_default(),
        strict: o.strict || src.strict.unwrap_or(false),
        textures: None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unknown_key_names_key_and_file() {
        let e = parse_pipeline("[octree]\ndepht = 8\n", Path::new("p.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("p.toml") && e.contains("depht"), "{e}");
    }

    #[test]
    fn samples_section_flags_and_errors() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("s.toml");
        std::fs::write(
            &p,
            "[samples]\nsurface_points = [3000, 300, 3000]\nsets = [\"uniform:16\", \"near-surface:1000:0.08/0.02/0.003:1/49/50\"]\n",
        )
        .unwrap();
        let o = Overrides {
            pipeline: Some(p.clone()),
            ..Default::default()
        };
        let r = resolve(&o).unwrap();
        assert_eq!(r.run.params.surface_points, vec![300, 3000]);
        let names: Vec<String> = r.run.params.samples.iter().map(|s| s.to_string()).collect();
        assert_eq!(
            names,
            ["uniform:16", "near-surface:1000:0.08/0.02/0.003:1/49/50"]
        );
        // Flags replace the file's lists.
        let r = resolve(&Overrides {
            surface_points: Some(vec![10]),
            samples: vec!["random:5".parse().unwrap()],
            ..o.clone()
        })
        .unwrap();
        assert_eq!(r.run.params.surface_points, vec![10]);
        assert_eq!(r.run.params.samples.len(), 1);
        let bad = |text: &str| {
            std::fs::write(&p, text).unwrap();
            resolve(&o).unwrap_err().to_string()
        };
        assert!(bad("[samples]\npoints = [3]\n").contains("points"));
        assert!(bad("[samples]\nsets = [\"gauss:3\"]\n").contains("gauss:3"));
        assert!(bad("[samples]\nsets = [\"random:3\", \"random:3\"]\n").contains("twice"));
        assert!(bad("[samples]\nsurface_points = [0]\n").contains("outside"));
    }

    #[test]
    fn sizes() {
        assert_eq!(parse_size("256MiB").unwrap(), 256 << 20);
        assert_eq!(parse_size("1.5GB").unwrap(), 1_500_000_000);
        assert_eq!(parse_size("1000").unwrap(), 1000);
        assert!(parse_size("12 parsecs").is_err());
        assert!(parse_size("0").is_err());
    }

    #[test]
    fn flags_override_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("x.toml");
        std::fs::write(
            &p,
            "[source]\nkind = \"files\"\ninputs = [\"meshes\"]\n[octree]\ndepth = 6\n[output]\nxyz = true\nshard_size = \"1MiB\"\n",
        )
        .unwrap();
        let r = resolve(&Overrides {
            pipeline: Some(p.clone()),
            depth: Some(7),
            ..Default::default()
        })
        .unwrap();
        assert_eq!(r.run.params.depth, 7);
        assert!(r.run.params.xyz);
        assert_eq!(r.run.shard_size, 1 << 20);
        let want = vec![dir.path().join("meshes").to_string_lossy().into_owned()];
        assert!(matches!(&r.inputs, SourceSpec::Files(v) if *v == want));
        let r = resolve(&Overrides::default()).unwrap();
        assert!(matches!(r.inputs, SourceSpec::Demo));
        assert_eq!(r.run.params.depth, 8);
        assert!(
            resolve(&Overrides {
                depth: Some(0),
                ..Default::default()
            })
            .is_err()
        );
    }

    #[test]
    fn max_memory_from_the_flag_over_the_pipeline_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("p.toml");
        std::fs::write(&p, "[run]\nmax_memory = \"2G\"\n").unwrap();
        let with = |flag: Option<&str>| {
            resolve(&Overrides {
                pipeline: Some(p.clone()),
                max_memory: flag.map(String::from),
                ..Default::default()
            })
        };
        assert_eq!(with(None).unwrap().run.max_memory, 2_000_000_000);
        assert_eq!(with(Some("500M")).unwrap().run.max_memory, 500_000_000);
        assert_eq!(with(Some("1GiB")).unwrap().run.max_memory, 1 << 30);
        let e = with(Some("100k")).unwrap_err().to_string();
        assert!(
            e.contains("--max-memory") && e.contains("less than 1 MB"),
            "{e}"
        );
        std::fs::write(&p, "[run]\nmax_memory = 3000000\n").unwrap();
        assert_eq!(with(None).unwrap().run.max_memory, 3_000_000);
        assert_eq!(resolve(&Overrides::default()).unwrap().run.max_memory, 0);
    }
}
