//! Pipeline files (TOML) and their merge with command-line flags into one resolved plan.
//!
//! Precedence: a flag given on the command line, else the pipeline file's value, else
//! the built-in default. Unknown keys in a pipeline file are errors naming the key and
//! the file.

use crate::label::Closest;
use crate::normalise::{DEFAULT_MARGIN, Normalisation};
use crate::params::Params;
use crate::progress::ProgressMode;
use crate::run::{DEFAULT_SHARD_SIZE, DEFAULT_ZSTD_LEVEL, RunOptions};
use crate::schema::LABEL_SEMANTICS;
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
    /// Normalisation settings.
    #[serde(default)]
    pub normalise: NormaliseSection,
    /// Labelling settings.
    #[serde(default)]
    pub label: LabelSection,
    /// Output settings.
    #[serde(default)]
    pub output: OutputSection,
    /// Execution settings.
    #[serde(default)]
    pub run: RunSection,
}

/// `[source]`.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SourceSection {
    /// `demo` (the built-in set) or `files`.
    pub kind: Option<SourceKind>,
    /// Files, folders or globs; relative paths are relative to the pipeline file.
    pub inputs: Option<Vec<String>>,
}

/// Source kinds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SourceKind {
    /// The built-in demo set.
    Demo,
    /// Mesh files, folders and globs.
    Files,
}

/// `[octree]`.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OctreeSection {
    /// Maximum depth.
    pub depth: Option<u8>,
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

/// Parses `--box`: six numbers `xmin,ymin,zmin,xmax,ymax,zmax`, or one number `s`
/// for the box `[-s, s]^3`.
pub fn parse_box(values: &[f64]) -> Result<Normalisation, ConfigError> {
    match values {
        [s] if *s > 0.0 => Ok(Normalisation::Box {
            min: [-s; 3],
            max: [*s; 3],
        }),
        [a, b, c, d, e, f] => {
            if !(d > a && e > b && f > c) {
                return Err(ConfigError::Invalid(format!(
                    "box {values:?}: each max must be greater than its min"
                )));
            }
            Ok(Normalisation::Box {
                min: [*a, *b, *c],
                max: [*d, *e, *f],
            })
        }
        _ => Err(ConfigError::Invalid(format!(
            "box {values:?}: give six numbers xmin,ymin,zmin,xmax,ymax,zmax or one half-size"
        ))),
    }
}

/// Values from the command line; `None` means "not given".
#[derive(Clone, Debug, Default)]
pub struct Overrides {
    /// `--pipeline`.
    pub pipeline: Option<PathBuf>,
    /// `--input` (repeatable).
    pub inputs: Vec<String>,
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
    /// `--xyz`.
    pub xyz: bool,
    /// `--threads`.
    pub threads: Option<usize>,
    /// `--in-flight`.
    pub in_flight: Option<usize>,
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
            || self.xyz
    }
}

/// What to read, resolved.
#[derive(Clone, Debug, PartialEq)]
pub enum Inputs {
    /// The demo set.
    Demo,
    /// Files, folders, globs.
    Files(Vec<String>),
}

/// The resolved plan of a generate run.
#[derive(Clone, Debug)]
pub struct Resolved {
    /// What to read.
    pub inputs: Inputs,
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
    let inputs = if !o.inputs.is_empty() {
        Inputs::Files(o.inputs.clone())
    } else {
        match (file.source.kind, &file.source.inputs) {
            (Some(SourceKind::Demo), _) | (None, None) => Inputs::Demo,
            (_, Some(list)) if !list.is_empty() => Inputs::Files(
                list.iter()
                    .map(|s| {
                        if Path::new(s).is_absolute() {
                            s.clone()
                        } else {
                            base.join(s).to_string_lossy().into_owned()
                        }
                    })
                    .collect(),
            ),
            _ => {
                return Err(ConfigError::Invalid(
                    "source kind \"files\" needs inputs: give --input PATH or [source] inputs"
                        .into(),
                ));
            }
        }
    };
    let depth = o.depth.or(file.octree.depth).unwrap_or(8);
    if !(1..=crate::octree::MAX_DEPTH).contains(&depth) {
        return Err(ConfigError::Invalid(format!(
            "depth {depth} is outside 1..={}",
            crate::octree::MAX_DEPTH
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
    let params = Params {
        depth,
        normalisation,
        closest: o.closest.or(file.label.closest).unwrap_or(Closest::Local),
        xyz: o.xyz || file.output.xyz.unwrap_or(false),
        label_semantics: LABEL_SEMANTICS.to_string(),
    };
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
        progress: o.progress,
        overwrite: o.overwrite,
    };
    Ok(Resolved { inputs, run })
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
        assert_eq!(
            r.inputs,
            Inputs::Files(vec![
                dir.path().join("meshes").to_string_lossy().into_owned()
            ])
        );
        let r = resolve(&Overrides::default()).unwrap();
        assert_eq!(r.inputs, Inputs::Demo);
        assert_eq!(r.run.params.depth, 8);
        assert!(
            resolve(&Overrides {
                depth: Some(0),
                ..Default::default()
            })
            .is_err()
        );
    }
}
