//! The commands the documentation shows, and a workspace to run them in.
//!
//! Commands are found where a reader sees them: every line of the ```sh (bash, shell) blocks
//! of the repository's Markdown files (a trailing `\` continues a line, `#` starts a comment),
//! the `$ ` lines of ```text and ```console blocks with the output shown under them
//! (transcripts), and the lines under `Examples:` in `gen-dataset [VERB] --help`. Inline code in
//! prose is not a command. [`Workspace`] is a folder laid out like the reader's: the
//! fixtures under the names the examples use (`meshes/`, `scene.gltf`, `/data/ShapeNetCore.v2`
//! ...), and `pipelines/` with their `/data/...` paths moved into it.

use super::{fixture, layouts};
use std::fs;
use std::path::{Path, PathBuf};

/// One command as the documentation shows it.
#[derive(Clone, Debug)]
pub struct Example {
    /// Where it is shown: `README.md:42` or `gen-dataset --help`.
    pub place: String,
    /// The command as shown, continuation lines joined, without its comment.
    pub command: String,
    /// Leading `NAME=VALUE` words (environment variables).
    pub env: Vec<(String, String)>,
    /// Its words, as a POSIX shell splits them (quotes removed, no globbing).
    pub words: Vec<String>,
    /// For a transcript (`$ ` in a text block): the output shown under it.
    pub output: Option<Vec<String>>,
}

/// The repository root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Every Markdown file of the repository that a reader is pointed to: all `*.md` outside
/// `target/`, `tests/` (fixture credits) and hidden folders, sorted, relative to the root.
pub fn documents() -> Vec<PathBuf> {
    fn walk(dir: &Path, rel: &Path, out: &mut Vec<PathBuf>) {
        for e in fs::read_dir(dir).unwrap() {
            let e = e.unwrap();
            let name = e.file_name().to_string_lossy().into_owned();
            let rel = rel.join(&name);
            if e.file_type().unwrap().is_dir() {
                let skip = name.starts_with('.')
                    || rel == Path::new("target")
                    || rel == Path::new("tests");
                if !skip {
                    walk(&e.path(), &rel, out);
                }
            } else if name.ends_with(".md") {
                out.push(rel);
            }
        }
    }
    let mut out = Vec::new();
    walk(&root(), Path::new(""), &mut out);
    out.sort();
    out
}

/// The examples of one Markdown file (`rel` to the repository root), in document order.
pub fn in_markdown(rel: &Path) -> Vec<Example> {
    let text = fs::read_to_string(root().join(rel)).unwrap();
    in_markdown_text(&text, &rel.to_string_lossy())
}

/// The examples of Markdown `text`; `name` prefixes their places.
pub fn in_markdown_text(text: &str, name: &str) -> Vec<Example> {
    let mut out: Vec<Example> = Vec::new();
    let mut block: Option<String> = None;
    let mut pending: Option<(usize, String)> = None;
    // Whether the last example is a transcript of the current block (its output goes on).
    let mut transcript = false;
    for (n, line) in text.lines().enumerate() {
        let t = line.trim_start();
        if let Some(info) = t.strip_prefix("```") {
            block = match block {
                None => Some(info.trim().to_string()),
                Some(_) => None,
            };
            transcript = false;
            continue;
        }
        let Some(kind) = block.as_deref() else {
            continue;
        };
        let place = format!("{name}:{}", n + 1);
        match kind {
            "sh" | "bash" | "shell" => {
                let (start, mut joined) = pending.take().unwrap_or((n + 1, String::new()));
                if let Some(head) = line.trim_end().strip_suffix('\\') {
                    joined += head;
                    pending = Some((start, joined));
                    continue;
                }
                joined += line;
                if let Some(ex) = parse(&format!("{name}:{start}"), &joined, None) {
                    out.push(ex);
                }
            }
            "text" | "console" => {
                if let Some(cmd) = t.strip_prefix("$ ") {
                    out.extend(parse(&place, cmd, Some(Vec::new())));
                    transcript = true;
                } else if let (
                    true,
                    Some(Example {
                        output: Some(o), ..
                    }),
                ) = (transcript, out.last_mut())
                {
                    o.push(line.to_string());
                }
            }
            _ => {}
        }
    }
    out
}

/// The ```toml blocks of one Markdown file: (place of the block's first line, text).
pub fn toml_blocks(rel: &Path) -> Vec<(String, String)> {
    blocks(rel, "toml")
}

