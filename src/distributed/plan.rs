//! The plan of a distributed run (`OUT/plan.json`): the sorted shape list with cost estimates, the parameters and their hash.
//!
//! A plan is made once (`gen-dataset plan`) and read by every rank, so all ranks agree on
//! the shape list whatever their file systems list. Shape sources are stored as absolute
//! paths: the inputs must be visible at the same paths on every worker.

use crate::dataset::params::Params;
use crate::dataset::schema;
use crate::dataset::write::write_atomic;
use crate::run::source::demo;
use crate::run::source::{Origin, ShapeJob};
use crate::run::stamp::{self, Stamp};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::fs;
use std::path::{Path, PathBuf};

/// The `format` value of a plan file.
pub const PLAN_FORMAT: &str = "gen-dataset plan";
/// The plan file version this build reads and writes.
pub const PLAN_VERSION: u32 = 1;
/// The fixed part of every shape's estimated cost, in bytes of mesh file.
///
/// A shape's octree and labels cost about the same at a given depth whatever its file
/// size (the number of corners grows with the surface area in the cube, not with the
/// face count), so each shape counts as this many bytes plus its file size.
pub const SHAPE_BASE_COST: u64 = 256 * 1024;

/// The file name of a plan inside a dataset directory.
pub const PLAN_FILE: &str = "plan.json";

/// Where the planned shapes come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlanSource {
    /// Mesh files (absolute paths in [`PlannedShape::source`]).
    Files,
    /// The built-in demo set (looked up by id).
    Demo,
}

/// One shape of a plan.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlannedShape {
    /// Shape id, unique in the plan.
    pub id: String,
    /// Absolute path of the mesh file, or `demo:NAME` / `procedural:NAME`.
    pub source: String,
    /// Bytes of the mesh file (for glTF, with its external buffers).
    pub bytes: u64,
    /// Estimated cost: [`SHAPE_BASE_COST`] + `bytes`.
    pub cost: u64,
    /// The newest modification time of the shape's files at planning, in nanoseconds since
    /// 1970: a worker fails the shape when its files no longer have this time and `bytes`
    /// ([`crate::run::stamp`]). Absent for the demo set.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mtime_ns: Option<u64>,
    /// Dataset layout name.
    pub dataset: String,
    /// Category, when the layout has one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub category: Option<String>,
    /// How to rebuild the shape when it is not one mesh file: several files, a 3D-FRONT
    /// scene, or a shape its layout could not describe.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub origin: Option<PlannedOrigin>,
}

/// A shape that is not a single mesh file, as stored in the plan.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum PlannedOrigin {
    /// Several mesh files forming one shape (absolute paths).
    Files {
        /// The files.
        paths: Vec<PathBuf>,
    },
    /// A 3D-FRONT scene or room.
    Front3d(crate::run::source::front3d::SceneJob),
    /// A shape that fails at load with this message.
    Unusable {
        /// The file or folder.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

/// `OUT/plan.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    /// Always [`PLAN_FORMAT`].
    pub format: String,
    /// Plan file version ([`PLAN_VERSION`]).
    pub version: u32,
    /// The generator that wrote the plan.
    pub generator: String,
    /// Where the shapes come from.
    pub source: PlanSource,
    /// The inputs as the user gave them (for people; workers use `shapes`).
    pub inputs: Vec<String>,
    /// The number of ranks, when fixed at planning time (`plan --world N`).
    #[serde(default)]
    pub world: Option<u32>,
    /// The row-affecting parameters every rank must run with.
    pub params: Params,
    /// Hash of `params` ([`Params::hash`]).
    pub params_hash: String,
    /// How `cost` was estimated.
    pub cost_rule: String,
    /// Sum of the shapes' costs.
    pub total_cost: u64,
    /// The shapes, sorted by id.
    pub shapes: Vec<PlannedShape>,
}

/// Errors of making, reading and using a plan.
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    /// The plan file cannot be read or written.
    #[error("{path}: {message}")]
    File {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The plan file is not a valid plan.
    #[error("{path}: not a valid gen-dataset plan: {message}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A mesh file of the plan cannot be inspected.
    #[error("{path}: cannot read the mesh file's size: {source}")]
    Stat {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The worker's parameters are not the plan's.
    #[error(
        "{path}: the plan was made with other parameters (plan hash {plan_hash}…, this worker {worker_hash}…): {differences}; \
         run the worker with the plan's settings (or without row-affecting flags to use them), or plan into another --output"
    )]
    ParamsMismatch {
        /// The plan file.
        path: PathBuf,
        /// First 12 hex digits of the plan's hash.
        plan_hash: String,
        /// First 12 hex digits of the worker's hash.
        worker_hash: String,
        /// Which parameters differ, e.g. `depth: plan 6, worker 7`.
        differences: String,
    },
    /// The worker's world size is not the plan's or the dataset's.
    #[error("{path}: {message}")]
    World {
        /// The plan file or the completion marker at odds.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The plan names a demo shape this build does not have.
    #[error("{path}: shape {id} is not in this build's demo set")]
    UnknownDemo {
        /// The plan file.
        path: PathBuf,
        /// The id.
        id: String,
    },
}

