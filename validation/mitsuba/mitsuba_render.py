"""Mitsuba 3 renders of the validation scene with pemlight's conventions.

- Materials (docs/design.md "Ground truth"): the kd term is Mitsuba's `diffuse`, the mirror (g = 1)
  its `conductor` with `material = "none"` (reflectance 1) scaled by `specular_reflectance = ks`,
  the glossy lobe our `pemlight_phong` plugin (phong.py), a glTF material our `pemlight_gltf`
  plugin (gltf_brdf.py); each wrapped in `twosided`, which
  evaluates the back side with the shading frame flipped towards the viewer, as docs/design.md's
  two-sided shading does.
- Light transport: the `path` integrator with `max_depth = 2`, i.e. emitter light reaching the
  first hit only (one emitter sample and one BSDF sample per path, combined by MIS): a BSDF or
  shadow ray that hits geometry contributes nothing, exactly docs/design.md's "occluded directions
  are black". `hide_emitters` blacks out camera rays that miss (pemlight's background off).
- Camera: `perspective` with `fov_axis = "y"` and a look-at `to_world`. Mitsuba's `render()`
  jitters every sample inside its pixel (the `independent` sampler has no pixel-centre mode),
  whereas pemlight shades pixel (i, j) along the ray through (i + ½, j + ½) only. So the image
  is not made by `mi.render`: rays are generated here with `Sensor.sample_ray` at the exact
  pixel centres (film position ((i + ½)/W, (j + ½)/H)) and handed to the integrator's
  `sample`, spp times per pixel with independent random streams. The film's `box` filter is
  set for completeness but plays no part.
"""

import math

import numpy as np


def bsdf_dict(material):
    """The Mitsuba BSDF of one (kd, ks, gloss) material that has exactly one term, or of a
    glTF material (scenes.gltf: the `pemlight_gltf` plugin of gltf_brdf.py)."""
    from scenes import case_kind

    kind = case_kind(material)
    if kind == "gltf":
        from gltf_brdf import PARAMETERS, PLUGIN_NAME

        inner = {"type": PLUGIN_NAME}
        for name in PARAMETERS:
            value = material[name]
            inner[name] = list(value) if isinstance(value, tuple) else float(value)
        return {"type": "twosided", "bsdf": inner}
    kd, ks, g = material
    if kind == "diffuse":
        inner = {"type": "diffuse", "reflectance": {"type": "rgb", "value": list(kd)}}
    elif kind == "mirror":
        inner = {
            "type": "conductor",
            "material": "none",
            "specular_reflectance": {"type": "rgb", "value": list(ks)},
        }
    else:
        inner = {"type": "pemlight_phong", "ks": list(ks), "gloss": float(g)}
    return {"type": "twosided", "bsdf": inner}


def sensor_dict(camera):
    """`perspective` sensor matching docs/design.md's camera (look-at, vertical fov)."""
    import mitsuba as mi

    return {
        "type": "perspective",
        "fov": float(camera["fov_y_deg"]),
        "fov_axis": "y",
        "to_world": mi.ScalarTransform4f().look_at(
            origin=camera["origin"], target=camera["target"], up=camera["up"]
        ),
        "film": {
            "type": "hdrfilm",
            "width": int(camera["width"]),
            "height": int(camera["height"]),
            "rfilter": {"type": "box"},
            "pixel_format": "rgb",
        },
        "sampler": {"type": "independent", "sample_count": 1},
    }


def load_scene(mesh_paths, materials, camera, env=None, constant=None):
    """A Mitsuba scene of the OBJ meshes `mesh_paths` (name → path) with `materials`
    (name → (kd, ks, gloss)), the camera, and either an equirect `envmap` file `env` or a
    `constant` RGB environment (white-furnace tests)."""
    import mitsuba as mi

    d = {"type": "scene", "sensor": sensor_dict(camera)}
    if env is not None:
        d["emitter"] = {"type": "envmap", "filename": str(env)}
    else:
        d["emitter"] = {"type": "constant", "radiance": {"type": "rgb", "value": list(constant)}}
    for name, path in mesh_paths.items():
        d[name] = {
            "type": "obj",
            "id": name,
            "filename": str(path),
            "face_normals": False,
            "bsdf": bsdf_dict(materials[name]),
        }
    return mi.load_dict(d)