/// The blocks of one Markdown file whose info string is `lang`: (place of the block's first
/// line, text).
pub fn blocks(rel: &Path, lang: &str) -> Vec<(String, String)> {
    let text = fs::read_to_string(root().join(rel)).unwrap();
    let mut out: Vec<(String, String)> = Vec::new();
    let mut inside: Option<usize> = None;
    for (n, line) in text.lines().enumerate() {
        let t = line.trim_start();
        if let Some(info) = t.strip_prefix("```") {
            inside = match inside {
                None if info.trim() == lang => {
                    out.push((format!("{}:{}", rel.display(), n + 2), String::new()));
                    Some(n)
                }
                None => Some(usize::MAX),
                Some(_) => None,
            };
        } else if inside.is_some_and(|i| i != usize::MAX) {
            let last = out.last_mut().unwrap();
            last.1 += line;
            last.1 += "\n";
        }
    }
    out
}

/// The examples under `Examples:` in a `--help` text; `place` names the help.
pub fn in_help(help: &str, place: &str) -> Vec<Example> {
    let mut out = Vec::new();
    let mut inside = false;
    for line in help.lines() {
        if line.trim_end() == "Examples:" {
            inside = true;
        } else if inside && line.starts_with("  ") {
            out.extend(parse(place, line.trim(), None));
        } else if inside {
            inside = false;
        }
    }
    out
}

/// One command line: comment removed, environment words split off. None for a line that
/// is only a comment or blank.
fn parse(place: &str, line: &str, output: Option<Vec<String>>) -> Option<Example> {
    let (mut words, command) = shell_words(line);
    let mut env = Vec::new();
    while let Some((k, v)) = words.first().and_then(|w| w.split_once('=')) {
        if k.is_empty() || !k.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
            break;
        }
        env.push((k.to_string(), v.to_string()));
        words.remove(0);
    }
    (!words.is_empty()).then(|| Example {
        place: place.to_string(),
        command,
        env,
        words,
        output,
    })
}

/// Splits `line` as a POSIX shell does (single and double quotes, backslash escapes; a `#`
/// starting a word starts a comment); also returns the line up to its comment, trimmed.
pub fn shell_words(line: &str) -> (Vec<String>, String) {
    let mut words = Vec::new();
    let mut word: Option<String> = None;
    let mut chars = line.char_indices().peekable();
    let mut end = line.len();
    while let Some((i, c)) = chars.next() {
        match c {
            '#' if word.is_none() => {
                end = i;
                break;
            }
            c if c.is_whitespace() => {
                words.extend(word.take());
            }
            '\'' => {
                let w = word.get_or_insert_with(String::new);
                for (_, q) in chars.by_ref() {
                    if q == '\'' {
                        break;
                    }
                    w.push(q);
                }
            }
            '"' => {
                let w = word.get_or_insert_with(String::new);
                while let Some((_, q)) = chars.next() {
                    match q {
                        '"' => break,
                        '\\' => w.extend(chars.next().map(|x| x.1)),
                        q => w.push(q),
                    }
                }
            }
            '\\' => {
                let w = word.get_or_insert_with(String::new);
                w.extend(chars.next().map(|x| x.1));
            }
            c => word.get_or_insert_with(String::new).push(c),
        }
    }
    words.extend(word);
    (
        words,
        line[..end].split_whitespace().collect::<Vec<_>>().join(" "),
    )
}

/// A line of output with what changes from run to run (durations, rates, sizes in bytes)
/// replaced by `#`, and runs of spaces collapsed: what a transcript's line is compared by.
pub fn output_shape(line: &str) -> String {
    let line = line.split_whitespace().collect::<Vec<_>>().join(" ");
    let all = line.starts_with("stage seconds");
    let mut out = String::new();
    let mut rest = line.as_str();
    while let Some(start) = rest.find(|c: char| c.is_ascii_digit()) {
        out += &rest[..start];
        let tail = &rest[start..];
        let len = tail
            .find(|c: char| !(c.is_ascii_digit() || c == '.'))
            .unwrap_or(tail.len());
        let (num, after) = tail.split_at(len);
        let unit = after.trim_start_matches(['k', 'M', 'G']);
        let a = after.strip_prefix(' ').unwrap_or(after);
        let seconds = a.starts_with('s') && !a[1..].starts_with(|c: char| c.is_alphanumeric());
        let varies = all
            || seconds
            || [" points/s", " MB", " GB", " kB", " KB", " B)"]
                .iter()
                .any(|u| unit.starts_with(u));
        let rate = unit.starts_with(" points/s");
        out += if varies { "#" } else { num };
        rest = if rate { unit } else { after };
    }
    out + rest
}

/// Absolute paths of the examples that stand for the reader's data, and where they are
/// made in a [`Workspace`] (a path under one of these is moved into the workspace).
pub const SUBSTITUTED_ROOTS: [&str; 2] = ["/data/", "/scratch/"];

