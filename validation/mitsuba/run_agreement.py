#!/usr/bin/env python3
"""Independent validation of pemlight's CPU reference renderer against Mitsuba 3.

Renders the validation scene (scenes.py: a box and a sphere on a plane under a smooth analytic
environment) in six cases — three of the Phong model: every surface diffuse (kd only), a mirror
(g = 1), glossy (g = 0.9, s = 10); three of the glTF model: GGX dielectrics (diffuse and
specular, roughness 0.25 to 0.5), GGX metals (roughness 0.25 to 0.45) and sheen over rough
dielectrics — with Mitsuba (mitsuba_render.py; the glTF cases through gltf_brdf.py's plugin)
and with `pemlight reference`, each twice
with independent seeds at the same sample count, and decides whether they agree within the
Monte Carlo noise that the seed pairs measure. Writes a JSON summary and side-by-side PNGs
(Mitsuba | pemlight | 4×|difference − E|, E below); exits 0 when every check passes, 1 when one disagrees,
2 when it could not run (bad arguments, pemlight missing or failing).

Per case, over the pixels whose centre ray hits geometry in both renderers (M1, M2:
Mitsuba's two runs, P1, P2: pemlight's; per pixel and channel; E the expected representation
difference below, zero for the smooth cases):

- agreement: A = mean |(M1 + M2 − P1 − P2)/2 − E| against the noise floor
  N = mean |(M1 − M2 − P1 + P2)/2|. Both combinations have the variance (σ_M² + σ_P²)/2 per
  pixel, and with Gaussian noise the same distribution when the renderers agree, but only A
  holds a difference of their expectations: A ≤ K_AGREE·N + floor. A localised disagreement
  (a shadow in the wrong place, a lobe too wide) that cancels in the image mean still raises A.
- bias: the image mean of the per-pixel grey difference b = mean(M̄ − P̄ − E) against its
  standard error σ_b = √(Σ_i [(M1−M2)_i² + (P1−P2)_i²]/4)/n (per-pixel variances measured from
  the seed pairs): |b| ≤ K_BIAS·σ_b + floor.
- geometry: the hit masks (Mitsuba's pixel-centre intersections, pemlight's mask AOV) differ in
  at most MAX_MASK_MISMATCH of the pixels.

The representation difference. pemlight holds L(ω) as a cube map, piecewise constant per texel
(each texel the mean of L over it); Mitsuba interpolates an equirect image bilinearly, i.e.
follows the smooth L(ω) itself. Integrated over a diffuse or glossy lobe the two differ only
to second order in the texel size: `scenes.representation_residual` measures the largest
relative change (~3e-5; `scenes.representation_residual_gltf` for the glTF materials' whole
BRDF), and that times the pixel value is the floor of those cases. The
mirror is a pure lookup L(r), deterministic on both sides, so the first-order difference
shows per pixel (~0.3 % mean): it is predicted exactly, E = M̄·(1 − L_cube(r)/L_mitsuba(r))
where r is unoccluded (r and the visibility from Mitsuba's own pixel-centre hits, L_cube from
docs/design.md's cube convention emulated in scenes.py, L_mitsuba from Mitsuba's envmap), and what
remains must be below MIRROR_RESIDUAL_REL of the image mean. Both residuals are reported.

Two more checks:
- convention: one shared EXR with two small bright patches, the mirror scene with the background
  on: the patches appear at the same place in both images (centroid of the bright pixels within
  MAX_PATCH_SHIFT_PX, in the background and in the mirror reflections), which confirms that
  pemlight's equirect convention is Mitsuba 3's (docs/design.md): no rotation, no mirroring.
- power: the diffuse case rendered by Mitsuba with max_depth = 3 (one bounce of
  interreflection) must FAIL the agreement against pemlight, showing that the statistics see
  interreflection and that max_depth = 2 is what removes it; the glossy case rendered by
  Mitsuba with a slightly wider lobe (POWER_GLOSS) must fail too, and so must each glTF case
  rendered by Mitsuba with one parameter slightly off (POWER_GLTF).
"""

import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

