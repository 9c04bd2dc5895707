//! The default verb: label meshes into a dataset.

use anyhow::Context;
use clap::Args;
use gen_dataset::distributed::plan::Plan;
use gen_dataset::distributed::rank;
use gen_dataset::field::label::Closest;
use gen_dataset::field::samples::SampleSpec;
use gen_dataset::run::config::{self, List, Overrides, SourceKind};
use gen_dataset::run::driver::{self, RunSummary};
use gen_dataset::run::lock;
use gen_dataset::run::progress::{ProgressMode, human_count};
use gen_dataset::run::source::{ShapeJob, SourceSpec};
use std::path::PathBuf;
use std::process::ExitCode;

/// The flags that say what to read and with which parameters (shared by `plan`).
#[derive(Args, Debug)]
pub struct SettingsArgs {
    /// Pipeline file (TOML) with the dataset's settings; flags override it.
    #[arg(long, value_name = "FILE")]
    pub pipeline: Option<PathBuf>,
    /// A mesh file (.obj, .gltf, .glb, .ply), a folder (searched recursively) or a glob.
    /// Repeatable. Without any, the built-in demo set is used. Not with a plan: planned
    /// workers read the shape list from OUT/plan.json.
    #[arg(long, short, value_name = "PATH")]
    pub input: Vec<String>,
    /// The layout of the inputs: files (meshes, folders, globs), shapenet (ShapeNetCore v1/v2
    /// roots), mgn (Multi-Garment Net roots), 3d-front (scene JSON folders; needs --models),
    /// demo [default: files with --input, else demo].
    #[arg(long, value_enum, value_name = "KIND")]
    pub source: Option<SourceKind>,
    /// 3d-front: the 3D-FUTURE model folder (JID/raw_model.obj).
    #[arg(long, value_name = "DIR")]
    pub models: Option<String>,
    /// 3d-front: the 3D-FRONT-texture folder (HASH/texture.png) for floor and wall
    /// textures in rendered views [default: their materials' colours only].
    #[arg(long, value_name = "DIR")]
    pub textures: Option<String>,
    /// What one shape is: mgn garment|subject, 3d-front scene|room.
    #[arg(long, value_name = "UNIT")]
    pub unit: Option<String>,
    /// 3d-front: fail a scene whose furniture model is missing (default: warn and skip it).
    #[arg(long)]
    pub strict: bool,
    /// shapenet: only this synset (repeatable), e.g. 03001627.
    #[arg(long, value_name = "SYNSET")]
    pub synset: Vec<String>,
    /// shapenet: only the ids in this file (one ID or SYNSET/ID per line, or the official
    /// split CSV).
    #[arg(long = "ids", value_name = "FILE")]
    pub ids_file: Option<String>,
    /// shapenet: with the official split CSV, only this split (train, val, test).
    #[arg(long, value_name = "NAME")]
    pub split: Option<String>,
    /// mgn: also take body meshes (smpl_registered.obj, scan.obj, body.obj).
    #[arg(long)]
    pub include_body: bool,
    /// Dataset directory to write [default: dataset].
    #[arg(long, short, value_name = "DIR")]
    pub output: Option<PathBuf>,
    /// Octree depth D: the finest cells form a (2^D)^3 grid (6 = 64^3 ... 10 = 1024^3);
    /// 1 to 15 [default: 8].
    #[arg(long, short, value_name = "D")]
    pub depth: Option<u8>,
    /// Fit each shape into the cube [-0.5, 0.5]^3 leaving this fraction of the cube free
    /// on each side [default: 0.05].
    #[arg(long, value_name = "M", conflicts_with = "box_")]
    pub margin: Option<f64>,
    /// Use one fixed box for every shape instead of fitting each: six numbers
    /// xmin,ymin,zmin,xmax,ymax,zmax in source units (one argument, commas, negative numbers
    /// as they are: --box -5,-5,-5,5,5,5), or one half-size S for [-S, S]^3.
    #[arg(long = "box", id = "box_", value_name = "BOX", allow_hyphen_values = true, value_parser = config::box_flag)]
    pub box_: Option<List<f64>>,
    /// Where a signed corner's closest point is searched: among the triangles of the
    /// surface cells touching it (local, as in 3PSDF) or on the whole mesh (global).
    #[arg(long, value_enum, value_name = "MODE")]
    pub closest: Option<Closest>,
    /// Re-orient faces by visibility before labelling (visibility), or keep the winding as
    /// loaded (none) [default: visibility].
    #[arg(long, value_enum, value_name = "MODE")]
    pub orient: Option<gen_dataset::orient::OrientMode>,
    /// The input files are scenes (rooms seen from inside): faces turn towards the room air,
    /// not towards the outside. 3D-FRONT shapes are always scenes.
    #[arg(long)]
    pub scene: bool,
    /// Also write float x, y, z columns (positions in the cube).
    #[arg(long)]
    pub xyz: bool,
    /// Keep a shape with no surface cell (no triangle inside the cube, e.g. a --box that
    /// misses it: every corner null) with a warning, instead of failing it.
    #[arg(long)]
    pub allow_empty: bool,
    /// Also write surface point clouds of these sizes to OUT/surface/ (area-weighted, with
    /// face normals and indices, seeded from the shape id), e.g. 300,3000,10000.
    #[arg(long, value_name = "N,N,...")]
    pub surface_points: Option<List<u32>>,
    /// Also write a set of query points to OUT/samples/ with their 3PSDF label, signed local
    /// distance, unsigned distance and occupancy (repeatable): uniform:R (the R^3 cell
    /// centres), random:N (uniform in the cube) or near-surface:N:SIGMA[/SIGMA...][:SHARE/...]
    /// (surface points plus Gaussian offsets; NDF's: near-surface:100000:0.08/0.02/0.003:1/49/50).
    #[arg(long, value_name = "SET")]
    pub samples: Vec<List<SampleSpec>>,
    /// Also render N views of each shape to OUT/views/ (24 is the usual choice; 0: none),
    /// with their cameras (K and world-to-camera [R|t], OpenCV convention, in the labels'
    /// frame). The --view-* flags replace the pipeline file's [views].
    #[arg(long, value_name = "N")]
    pub views: Option<u32>,
    /// Width and height of each view in pixels (default 224; 3D-R2N2: 137).
    #[arg(long, value_name = "PX")]
    pub view_size: Option<u32>,
    /// The maps stored per view: any of rgb (RGBA, alpha = silhouette), depth, normal
    /// (default rgb,depth).
    #[arg(long, value_name = "MAPS")]
    pub view_maps: Option<gen_dataset::views::Maps>,
    /// Camera elevation range in degrees (default 25,30).
    #[arg(long, value_name = "LO,HI", allow_hyphen_values = true)]
    pub view_elevation: Option<List<f64>>,
    /// Camera azimuth range in degrees (default 0,360).
    #[arg(long, value_name = "LO,HI", allow_hyphen_values = true)]
    pub view_azimuth: Option<List<f64>>,
    /// Field of view in degrees (default 30; scenes: 60).
    #[arg(long, value_name = "DEG")]
    pub view_fov: Option<f64>,
    /// Camera distance from the cube's centre (default: the unit cube's bounding sphere
    /// just fills the field of view).
    #[arg(long, value_name = "D")]
    pub view_distance: Option<f64>,
    /// Cameras on a fixed ring (evenly spaced azimuths, the middle elevation) instead of
    /// random draws seeded from the shape id.
    #[arg(long)]
    pub view_ring: bool,
    /// 2x2 supersampling of the RGBA image.
    #[arg(long)]
    pub view_supersample: bool,
}

