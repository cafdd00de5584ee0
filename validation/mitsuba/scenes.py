"""The validation scene, written as files both renderers read.

One small scene with self-occlusion (docs/design.md "Ground truth"): a ground plane, a box standing
on it and a smooth sphere floating just above it beside the box, so that the box shadows the
plane and the sphere, the sphere shadows the plane, and the plane hides the lower half of every
lobe. All geometry is written as OBJ files (the same files for Mitsuba and pemlight); the box
and the plane have flat faces, the sphere interpolated vertex normals.

The environment is an analytic, smooth, low-frequency radiance L(ω) (a sky gradient plus three
broad coloured lobes `a·exp(κ(ω·c − 1))`), written as an equirectangular EXR for each renderer
at that renderer's own texel centres:

- columns at u = (i + ½)/W on both sides (docs/design.md; Mitsuba 3's envmap shifts by half a texel
  so that its columns are centred there too);
- rows at v = (j + ½)/H for pemlight (docs/design.md) but at v = j/(H − 1) for Mitsuba, whose envmap
  puts the first and last rows on the poles (its `eval_spectrum` scales v by H − 1).

Sampling the same function at each side's centres removes the half-texel row offset that a
shared file would carry (a known, documented difference of conventions, not a renderer error),
so that both sides see the same continuous L(ω) up to interpolation error. The residual is
pemlight's representation of L as a cube map that is piecewise constant per texel (the mean of
L over the texel): `cube_texel_means`, `cube_lookup` and `representation_residual` below
emulate it to measure that residual.

The convention itself (no rotation, no mirroring between pemlight's and Mitsuba's equirect
mapping) is checked separately with ONE shared file holding two small bright patches
(`patch_radiance`).
"""

import math
import os

import numpy as np

# --- environment -------------------------------------------------------------------------

# Equirectangular size of the smooth map: 1024×512, a texel of 0.35°, far below the lobes'
# widths (≥ 21°), so that bilinear interpolation of either file is within ~1e-4 of L(ω).
ENV_WIDTH = 1024
ENV_HEIGHT = 512

# Cube-map face size pemlight resamples the environment to: texels of at most 2/256 rad
# (0.45°), so that the piecewise-constant representation is within ~0.5 % of L (measured at run
# time by run_agreement.py).
FACE_SIZE = 256


