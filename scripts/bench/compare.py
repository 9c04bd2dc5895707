#!/usr/bin/env python3
"""Side-by-side benchmark: gen-dataset against py3psdf (numpy + Open3D + pyarrow), same rules.

Run through scripts/bench/compare.sh, which builds the binary and the venv. For every shape and
depth it alternates the two tools (A B, B A, ...) over several runs, measures each process
with /usr/bin/time (wall, user + system CPU, peak RSS), reads the stage seconds each tool
reports, checks that both produced the same rows, and writes:

- OUT_DIR/compare.json  every run, the medians and the agreement per (shape, depth);
- OUT_DIR/compare.md    the tables for docs/PERFORMANCE.md;
- PLOT                  time against depth for both tools (PNG).

Also times the meshing step a Python researcher would use (scikit-image's dense marching
cubes on the labelled corners, scripts/bench/py_mesh.py); the gen-dataset side of that row is
timed only if the binary has a `mesh` verb.
"""

from __future__ import annotations

import argparse
import datetime
import glob
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
sys.path.insert(0, HERE)

import agreement  # noqa: E402

SHAPES = {
    "spot": "tests/fixtures/classic/spot_triangulated.obj",
    "truck": "scripts/bench/data/truck/model_normalized.obj",
    "garment": "tests/fixtures/garments/makehuman/female_casualsuit01.obj",
    "scene": "scripts/bench/data/3dfront_mini/assembled_reference.obj",
}
DEFAULT_RUNS = {6: 3, 7: 3, 8: 3, 9: 3, 10: 3}


def timed(cmd, env=None):
    """Runs cmd under /usr/bin/time; returns (stdout, wall s, cpu s, peak RSS MiB).

    The wall time is taken here with a monotonic clock (GNU time prints it in 10 ms steps,
    too coarse for the small runs); CPU and peak RSS come from GNU time."""
    with tempfile.NamedTemporaryFile("r", suffix=".time") as tf:
        full = ["/usr/bin/time", "-f", "%e %U %S %M", "-o", tf.name] + cmd
        t0 = time.perf_counter()
        p = subprocess.run(full, capture_output=True, text=True, env=env)
        wall = time.perf_counter() - t0
        if p.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd)} failed ({p.returncode}):\n{p.stderr[-2000:]}")
        _, user, sys_, rss = tf.read().split()[-4:]
    return p.stdout, wall, float(user) + float(sys_), int(rss) / 1024.0


def run_rust(binary, mesh, out, depth, threads, extra):
    cmd = [binary, "-i", mesh, "-o", out, "--depth", str(depth), "--threads", str(threads),
           "--overwrite", "--progress", "quiet"] + extra
    _, wall, cpu, rss = timed(cmd)
    with open(os.path.join(out, "stats", "00000.json")) as f:
        st = json.load(f)
    stages = dict(st["stage_seconds"])
    stages["write"] = st.get("write_seconds", 0.0)
    return {"wall": wall, "cpu": cpu, "rss_mib": rss, "points": st["points"], "stages": stages}


def run_py(python, mesh, out, depth, closest):
    shutil.rmtree(out, ignore_errors=True)
    cmd = [python, os.path.join(HERE, "py3psdf.py"), "-i", mesh, "-o", out, "--depth", str(depth),
           "--closest", closest]
    stdout, wall, cpu, rss = timed(cmd)
    st = json.loads(stdout.strip().splitlines()[-1])
    return {"wall": wall, "cpu": cpu, "rss_mib": rss, "points": st["points"],
            "stages": st["stage_seconds"]}


def median(runs, key):
    return statistics.median(r[key] for r in runs)