import numpy as np  # noqa: E402

# ---------------------------------------------------------------------------------------------
# Decision constants (data, with their reasons).

# A and N are means over n ≈ 1900 geometry pixels (× 3 correlated channels) of |Gaussian|-like
# terms whose coefficient of variation is √(π/2 − 1) ≈ 0.76; the ratio of two independent such
# means has a relative standard deviation ≈ √2·0.76/√n ≈ 0.025 at n = 1900 (more where the noise
# is uneven across pixels: the run reports what it measured as `ratio_sd`, ~0.03). 1.25 is
# eight of those above 1, so a false alarm essentially never happens, while a difference of
# expectations of ~0.7 σ per pixel (E|b + σZ| ≈ σ√(2/π)·(1 + b²/2σ²)) fails.
K_AGREE = 1.25
# The image-mean difference over n pixels is Gaussian to a very good approximation (a sum of n
# independent terms); σ_b comes from n pairs per side, so its own relative error is ~1/√(2n).
# 4.5 σ: a two-sided false-alarm probability of 7e-6 per check.
K_BIAS = 4.5
# What is left of the mirror's representation difference once E is removed is second order:
# texel mean against texel-centre value (h²/24·|ΔL|/L ≤ 2.5e-6·2κ ≈ 7e-5 for texels of
# h = 2/256 rad and lobes of κ ≤ 14), the bilinear interpolation of the 1024×512 files
# (h_eq²/8·κ ≈ 7e-5 on each side) and float32 (~1e-6): ≤ 2e-4 of the radiance at worst, less on
# average. 5e-4 of the image mean leaves a factor of 2.5 over that worst case; a wrong
# visibility, normal or lookup at even one pixel in 500 exceeds it.
MIRROR_RESIDUAL_REL = 5e-4
# Both renderers store 32-bit floats accumulated over spp samples: an absolute allowance per
# pixel-channel (radiance ~0.1–10) on top of the statistical bounds, which matters only where
# the statistical bound is zero (the deterministic mirror).
FLOAT_ABS = 1e-5
# Silhouette pixels whose centre ray grazes an edge may hit in one renderer and miss in the
# other; more than this fraction of the image means the geometry or the camera differs.
MAX_MASK_MISMATCH = 0.01
# Patch centroid agreement, pixels. pemlight shows the patch through cube texels of 0.45°
# (≈ 0.54 px of this camera), so its centroid may move by up to half a texel per axis
# (≈ 0.4 px diagonally); any rotation or mirroring of the map moves the patch by tens of
# pixels or out of view.
MAX_PATCH_SHIFT_PX = 1.0
# A pixel belongs to the patch when its grey value exceeds this multiple of the background.
PATCH_THRESHOLD = 20.0

# Samples per pixel on both sides: at 256 the per-pixel noise is ~3 % and the image-mean bias
# check resolves ~0.4 %, while the whole run stays near a minute on two cores. The scalar_rgb
# fallback runs the Python plugin once per ray, so it uses 64 (noise ×2, same statistics).
DEFAULT_SPP = 256
DEFAULT_SPP_SCALAR = 64
# The glossy power check: Mitsuba with g = 0.88 (s = 8.3, a lobe ~10 % wider than s = 10) against
# pemlight's g = 0.9 must fail; measured at 256 spp it misses by A/N ≈ 1.5 and bias z ≈ 16, and
# g = 0.89 (s = 9.1) already gives z ≈ 9.
POWER_GLOSS = 0.88
# The glTF cases' power checks: Mitsuba with one parameter of every mesh scaled, against
# pemlight's case, must fail. Measured at 256 spp (A/N, bias z): roughness × 1.1 of the GGX
# dielectric (lobes ~10 % wider), roughness × 1.1 of the metal, sheen roughness × 1.2 of the
# sheen case; see the summary's `gltf_power` for the numbers of a run.
POWER_GLTF = {
    "ggx_dielectric": ("roughness", 1.1),
    "ggx_metal": ("roughness", 1.1),
    "sheen": ("sheen_roughness", 1.2),
}
SEEDS = (1, 2)