fn file_err(path: &Path, message: impl ToString) -> PlanError {
    PlanError::File {
        path: path.to_path_buf(),
        message: message.to_string(),
    }
}

fn invalid(path: &Path, message: impl ToString) -> PlanError {
    PlanError::Invalid {
        path: path.to_path_buf(),
        message: message.to_string(),
    }
}

/// Bytes of a mesh file; for `.gltf`, plus the external buffers it names.
pub fn mesh_bytes(path: &Path) -> Result<u64, PlanError> {
    stamp::stamp(&[path.to_path_buf()])
        .map(|s| s.bytes)
        .map_err(|(path, source)| PlanError::Stat { path, source })
}

impl Plan {
    /// A plan of `jobs` (sorted by id, as [`crate::run::source::files()`] and [`demo::jobs`]
    /// return them) with `params`. File paths are made absolute.
    pub fn new(
        jobs: &[ShapeJob],
        params: &Params,
        inputs: Vec<String>,
        world: Option<u32>,
    ) -> Result<Plan, PlanError> {
        let mut source = PlanSource::Files;
        let mut shapes = Vec::with_capacity(jobs.len());
        for job in jobs {
            let mut origin = None;
            let abs = |p: &Path| {
                std::path::absolute(p).map_err(|source| PlanError::Stat {
                    path: p.to_path_buf(),
                    source,
                })
            };
            let (src, bytes) = match &job.origin {
                Origin::Files(paths) => {
                    let paths: Vec<PathBuf> =
                        paths.iter().map(|p| abs(p)).collect::<Result<_, _>>()?;
                    let mut bytes = 0;
                    for p in &paths {
                        bytes += mesh_bytes(p)?;
                    }
                    origin = Some(PlannedOrigin::Files {
                        paths: paths.clone(),
                    });
                    (Origin::Files(paths).describe(), bytes)
                }
                Origin::Front3d(scene) => {
                    let mut scene = (**scene).clone();
                    scene.json = abs(&scene.json)?;
                    scene.models = abs(&scene.models)?;
                    let bytes = fs::metadata(&scene.json).map(|m| m.len()).unwrap_or(0);
                    let src = Origin::Front3d(std::sync::Arc::new(scene.clone())).describe();
                    origin = Some(PlannedOrigin::Front3d(scene));
                    (src, bytes)
                }
                Origin::Unusable { path, message } => {
                    origin = Some(PlannedOrigin::Unusable {
                        path: path.clone(),
                        message: message.clone(),
                    });
                    (path.display().to_string(), 0)
                }
                Origin::File(p) => {
                    let abs = std::path::absolute(p).map_err(|source| PlanError::Stat {
                        path: p.clone(),
                        source,
                    })?;
                    let bytes = mesh_bytes(&abs)?;
                    (abs.to_string_lossy().into_owned(), bytes)
                }
                Origin::Embedded { bytes, .. } => {
                    source = PlanSource::Demo;
                    (job.origin.describe(), bytes.len() as u64)
                }
                Origin::Procedural { .. } => {
                    source = PlanSource::Demo;
                    (job.origin.describe(), 0)
                }
            };
            let files = match &origin {
                Some(PlannedOrigin::Files { paths }) => paths.clone(),
                Some(PlannedOrigin::Front3d(scene)) => vec![scene.json.clone()],
                Some(PlannedOrigin::Unusable { .. }) => Vec::new(),
                None if source == PlanSource::Files => vec![PathBuf::from(&src)],
                None => Vec::new(),
            };
            let mtime_ns = stamp::stamp(&files).ok().and_then(|s| s.mtime_ns);
            shapes.push(PlannedShape {
                id: job.id.clone(),
                source: src,
                bytes,
                cost: SHAPE_BASE_COST + bytes,
                mtime_ns,
                dataset: job.dataset.clone(),
                category: job.category.clone(),
                origin,
            });
        }
        shapes.sort_by(|a, b| a.id.cmp(&b.id));
        let total_cost = shapes.iter().map(|s| s.cost).sum();
        Ok(Plan {
            format: PLAN_FORMAT.into(),
            version: PLAN_VERSION,
            generator: schema::GENERATOR.into(),
            source,
            inputs,
            world,
            params: params.clone(),
            params_hash: params.hash(),
            cost_rule: format!("{SHAPE_BASE_COST} + file bytes (glTF: with external buffers)"),
            total_cost,
            shapes,
        })
    }