def machine():
    def sh(cmd):
        try:
            return subprocess.run(cmd, shell=True, capture_output=True, text=True).stdout.strip()
        except OSError:
            return ""

    import numpy
    import open3d
    import pyarrow
    import skimage
    import trimesh

    return {
        "date": datetime.date.today().isoformat(),
        "cpu": sh("lscpu | sed -n 's/^Model name: *//p'"),
        "cores": os.cpu_count(),
        "memory": sh("free -g | awk '/Mem:/{print $2\" GiB\"}'"),
        "kernel": platform.release(),
        "rustc": sh("rustc --version"),
        "python": platform.python_version(),
        "numpy": numpy.__version__, "open3d": open3d.__version__, "trimesh": trimesh.__version__,
        "scikit-image": skimage.__version__, "pyarrow": pyarrow.__version__,
    }


def loadavg():
    return round(os.getloadavg()[0], 2)


def has_flag(binary, needle):
    p = subprocess.run([binary, "--help"], capture_output=True, text=True)
    return needle in p.stdout


def shape_id_of(out):
    """The shape id of the one shape in a gen-dataset output folder."""
    import pyarrow.parquet as pq

    files = sorted(glob.glob(os.path.join(out, "shapes", "*.parquet")))
    return pq.read_table(files[0], columns=["shape_id"]).column(0)[0].as_py()


def has_verb(binary, verb):
    p = subprocess.run([binary, verb, "--help"], capture_output=True, text=True)
    return p.returncode == 0


