#!/usr/bin/env python3
"""Render one Mitsuba 3 XML scene with Mitsuba 3's `path` integrator and with bdpm, and
check that they agree: in the image mean and in the means of 32x32 pixel blocks, within
the noise of both (estimated from independent runs) plus bdpm's kernel bias (estimated
from renders at half the gather radius, as 2·(m(r) − m(r/2)), the rate of the boundary
loss at edges).

Needs `pip install mitsuba numpy` (the `scalar_rgb` variant needs nothing else) and a built
`bdpm` (default: target/release/bdpm). Not part of .ci/run. Small by default, one thread
each (the machine is shared):

    python3 tools/compare_mitsuba.py docs/examples/mitsuba-compare.xml

Prints a markdown report (and writes it with --out); exit status 1 when a block or the
mean disagrees by more than --z standard errors after the bias allowance.
"""

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time

import numpy as np


def luminance(img):
    return img[..., 0] * 0.212671 + img[..., 1] * 0.715160 + img[..., 2] * 0.072169


def block_means(img, side):
    h, w = img.shape[:2]
    by, bx = h // side, w // side
    img = img[: by * side, : bx * side]
    return img.reshape(by, side, bx, side, -1).mean(axis=(1, 3))


def read_exr(path):
    import drjit as dr
    import mitsuba as mi

    # Mitsuba 3.9's EXR I/O waits on its thread pool: with one thread it never returns.
    dr.set_thread_count(2)
    return np.array(mi.Bitmap(path), dtype=np.float64)[..., :3]


def render_mitsuba(scene_path, res, spp, seed, threads):
    import drjit as dr
    import mitsuba as mi

    dr.set_thread_count(threads)
    scene = mi.load_file(scene_path, res=res, spp=spp)
    img = mi.render(scene, spp=spp, seed=seed)
    out = np.array(img, dtype=np.float64)[..., :3]
    dr.set_thread_count(2)
    return out


def render_bdpm(bdpm, scene_path, res, iterations, photons, radius, seed, threads, out):
    cmd = [
        bdpm, "render", scene_path, "-D", f"res={res}", "--threads", str(threads),
        "--iterations", str(iterations), "--photons", str(photons), "--seed", str(seed),
        "--quiet", "--json", "--out", out,
    ]
    if radius is not None:
        cmd += ["--radius", repr(radius)]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"bdpm failed: {' '.join(cmd)}\n{r.stderr}")
    summary = json.loads(r.stdout)
    return read_exr(out), summary


