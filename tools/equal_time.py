#!/usr/bin/env python3
"""Equal-time comparison of bdpm's strategies against converged references: the README's
headline table.

For every scene and strategy it runs

    bdpm render --scene SCENE --time SECONDS --threads THREADS --reference REF.exr <flags>

one after another (nothing else should run on the machine meanwhile), reads the last
checkpoint of each render's JSON file and prints a markdown table per scene: iterations
done, CPU seconds, RMSE, the 32x32-block relative error, the 0.1 %-trimmed RMSE, the RMSE
with the reference's own noise taken out (sqrt(RMSE^2 - noise_ref^2), noise_ref the
reference's split-half estimate: its noise is independent of the render's, so the squared
errors add), and the ratio of that RMSE to the better of fixed BDD M and M+1.

References: `bdpm reference --scene SCENE --time T --out DIR/SCENE-ref.exr` (a progressive
render with a shrinking radius; its JSON sidecar carries the split-half noise estimate).

Drift: a VM's speed can drift by a third within an hour, and the entries of one pass run
one after another, so a pass favours whichever entry ran in a fast spell. `--passes K`
runs the entries K times, in reverse order on every second pass (A B C, C B A, ...) and
with seed SEED + pass, and ends with each entry's ratio per pass and their mean: a drift
that is linear over the run cancels in the mean of two passes.

Usage:
    python3 tools/equal_time.py --refs DIR [--bdpm target/release/bdpm] [--time 30]
        [--threads 2] [--scenes svcm-point,svcm-sun,cornell-glossy] [--out DIR]
        [--seed 1] [--passes 1] [--entries "fixed:1|--bdd 1" ...]
"""
import argparse
import json
import math
import os
import subprocess
import sys

DEFAULT_ENTRIES = [
    ("fixed BDD 1", "--bdd 1"),
    ("fixed BDD 2", "--bdd 2"),
    ("balance", "--strategy balance"),
    ("camis", "--strategy camis"),
    ("optimal-box (plain)", "--strategy optimal-box --continuation always --weights exact"),
    ("optimal-box", "--strategy optimal-box"),
]


def last_checkpoint(path):
    with open(path) as f:
        doc = json.load(f)
    rows = doc.get("checkpoints") or []
    return doc, (rows[-1] if rows else None)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bdpm", default="target/release/bdpm")
    ap.add_argument("--refs", required=True, help="directory with SCENE-ref.exr and SCENE-ref.json")
    ap.add_argument("--time", type=float, default=30.0)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--passes", type=int, default=1, help="passes, alternating the order (see above)")
    ap.add_argument("--scenes", default="svcm-point,svcm-sun,cornell-glossy")
    ap.add_argument("--out", default="target/equal-time")
    ap.add_argument("--entries", nargs="*", help='"label|flags" pairs (default: the six of the README)')
    a = ap.parse_args()
    entries = DEFAULT_ENTRIES
    if a.entries:
        entries = [tuple(e.split("|", 1)) if "|" in e else (e, e) for e in a.entries]
    os.makedirs(a.out, exist_ok=True)
    for scene in a.scenes.split(","):
        ref = os.path.join(a.refs, f"{scene}-ref.exr")
        if not os.path.exists(ref):
            sys.exit(f"equal_time: no reference {ref} (make it with `bdpm reference --scene {scene} --time T --out {ref}`)")
        ref_noise = None
        try:
            _, rc = last_checkpoint(os.path.join(a.refs, f"{scene}-ref.json"))
            ref_noise = rc and rc.get("split_half_rmse")
        except (OSError, ValueError):
            pass
        ratios = {label: [] for label, _ in entries}
        for k in range(max(1, a.passes)):
            seed = a.seed + k
            order = entries if k % 2 == 0 else entries[::-1]
            rows = {}
            for label, flags in order:
                stem = os.path.join(a.out, f"{scene}-{label.replace(' ', '_').replace('(', '').replace(')', '')}")
                if a.passes > 1:
                    stem += f"-seed{seed}"
                cmd = [a.bdpm, "render", "--scene", scene, "--time", str(a.time), "--threads", str(a.threads),
                       "--seed", str(seed), "--reference", ref, "--out", stem + ".exr"] + flags.split()
                print("$ " + " ".join(cmd), file=sys.stderr, flush=True)
                r = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
                if r.returncode != 0:
                    sys.exit(f"equal_time: {' '.join(cmd)} failed:\n{r.stderr}")
                _, c = last_checkpoint(stem + ".json")
                e = c["reference"]
                clean = math.sqrt(max(0.0, e["rmse"] ** 2 - (ref_noise or 0.0) ** 2))
                rows[label] = (c["iterations"], c["wall_seconds"], c["cpu_seconds"], e["rmse"],
                               e["block_rel_error"], e["trimmed_rmse"], clean)
            fixed = [r[6] for label, r in rows.items() if label.startswith("fixed")]
            best = min(fixed) if fixed else None
            when = f", pass {k + 1} of {a.passes} ({'forward' if k % 2 == 0 else 'reverse'} order)" if a.passes > 1 else ""
            print(f"\n### {scene} — {a.time:g} s wall, {a.threads} threads, seed {seed}{when}")
            noise = f"{ref_noise:.4f}" if ref_noise is not None else "unknown"
            print(f"reference {ref} (split-half noise {noise})\n")
            print("| strategy | iterations | CPU s | RMSE | 32×32-block rel. error | 0.1 %-trimmed RMSE "
                  "| RMSE − ref. noise | vs better fixed |")
            print("|---|---:|---:|---:|---:|---:|---:|---:|")
            for label, _ in entries:
                (it, wall, cpu, rmse, block, trimmed, clean) = rows[label]
                ratio = f"{clean / best:.3f}" if best else "-"
                if best:
                    ratios[label].append(clean / best)
                print(f"| {label} | {it} | {cpu:.1f} | {rmse:.4f} | {block:.4f} | {trimmed:.4f} | {clean:.4f} | {ratio} |")
            sys.stdout.flush()
        if a.passes > 1:
            print(f"\n{scene}: vs better fixed, per pass and mean")
            for label, _ in entries:
                rs = ratios[label]
                if rs:
                    print(f"  {label}: {' / '.join(f'{x:.3f}' for x in rs)}  mean {sum(rs) / len(rs):.3f}")
            sys.stdout.flush()

if __name__ == "__main__":
    main()
