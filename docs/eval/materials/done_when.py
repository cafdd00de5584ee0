#!/usr/bin/env python3
"""Tables of docs/eval/materials/README.md from results.csv (issue 33, item 6, "Done when").

Usage: python3 docs/eval/materials/done_when.py docs/eval/materials/results.csv

Prints markdown: per method, mean FLIP / mean relative MSE over the scene × environment
pairs as roughness rows × metallic columns, then the sheen case; then the two checks of
the issue: (1) regions64 has a lower mean FLIP than lights in every case (each roughness ×
metallic, and sheen), (2) regions256 has FLIP <= 0.04 in every cell (scene, env, case).
Both checks are printed for the hit mask (the primary region of table.md) and for the
object alone. No tolerance is added to either bound: they are the issue's.
"""
import csv
import sys
from collections import defaultdict

BOUND_256 = 0.04  # the "N = 256 within 0.04 at every cell"


def main(path):
    rows = list(csv.DictReader(open(path, newline="")))
    methods = list(dict.fromkeys(r["method"] for r in rows))
    cases = list(dict.fromkeys(r["case"] for r in rows))
    info = {}
    for r in rows:
        info[r["case"]] = (r["roughness"], r["metallic"], r["sheen"] == "true")
    regions = [("hit mask", "flip", "rel_mse", "noise_flip"),
               ("object only", "object_flip", "object_rel_mse", "object_noise_flip")]
    out = []
    w = out.append
    for name, fk, rk, nk in regions:
        mean = defaultdict(list)
        for r in rows:
            if r[fk] == "":
                continue
            mean[(r["case"], r["method"])].append((float(r[fk]), float(r[rk])))

        def m(case, method):
            v = mean.get((case, method), [])
            if not v:
                return None
            return (sum(x for x, _ in v) / len(v), sum(y for _, y in v) / len(v))

        w(f"### Mean FLIP / mean relative MSE, {name}\n")
        rough = sorted({info[c][0] for c in cases if not info[c][2] and info[c][0]}, key=float)
        metal = sorted({info[c][1] for c in cases if not info[c][2] and info[c][1]}, key=float)
        head = "| roughness |" + "".join(
            f" {meth} m={float(mm):g} |" for meth in methods for mm in metal)
        w(head)
        w("|---:|" + "---:|" * (len(methods) * len(metal)))
        by_rm = {(info[c][0], info[c][1]): c for c in cases if not info[c][2]}
        for rr in rough:
            line = f"| {float(rr):g} |"
            for meth in methods:
                for mm in metal:
                    c = by_rm.get((rr, mm))
                    v = c and m(c, meth)
                    line += f" {v[0]:.3f} / {v[1]:.3g} |" if v else " – |"
            w(line)
        for c in cases:
            if info[c][2]:
                line = f"| {c} |"
                for meth in methods:
                    v = m(c, meth)
                    line += f" {v[0]:.3f} / {v[1]:.3g} |" if v else " – |"
                    line += " |" * (len(metal) - 1)
                w(line)
        w("")

        w(f"### Check 1, {name}: regions64 mean FLIP < lights mean FLIP\n")
        w("| case | regions64 | lights | pass |")
        w("|:---|---:|---:|:---|")
        fails = []
        for c in cases:
            a, b = m(c, "regions64"), m(c, "lights")
            if a is None or b is None:
                continue
            ok = a[0] < b[0]
            if not ok:
                fails.append(c)
            w(f"| {c} | {a[0]:.3f} | {b[0]:.3f} | {'yes' if ok else '**no**'} |")
        w(f"\nFails in {len(fails)} of {len(cases)} cases"
          + (f": {', '.join(fails)}." if fails else ".") + "\n")

        w(f"### Check 2, {name}: regions256 FLIP <= {BOUND_256} in every cell\n")
        cells = [r for r in rows if r["method"] == "regions256" and r[fk] != ""]
        bad = [r for r in cells if float(r[fk]) > BOUND_256]
        w(f"{len(cells) - len(bad)} of {len(cells)} cells pass; max FLIP "
          f"{max(float(r[fk]) for r in cells):.3f}.")
        if bad:
            w("\n| scene | env | case | regions256 FLIP | noise floor FLIP |")
            w("|:---|:---|:---|---:|---:|")
            for r in sorted(bad, key=lambda r: -float(r[fk])):
                w(f"| {r['scene']} | {r['env']} | {r['case']} | {float(r[fk]):.3f} | "
                  f"{float(r[nk]):.3f} |")
        per_case = [(c, m(c, "regions256")[0]) for c in cases if m(c, "regions256")]
        bad_mean = [c for c, v in per_case if v > BOUND_256]
        w(f"\nPer case (mean over the pairs): {len(per_case) - len(bad_mean)} of "
          f"{len(per_case)} cases have a mean FLIP <= {BOUND_256}"
          + (f"; above: {', '.join(f'{c} ({v:.3f})' for c, v in per_case if v > BOUND_256)}."
             if bad_mean else ".") + "\n")
    print("\n".join(out))


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "docs/eval/materials/results.csv")
