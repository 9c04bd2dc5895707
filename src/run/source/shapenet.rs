//! ShapeNetCore v1 (`SYNSET/ID/model.obj`) and v2 (`SYNSET/ID/models/model_normalized.obj`).
//!
//! Shape ids are `SYNSET/ID`; the category is the synset's name from `taxonomy.json` at
//! the root when present (its first comma-separated name), else from the built-in table
//! of the 55 ShapeNetCore synsets. Filters: a list of synsets, and an id list — a text
//! file with one `ID` or `SYNSET/ID` per line (`#` comments), or ShapeNet's official
//! split CSV (columns `synsetId`, `modelId`, `split`; with `split` chosen by name).
//! Synset folders are listed one at a time, sorted, so a 50k-model tree starts at once.

use super::{Jobs, Origin, ShapeJob, SourceError, sorted_entries};
use std::collections::{BTreeMap, HashSet};
use std::path::{Path, PathBuf};

/// The 55 synsets of ShapeNetCore v2 and their names.
pub const SYNSETS: [(&str, &str); 55] = [
    ("02691156", "airplane"),
    ("02747177", "trash bin"),
    ("02773838", "bag"),
    ("02801938", "basket"),
    ("02808440", "bathtub"),
    ("02818832", "bed"),
    ("02828884", "bench"),
    ("02843684", "birdhouse"),
    ("02871439", "bookshelf"),
    ("02876657", "bottle"),
    ("02880940", "bowl"),
    ("02924116", "bus"),
    ("02933112", "cabinet"),
    ("02942699", "camera"),
    ("02946921", "can"),
    ("02954340", "cap"),
    ("02958343", "car"),
    ("02992529", "cellphone"),
    ("03001627", "chair"),
    ("03046257", "clock"),
    ("03085013", "keyboard"),
    ("03207941", "dishwasher"),
    ("03211117", "display"),
    ("03261776", "earphone"),
    ("03325088", "faucet"),
    ("03337140", "file cabinet"),
    ("03467517", "guitar"),
    ("03513137", "helmet"),
    ("03593526", "jar"),
    ("03624134", "knife"),
    ("03636649", "lamp"),
    ("03642806", "laptop"),
    ("03691459", "loudspeaker"),
    ("03710193", "mailbox"),
    ("03759954", "microphone"),
    ("03761084", "microwave"),
    ("03790512", "motorbike"),
    ("03797390", "mug"),
    ("03928116", "piano"),
    ("03938244", "pillow"),
    ("03948459", "pistol"),
    ("03991062", "pot"),
    ("04004475", "printer"),
    ("04074963", "remote control"),
    ("04090263", "rifle"),
    ("04099429", "rocket"),
    ("04225987", "skateboard"),
    ("04256520", "sofa"),
    ("04330267", "stove"),
    ("04379243", "table"),
    ("04401088", "telephone"),
    ("04460130", "tower"),
    ("04468005", "train"),
    ("04530566", "watercraft"),
    ("04554684", "washer"),
];

/// Options of the ShapeNet source.
#[derive(Clone, Debug, Default)]
pub struct ShapeNetOptions {
    /// Only these synsets (all when empty).
    pub synsets: Vec<String>,
    /// Only the ids listed in this file.
    pub ids_file: Option<PathBuf>,
    /// With an official split CSV: only rows of this split (`train`, `val`, `test`).
    pub split: Option<String>,
}