def grey(img):
    """Per-pixel mean of the RGB channels."""
    return img.mean(axis=-1)


def agreement_stats(M1, M2, P1, P2, mask, expected, floor):
    """The agreement and bias statistics of the module docs over `mask` (H, W).
    `expected` (H, W, 3) is the predicted representation difference E (zeros for the smooth
    cases), `floor` the allowance per pixel-channel and for the image mean."""
    m1, m2, p1, p2, e = (x[mask] for x in (M1, M2, P1, P2, expected))
    n = int(mask.sum())
    if n == 0:
        raise SetupError("no pixel hits geometry in both renderers")
    diff = 0.5 * (m1 + m2 - p1 - p2) - e
    null = 0.5 * (m1 - m2 - p1 + p2)
    A = float(np.mean(np.abs(diff)))
    N = float(np.mean(np.abs(null)))
    per_pixel = np.abs(null).mean(axis=-1)
    ratio_sd = float(math.sqrt(2.0) * per_pixel.std() / per_pixel.mean() / math.sqrt(n)) if N > 0 else 0.0
    agree_limit = K_AGREE * N + floor + FLOAT_ABS
    b = float(np.mean(grey(diff)))
    var_i = ((grey(m1) - grey(m2)) ** 2 + (grey(p1) - grey(p2)) ** 2) / 4.0
    sigma_b = float(math.sqrt(var_i.sum()) / n)
    bias_limit = K_BIAS * sigma_b + floor + FLOAT_ABS
    mean_M = float(np.mean(grey(0.5 * (m1 + m2))))
    mean_P = float(np.mean(grey(0.5 * (p1 + p2))))
    return {
        "pixels": n,
        "mean_mitsuba": mean_M,
        "mean_pemlight": mean_P,
        "agreement": {
            "A_mean_abs_diff": A,
            "N_noise_floor": N,
            "A_over_N": A / N if N > 0 else None,
            "ratio_sd": ratio_sd,
            "floor": floor,
            "limit": agree_limit,
            "pass": A <= agree_limit,
        },
        "bias": {
            "mean_diff": b,
            "relative": b / mean_M if mean_M else None,
            "sigma": sigma_b,
            "z": b / sigma_b if sigma_b > 0 else None,
            "floor": floor,
            "limit": bias_limit,
            "pass": abs(b) <= bias_limit,
        },
    }


# ---------------------------------------------------------------------------------------------
# pemlight side.


class SetupError(RuntimeError):
    """The check could not run (exit status 2)."""


def find_pemlight(explicit):
    """The pemlight binary: `--pemlight PATH`, else `$PEMLIGHT_BIN`, else
    `cargo build -p pemlight` in the workspace and its `target/debug/pemlight`
    (`CARGO_TARGET_DIR` honoured)."""
    path = explicit or os.environ.get("PEMLIGHT_BIN")
    if path:
        if not (os.path.isfile(path) and os.access(path, os.X_OK)):
            raise SetupError(f"--pemlight {path}: not an executable file")
        return os.path.abspath(path)
    root = os.path.abspath(os.path.join(HERE, "..", ".."))
    cargo = shutil.which("cargo")
    if cargo is None:
        raise SetupError("cargo not found: build pemlight and pass --pemlight PATH")
    print("mitsuba validation: cargo build -p pemlight", file=sys.stderr)
    r = subprocess.run([cargo, "build", "-p", "pemlight"], cwd=root)
    if r.returncode != 0:
        raise SetupError(f"cargo build -p pemlight failed (exit {r.returncode})")
    target = os.environ.get("CARGO_TARGET_DIR") or os.path.join(root, "target")
    if not os.path.isabs(target):
        target = os.path.join(root, target)
    path = os.path.join(target, "debug", "pemlight")
    if not os.path.isfile(path):
        raise SetupError(f"{path}: not found after cargo build -p pemlight")
    return path


def read_exr(path):
    """A linear RGB image (H, W, 3) float64 from an EXR (Mitsuba's Bitmap reader)."""
    import mitsuba as mi

    if not os.path.isfile(path):
        raise SetupError(f"{path}: missing (pemlight wrote no image)")
    bmp = mi.Bitmap(path).convert(mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.Float32, srgb_gamma=False)
    return np.array(bmp, dtype=np.float64)


