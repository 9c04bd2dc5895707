//! The dataset card `OUT/README.md`: written by a single-rank run and by `finalize`, with the
//! Hugging Face `configs:` of the points (default) and shapes tables; `check` accepts it; a
//! README the user wrote is kept. (`python/tests/test_tools.py` loads it with `datasets`.)

use crate::common;

use common::{assert_ok, bin, fixture, run, text};
use std::fs;
use std::path::Path;

const DEPTH: &str = "5";

/// Two small meshes: the disk and the hemisphere.
fn inputs() -> String {
    format!("{}/[dh]*.obj", fixture("topology").display())
}

fn generate(out: &Path, extra: &[&str]) {
    let inputs = inputs();
    let mut args = vec!["-i", &inputs, "--depth", DEPTH, "--orient", "none"];
    args.extend(["-o", out.to_str().unwrap(), "--progress", "quiet"]);
    args.extend(extra);
    assert_ok(&run(&args));
}

/// The YAML front matter's configs as (name, data_files path, default) from the card text.
fn configs(card: &str) -> Vec<(String, String, bool)> {
    let front = card
        .strip_prefix("---\n")
        .and_then(|rest| rest.split_once("\n---\n"))
        .map(|(f, _)| f)
        .expect("the card opens with YAML front matter between --- lines");
    let mut out: Vec<(String, String, bool)> = Vec::new();
    for line in front.lines().take_while(|l| *l != "dataset_info:") {
        let t = line.trim();
        if let Some(name) = t.strip_prefix("- config_name: ") {
            out.push((name.to_string(), String::new(), false));
        } else if let Some(p) = t.strip_prefix("path: ") {
            out.last_mut().expect("a path inside a config").1 = p.trim_matches('"').to_string();
        } else if t == "default: true" {
            out.last_mut().expect("default inside a config").2 = true;
        }
    }
    out
}

fn manifest(out: &Path) -> serde_json::Value {
    serde_json::from_str(&fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap()
}

#[test]
fn a_single_rank_run_writes_a_card_listing_the_points_and_shapes_configs() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    generate(&out, &[]);
    let card = fs::read_to_string(out.join("README.md")).expect("README.md written");
    assert_eq!(
        configs(&card),
        [
            ("points".into(), "points/*.parquet".into(), true),
            ("shapes".into(), "shapes/*.parquet".into(), false),
        ]
    );
    let m = manifest(&out);
    let t = &m["totals"];
    assert_eq!(t["shapes"], 2);
    for line in [
        format!("- shapes: {} (0 failed", t["shapes"]),
        format!("- points: {} (inside {},", t["points"], t["inside"]),
        format!("parameters hash: `{}`", m["params_hash"].as_str().unwrap()),
    ] {
        assert!(card.contains(&line), "card lacks {line:?}:\n{card}");
    }
    assert!(!out.join(".README.md.tmp").exists());
    // `check` is clean with the card there, and does not mention it.
    let c = bin()
        .args(["check", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(c.status.success(), "{}", text(&c));
    assert!(!text(&c).contains("README"), "{}", text(&c));
}

#[test]
fn finalize_writes_the_same_card_as_a_single_rank_run() {
    let dir = tempfile::tempdir().unwrap();
    let single = dir.path().join("single");
    generate(&single, &[]);
    let out = dir.path().join("ranks");
    let o = out.to_str().unwrap();
    let inputs = inputs();
    let plan = [
        "plan", "-i", &inputs, "--depth", DEPTH, "--orient", "none", "--world", "2", "-o", o,
    ];
    assert_ok(&run(&plan));
    for rank in ["0", "1"] {
        assert_ok(&run(&["-o", o, "--rank", rank, "--progress", "quiet"]));
    }
    assert!(
        !out.join("README.md").exists(),
        "no card before the dataset is finalised"
    );
    assert_ok(&run(&["finalize", o]));
    let card = fs::read_to_string(out.join("README.md")).expect("finalize writes README.md");
    assert_eq!(configs(&card).len(), 2);
    assert_eq!(manifest(&out)["world"], 2);
    assert_eq!(
        card,
        fs::read_to_string(single.join("README.md")).unwrap(),
        "the card describes the data, not how many ranks made it"
    );
}

#[test]
fn a_readme_the_user_wrote_is_kept_and_ours_is_rewritten() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    generate(&out, &[]);
    let path = out.join("README.md");
    let ours = fs::read_to_string(&path).unwrap();
    // Ours is rewritten by the next run (here a resumed one that skips every shape).
    fs::write(&path, ours.replace("# 3PSDF training data", "# stale")).unwrap();
    generate(&out, &[]);
    assert_eq!(fs::read_to_string(&path).unwrap(), ours);
    // A card without the marker line is the user's: kept.
    let mine = "---\nconfigs:\n- config_name: mine\n  data_files: points/*.parquet\n---\nMine.\n";
    fs::write(&path, mine).unwrap();
    generate(&out, &[]);
    assert_eq!(fs::read_to_string(&path).unwrap(), mine);
}

#[test]
fn every_table_written_is_a_config_and_label_is_a_class() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    generate(
        &out,
        &[
            "--surface-points",
            "20",
            "--samples",
            "uniform:4",
            "--views",
            "1",
            "--view-size",
            "16",
        ],
    );
    let card = fs::read_to_string(out.join("README.md")).unwrap();
    let names: Vec<String> = configs(&card).into_iter().map(|c| c.0).collect();
    assert_eq!(
        names,
        ["points", "shapes", "surface", "samples", "views"],
        "{card}"
    );
    for (name, path, _) in configs(&card) {
        assert_eq!(path, format!("{name}/*.parquet"));
        assert!(out.join(&name).is_dir(), "{name}: no folder");
    }
    // dataset_info: the points and samples columns, label a class named by value.
    let info = card.split("dataset_info:\n").nth(1).unwrap();
    let info = info.split("\ntags:").next().unwrap();
    let class = "  - name: label\n    dtype:\n      class_label:\n        names:\n          '0': 'inside'\n          '1': 'outside'\n          '2': 'null'\n";
    assert_eq!(info.matches(class).count(), 2, "{info}");
    assert!(
        info.contains(
            "- config_name: points\n  features:\n  - name: shape_id\n    dtype: string\n"
        ),
        "{info}"
    );
    assert!(info.contains("- config_name: samples\n"), "{info}");
    // Without the per-shape tables, only points and shapes.
    let plain = dir.path().join("plain");
    generate(&plain, &[]);
    let card = fs::read_to_string(plain.join("README.md")).unwrap();
    assert_eq!(configs(&card).len(), 2, "{card}");
    assert!(!card.contains("config_name: samples"), "{card}");
}
