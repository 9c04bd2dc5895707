//! The Multi-Garment Net (MGN) layout: one folder per subject holding garment OBJs.
//!
//! Garments are the files named after MGN's five garment classes (`Pants`, `ShortPants`,
//! `ShirtNoCoat`, `TShirtNoCoat`, `LongCoat`; `.obj`, any case). Each garment is a shape
//! `SUBJECT/GARMENT` (category = the garment class), or with `unit = subject` a subject's
//! garments together are one shape `SUBJECT` (category `subject`). Body meshes
//! (`smpl_registered.obj`, `scan.obj`, `body.obj`) are left out unless asked for; they
//! are then shapes of their own (`SUBJECT/BODY`, category `body`) or part of the subject.

use super::{Jobs, Origin, ShapeJob, SourceError, sorted_entries};
use std::path::{Path, PathBuf};

/// MGN's garment classes.
pub const GARMENTS: [&str; 5] = [
    "LongCoat",
    "Pants",
    "ShirtNoCoat",
    "ShortPants",
    "TShirtNoCoat",
];
/// File stems taken as body meshes.
pub const BODIES: [&str; 3] = ["body", "scan", "smpl_registered"];

/// What one MGN shape is.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum MgnUnit {
    /// One shape per garment.
    #[default]
    Garment,
    /// One shape per subject, its garments together.
    Subject,
}

/// Options of the MGN source.
#[derive(Clone, Debug, Default)]
pub struct MgnOptions {
    /// What one shape is.
    pub unit: MgnUnit,
    /// Only these garment classes (all when empty).
    pub garments: Vec<String>,
    /// Include body meshes.
    pub include_body: bool,
}

fn classify(p: &Path) -> Option<(String, bool)> {
    if !p.extension().is_some_and(|e| e.eq_ignore_ascii_case("obj")) {
        return None;
    }
    let stem = p.file_stem()?.to_string_lossy().into_owned();
    if let Some(g) = GARMENTS.iter().find(|g| g.eq_ignore_ascii_case(&stem)) {
        return Some((g.to_string(), false));
    }
    BODIES
        .iter()
        .any(|b| b.eq_ignore_ascii_case(&stem))
        .then_some((stem, true))
}

/// The MGN shapes under `root`, lazily, sorted.
pub fn mgn(root: &Path, opts: &MgnOptions) -> Result<Jobs, SourceError> {
    if !root.is_dir() {
        return Err(SourceError::NotFound(root.display().to_string()));
    }
    for g in &opts.garments {
        if !GARMENTS.iter().any(|x| x.eq_ignore_ascii_case(g)) {
            return Err(SourceError::Option(format!(
                "unknown MGN garment {g:?} (expected one of {GARMENTS:?})"
            )));
        }
    }
    let subjects: Vec<PathBuf> = sorted_entries(root)?
        .into_iter()
        .filter(|p| p.is_dir())
        .collect();
    let opts = opts.clone();
    let iter = subjects.into_iter().flat_map(move |dir| {
        let subject = dir
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let mut files: Vec<(String, bool, PathBuf)> = match sorted_entries(&dir) {
            Err(e) => return vec![Err(e)],
            Ok(entries) => entries
                .into_iter()
                .filter_map(|p| classify(&p).map(|(name, body)| (name, body, p)))
                .filter(|(name, body, _)| {
                    if *body {
                        opts.include_body
                    } else {
                        opts.garments.is_empty()
                            || opts.garments.iter().any(|g| g.eq_ignore_ascii_case(name))
                    }
                })
                .collect(),
        };
        files.sort_by(|a, b| a.0.cmp(&b.0));
        match opts.unit {
            MgnUnit::Garment => files
                .into_iter()
                .map(|(name, body, path)| {
                    Ok(ShapeJob {
                        id: format!("{subject}/{name}"),
                        origin: Origin::File(path),
                        dataset: "mgn".into(),
                        category: Some(if body { "body".into() } else { name }),
                    })
                })
                .collect(),
            MgnUnit::Subject if files.is_empty() => Vec::new(),
            MgnUnit::Subject => vec![Ok(ShapeJob {
                id: subject.clone(),
                origin: Origin::Files(files.into_iter().map(|f| f.2).collect()),
                dataset: "mgn".into(),
                category: Some("subject".into()),
            })],
        }
    });
    Ok(Box::new(iter))
}