def read_mask_png(path):
    """pemlight's hit-mask AOV (white where the centre ray hit a mesh) as a bool (H, W)."""
    import mitsuba as mi

    if not os.path.isfile(path):
        raise SetupError(f"{path}: missing (pemlight wrote no mask AOV)")
    arr = np.array(mi.Bitmap(path))
    return (arr[..., 0] if arr.ndim == 3 else arr) > 127


def pemlight_reference(binary, scene_file, spp, seed, out_exr, threads=None):
    """Runs `pemlight reference --scene FILE --spp N --seed S --out OUT --aov-prefix P --json J
    --quiet`; returns (image (H, W, 3), hit mask (H, W), wall seconds, pemlight's statistics)."""
    stem = out_exr[: -len(".exr")]
    stats_path = stem + ".stats.json"
    # Both sides trace every sample through the pixel centre (mitsuba_render.py); pemlight's
    # reference box-filters its primary rays by default, so it is asked for centre rays here.
    cmd = [binary, "reference", "--scene", scene_file, "--spp", str(spp), "--seed", str(seed),
           "--pixel-filter", "center",
           "--out", out_exr, "--aov-prefix", stem, "--json", stats_path, "--quiet"]
    if threads:
        cmd += ["--threads", str(threads)]
    t0 = time.time()
    r = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.time() - t0
    if r.returncode != 0:
        raise SetupError(f"{' '.join(cmd)} failed (exit {r.returncode}):\n{r.stderr.strip()}")
    stats = {}
    if os.path.isfile(stats_path):
        with open(stats_path) as f:
            stats = json.load(f).get("stats", {})
    return read_exr(out_exr), read_mask_png(stem + ".mask.png"), wall, stats


# ---------------------------------------------------------------------------------------------
# Images for people.


def write_preview(path, images, exposure=1.0):
    """A PNG of the images side by side (tone-mapped x/(1+x), sRGB, 4× nearest upscaling)."""
    import mitsuba as mi

    row = np.concatenate([np.asarray(im, float) for im in images], axis=1) * exposure
    row = row / (1.0 + row)
    row = np.repeat(np.repeat(row, 4, axis=0), 4, axis=1)
    mi.util.write_bitmap(path, row.astype(np.float32))


def patch_centroid(img, region, background):
    """Centroid (x, y) in pixels (centres at i + ½) of the pixels of `region` brighter than
    PATCH_THRESHOLD × background, weighted by grey value, and their count; (None, 0) if none."""
    g = grey(img)
    sel = region & (g > PATCH_THRESHOLD * background)
    if not sel.any():
        return None, 0
    ys, xs = np.nonzero(sel)
    w = g[sel]
    return [float(np.sum((xs + 0.5) * w) / w.sum()), float(np.sum((ys + 0.5) * w) / w.sum())], int(sel.sum())


# ---------------------------------------------------------------------------------------------


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--pemlight", help="the pemlight binary (default: $PEMLIGHT_BIN, else cargo build -p pemlight)")
    ap.add_argument("--out", default=os.path.join(HERE, "..", "..", "out", "mitsuba"), help="output folder")
    ap.add_argument("--json", help="summary JSON (default OUT/summary.json)")
    ap.add_argument(
        "--spp", type=int, help=f"samples per pixel on both sides ({DEFAULT_SPP}; {DEFAULT_SPP_SCALAR} with scalar_rgb)"
    )
    ap.add_argument("--variant", default="auto", help="auto, llvm_ad_rgb or scalar_rgb")
    ap.add_argument("--threads", type=int, help="pemlight --threads")
    ap.add_argument(
        "--cases", default="diffuse,mirror,glossy,ggx_dielectric,ggx_metal,sheen", help="comma-separated subset of the cases"
    )
    args = ap.parse_args(argv)
    try:
        return run(args)
    except SetupError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2


def verdict(ok):
    return "ok  " if ok else "FAIL"