    /// The path of the plan of dataset `root`.
    pub fn path(root: &Path) -> PathBuf {
        root.join(PLAN_FILE)
    }

    /// Reads and checks a plan file: format, version, unique sorted ids, and that the
    /// stored hash is the hash of the stored parameters.
    pub fn read(path: &Path) -> Result<Plan, PlanError> {
        let text = fs::read_to_string(path).map_err(|e| file_err(path, e))?;
        let plan: Plan = serde_json::from_str(&text).map_err(|e| invalid(path, e))?;
        if plan.format != PLAN_FORMAT {
            return Err(invalid(
                path,
                format!("format is {:?}, expected {PLAN_FORMAT:?}", plan.format),
            ));
        }
        if plan.version != PLAN_VERSION {
            return Err(invalid(
                path,
                format!(
                    "version {} (this build reads version {PLAN_VERSION})",
                    plan.version
                ),
            ));
        }
        let hash = plan.params.hash();
        if hash != plan.params_hash {
            return Err(invalid(
                path,
                format!(
                    "params_hash {}… is not the hash of its params ({}…): the file was edited; re-plan",
                    short(&plan.params_hash),
                    short(&hash)
                ),
            ));
        }
        for w in plan.shapes.windows(2) {
            if w[0].id >= w[1].id {
                return Err(invalid(
                    path,
                    format!(
                        "shape ids are not sorted and unique at {:?}, {:?}",
                        w[0].id, w[1].id
                    ),
                ));
            }
        }
        if plan.world == Some(0) {
            return Err(invalid(path, "world is 0"));
        }
        Ok(plan)
    }

    /// Writes the plan atomically to `path`.
    pub fn write(&self, path: &Path) -> Result<(), PlanError> {
        let text = serde_json::to_string(self).expect("plan serialises") + "\n";
        write_atomic(path, text.as_bytes()).map_err(|e| file_err(path, e))
    }

    /// True when `other` plans the same work: same shapes, parameters and world
    /// (the generator and input spelling may differ).
    pub fn same_work(&self, other: &Plan) -> bool {
        self.shapes == other.shapes
            && self.params_hash == other.params_hash
            && self.world == other.world
    }

    /// Refuses a worker whose parameters are not the plan's; `path` is named in the error.
    pub fn check_params(&self, worker: &Params, path: &Path) -> Result<(), PlanError> {
        let worker_hash = worker.hash();
        if worker_hash == self.params_hash {
            return Ok(());
        }
        Err(PlanError::ParamsMismatch {
            path: path.to_path_buf(),
            plan_hash: short(&self.params_hash).into(),
            worker_hash: short(&worker_hash).into(),
            differences: differences(&self.params, worker),
        })
    }

    /// The shape jobs at `indices` of the plan, in that order.
    pub fn jobs(&self, indices: &[usize], path: &Path) -> Result<Vec<ShapeJob>, PlanError> {
        let demo: HashMap<String, ShapeJob> = if self.source == PlanSource::Demo {
            demo::jobs()
                .into_iter()
                .map(|j| (j.id.clone(), j))
                .collect()
        } else {
            HashMap::new()
        };
        indices
            .iter()
            .map(|&i| {
                let s = &self.shapes[i];
                match self.source {
                    PlanSource::Files => Ok(ShapeJob {
                        id: s.id.clone(),
                        origin: match &s.origin {
                            None => Origin::File(PathBuf::from(&s.source)),
                            Some(PlannedOrigin::Files { paths }) => Origin::Files(paths.clone()),
                            Some(PlannedOrigin::Front3d(scene)) => {
                                Origin::Front3d(std::sync::Arc::new(scene.clone()))
                            }
                            Some(PlannedOrigin::Unusable { path, message }) => Origin::Unusable {
                                path: path.clone(),
                                message: message.clone(),
                            },
                        },
                        dataset: s.dataset.clone(),
                        category: s.category.clone(),
                    }),
                    PlanSource::Demo => {
                        demo.get(&s.id)
                            .cloned()
                            .ok_or_else(|| PlanError::UnknownDemo {
                                path: path.to_path_buf(),
                                id: s.id.clone(),
                            })
                    }
                }
            })
            .collect()
    }