def main(argv=None):
    ap = argparse.ArgumentParser(description="gen-dataset vs py3psdf, side by side")
    ap.add_argument("--bin", help="the gen-dataset release binary (required unless --replot)")
    ap.add_argument("--shapes", default="spot,truck,garment,scene")
    ap.add_argument("--depths", default="6,7,8,9,10")
    ap.add_argument("--runs", default=",".join(f"{d}:{r}" for d, r in DEFAULT_RUNS.items()),
                    help="runs per depth, e.g. 6:3,7:3,8:3,9:2,10:1")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--closest", default="open3d", choices=["open3d", "numpy"],
                    help="py3psdf's closest-point strategy")
    ap.add_argument("--budget", type=float, default=300.0,
                    help="skip py3psdf at a depth when its previous depth took more than "
                    "budget / 8 s (the work grows about 4x per level)")
    ap.add_argument("--mesh-depths", default="6,7,8,9", help="depths of the meshing rows ('' = none)")
    scratch = os.path.join(tempfile.gettempdir(), "gen-dataset-bench", "compare")
    ap.add_argument("--out", default=scratch,
                    help="folder of compare.json and compare.md [%(default)s; outside the tracked "
                    "tree: compare.sh --update-docs gives docs/bench]")
    ap.add_argument("--plot", default=None,
                    help="the plot's PNG [OUT/compare-time-vs-depth.png]")
    ap.add_argument("--replot", metavar="JSON",
                    help="only rewrite compare.md and the plot from an earlier compare.json")
    a = ap.parse_args(argv)
    if a.plot is None:
        a.plot = os.path.join(a.out, "compare-time-vs-depth.png")
    if a.replot:
        with open(a.replot) as f:
            publish(json.load(f), a.out, a.plot)
        return 0

    if not a.bin:
        ap.error("--bin is required")
    runs_per = {int(k): int(v) for k, v in (x.split(":") for x in a.runs.split(","))}
    depths = [int(d) for d in a.depths.split(",")]
    shapes = a.shapes.split(",")
    mesh_depths = [int(d) for d in a.mesh_depths.split(",") if d]
    python = sys.executable
    extra = ["--orient", "none"] if has_flag(a.bin, "--orient") else []
    rust_mesh = has_verb(a.bin, "mesh")
    os.makedirs(a.out, exist_ok=True)
    work = tempfile.mkdtemp(prefix="gen-dataset-compare-")
    info = machine()
    info["load_average_start"] = loadavg()
    info["gen_dataset_flags"] = ["--threads", str(a.threads)] + extra
    info["py3psdf_closest"] = a.closest
    results = {"machine": info, "label": [], "mesh": []}
    print(f"machine: {info}", flush=True)
    try:
        for shape in shapes:
            mesh = os.path.join(ROOT, SHAPES[shape])
            prev_py = None
            for depth in depths:
                nruns = runs_per.get(depth, 1)
                skip_py = prev_py is not None and prev_py > a.budget / 8.0
                rs_out = os.path.join(work, f"rs-{shape}-{depth}")
                py_out = os.path.join(work, f"py-{shape}-{depth}")
                row = {"shape": shape, "depth": depth, "runs": nruns, "rust": [], "py": [],
                       "py_skipped": skip_py, "load_average": loadavg()}
                for r in range(nruns):
                    order = ["rust", "py"] if r % 2 == 0 else ["py", "rust"]
                    for tool in order:
                        if tool == "rust":
                            row["rust"].append(run_rust(a.bin, mesh, rs_out, depth, a.threads, extra))
                        elif not skip_py:
                            row["py"].append(run_py(python, mesh, py_out, depth, a.closest))
                rm = {k: median(row["rust"], k) for k in ("wall", "cpu", "rss_mib")}
                row["rust_median"] = rm
                msg = f"{shape} d{depth}: gen-dataset {rm['wall']:.3f} s"
                if row["py"]:
                    pm = {k: median(row["py"], k) for k in ("wall", "cpu", "rss_mib")}
                    pm["wall_no_import"] = statistics.median(
                        x["wall"] - x["stages"].get("import", 0.0) for x in row["py"])
                    row["py_median"] = pm
                    row["agreement"] = agreement.compare(rs_out, py_out)
                    prev_py = pm["wall"]
                    msg += (f", py3psdf {pm['wall']:.2f} s, x{pm['wall'] / rm['wall']:.1f}, "
                            f"labels {100 * row['agreement']['label_agreement']:.3f}%")
                else:
                    msg += ", py3psdf skipped (budget)"
                print(msg, flush=True)
                results["label"].append(row)
                if depth in mesh_depths:
                    sid = shape_id_of(rs_out)
                    mrow = {"shape": shape, "depth": depth, "py": [], "rust": []}
                    for r in range(min(nruns, 3)):
                        order = ["rust", "py"] if r % 2 == 0 else ["py", "rust"]
                        for tool in order:
                            if tool == "py":
                                out, wall, cpu, rss = timed([python, os.path.join(HERE, "py_mesh.py"), rs_out,
                                                             os.path.join(work, "mesh.ply"), "--depth", str(depth)])
                                st = json.loads(out.strip().splitlines()[-1])
                                mrow["py"].append({"wall": wall, "cpu": cpu, "rss_mib": rss,
                                                   "faces": st["faces"], "stages": st["stage_seconds"]})
                            elif rust_mesh:
                                # --field sdf: vertices at the zero of the interpolated
                                # distances, as scikit-image places them.
                                _, wall, cpu, rss = timed([a.bin, "mesh", rs_out, "--shape", sid, "--field", "sdf",
                                                           "-o", os.path.join(work, "rs.ply")])
                                mrow["rust"].append({"wall": wall, "cpu": cpu, "rss_mib": rss})
                    results["mesh"].append(mrow)
                    msg = (f"{shape} d{depth}: scikit-image marching cubes "
                           f"{median(mrow['py'], 'wall'):.2f} s")
                    if mrow["rust"]:
                        msg += f", gen-dataset mesh {median(mrow['rust'], 'wall'):.3f} s"
                    print(msg, flush=True)
                shutil.rmtree(rs_out, ignore_errors=True)
                shutil.rmtree(py_out, ignore_errors=True)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    info["load_average_end"] = loadavg()
    with open(os.path.join(a.out, "compare.json"), "w") as f:
        json.dump(results, f, indent=1)
    publish(results, a.out, a.plot)
    return 0


def publish(results, out, plot_path):
    """Writes OUT/compare.md and the plot from the results, and prints the tables."""
    md = tables(results)
    with open(os.path.join(out, "compare.md"), "w") as f:
        f.write(md)
    plot(results, plot_path)
    print(md)