impl SettingsArgs {
    /// The views the --view* flags ask for (None when none is given).
    fn view_params(&self) -> Result<Option<gen_dataset::views::ViewParams>, String> {
        gen_dataset::views::ViewFlags {
            count: self.views,
            size: self.view_size,
            maps: self.view_maps,
            elevation: self.view_elevation.as_ref().map(|l| l.0.clone()),
            azimuth: self.view_azimuth.as_ref().map(|l| l.0.clone()),
            fov: self.view_fov,
            distance: self.view_distance,
            ring: self.view_ring,
            supersample: self.view_supersample,
        }
        .params()
    }

    /// The overrides these flags give (run options at their defaults).
    pub fn overrides(self) -> Result<Overrides, String> {
        let views = self.view_params()?;
        Ok(Overrides {
            pipeline: self.pipeline,
            inputs: self.input,
            source: self.source,
            models: self.models,
            textures: self.textures,
            unit: self.unit,
            strict: self.strict,
            synsets: self.synset,
            ids_file: self.ids_file,
            split: self.split,
            include_body: self.include_body,
            output: self.output,
            depth: self.depth,
            margin: self.margin,
            box_: self.box_.map(|l| l.0),
            closest: self.closest,
            orient: self.orient,
            scene: self.scene,
            xyz: self.xyz,
            allow_empty: self.allow_empty,
            surface_points: self.surface_points.map(|l| l.0),
            samples: self.samples.into_iter().flat_map(|l| l.0).collect(),
            views,
            ..Overrides::default()
        })
    }
}