def run(args):
    t_start = time.time()
    import variant

    try:
        chosen, info = variant.select_variant(args.variant)
    except (ValueError, RuntimeError) as e:
        raise SetupError(str(e))
    if args.spp is None:
        args.spp = DEFAULT_SPP_SCALAR if chosen == "scalar_rgb" else DEFAULT_SPP
    if args.spp < 2:
        raise SetupError(f"--spp must be at least 2, got {args.spp}")
    import gltf_brdf
    import mitsuba_render as mr
    import phong
    import scenes

    phong.register()
    gltf_brdf.register()
    cases = [c for c in args.cases.split(",") if c]
    for c in cases:
        if c not in scenes.CASES:
            raise SetupError(f"--cases: unknown case {c!r} (have {', '.join(scenes.CASES)})")
    binary = find_pemlight(args.pemlight)
    out = os.path.abspath(args.out)
    paths = scenes.build(os.path.join(out, "scene"))
    summary = {
        "mitsuba": info,
        "pemlight": binary,
        "spp": args.spp,
        "seeds": list(SEEDS),
        "image": [scenes.CAMERA["width"], scenes.CAMERA["height"]],
        "constants": {
            "K_AGREE": K_AGREE,
            "K_BIAS": K_BIAS,
            "MIRROR_RESIDUAL_REL": MIRROR_RESIDUAL_REL,
            "FLOAT_ABS": FLOAT_ABS,
            "MAX_MASK_MISMATCH": MAX_MASK_MISMATCH,
            "MAX_PATCH_SHIFT_PX": MAX_PATCH_SHIFT_PX,
            "POWER_GLOSS": POWER_GLOSS,
            "POWER_GLTF": POWER_GLTF,
            "face_size": scenes.FACE_SIZE,
            "env_size": [scenes.ENV_WIDTH, scenes.ENV_HEIGHT],
        },
        "cases": {},
    }
    ok = True

    # Camera conventions: Mitsuba's pixel-centre rays against docs/design.md's (mitsuba_render.py).
    probe = mr.load_scene({}, {}, scenes.CAMERA, constant=[1.0, 1.0, 1.0])
    _, d_mi = mr.sensor_rays(probe)
    chord = float(np.linalg.norm(d_mi - mr.design_camera_rays(scenes.CAMERA), axis=-1).max())
    camera_ok = chord <= 1e-5  # float32 unit vectors; any convention error is ≥ 1e-2
    summary["camera"] = {"max_chord": chord, "pass": camera_ok}
    ok &= camera_ok
    print(f"{verdict(camera_ok)} camera   Mitsuba's pixel-centre rays vs docs/design.md's: max chord {chord:.2g}", file=sys.stderr)

    # Representation residuals (module docs).
    t0 = time.time()
    rep = scenes.representation_residual(scenes.FACE_SIZE, s=phong.phong_exponent(0.9))
    cube = scenes.cube_texel_means(scenes.env_radiance, scenes.FACE_SIZE, k=2)
    summary["representation_residual_rel"] = rep
    summary["seconds_representation"] = time.time() - t0

    integrator = mr.direct_integrator()
    for case in cases:
        c = {}
        scene = mr.load_scene(paths["meshes"], scenes.CASES[case], scenes.CAMERA, env=paths["env_mitsuba"])
        hit_m, _, r_dir, vis = mr.hit_info(scene)
        t0 = time.time()
        M = [mr.render_centres(scene, integrator, args.spp, s) for s in SEEDS]
        c["seconds_mitsuba"] = time.time() - t0
        P, hits, c["seconds_pemlight"], c["pemlight_stats"] = [], [], 0.0, []
        for s in SEEDS:
            img, hit_p, wall, stats = pemlight_reference(
                binary, paths["scenes"][case], args.spp, s, os.path.join(out, f"{case}_pemlight_s{s}.exr"), args.threads
            )
            P.append(img)
            hits.append(hit_p)
            c["seconds_pemlight"] += wall
            c["pemlight_stats"].append(stats)
        if P[0].shape != M[0].shape:
            raise SetupError(f"{case}: pemlight image {P[0].shape[1]}x{P[0].shape[0]}, Mitsuba's {M[0].shape[1]}x{M[0].shape[0]}")
        mismatch = int(np.sum(hits[0] != hit_m))
        mask = hits[0] & hit_m
        Mbar = 0.5 * (M[0] + M[1])
        kind = scenes.case_kind(next(iter(scenes.CASES[case].values())))
        if kind == "mirror":
            L_mi = mr.env_eval(scene, r_dir)
            L_cube = scenes.cube_lookup(cube, r_dir)
            expected = np.where(vis[..., None], Mbar * (1.0 - L_cube / np.maximum(L_mi, 1e-30)), 0.0)
            floor = MIRROR_RESIDUAL_REL * float(np.mean(Mbar[mask]))
            c["representation_mean_abs"] = float(np.mean(np.abs(expected[mask])))
        else:
            expected = np.zeros_like(Mbar)
            if kind == "gltf":
                t0 = time.time()
                rel = scenes.representation_residual_gltf(list(scenes.CASES[case].values()))
                c["representation_residual_rel"] = rel
                summary["seconds_representation"] += time.time() - t0
            else:
                rel = rep[kind]
            floor = rel * float(np.mean(Mbar[mask]))
            c["representation_mean_abs"] = floor
        c.update(agreement_stats(M[0], M[1], P[0], P[1], mask, expected, floor))
        c["mask_mismatch_pixels"] = mismatch
        c["mask_pass"] = mismatch <= MAX_MASK_MISMATCH * mask.size
        passed = c["agreement"]["pass"] and c["bias"]["pass"] and c["mask_pass"]
        c["pass"] = passed
        ok &= passed
        Pbar = 0.5 * (P[0] + P[1])
        write_preview(os.path.join(out, f"{case}.png"), [Mbar, Pbar, 4.0 * np.abs(Mbar - Pbar - expected)])
        summary["cases"][case] = c
        a, b = c["agreement"], c["bias"]
        print(
            f"{verdict(passed)} {case:8s} A={a['A_mean_abs_diff']:.4g} N={a['N_noise_floor']:.4g} "
            f"limit={a['limit']:.4g} | bias={b['mean_diff']:.3g} (rel {b['relative']:.2e}) "
            f"sigma={b['sigma']:.3g} limit={b['limit']:.3g} | mask mismatch {mismatch} px",
            file=sys.stderr,
        )
        if case == "diffuse":
            # Power: one bounce of interreflection must be rejected by the same statistics.
            deep = mr.direct_integrator(max_depth=3)
            M3 = [mr.render_centres(scene, deep, args.spp, s + 100) for s in SEEDS]
            st = agreement_stats(M3[0], M3[1], P[0], P[1], mask, expected, floor)
            rejected = not (st["agreement"]["pass"] and st["bias"]["pass"])
            summary["interreflection_power"] = {"max_depth_3_vs_pemlight": st, "rejected": rejected, "pass": rejected}
            ok &= rejected
            print(
                f"{verdict(rejected)} power    Mitsuba max_depth=3 (interreflection) vs pemlight: "
                f"A/N={st['agreement']['A_over_N']:.3g}, bias z={st['bias']['z']:.3g}: "
                f"{'rejected' if rejected else 'NOT rejected'}",
                file=sys.stderr,
            )
        if kind == "glossy":
            # Power: a lobe slightly too wide (Mitsuba at POWER_GLOSS) must be rejected too.
            wider = {k: (kd, ks, POWER_GLOSS) for k, (kd, ks, _) in scenes.CASES[case].items()}
            scene_w = mr.load_scene(paths["meshes"], wider, scenes.CAMERA, env=paths["env_mitsuba"])
            Mw = [mr.render_centres(scene_w, integrator, args.spp, s + 200) for s in SEEDS]
            st = agreement_stats(Mw[0], Mw[1], P[0], P[1], mask, expected, floor)
            rejected = not (st["agreement"]["pass"] and st["bias"]["pass"])
            summary["gloss_power"] = {"gloss": POWER_GLOSS, "vs_pemlight": st, "rejected": rejected, "pass": rejected}
            ok &= rejected
            print(
                f"{verdict(rejected)} power    Mitsuba gloss {POWER_GLOSS} (s = {phong.phong_exponent(POWER_GLOSS):.2f}) "
                f"vs pemlight gloss 0.9 (s = 10): A/N={st['agreement']['A_over_N']:.3g}, "
                f"bias z={st['bias']['z']:.3g}: {'rejected' if rejected else 'NOT rejected'}",
                file=sys.stderr,
            )

        if kind == "gltf" and case in POWER_GLTF:
            # Power: one parameter slightly off in Mitsuba must be rejected too.
            key, factor = POWER_GLTF[case]
            off = {k: dict(m, **{key: min(1.0, m[key] * factor)}) for k, m in scenes.CASES[case].items()}
            scene_o = mr.load_scene(paths["meshes"], off, scenes.CAMERA, env=paths["env_mitsuba"])
            Mo = [mr.render_centres(scene_o, integrator, args.spp, s + 300) for s in SEEDS]
            st = agreement_stats(Mo[0], Mo[1], P[0], P[1], mask, expected, floor)
            rejected = not (st["agreement"]["pass"] and st["bias"]["pass"])
            summary.setdefault("gltf_power", {})[case] = {
                "parameter": key,
                "factor": factor,
                "vs_pemlight": st,
                "rejected": rejected,
                "pass": rejected,
            }
            ok &= rejected
            print(
                f"{verdict(rejected)} power    Mitsuba {case} with {key} × {factor} vs pemlight: "
                f"A/N={st['agreement']['A_over_N']:.3g}, bias z={st['bias']['z']:.3g}: "
                f"{'rejected' if rejected else 'NOT rejected'}",
                file=sys.stderr,
            )

    # Convention: one shared patch map, the background on (deterministic: 2 spp suffice).
    scene = mr.load_scene(paths["meshes"], scenes.CASES["mirror"], scenes.CAMERA, env=paths["env_patch"])
    hit_m, _, _, _ = mr.hit_info(scene)
    Mp = mr.render_centres(scene, mr.direct_integrator(show_background=True), 2, 1)
    Pp, _, _, _ = pemlight_reference(binary, paths["scenes"]["patch"], 2, 1, os.path.join(out, "patch_pemlight.exr"), args.threads)
    conv = {}
    conv_ok = True
    for region_name, region in (("background", ~hit_m), ("reflection", hit_m)):
        cm, nm = patch_centroid(Mp, region, scenes.PATCH_BACKGROUND)
        cp, npx = patch_centroid(Pp, region, scenes.PATCH_BACKGROUND)
        shift = float(math.hypot(cm[0] - cp[0], cm[1] - cp[1])) if cm and cp else None
        good = shift is not None and shift <= MAX_PATCH_SHIFT_PX
        conv[region_name] = {"mitsuba_centroid": cm, "pemlight_centroid": cp, "pixels": [nm, npx], "shift_px": shift, "pass": good}
        conv_ok &= good
    conv["pass"] = conv_ok
    summary["convention"] = conv
    ok &= conv_ok
    write_preview(os.path.join(out, "patch.png"), [Mp, Pp, 4.0 * np.abs(Mp - Pp)], exposure=0.5)
    print(
        f"{verdict(conv_ok)} patch    centroid shift, background {conv['background']['shift_px']} px, "
        f"reflection {conv['reflection']['shift_px']} px",
        file=sys.stderr,
    )

    summary["seconds_total"] = time.time() - t_start
    summary["pass"] = bool(ok)
    js = args.json or os.path.join(out, "summary.json")
    tmp = js + ".partial"
    with open(tmp, "w") as f:
        json.dump(summary, f, indent=2)
    os.replace(tmp, js)
    print(
        f"mitsuba validation: {'agreement' if ok else 'DISAGREEMENT'} "
        f"({summary['seconds_total']:.0f} s, {info['variant']}); summary in {js}",
        file=sys.stderr,
    )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