def direct_integrator(show_background=False, max_depth=2):
    """`path` with max_depth = 2: direct light from the environment only (module docs).
    max_depth = 3 adds one bounce of interreflection (used to show that the check would see it)."""
    import mitsuba as mi

    return mi.load_dict({"type": "path", "max_depth": int(max_depth), "hide_emitters": not show_background})


def design_camera_rays(camera):
    """docs/design.md's primary rays (crates/core/src/scene/mod.rs `Camera::ray` at pixel centres),
    computed here independently of both renderers: unit directions, shape (H, W, 3)."""
    o = np.asarray(camera["origin"], float)
    forward = np.asarray(camera["target"], float) - o
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, np.asarray(camera["up"], float))
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    w, h = camera["width"], camera["height"]
    t = math.tan(0.5 * math.radians(camera["fov_y_deg"]))
    px = np.arange(w) + 0.5
    py = np.arange(h) + 0.5
    sx = (2.0 * px / w - 1.0) * t * w / h
    sy = (1.0 - 2.0 * py / h) * t
    d = forward + sx[None, :, None] * right + sy[:, None, None] * up
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def _is_jit():
    import mitsuba as mi

    return not mi.variant().startswith("scalar")


def _centre_positions(width, height, repeat):
    """Film positions of the pixel centres, each repeated `repeat` times (lane = pixel·repeat +
    k, pixels row-major from the top)."""
    import drjit as dr
    import mitsuba as mi

    idx = dr.arange(mi.UInt32, width * height * repeat)
    pix = idx // repeat
    x = mi.Float(pix % width)
    y = mi.Float(pix // width)
    return mi.Point2f((x + 0.5) / width, (y + 0.5) / height)


def sensor_rays(scene):
    """Mitsuba's own primary rays through the pixel centres: (origins, unit directions), each
    (H, W, 3). Compared against `design_camera_rays` to check the camera conventions."""
    import mitsuba as mi

    sensor = scene.sensors()[0]
    w, h = sensor.film().crop_size()
    if _is_jit():
        ray, _ = sensor.sample_ray(0.0, 0.5, _centre_positions(w, h, 1), mi.Point2f(0.5))
        o = np.array(ray.o).T.reshape(h, w, 3)
        d = np.array(ray.d).T.reshape(h, w, 3)
        return o, d
    o = np.empty((h, w, 3))
    d = np.empty((h, w, 3))
    for j in range(h):
        for i in range(w):
            ray, _ = sensor.sample_ray(0.0, 0.5, mi.Point2f((i + 0.5) / w, (j + 0.5) / h), mi.Point2f(0.5))
            o[j, i] = np.array(ray.o)
            d[j, i] = np.array(ray.d)
    return o, d


def render_centres(scene, integrator, spp, seed, max_lanes=1 << 21):
    """Mean radiance per pixel of `spp` integrator samples along each pixel-centre ray
    (module docs), linear RGB (H, W, 3) float64. `seed` selects independent random streams:
    two seeds give statistically independent images."""
    import drjit as dr
    import mitsuba as mi

    sensor = scene.sensors()[0]
    w, h = sensor.film().crop_size()
    n_pix = w * h
    acc = np.zeros((n_pix, 3))
    if _is_jit():
        per_pass = max(1, min(spp, max_lanes // n_pix))
        done, pass_index = 0, 0
        while done < spp:
            k = min(per_pass, spp - done)
            n = n_pix * k
            sampler = mi.load_dict({"type": "independent", "sample_count": k})
            # A distinct stream per (seed, pass); the sampler decorrelates lanes itself.
            sampler.seed(int(seed) * 7919 + pass_index, n)
            ray, weight = sensor.sample_ray(0.0, sampler.next_1d(), _centre_positions(w, h, k), mi.Point2f(0.5))
            L, _, _ = integrator.sample(scene, sampler, mi.RayDifferential3f(ray), None, True)
            L = L * weight
            dr.eval(L)
            acc += np.array(L).T.reshape(n_pix, k, 3).sum(axis=1)
            done += k
            pass_index += 1
    else:
        sampler = mi.load_dict({"type": "independent", "sample_count": spp})
        for p in range(n_pix):
            i, j = p % w, p // w
            # One stream per (seed, pixel); the value must fit 32 bits.
            sampler.seed((int(seed) * n_pix + p) % (1 << 32), 1)
            pos = mi.Point2f((i + 0.5) / w, (j + 0.5) / h)
            for _ in range(spp):
                ray, weight = sensor.sample_ray(0.0, sampler.next_1d(), pos, mi.Point2f(0.5))
                L, _, _ = integrator.sample(scene, sampler, mi.RayDifferential3f(ray), None, True)
                acc[p] += np.array(L * weight)
                sampler.advance()
    return (acc / spp).reshape(h, w, 3)


def hit_info(scene):
    """Per pixel-centre ray: hit mask (H, W), shading normal flipped towards the viewer (two-
    sided), the mirror direction r = reflect(−v, n) and whether r is unoccluded (H, W, 3 / H, W).
    Used for the geometry mask and for the mirror case's representation residual."""
    import drjit as dr
    import mitsuba as mi

    sensor = scene.sensors()[0]
    w, h = sensor.film().crop_size()

    def one(ray):
        si = scene.ray_intersect(ray)
        wi = -ray.d
        n = si.sh_frame.n
        n = dr.select(dr.dot(n, wi) < 0.0, -n, n)
        r = 2.0 * dr.dot(n, wi) * n - wi
        vis = ~scene.ray_test(si.spawn_ray(r))
        return si.is_valid(), n, r, vis & si.is_valid()

    if _is_jit():
        ray, _ = sensor.sample_ray(0.0, 0.5, _centre_positions(w, h, 1), mi.Point2f(0.5))
        hit, n, r, vis = one(ray)
        return (
            np.array(hit).reshape(h, w),
            np.array(n).T.reshape(h, w, 3),
            np.array(r).T.reshape(h, w, 3),
            np.array(vis).reshape(h, w),
        )
    hit = np.zeros((h, w), bool)
    nn = np.zeros((h, w, 3))
    rr = np.zeros((h, w, 3))
    vv = np.zeros((h, w), bool)
    for j in range(h):
        for i in range(w):
            ray, _ = sensor.sample_ray(0.0, 0.5, mi.Point2f((i + 0.5) / w, (j + 0.5) / h), mi.Point2f(0.5))
            a, b, c, d = one(ray)
            hit[j, i], nn[j, i], rr[j, i], vv[j, i] = bool(a), np.array(b), np.array(c), bool(d)
    return hit, nn, rr, vv


def env_eval(scene, dirs):
    """Mitsuba's environment radiance L(ω) (its `envmap` bilinear lookup) at unit directions
    `dirs` (..., 3)."""
    import mitsuba as mi

    emitter = scene.environment()
    shape = dirs.shape
    flat = np.asarray(dirs, float).reshape(-1, 3)
    if _is_jit():
        si = mi.SurfaceInteraction3f()
        si.wi = mi.Vector3f(-flat[:, 0], -flat[:, 1], -flat[:, 2])
        return np.array(emitter.eval(si)).T.reshape(shape)
    out = np.empty_like(flat)
    for k, d in enumerate(flat):
        si = mi.SurfaceInteraction3f()
        si.wi = mi.Vector3f(-d)
        out[k] = np.array(emitter.eval(si))
    return out.reshape(shape)