/// Flags of the generate verb.
#[derive(Args, Debug)]
pub struct GenerateArgs {
    #[command(flatten)]
    pub settings: SettingsArgs,
    /// Worker threads; 0 uses every core [default: 0].
    #[arg(long, short = 'j', value_name = "N")]
    pub threads: Option<usize>,
    /// Shapes processed or waiting to be written at once; bounds memory; 0 uses the default
    /// [default: threads + 1].
    #[arg(long, value_name = "N")]
    pub in_flight: Option<usize>,
    /// Memory the shapes in flight may use together, e.g. 2G, 500M, 8GiB (decimal units,
    /// KiB/MiB/GiB binary), divided among them. A shape whose rows would not fit in its
    /// share is labelled and written plane by plane (the same bytes); one that cannot fit
    /// even so fails (stage label) and the run goes on [default: 3/4 of the memory
    /// available at start].
    #[arg(long, value_name = "SIZE")]
    pub max_memory: Option<String>,
    /// zstd compression level of the shards, 1 to 22 [default: 3].
    #[arg(long, value_name = "L")]
    pub zstd_level: Option<i32>,
    /// Start a new shard once a points shard reaches this size, e.g. 256MiB, 1GB
    /// [default: 256MiB].
    #[arg(long, value_name = "SIZE")]
    pub shard_size: Option<String>,
    /// Replace earlier output of this rank written with other parameters (by default a
    /// rerun with the same parameters resumes, and other parameters are refused).
    #[arg(long)]
    pub overwrite: bool,
    /// Progress display: a bar on a terminal, log lines otherwise (auto).
    #[arg(long, value_enum, default_value_t = ProgressMode::Auto, value_name = "MODE")]
    pub progress: ProgressMode,
    /// This worker's rank, 0 to N-1, in a distributed run (needs `gen-dataset plan`
    /// first). Default: from the environment: Slurm arrays (SLURM_ARRAY_TASK_ID minus
    /// SLURM_ARRAY_TASK_MIN, or minus GEN_DATASET_ARRAY_BASE), srun (SLURM_PROCID),
    /// Kubernetes Indexed Jobs (JOB_COMPLETION_INDEX), RANK; else 0.
    #[arg(long, value_name = "R")]
    pub rank: Option<u32>,
    /// Number of ranks N. Default: SLURM_ARRAY_TASK_COUNT, SLURM_NTASKS, WORLD_SIZE, the
    /// plan's world size (`plan --world`), else 1. Required with JOB_COMPLETION_INDEX.
    #[arg(long, value_name = "N")]
    pub world: Option<u32>,
    /// Lease of this worker's rank lock, in seconds (at least 15). The lock's heartbeat is
    /// renewed every 5 s; a worker on another host takes the rank over once the heartbeat
    /// is older than the lease, and this worker stops, exit 2, once none of its heartbeats
    /// reached the file system for two thirds of it [default: 30].
    #[arg(long, value_name = "SECONDS", value_parser = parse_lease)]
    pub lock_lease: Option<u64>,
}