    /// Refuses a world size other than the plan's (`plan --world N`) or than the one
    /// ranks of dataset `root` already completed with: shares depend on the world size,
    /// so mixing two would write some shapes twice and others never.
    pub fn check_world(&self, world: u32, root: &Path) -> Result<(), PlanError> {
        if let Some(w) = self.world
            && w != world
        {
            return Err(PlanError::World {
                path: Self::path(root),
                message: format!(
                    "the plan is for {w} ranks, this worker was started as one of {world}; use --world {w}"
                ),
            });
        }
        let dir = root.join("completions");
        for e in fs::read_dir(&dir).into_iter().flatten().flatten() {
            let Ok(text) = fs::read_to_string(e.path()) else {
                continue;
            };
            if let Ok(v) = serde_json::from_str::<serde_json::Value>(&text)
                && let Some(w) = v.get("world").and_then(|w| w.as_u64())
                && w != world as u64
            {
                return Err(PlanError::World {
                    path: e.path(),
                    message: format!(
                        "this rank completed as one of {w} ranks, this worker was started as one of {world}; \
                         keep one world size per dataset (or write into another --output)"
                    ),
                });
            }
        }
        Ok(())
    }

    /// What the files of the shapes at `indices` were at planning, by shape id, for the
    /// worker to check ([`crate::run::stamp::check`]). Shapes without files (the demo set, an
    /// unusable entry) have none.
    pub fn stamps(&self, indices: &[usize]) -> HashMap<String, Stamp> {
        indices
            .iter()
            .map(|&i| &self.shapes[i])
            .filter(|s| s.mtime_ns.is_some() || self.source == PlanSource::Files)
            .filter(|s| !matches!(s.origin, Some(PlannedOrigin::Unusable { .. })))
            .map(|s| {
                (
                    s.id.clone(),
                    Stamp {
                        bytes: s.bytes,
                        mtime_ns: s.mtime_ns,
                    },
                )
            })
            .collect()
    }

    /// The estimated costs, in plan order.
    pub fn costs(&self) -> Vec<u64> {
        self.shapes.iter().map(|s| s.cost).collect()
    }
}

fn short(h: &str) -> &str {
    h.get(..12).unwrap_or(h)
}

/// Human list of the parameters that differ between `plan` and `worker`.
fn differences(plan: &Params, worker: &Params) -> String {
    let a = serde_json::to_value(plan).expect("serialises");
    let b = serde_json::to_value(worker).expect("serialises");
    let mut out = Vec::new();
    if let (Some(a), Some(b)) = (a.as_object(), b.as_object()) {
        for (k, va) in a {
            let vb = b.get(k).cloned().unwrap_or(serde_json::Value::Null);
            if *va != vb {
                out.push(format!("{k}: plan {va}, worker {vb}"));
            }
        }
    }
    if out.is_empty() {
        "the parameter sets differ".into()
    } else {
        out.join("; ")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn demo_plan_round_trips_and_rebuilds_jobs() {
        let dir = tempfile::tempdir().unwrap();
        let plan = Plan::new(&demo::jobs(), &Params::default(), vec![], Some(3)).unwrap();
        assert_eq!(plan.source, PlanSource::Demo);
        assert_eq!(plan.shapes.len(), demo::jobs().len());
        let p = dir.path().join(PLAN_FILE);
        plan.write(&p).unwrap();
        let back = Plan::read(&p).unwrap();
        assert_eq!(back, plan);
        let jobs = back.jobs(&[2, 0], &p).unwrap();
        assert_eq!(jobs[0].id, plan.shapes[2].id);
        assert_eq!(jobs[1].id, plan.shapes[0].id);
    }

    #[test]
    fn edited_plan_and_other_params_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join(PLAN_FILE);
        let plan = Plan::new(&demo::jobs(), &Params::default(), vec![], None).unwrap();
        let worker = Params {
            depth: 7,
            ..Params::default()
        };
        let e = plan.check_params(&worker, &p).unwrap_err().to_string();
        assert!(e.contains("depth: plan 8, worker 7"), "{e}");
        assert!(plan.check_params(&Params::default(), &p).is_ok());
        let mut edited = plan.clone();
        edited.params.depth = 9;
        edited.write(&p).unwrap();
        let e = Plan::read(&p).unwrap_err().to_string();
        assert!(e.contains("was edited"), "{e}");
        fs::write(&p, "{\"format\": 3}").unwrap();
        assert!(
            Plan::read(&p)
                .unwrap_err()
                .to_string()
                .contains("plan.json")
        );
    }
}