def stats(runs, side):
    """Mean image, per-block mean and standard error over independent runs."""
    lum = [luminance(x) for x in runs]
    blocks = np.array([block_means(l[..., None], side)[..., 0] for l in lum])
    means = np.array([l.mean() for l in lum])
    n = len(runs)
    return {
        "mean": means.mean(),
        "mean_se": means.std(ddof=1) / math.sqrt(n),
        "blocks": blocks.mean(axis=0),
        "blocks_se": blocks.std(axis=0, ddof=1) / math.sqrt(n),
        "rgb_mean": np.mean([x.reshape(-1, 3).mean(axis=0) for x in runs], axis=0),
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scene", nargs="?", default="docs/examples/mitsuba-compare.xml")
    ap.add_argument("--bdpm", default="target/release/bdpm")
    ap.add_argument("--res", type=int, default=128)
    ap.add_argument("--block", type=int, default=32)
    ap.add_argument("--runs", type=int, default=4, help="independent renders of each")
    ap.add_argument("--mi-spp", type=int, default=256, help="Mitsuba samples per pixel per run")
    ap.add_argument("--iterations", type=int, default=64, help="bdpm iterations per run")
    ap.add_argument("--photons", type=int, default=50000, help="bdpm light paths per iteration")
    ap.add_argument("--radius", type=float, default=None, help="bdpm gather radius (default: the scene's)")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--z", type=float, default=4.0, help="allowed standard errors")
    ap.add_argument("--out", default=None, help="also write the report here (markdown)")
    a = ap.parse_args()

    import mitsuba as mi

    mi.set_variant("scalar_rgb")
    mi.set_log_level(mi.LogLevel.Warn)

    tmp = tempfile.mkdtemp(prefix="bdpm-vs-mitsuba-")
    t0 = time.time()
    mi_runs = [render_mitsuba(a.scene, a.res, a.mi_spp, 1000 + k, a.threads) for k in range(a.runs)]
    t_mi = time.time() - t0
    t0 = time.time()
    bd_runs, summaries = [], []
    for k in range(a.runs):
        img, s = render_bdpm(a.bdpm, a.scene, a.res, a.iterations, a.photons, a.radius,
                             1 + k, a.threads, os.path.join(tmp, f"bdpm-{k}.exr"))
        bd_runs.append(img)
        summaries.append(s)
    t_bd = time.time() - t0
    radius = summaries[0]["radius"]
    # Kernel bias: the same renders at half the radius. Where the radiance is smooth the
    # bias shrinks as r², at edges and corners (the gather ball's boundary loss) as r; the
    # linear case gives the larger allowance, b(r) ≈ 2·(m(r) − m(r/2)).
    half_runs = []
    for k in range(a.runs):
        img, _ = render_bdpm(a.bdpm, a.scene, a.res, a.iterations, a.photons, radius / 2,
                             101 + k, a.threads, os.path.join(tmp, f"bdpm-half-{k}.exr"))
        half_runs.append(img)

    m, b, h = stats(mi_runs, a.block), stats(bd_runs, a.block), stats(half_runs, a.block)
    bias_blocks = 2.0 * (b["blocks"] - h["blocks"])
    bias_se = 2.0 * np.sqrt(b["blocks_se"] ** 2 + h["blocks_se"] ** 2)
    bias_mean = 2.0 * (b["mean"] - h["mean"])
    diff = b["blocks"] - m["blocks"]
    se = np.sqrt(b["blocks_se"] ** 2 + m["blocks_se"] ** 2)
    z_noise = diff / se
    # Allow the bias estimate (with its own noise) on top of the noise.
    allowance = np.abs(bias_blocks) + bias_se
    z_allowed = np.maximum(np.abs(diff) - allowance, 0.0) / se
    mean_diff = b["mean"] - m["mean"]
    mean_se = math.hypot(b["mean_se"], m["mean_se"])
    mean_z = mean_diff / mean_se
    mean_z_allowed = max(abs(mean_diff) - abs(bias_mean) - 2.0 * math.hypot(b["mean_se"], h["mean_se"]), 0.0) / mean_se
    ok = float(np.max(z_allowed)) <= a.z and mean_z_allowed <= a.z

    lines = [
        f"## bdpm vs Mitsuba {mi.__version__} (`scalar_rgb`, `path`): `{a.scene}`",
        "",
        f"{a.res}×{a.res} pixels, {a.runs} independent runs each, {a.threads} thread(s). "
        f"Mitsuba: {a.mi_spp} spp per run ({t_mi:.0f} s in all). bdpm: {a.iterations} iterations × "
        f"{a.photons} light paths, radius {radius:.4g} ({t_bd:.0f} s in all); kernel bias "
        f"from {a.runs} more runs at radius {radius / 2:.4g}.",
        "",
        "| | Mitsuba | bdpm | bdpm − Mitsuba | z (noise) | kernel-bias estimate |",
        "|---|---|---|---|---|---|",
        f"| image mean (luminance) | {m['mean']:.5f} ± {m['mean_se']:.5f} | {b['mean']:.5f} ± {b['mean_se']:.5f} | "
        f"{mean_diff:+.5f} ({100 * mean_diff / m['mean']:+.2f} %) | {mean_z:+.2f} | {bias_mean:+.5f} |",
        f"| RGB mean | {np.array2string(m['rgb_mean'], precision=4)} | {np.array2string(b['rgb_mean'], precision=4)} | | | |",
        "",
        f"{a.block}×{a.block} blocks ({diff.size}): largest |z| from noise alone {np.max(np.abs(z_noise)):.2f}, "
        f"after the bias allowance {np.max(z_allowed):.2f} (limit {a.z}); mean |relative difference| "
        f"{100 * np.mean(np.abs(diff) / m['blocks']):.2f} %, largest {100 * np.max(np.abs(diff) / m['blocks']):.2f} %.",
        "",
        "| block (row, col) | Mitsuba ± s.e. | bdpm ± s.e. | rel. diff | z (noise) | bias est. |",
        "|---|---|---|---|---|---|",
    ]
    for (i, j), mv in np.ndenumerate(m["blocks"]):
        lines.append(
            f"| {i}, {j} | {mv:.5f} ± {m['blocks_se'][i, j]:.5f} | "
            f"{b['blocks'][i, j]:.5f} ± {b['blocks_se'][i, j]:.5f} | {100 * diff[i, j] / mv:+.2f} % | "
            f"{z_noise[i, j]:+.2f} | {bias_blocks[i, j]:+.5f} |"
        )
    lines += ["", "agreement: " + ("yes" if ok else "NO")]
    report = "\n".join(lines) + "\n"
    print(report)
    if a.out:
        with open(a.out, "w") as f:
            f.write(report)
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