/// `--lock-lease`: whole seconds, at least [`lock::MIN_LEASE_SECS`].
fn parse_lease(s: &str) -> Result<u64, String> {
    let secs: u64 = s
        .parse()
        .map_err(|_| format!("{s:?} is not a whole number of seconds"))?;
    if secs < lock::MIN_LEASE_SECS {
        return Err(format!(
            "{secs} s is too short: at least {} s, three heartbeats of {} s",
            lock::MIN_LEASE_SECS,
            lock::HEARTBEAT.as_secs()
        ));
    }
    Ok(secs)
}

/// Runs the generate verb.
pub fn generate(a: GenerateArgs) -> anyhow::Result<ExitCode> {
    let overrides = Overrides {
        threads: a.threads,
        in_flight: a.in_flight,
        max_memory: a.max_memory,
        zstd_level: a.zstd_level,
        shard_size: a.shard_size,
        overwrite: a.overwrite,
        progress: a.progress,
        ..a.settings.overrides().map_err(anyhow::Error::msg)?
    };
    let mut resolved = config::resolve(&overrides)?;
    if let Some(secs) = a.lock_lease {
        resolved.run.lock_lease = std::time::Duration::from_secs(secs);
    }
    let output = resolved.run.output.clone();
    let plan_path = Plan::path(&output);
    let plan = if plan_path.is_file() {
        Some(Plan::read(&plan_path)?)
    } else {
        None
    };
    let env = |k: &str| std::env::var(k).ok();
    let detected = rank::detect(a.rank, a.world, plan.as_ref().and_then(|p| p.world), env)?;
    let listing_error: std::sync::Arc<
        std::sync::Mutex<Option<gen_dataset::run::source::SourceError>>,
    > = Default::default();
    let jobs: Box<dyn Iterator<Item = ShapeJob>> = if let Some(plan) = plan {
        if !overrides.inputs.is_empty() {
            anyhow::bail!(
                "{} exists: planned workers take their shapes from it; drop --input (or plan into another --output)",
                plan_path.display()
            );
        }
        if overrides.sets_params() {
            plan.check_params(&resolved.run.params, &plan_path)?;
        } else {
            resolved.run.params = plan.params.clone();
        }
        let rw = detected;
        if rw.world > 1 && !rw.rank_given() {
            anyhow::bail!(
                "{} plans {} ranks: say which one this worker is with --rank R (or run it under Slurm, Kubernetes or RANK/WORLD_SIZE)",
                plan_path.display(),
                rw.world
            );
        }
        plan.check_world(rw.world, &output)?;
        let indices = rank::share(&plan.costs(), rw.rank, rw.world);
        errln!(
            "gen-dataset: {rw}: {} of the plan's {} shapes",
            indices.len(),
            plan.shapes.len()
        );
        resolved.run.rank = rw.rank;
        resolved.run.world = rw.world;
        resolved.run.planned = Some(std::sync::Arc::new(plan.stamps(&indices)));
        Box::new(plan.jobs(&indices, &plan_path)?.into_iter())
    } else {
        if detected.world > 1 {
            anyhow::bail!(
                "{}: no plan.json: a distributed run ({detected}) needs a plan that every rank reads; \
                 run `gen-dataset plan --output {} ...` first",
                output.display(),
                output.display()
            );
        }
        if matches!(resolved.inputs, SourceSpec::Demo) {
            errln!(
                "gen-dataset: no --input given: labelling the built-in demo set ({} shapes)",
                gen_dataset::run::source::demo::jobs().len()
            );
        }
        // Listed lazily: a large dataset starts processing while it is still being listed.
        // A listing error stops the listing; what was listed is still written.
        let listing_error = listing_error.clone();
        let listed = resolved.inputs.jobs()?;
        let known = match listed.size_hint() {
            (lo, Some(hi)) if lo == hi => Some(lo),
            _ => None,
        };
        let jobs = listed.map_while(move |r| match r {
            Ok(j) => Some(j),
            Err(e) => {
                *listing_error.lock().expect("not poisoned") = Some(e);
                None
            }
        });
        Box::new(KnownLen { jobs, left: known })
    };
    let summary = driver::run(jobs, &resolved.run)
        .with_context(|| format!("run into {}", resolved.run.output.display()))?;
    if let Some(e) = listing_error.lock().expect("not poisoned").take() {
        print_summary(&summary, &resolved.run.output);
        anyhow::bail!("listing the inputs stopped early: {e}");
    }
    print_summary(&summary, &resolved.run.output);
    if resolved.run.world > 1 {
        outln!(
            "rank {} of {} complete; when every rank is, run `gen-dataset finalize {}`",
            resolved.run.rank,
            resolved.run.world,
            output.display()
        );
    }
    Ok(if summary.stats.shapes_failed > 0 {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    })
}