def tables(res):
    """Markdown tables of the medians."""
    L = []
    L.append("| shape | depth | points | runs | gen-dataset wall s | CPU s | peak RSS MiB | Mpts/s "
             "| py3psdf wall s | w/o import | CPU s | peak RSS MiB | Mpts/s | wall py/gen "
             "| w/o import py/gen | CPU py/gen | RSS gen/py | labels equal |")
    L.append("|" + "---|" * 18)
    for r in res["label"]:
        rm = r["rust_median"]
        pts = r["rust"][0]["points"]
        cells = [r["shape"], str(r["depth"]), f"{pts:,}", str(r["runs"]), f"{rm['wall']:.3f}",
                 f"{rm['cpu']:.2f}", f"{rm['rss_mib']:.0f}", f"{pts / rm['wall'] / 1e6:.2f}"]
        if "py_median" in r:
            pm = r["py_median"]
            ag = r["agreement"]
            cells += [f"{pm['wall']:.2f}", f"{pm['wall_no_import']:.2f}", f"{pm['cpu']:.2f}",
                      f"{pm['rss_mib']:.0f}", f"{pts / pm['wall'] / 1e6:.3f}",
                      f"**{pm['wall'] / rm['wall']:.1f}x**",
                      f"{pm['wall_no_import'] / rm['wall']:.1f}x",
                      (f"{pm['cpu'] / rm['cpu']:.1f}x" if rm["cpu"] > 0 else "n/a (< 10 ms)"),
                      f"{rm['rss_mib'] / pm['rss_mib']:.2f}",
                      f"{100 * ag['label_agreement']:.3f}%"]
        else:
            cells += ["skipped (budget)"] + [""] * 9
        L.append("| " + " | ".join(cells) + " |")
    L.append("")
    L.append("Against the targets (wall-time ratios of the medians; CPU ratio in brackets):")
    L.append("")
    L.append("| target | measured | met? |")
    L.append("|---|---|---|")
    for depth, want in ((8, 20.0), (10, 30.0)):
        rows = [r for r in res["label"] if r["depth"] == depth and "py_median" in r]
        if not rows:
            continue
        parts, ok = [], True
        for r in rows:
            rm, pm = r["rust_median"], r["py_median"]
            x = pm["wall"] / rm["wall"]
            cpu = f"{pm['cpu'] / rm['cpu']:.1f}x" if rm["cpu"] > 0 else "n/a"
            parts.append(f"{r['shape']} {x:.1f}x ({cpu})")
            ok = ok and x >= want
        L.append(f"| >= {want:.0f}x faster than py3psdf at depth {depth} | {', '.join(parts)} "
                 f"| {'**yes**' if ok else '**no**'} |")
    mem = [r["rust_median"]["rss_mib"] / r["py_median"]["rss_mib"]
           for r in res["label"] if "py_median" in r]
    if mem:
        L.append(f"| <= 1/4 of py3psdf's peak memory | {min(mem):.2f}-{max(mem):.2f} of it "
                 f"| {'**yes**' if max(mem) <= 0.25 else '**no**'} |")
    L.append("")
    L.append("Stage seconds (medians; gen-dataset from OUT/stats/00000.json, py3psdf from its "
             "own timers; `import` is the interpreter loading trimesh, pyarrow and Open3D; "
             "`orient` is 0 because the comparison runs gen-dataset with `--orient none`, "
             "py3psdf having no orientation stage):")
    L.append("")
    L.append("| shape | depth | tool | import | load | clean | orient | normalise | octree | label "
             "| write |")
    L.append("|" + "---|" * 11)
    for r in res["label"]:
        for tool, name in (("rust", "gen-dataset"), ("py", "py3psdf")):
            if not r[tool]:
                continue
            keys = ["import", "load", "clean", "orient", "normalise", "octree", "label", "write"]
            vals = []
            for k in keys:
                xs = [x["stages"].get(k) for x in r[tool]]
                vals.append("" if xs[0] is None else f"{statistics.median(xs):.3f}")
            L.append(f"| {r['shape']} | {r['depth']} | {name} | " + " | ".join(vals) + " |")
    if res["mesh"]:
        L.append("")
        L.append("Meshing one labelled shape (medians; whole processes: read the shape's rows, "
                 "mesh, write binary PLY). scikit-image: dense grid + `marching_cubes`; "
                 "gen-dataset: `gen-dataset mesh --field sdf` over the surface cells.")
        L.append("")
        L.append("| shape | depth | runs | scikit-image wall s | CPU s | peak RSS MiB | faces "
                 "| grid s | marching_cubes s | gen-dataset mesh wall s | CPU s | peak RSS MiB "
                 "| wall skimage/gen | RSS gen/skimage |")
        L.append("|" + "---|" * 14)
        for m in res["mesh"]:
            st = m["py"]
            rs = m["rust"] or []
            if isinstance(rs, dict):  # older compare.json: one run
                rs = [rs]
            cells = [f"{m['shape']}", f"{m['depth']}", f"{len(st)}",
                     f"{median(st, 'wall'):.2f}", f"{median(st, 'cpu'):.2f}",
                     f"{median(st, 'rss_mib'):.0f}", f"{st[0]['faces']:,}",
                     f"{statistics.median(x['stages']['grid'] for x in st):.3f}",
                     f"{statistics.median(x['stages']['marching_cubes'] for x in st):.3f}"]
            if rs:
                rw, rr = median(rs, "wall"), median(rs, "rss_mib")
                cells += [f"{rw:.3f}", f"{median(rs, 'cpu'):.2f}", f"{rr:.0f}",
                          f"**{median(st, 'wall') / max(rw, 0.005):.1f}x**",
                          f"{rr / median(st, 'rss_mib'):.2f}"]
            else:
                cells += ["(no `mesh` verb)", "", "", "", ""]
            L.append("| " + " | ".join(cells) + " |")
    return "\n".join(L) + "\n"