/// The ShapeNet shapes under `root`, lazily, sorted by `SYNSET/ID`.
pub fn shapenet(root: &Path, opts: &ShapeNetOptions) -> Result<Jobs, SourceError> {
    if !root.is_dir() {
        return Err(SourceError::NotFound(root.display().to_string()));
    }
    let names = categories(root)?;
    let wanted = match &opts.ids_file {
        Some(f) => Some(read_ids(f, opts.split.as_deref())?),
        None => {
            if opts.split.is_some() {
                return Err(SourceError::Option(
                    "a ShapeNet split needs an ids file (the official split CSV)".into(),
                ));
            }
            None
        }
    };
    let synset_filter: HashSet<String> = opts.synsets.iter().cloned().collect();
    let synsets: Vec<PathBuf> = sorted_entries(root)?
        .into_iter()
        .filter(|p| p.is_dir())
        .filter(|p| {
            let name = p
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            name.len() == 8
                && name.bytes().all(|b| b.is_ascii_digit())
                && (synset_filter.is_empty() || synset_filter.contains(&name))
        })
        .collect();
    let iter = synsets.into_iter().flat_map(move |dir| {
        let synset = dir
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let category = names.get(&synset).cloned();
        let wanted = wanted.clone();
        let models: Vec<Result<ShapeJob, SourceError>> = match sorted_entries(&dir) {
            Err(e) => vec![Err(e)],
            Ok(entries) => entries
                .into_iter()
                .filter(|p| p.is_dir())
                .filter_map(|model_dir| {
                    let id = model_dir.file_name()?.to_string_lossy().into_owned();
                    let full = format!("{synset}/{id}");
                    if let Some(w) = &wanted
                        && !w.contains(&full)
                        && !w.contains(&id)
                    {
                        return None;
                    }
                    let v2 = model_dir.join("models").join("model_normalized.obj");
                    let v1 = model_dir.join("model.obj");
                    let file = if v2.is_file() {
                        v2
                    } else if v1.is_file() {
                        v1
                    } else {
                        return Some(Err(SourceError::Dataset {
                            path: model_dir.clone(),
                            message: "no models/model_normalized.obj (v2) or model.obj (v1)".into(),
                        }));
                    };
                    Some(Ok(ShapeJob {
                        id: full,
                        origin: Origin::File(file),
                        dataset: "shapenet".into(),
                        category: category.clone().or_else(|| Some(synset.clone())),
                    }))
                })
                .collect(),
        };
        models
    });
    Ok(Box::new(iter))
}

/// Synset names: `taxonomy.json` when present, else the built-in table.
fn categories(root: &Path) -> Result<BTreeMap<String, String>, SourceError> {
    let mut names: BTreeMap<String, String> = SYNSETS
        .iter()
        .map(|(s, n)| (s.to_string(), n.to_string()))
        .collect();
    let tax = root.join("taxonomy.json");
    if tax.is_file() {
        let bad = |message: String| SourceError::Dataset {
            path: tax.clone(),
            message,
        };
        let text = std::fs::read_to_string(&tax).map_err(|e| bad(e.to_string()))?;
        let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| bad(e.to_string()))?;
        let list = v
            .as_array()
            .ok_or_else(|| bad("expected a JSON list".into()))?;
        for entry in list {
            if let (Some(id), Some(name)) = (
                entry.get("synsetId").and_then(|x| x.as_str()),
                entry.get("name").and_then(|x| x.as_str()),
            ) {
                let first = name.split(',').next().unwrap_or(name).trim().to_string();
                names.insert(id.to_string(), first);
            }
        }
    }
    Ok(names)
}

/// Reads an id list: a text file of `ID` / `SYNSET/ID` lines, or the official split CSV.
fn read_ids(path: &Path, split: Option<&str>) -> Result<HashSet<String>, SourceError> {
    let bad = |message: String| SourceError::Dataset {
        path: path.to_path_buf(),
        message,
    };
    let text = std::fs::read_to_string(path).map_err(|e| bad(e.to_string()))?;
    let mut lines = text
        .lines()
        .filter(|l| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
    let mut ids = HashSet::new();
    let first = lines.next().unwrap_or("");
    if first.contains("modelId") {
        let cols: Vec<&str> = first.split(',').map(str::trim).collect();
        let col = |name: &str| {
            cols.iter()
                .position(|c| *c == name)
                .ok_or_else(|| bad(format!("split CSV has no {name} column")))
        };
        let (syn, model) = (col("synsetId")?, col("modelId")?);
        let sp = cols.iter().position(|c| *c == "split");
        if split.is_some() && sp.is_none() {
            return Err(bad("split CSV has no split column".into()));
        }
        for (n, line) in lines.enumerate() {
            let f: Vec<&str> = line.split(',').map(str::trim).collect();
            let get = |i: usize| {
                f.get(i)
                    .copied()
                    .ok_or_else(|| bad(format!("line {}: too few columns", n + 2)))
            };
            if let (Some(want), Some(i)) = (split, sp)
                && get(i)? != want
            {
                continue;
            }
            // The CSV writes synsets without their leading zero.
            ids.insert(format!("{:0>8}/{}", get(syn)?, get(model)?));
        }
    } else {
        if split.is_some() {
            return Err(bad(
                "a split name needs the official split CSV (with a modelId column)".into(),
            ));
        }
        for l in std::iter::once(first).chain(lines) {
            ids.insert(l.trim().to_string());
        }
    }
    Ok(ids)
}

#[cfg(test)]
mod tests {
    #[test]
    fn table_has_the_55_core_synsets_sorted_and_unique() {
        let ids: Vec<&str> = super::SYNSETS.iter().map(|s| s.0).collect();
        let mut sorted = ids.clone();
        sorted.sort();
        sorted.dedup();
        assert_eq!(ids, sorted);
        assert_eq!(ids.len(), 55);
    }
}