/// A folder laid out as the examples assume, from the fixtures:
///
/// | the examples name | made from |
/// | --- | --- |
/// | `meshes/` | `classic/spot_triangulated.obj`, `topology/hemisphere.obj` |
/// | `more/**/*.glb` | `gltf/CesiumMilkTruck.glb`, `gltf/nested.glb` (in sub-folders) |
/// | `scene.gltf` | `gltf/three_cubes_instances.gltf` (metres, inside `[-5, 5]^3`) |
/// | `/data/ShapeNetCore.v2` | `shapenet_v2` (3 models) |
/// | `/data/ShapeNetCore.v1`, `/data/splits/all.csv` | the same models as v1, with `taxonomy.json` and the official split CSV |
/// | `/data/Multi-Garment_dataset` | two subjects of MakeHuman garments and a body |
/// | `/data/3D-FRONT`, `/data/3D-FUTURE-model` | `3dfront_mini` |
/// | `pipelines/*.toml` | the repository's, with `/data/` moved into the workspace |
/// | `assets/` | the repository's (the demo meshes `pipelines/files.toml` names) |
/// | `/scratch/...` | an empty folder in the workspace |
pub struct Workspace {
    dir: tempfile::TempDir,
}

impl Default for Workspace {
    fn default() -> Self {
        Self::new()
    }
}

impl Workspace {
    /// Makes the folder.
    pub fn new() -> Workspace {
        let dir = tempfile::tempdir().unwrap();
        let w = dir.path();
        let put = |from: &str, to: &str| {
            let to = w.join(to);
            fs::create_dir_all(to.parent().unwrap()).unwrap();
            fs::copy(fixture(from), to).unwrap();
        };
        put(
            "classic/spot_triangulated.obj",
            "meshes/spot_triangulated.obj",
        );
        put("topology/hemisphere.obj", "meshes/hemisphere.obj");
        put(
            "gltf/CesiumMilkTruck.glb",
            "more/trucks/CesiumMilkTruck.glb",
        );
        put("gltf/nested.glb", "more/nested.glb");
        put("gltf/three_cubes_instances.gltf", "scene.gltf");
        let data = w.join("data");
        layouts::shapenet_v2(&data.join("ShapeNetCore.v2"));
        layouts::shapenet_v1(&data.join("ShapeNetCore.v1"));
        layouts::shapenet_split_csv(&data.join("splits/all.csv"));
        layouts::mgn(&data.join("Multi-Garment_dataset"));
        layouts::front3d(&data.join("3D-FRONT"), &data.join("3D-FUTURE-model"));
        fs::create_dir_all(w.join("scratch")).unwrap();
        copy_tree(&root().join("assets"), &w.join("assets"));
        fs::create_dir_all(w.join("pipelines")).unwrap();
        for e in fs::read_dir(root().join("pipelines")).unwrap() {
            let p = e.unwrap().path();
            let text = fs::read_to_string(&p).unwrap();
            let moved = Workspace::move_roots(&text, w);
            fs::write(w.join("pipelines").join(p.file_name().unwrap()), moved).unwrap();
        }
        Workspace { dir }
    }

    /// The folder the examples run in.
    pub fn root(&self) -> &Path {
        self.dir.path()
    }

    /// `word` with a substituted absolute path moved into the workspace (also after `=`).
    /// Panics on any other absolute path: the examples must not reach outside.
    pub fn substitute(&self, word: &str) -> String {
        self.try_substitute(word).unwrap_or_else(|| {
            panic!("{word}: an absolute path with no substitute; add its root to SUBSTITUTED_ROOTS")
        })
    }

    /// [`Workspace::substitute`], None for an absolute path with no substitute.
    pub fn try_substitute(&self, word: &str) -> Option<String> {
        let moved = Workspace::move_roots(word, self.root());
        let value = moved.rsplit('=').next().unwrap_or(&moved);
        let inside = value.starts_with(&*self.root().to_string_lossy());
        (!value.starts_with('/') || inside).then_some(moved)
    }

    fn move_roots(text: &str, w: &Path) -> String {
        let mut s = text.to_string();
        for r in SUBSTITUTED_ROOTS {
            let to = format!("{}/{}", w.display(), &r[1..]);
            for before in ["\"", "=", " ", "'"] {
                s = s.replace(&format!("{before}{r}"), &format!("{before}{to}"));
            }
            if s.starts_with(r) {
                s = format!("{to}{}", &s[r.len()..]);
            }
        }
        s
    }
}

/// Copies the folder `from` to `to`, recursively.
fn copy_tree(from: &Path, to: &Path) {
    fs::create_dir_all(to).unwrap();
    for e in fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        if e.file_type().unwrap().is_dir() {
            copy_tree(&e.path(), &to.join(e.file_name()));
        } else {
            fs::copy(e.path(), to.join(e.file_name())).unwrap();
        }
    }
}