def plot(res, path):
    """Left: wall time against depth, both tools; right: the speed-up, whole process and
    without the interpreter's imports."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.5), dpi=110)
    shapes = sorted({r["shape"] for r in res["label"]}, key=list(SHAPES).index)
    colours = dict(zip(SHAPES, ["C0", "C1", "C2", "C3"]))
    for s in shapes:
        rows = [r for r in res["label"] if r["shape"] == s]
        c = colours[s]
        ax.plot([r["depth"] for r in rows], [r["rust_median"]["wall"] for r in rows], "-o",
                color=c, label=f"gen-dataset, {s}")
        py = [r for r in rows if "py_median" in r]
        ax.plot([r["depth"] for r in py], [r["py_median"]["wall"] for r in py], "--s",
                color=c, label=f"py3psdf, {s}")
        d = [r["depth"] for r in py]
        bx.plot(d, [r["py_median"]["wall"] / r["rust_median"]["wall"] for r in py], "-o",
                color=c, label=f"{s}, whole process")
        bx.plot(d, [r["py_median"]["wall_no_import"] / r["rust_median"]["wall"] for r in py],
                ":^", color=c, label=f"{s}, py3psdf without imports")
    for t, lbl in ((20, "target 20x (depth 8)"), (30, "target 30x (depth 10)")):
        bx.axhline(t, color="grey", lw=0.8, ls="--")
        bx.text(min(r["depth"] for r in res["label"]), t, " " + lbl, fontsize=7, va="bottom", color="grey")
    ax.set_yscale("log")
    ax.set_xlabel("octree depth")
    ax.set_ylabel("wall time per shape, s (median, whole process)")
    ax.set_title("time against depth: gen-dataset (solid) vs py3psdf (dashed)", fontsize=9)
    bx.set_yscale("log")
    bx.set_ylim(bottom=1.5)  # room for the legend below the curves
    bx.set_xlabel("octree depth")
    bx.set_ylabel("speed-up, py3psdf wall / gen-dataset wall")
    bx.set_title("speed-up of gen-dataset", fontsize=9)
    depths = sorted({r["depth"] for r in res["label"]})
    for x in (ax, bx):
        x.set_xticks(depths)
        x.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=6, ncol=2)
    bx.legend(fontsize=6, ncol=2, loc="lower right")
    m = res["machine"]
    fig.suptitle(f"label rules v1, {m['cores']} cores ({m['cpu']}), {m['date']}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