def _unit(v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


# (direction, κ, RGB amplitude): a warm key high at the front right, a cool fill at the left,
# a reddish rim low behind. κ ≤ 14 keeps each lobe broad (radius at 1/e ≥ 21°).
LOBES = (
    (_unit([0.55, 0.75, 0.40]), 14.0, np.array([9.0, 7.5, 5.5])),
    (_unit([-0.80, 0.35, 0.10]), 6.0, np.array([1.2, 1.8, 3.0])),
    (_unit([0.10, 0.20, -1.00]), 10.0, np.array([3.5, 2.0, 1.5])),
)


def env_radiance(d):
    """Analytic environment radiance at unit directions `d` (shape (..., 3)), linear RGB:
    a sky term `(0.30 + 0.22·y)·(0.75, 0.85, 1.0)` (brighter above, never below 0.08) plus the
    lobes `a·exp(κ(d·c − 1))` of LOBES. Smooth everywhere (no texel-sized features)."""
    d = np.asarray(d, dtype=np.float64)
    y = d[..., 1:2]
    out = (0.30 + 0.22 * y) * np.array([0.75, 0.85, 1.0])
    for c, kappa, amp in LOBES:
        out = out + amp * np.exp(kappa * (d @ c - 1.0))[..., None]
    return out


def equirect_directions(width, height, convention):
    """Directions of the texel centres of a `width × height` equirectangular image:
    φ = 2πu, θ = πv, d = (sin φ sin θ, cos θ, −cos φ sin θ) (docs/design.md = Mitsuba 3), with
    u = (i + ½)/W and v = (j + ½)/H for `convention="pemlight"`, v = j/(H − 1) for
    `convention="mitsuba"` (module docs). Shape (H, W, 3)."""
    u = (np.arange(width) + 0.5) / width
    if convention == "pemlight":
        v = (np.arange(height) + 0.5) / height
    elif convention == "mitsuba":
        v = np.arange(height) / (height - 1)
    else:
        raise ValueError(f"convention must be 'pemlight' or 'mitsuba', got {convention!r}")
    phi = 2.0 * math.pi * u[None, :]
    theta = math.pi * v[:, None]
    return np.stack(
        np.broadcast_arrays(np.sin(phi) * np.sin(theta), np.cos(theta), -np.cos(phi) * np.sin(theta)),
        axis=-1,
    )


def write_exr(path, rgb):
    """Writes a float32 RGB EXR with Mitsuba's Bitmap (needs a variant set)."""
    import mitsuba as mi

    mi.Bitmap(np.ascontiguousarray(rgb, dtype=np.float32)).write(str(path))


# The convention check's bright patches: narrow lobes (κ = 400, radius ~4° at 1/e) on a dim
# constant background. The first lies just below the horizon behind the scene, in view above
# the box and beyond the far edge of the ground; the second 24° above the horizon on the same
# side, out of view but reflected by the mirror ground to the right of the sphere. No axis
# flip or rotation leaves either in place.
PATCH_DIRS = (_unit([-0.25, -0.052, -1.0]), _unit([0.07, 0.45, -1.0]))
PATCH_KAPPA = 400.0
PATCH_RGB = np.array([40.0, 30.0, 20.0])
PATCH_BACKGROUND = 0.05


def patch_radiance(d):
    """The convention check's environment: PATCH_BACKGROUND plus the bright narrow lobes at
    PATCH_DIRS."""
    d = np.asarray(d, dtype=np.float64)
    out = np.full(d.shape[:-1] + (3,), PATCH_BACKGROUND)
    for c in PATCH_DIRS:
        out = out + PATCH_RGB * np.exp(PATCH_KAPPA * (d @ c - 1.0))[..., None]
    return out


# --- pemlight's cube representation (for the residual) ------------------------------------


def cube_face_coords(d):
    """docs/design.md's cube convention (crates/core/src/cube.rs `Face::from_direction`, Vulkan
    §16.5.4): face index (+X, −X, +Y, −Y, +Z, −Z = 0..5) and face coordinates (a, b) ∈ [−1, 1]²
    of unit directions `d` (..., 3). Ties go to X, then Y, then Z."""
    d = np.asarray(d, dtype=np.float64)
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    ax, ay, az = np.abs(x), np.abs(y), np.abs(z)
    face = np.where(
        (ax >= ay) & (ax >= az),
        np.where(x >= 0, 0, 1),
        np.where(ay >= az, np.where(y >= 0, 2, 3), np.where(z >= 0, 4, 5)),
    )
    with np.errstate(divide="ignore", invalid="ignore"):
        a = np.select(
            [face == 0, face == 1, face == 2, face == 3, face == 4, face == 5],
            [-z / ax, z / ax, x / ay, x / ay, x / az, -x / az],
        )
        b = np.select(
            [face == 0, face == 1, face == 2, face == 3, face == 4, face == 5],
            [-y / ax, -y / ax, z / ay, -z / ay, -y / az, -y / az],
        )
    return face, a, b


def cube_face_direction(face, a, b):
    """Inverse of `cube_face_coords` (cube.rs `Face::direction`), unnormalised."""
    one = np.ones_like(a)
    table = [
        (one, -b, -a),
        (-one, -b, a),
        (a, one, b),
        (a, -one, -b),
        (a, -b, one),
        (-a, -b, -one),
    ]
    return np.stack(table[face], axis=-1)


def cube_texel_means(radiance, size, k=4):
    """pemlight's cube map of `radiance`: every texel the solid-angle-weighted mean of L over a
    k×k stratified grid inside it (crates/core/src/env/resample.rs samples the equirect file
    bilinearly instead of L itself; for a map this smooth the two differ by O(texel²)).
    Returns an array (6, size, size, 3)."""
    out = np.empty((6, size, size, 3))
    sub = (np.arange(k) + 0.5) / k
    cells = np.arange(size)
    a = 2.0 * (cells[None, :, None, None] + sub[None, None, None, :]) / size - 1.0  # x, sub-x
    b = 2.0 * (cells[:, None, None, None] + sub[None, None, :, None]) / size - 1.0  # y, sub-y
    a, b = np.broadcast_arrays(a, b)  # (y, x, sy, sx)
    w = (1.0 + a * a + b * b) ** -1.5
    for face in range(6):
        d = cube_face_direction(face, a, b)
        d = d / np.linalg.norm(d, axis=-1, keepdims=True)
        L = radiance(d)
        out[face] = (L * w[..., None]).sum(axis=(2, 3)) / w.sum(axis=(2, 3))[..., None]
    return out


def cube_lookup(cube, d):
    """Nearest-texel value of `cube` (6, R, R, 3) at unit directions `d` (..., 3), the way
    pemlight's reference reads L(ω) (cube.rs `CubeMap::texel_at`)."""
    size = cube.shape[1]
    face, a, b = cube_face_coords(d)
    x = np.clip(((a + 1.0) * 0.5 * size).astype(np.int64), 0, size - 1)
    y = np.clip(((b + 1.0) * 0.5 * size).astype(np.int64), 0, size - 1)
    return cube[face, y, x]


def representation_residual(face_size=FACE_SIZE, s=10.0, n_dirs=12, k=3, seed=7):
    """How much pemlight's piecewise-constant cube representation of `env_radiance` changes the
    unoccluded integrals of the model: on a k×k sub-sample grid of every cube texel (face size
    `face_size`), ∫ L f dω against ∫ L̄_texel f dω for the diffuse kernel f = (n·ω)⁺/π and the
    Phong kernel f = K_s(r, ω) clipped at n·ω > 0 with r = n, over `n_dirs` random normals.
    The same grid serves both, so its quadrature error cancels and only the representation
    remains. Returns {"diffuse": max relative change, "glossy": …}: the floor below which the
    two renderers cannot agree on the smooth cases, whatever their integrators do."""
    rng = np.random.default_rng(seed)
    normals = rng.normal(size=(n_dirs, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    sub = (np.arange(k) + 0.5) / k
    cells = np.arange(face_size)
    a = 2.0 * (cells[None, :, None, None] + sub[None, None, None, :]) / face_size - 1.0
    b = 2.0 * (cells[:, None, None, None] + sub[None, None, :, None]) / face_size - 1.0
    a, b = np.broadcast_arrays(a, b)  # (y, x, sy, sx)
    w = (2.0 / (face_size * k)) ** 2 * (1.0 + a * a + b * b) ** -1.5  # sub-cell solid angle
    sums = {key: np.zeros((n_dirs, 3)) for key in ("d_true", "d_pem", "g_true", "g_pem")}
    for face in range(6):
        d = cube_face_direction(face, a, b)
        d = d / np.linalg.norm(d, axis=-1, keepdims=True)
        L = env_radiance(d)
        mean = (L * w[..., None]).sum(axis=(2, 3), keepdims=True) / w.sum(axis=(2, 3))[..., None, None, None]
        Lbar = np.broadcast_to(mean, L.shape)
        d2, L2, Lb2, w2 = d.reshape(-1, 3), L.reshape(-1, 3), Lbar.reshape(-1, 3), w.reshape(-1)
        for i in range(0, n_dirs, 4):
            cos_n = normals[i : i + 4] @ d2.T  # (4, M)
            fd = np.maximum(cos_n, 0.0) / math.pi * w2
            fg = np.where(cos_n > 0.0, (s + 1.0) / (2.0 * math.pi) * np.maximum(cos_n, 0.0) ** s, 0.0) * w2
            sums["d_true"][i : i + 4] += fd @ L2
            sums["d_pem"][i : i + 4] += fd @ Lb2
            sums["g_true"][i : i + 4] += fg @ L2
            sums["g_pem"][i : i + 4] += fg @ Lb2
    return {
        "diffuse": float(np.max(np.abs(sums["d_pem"] - sums["d_true"]) / sums["d_true"])),
        "glossy": float(np.max(np.abs(sums["g_pem"] - sums["g_true"]) / sums["g_true"])),
    }


def representation_residual_gltf(materials, face_size=FACE_SIZE, n_dirs=4, k=2, seed=7):
    """`representation_residual` for glTF materials: the largest relative change, over the
    materials and `n_dirs` random normals, of the unoccluded integral of L against the whole
    BRDF times the cosine, f(n, v = n, ω)·(n·ω) (gltf_brdf.brdf_np, all lobes, grey), when L is
    replaced by its texel means. The view along the normal puts every lobe about the normal,
    where it is narrowest."""
    import gltf_brdf

    data = gltf_brdf.load_data()
    table, size = np.asarray(data["sheen_albedo"], float), int(data["table_size"])
    rng = np.random.default_rng(seed)
    normals = rng.normal(size=(n_dirs, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    sub = (np.arange(k) + 0.5) / k
    cells = np.arange(face_size)
    a = 2.0 * (cells[None, :, None, None] + sub[None, None, None, :]) / face_size - 1.0
    b = 2.0 * (cells[:, None, None, None] + sub[None, None, :, None]) / face_size - 1.0
    a, b = np.broadcast_arrays(a, b)
    w = (2.0 / (face_size * k)) ** 2 * (1.0 + a * a + b * b) ** -1.5
    true = np.zeros((len(materials), n_dirs, 3))
    pem = np.zeros_like(true)
    for face in range(6):
        d = cube_face_direction(face, a, b)
        d = d / np.linalg.norm(d, axis=-1, keepdims=True)
        L = env_radiance(d)
        mean = (L * w[..., None]).sum(axis=(2, 3), keepdims=True) / w.sum(axis=(2, 3))[..., None, None, None]
        Lbar = np.broadcast_to(mean, L.shape)
        d2, L2, Lb2, w2 = d.reshape(-1, 3), L.reshape(-1, 3), Lbar.reshape(-1, 3), w.reshape(-1)
        for mi_, params in enumerate(materials):
            for i, n in enumerate(normals):
                cos_n = d2 @ n
                up = cos_n > 0.0
                h = n + d2[up]
                h /= np.linalg.norm(h, axis=-1, keepdims=True)
                vh = h @ n
                lobes = gltf_brdf.brdf_np(params, np.ones(up.sum()), cos_n[up], vh, vh, table, size)
                f = sum(lobes).mean(axis=-1) * cos_n[up] * w2[up]
                true[mi_, i] += f @ L2[up]
                pem[mi_, i] += f @ Lb2[up]
    return float(np.max(np.abs(pem - true) / true))


# --- geometry ----------------------------------------------------------------------------


def ground_mesh(half=2.5):
    """The ground: the square |x|, |z| ≤ half at y = 0, normal +Y, two CCW triangles."""
    p = np.array([[-half, 0, -half], [-half, 0, half], [half, 0, half], [half, 0, -half]], float)
    n = np.tile([0.0, 1.0, 0.0], (4, 1))
    return p, n, np.array([[0, 1, 2], [0, 2, 3]])


def box_mesh(lo, hi):
    """An axis-aligned box [lo, hi] with flat faces (4 vertices per face, outward normals)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    pos, nrm, tri = [], [], []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            u, v = [(axis + 1) % 3, (axis + 2) % 3]
            corners = []
            for cu, cv in ((0, 0), (1, 0), (1, 1), (0, 1)):
                q = np.where(sign > 0, hi, lo).astype(float).copy()
                q[u] = (lo, hi)[cu][u]
                q[v] = (lo, hi)[cv][v]
                corners.append(q)
            n = np.zeros(3)
            n[axis] = sign
            base = len(pos)
            # (u, v, axis) is right-handed, so (0,0)→(1,0)→(1,1) is CCW seen from +axis.
            order = [0, 1, 2, 0, 2, 3] if sign > 0 else [0, 2, 1, 0, 3, 2]
            pos.extend(corners)
            nrm.extend([n] * 4)
            tri.extend([[base + order[0], base + order[1], base + order[2]], [base + order[3], base + order[4], base + order[5]]])
    return np.array(pos), np.array(nrm), np.array(tri)


def sphere_mesh(centre, radius, n_lon=48, n_lat=24):
    """A UV sphere with smooth vertex normals (p − c)/r, CCW seen from outside."""
    centre = np.asarray(centre, float)
    pos, nrm, tri = [], [], []
    for j in range(n_lat + 1):
        theta = math.pi * j / n_lat
        for i in range(n_lon + 1):
            phi = 2.0 * math.pi * i / n_lon
            n = np.array([math.sin(theta) * math.cos(phi), math.cos(theta), -math.sin(theta) * math.sin(phi)])
            pos.append(centre + radius * n)
            nrm.append(n)
    row = n_lon + 1
    for j in range(n_lat):
        for i in range(n_lon):
            a, b = j * row + i, j * row + i + 1
            c, d = (j + 1) * row + i, (j + 1) * row + i + 1
            if j > 0:
                tri.append([a, c, b])
            if j < n_lat - 1:
                tri.append([b, c, d])
    return np.array(pos), np.array(nrm), np.array(tri)


def write_obj(path, positions, normals, triangles, name):
    """Writes a triangle mesh as OBJ with one normal per vertex (`f v//vn`)."""
    with open(path, "w") as f:
        f.write(f"# pemlight validation mesh: {name}\no {name}\n")
        for p in positions:
            f.write(f"v {p[0]:.9g} {p[1]:.9g} {p[2]:.9g}\n")
        for n in normals:
            f.write(f"vn {n[0]:.9g} {n[1]:.9g} {n[2]:.9g}\n")
        for t in triangles:
            a, b, c = (int(i) + 1 for i in t)
            f.write(f"f {a}//{a} {b}//{b} {c}//{c}\n")


MESHES = {
    "ground": ground_mesh(),
    "box": box_mesh([-1.0, 0.0, -0.45], [-0.2, 0.9, 0.35]),
    "sphere": sphere_mesh([0.45, 0.47, 0.15], 0.45),
}

# Camera (docs/design.md "Camera"): look-at, vertical field of view, rows from the top.
CAMERA = {
    "origin": [0.9, 1.5, 3.4],
    "target": [-0.15, 0.35, 0.0],
    "up": [0.0, 1.0, 0.0],
    "fov_y_deg": 40.0,
    "width": 64,
    "height": 48,
}

# --- cases -------------------------------------------------------------------------------


def gltf(base_color, metallic, roughness, sheen_color=(0.0, 0.0, 0.0), sheen_roughness=0.0):
    """A glTF material (docs/design.md "The glTF model"): base colour, metallic, perceptual
    roughness, sheen colour and roughness; pemlight's scene key `material = { model = "gltf",
    … }`, Mitsuba's `pemlight_gltf` plugin (gltf_brdf.py)."""
    return {
        "model": "gltf",
        "base_color": tuple(float(c) for c in base_color),
        "metallic": float(metallic),
        "roughness": float(roughness),
        "sheen_color": tuple(float(c) for c in sheen_color),
        "sheen_roughness": float(sheen_roughness),
    }


# Per mesh (kd, ks, gloss) for the Phong cases, each isolating one term of the model on every
# surface; the glTF cases (gltf(...)) have every lobe of their kind: the dielectric a diffuse
# and a GGX lobe (F0 = 0.04) of several roughness values, the metal a coloured GGX lobe, the
# sheen case rough dielectrics under sheens of three roughness values (the albedo scaling
# dims their base).
CASES = {
    "diffuse": {
        "ground": ((0.70, 0.70, 0.70), (0.0, 0.0, 0.0), 0.0),
        "box": ((0.80, 0.35, 0.25), (0.0, 0.0, 0.0), 0.0),
        "sphere": ((0.30, 0.50, 0.80), (0.0, 0.0, 0.0), 0.0),
    },
    "mirror": {
        "ground": ((0.0, 0.0, 0.0), (0.80, 0.80, 0.80), 1.0),
        "box": ((0.0, 0.0, 0.0), (0.90, 0.60, 0.40), 1.0),
        "sphere": ((0.0, 0.0, 0.0), (0.60, 0.75, 0.95), 1.0),
    },
    "glossy": {
        "ground": ((0.0, 0.0, 0.0), (0.75, 0.75, 0.75), 0.9),
        "box": ((0.0, 0.0, 0.0), (0.90, 0.55, 0.35), 0.9),
        "sphere": ((0.0, 0.0, 0.0), (0.45, 0.65, 0.90), 0.9),
    },
    "ggx_dielectric": {
        "ground": gltf((0.70, 0.70, 0.70), 0.0, 0.35),
        "box": gltf((0.80, 0.35, 0.25), 0.0, 0.5),
        "sphere": gltf((0.30, 0.50, 0.80), 0.0, 0.25),
    },
    "ggx_metal": {
        "ground": gltf((0.80, 0.80, 0.80), 1.0, 0.3),
        "box": gltf((0.90, 0.60, 0.40), 1.0, 0.45),
        "sphere": gltf((0.60, 0.75, 0.95), 1.0, 0.25),
    },
    "sheen": {
        "ground": gltf((0.30, 0.30, 0.30), 0.0, 0.8, (0.90, 0.90, 0.90), 0.5),
        "box": gltf((0.50, 0.20, 0.15), 0.0, 0.6, (1.00, 0.70, 0.50), 0.3),
        "sphere": gltf((0.20, 0.30, 0.60), 0.0, 0.7, (0.80, 0.80, 1.00), 0.8),
    },
}


def case_kind(material):
    """'diffuse', 'mirror' or 'glossy' for a (kd, ks, gloss) that has exactly one term;
    'gltf' for a glTF material."""
    if isinstance(material, dict):
        return "gltf"
    kd, ks, g = material
    if max(ks) == 0.0:
        return "diffuse"
    if max(kd) != 0.0:
        raise ValueError(f"material {material!r} mixes kd and ks; each case isolates one term")
    return "mirror" if g >= 1.0 else "glossy"


def _toml_vec(v):
    return "[" + ", ".join(f"{float(x):.9g}" for x in v) + "]"


def _toml_material(material):
    """The scene file's material table (crates/core/src/scene/file.rs) of a (kd, ks, gloss) or
    a gltf(...) material."""
    if isinstance(material, dict):
        m = material
        return (
            f'{{ model = "gltf", base_color = {_toml_vec(m["base_color"])}, metallic = {m["metallic"]:.9g}, '
            f'roughness = {m["roughness"]:.9g}, sheen_color = {_toml_vec(m["sheen_color"])}, '
            f'sheen_roughness = {m["sheen_roughness"]:.9g} }}'
        )
    kd, ks, g = material
    return f"{{ kd = {_toml_vec(kd)}, ks = {_toml_vec(ks)}, gloss = {float(g):.9g} }}"


def write_pemlight_scene(path, env_file, case, face_size=FACE_SIZE, background=False):
    """Writes the pemlight scene TOML for `case` in the schema of crates/core/src/scene/file.rs:
    the environment file (relative to the scene file) and cube face size, the three OBJ meshes
    with their materials, pemlight's own ground plane off (ours is a mesh), the camera, and
    whether camera rays that miss show the environment."""
    lines = [
        "# pemlight validation scene, written by validation/mitsuba/scenes.py for one run.",
        "[environment]",
        f'file = "{os.path.basename(env_file)}"',
        f"face_size = {int(face_size)}",
        "",
        "[ground]",
        "enabled = false",
        "",
        "[camera]",
        f"origin = {_toml_vec(CAMERA['origin'])}",
        f"target = {_toml_vec(CAMERA['target'])}",
        f"up = {_toml_vec(CAMERA['up'])}",
        f"fov_y_deg = {CAMERA['fov_y_deg']:.9g}",
        f"width = {CAMERA['width']}",
        f"height = {CAMERA['height']}",
        "",
        "[render]",
        f"background = {'true' if background else 'false'}",
    ]
    for name, material in CASES[case].items():
        lines += ["", "[[mesh]]", f'path = "{name}.obj"', f"material = {_toml_material(material)}"]
    with open(path, "w") as f:
        f.write("\n".join(lines) + "\n")


def build(out_dir):
    """Writes the meshes (OBJ), both environment files (smooth map per convention, the shared
    patch map) and one pemlight scene TOML per case into `out_dir`. Returns a dict of paths."""
    os.makedirs(out_dir, exist_ok=True)
    paths = {"meshes": {}, "scenes": {}}
    for name, (p, n, t) in MESHES.items():
        path = os.path.join(out_dir, f"{name}.obj")
        write_obj(path, p, n, t, name)
        paths["meshes"][name] = path
    for conv in ("pemlight", "mitsuba"):
        path = os.path.join(out_dir, f"env_{conv}.exr")
        write_exr(path, env_radiance(equirect_directions(ENV_WIDTH, ENV_HEIGHT, conv)))
        paths[f"env_{conv}"] = path
    # One shared file for the convention check, sampled at pemlight's centres.
    patch = os.path.join(out_dir, "env_patch.exr")
    write_exr(patch, patch_radiance(equirect_directions(ENV_WIDTH, ENV_HEIGHT, "pemlight")))
    paths["env_patch"] = patch
    for case in CASES:
        path = os.path.join(out_dir, f"scene_{case}.toml")
        write_pemlight_scene(path, paths["env_pemlight"], case)
        paths["scenes"][case] = path
    path = os.path.join(out_dir, "scene_patch.toml")
    write_pemlight_scene(path, patch, "mirror", background=True)
    paths["scenes"]["patch"] = path
    return paths