fn print_summary(s: &RunSummary, out: &std::path::Path) {
    let st = &s.stats;
    let pct = |n: u64| {
        if st.points == 0 {
            0.0
        } else {
            100.0 * n as f64 / st.points as f64
        }
    };
    outln!(
        "gen-dataset: {} shapes done, {} failed{} in {:.2} s",
        st.shapes_done,
        st.shapes_failed,
        if st.shapes_skipped > 0 {
            format!(", {} already done", st.shapes_skipped)
        } else {
            String::new()
        },
        st.wall_seconds
    );
    outln!(
        "points: {} (inside {:.1}%, outside {:.1}%, null {:.1}%), {} points/s",
        human_count(st.points),
        pct(st.counts[0]),
        pct(st.counts[1]),
        pct(st.counts[2]),
        human_count(st.points_per_second as u64)
    );
    let t = &st.stage_seconds;
    outln!(
        "stage seconds (summed over shapes): load {:.2}, clean {:.2}, orient {:.2}, normalise {:.2}, octree {:.2}, label {:.2}, write {:.2}",
        t.load,
        t.clean,
        t.orient,
        t.normalise,
        t.octree,
        t.label,
        st.write_seconds
    );
    if !st.table_rows.is_empty() {
        let rows: Vec<String> = st
            .table_rows
            .iter()
            .map(|(table, n)| format!("{table} {}", human_count(*n)))
            .collect();
        println!(
            "per-shape tables: {} rows ({:.2} s summed over shapes)",
            rows.join(", "),
            t.samples
        );
    }
    let bytes: u64 = s
        .shards
        .iter()
        .map(|x| x.points_bytes + x.shapes_bytes + x.tables.iter().map(|t| t.bytes).sum::<u64>())
        .sum();
    outln!(
        "output: {} ({} shard pairs, {:.1} MB){}",
        out.display(),
        s.shards.len(),
        bytes as f64 / 1e6,
        s.manifest
            .as_ref()
            .map(|m| format!(", manifest {}", m.display()))
            .unwrap_or_default()
    );
    if st.shapes_outside_box > 0 {
        outln!(
            "warning: {} {} vertices outside the box ({} vertices in all), cut off by the cube: \
             see the warnings and vertices_outside_box columns of the shapes table",
            st.shapes_outside_box,
            if st.shapes_outside_box == 1 {
                "shape has"
            } else {
                "shapes have"
            },
            st.vertices_outside_box
        );
    }
    if st.shapes_empty > 0 {
        outln!(
            "warning: {} {} no surface cell (every corner null), kept by --allow-empty",
            st.shapes_empty,
            if st.shapes_empty == 1 {
                "shape has"
            } else {
                "shapes have"
            }
        );
    }
    for f in &s.failures {
        outln!("failed: {f}");
    }
    if !s.failures.is_empty() {
        outln!("failures are listed in {}", out.join("failures").display());
    }
}

/// Jobs whose count the listing knew (files, the demo set): `map_while` forgets it, and the
/// progress bar shows a total and the time left only for an exact length.
struct KnownLen<I> {
    jobs: I,
    left: Option<usize>,
}

impl<I: Iterator> Iterator for KnownLen<I> {
    type Item = I::Item;

    fn next(&mut self) -> Option<I::Item> {
        let next = self.jobs.next();
        match &next {
            Some(_) => self.left = self.left.map(|n| n.saturating_sub(1)),
            None => self.left = Some(0),
        }
        next
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        match self.left {
            Some(n) => (n, Some(n)),
            None => self.jobs.size_hint(),
        }
    }
}
