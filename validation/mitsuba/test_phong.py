"""Tests of the Phong plugin (phong.py) and of the Mitsuba render harness (mitsuba_render.py)
against known answers, so that the validation's own side is checked before it judges pemlight.

Run: `validation/mitsuba/.venv/bin/python -m pytest validation/mitsuba` (conftest.py picks the
variant). Every tolerance is named next to its test with its unit and reason.
"""

import math

import drjit as dr
import mitsuba as mi
import numpy as np
import pytest

import mitsuba_render as mr
from phong import PLUGIN_NAME, phong_exponent

JIT = not mi.variant().startswith("scalar")


def _phong(ks, gloss):
    return mi.load_dict({"type": PLUGIN_NAME, "ks": ks, "gloss": gloss})


def _local(theta_deg, phi_deg=0.0):
    t, p = math.radians(theta_deg), math.radians(phi_deg)
    return [math.sin(t) * math.cos(p), math.sin(t) * math.sin(p), math.cos(t)]


def _si(wi, n=1):
    si = dr.zeros(mi.SurfaceInteraction3f, n) if JIT else mi.SurfaceInteraction3f()
    si.wi = mi.Vector3f(*wi)
    return si


def _hemisphere_grid(n_mu, n_phi):
    """Midpoint grid over the upper hemisphere in (μ = cos θ, φ): directions (M, 3) and the
    solid angle of each cell (dμ·dφ)."""
    mu = (np.arange(n_mu) + 0.5) / n_mu
    phi = 2.0 * math.pi * (np.arange(n_phi) + 0.5) / n_phi
    mu, phi = np.meshgrid(mu, phi, indexing="ij")
    st = np.sqrt(1.0 - mu * mu)
    d = np.stack([st * np.cos(phi), st * np.sin(phi), mu], axis=-1).reshape(-1, 3)
    return d, np.full(d.shape[0], (1.0 / n_mu) * (2.0 * math.pi / n_phi))


def _eval_many(bsdf, wi, wo, what="eval"):
    """The plugin's eval or pdf at many local directions `wo` (M, 3) for one `wi`: (M, 3) or (M,)."""
    ctx = mi.BSDFContext()
    if JIT:
        si = _si(wi, len(wo))
        w = mi.Vector3f(wo[:, 0], wo[:, 1], wo[:, 2])
        out = bsdf.eval(ctx, si, w) if what == "eval" else bsdf.pdf(ctx, si, w)
        return np.array(out).T if what == "eval" else np.array(out)
    si = _si(wi)
    rows = []
    for d in wo:
        w = mi.Vector3f(*d)
        rows.append(np.array(bsdf.eval(ctx, si, w)) if what == "eval" else float(bsdf.pdf(ctx, si, w)))
    return np.array(rows)


# float32 evaluation of cos^s and of the frame: relative error ~1e-6; 1e-5 leaves a margin.
EVAL_REL_TOL = 1e-5


def test_eval_matches_the_formula_of_design():
    """eval(wo) = ks·(s+1)/(2π)·cos^s α with α the angle between wo and r (docs/design.md), computed
    here by hand for wi at 40°, wo 30° from r in the plane of incidence, s = 1/(1 − 0.9) = 10."""
    ks = [0.2, 0.5, 0.9]
    bsdf = _phong(ks, 0.9)
    wi = _local(40.0, 0.0)
    # r = reflect(wi) = (−x, −y, z): θ = 40° at φ = 180°; 30° further from the normal: 10°.
    wo = np.array([_local(10.0, 180.0)])
    expected = np.array(ks) * 11.0 / (2.0 * math.pi) * math.cos(math.radians(30.0)) ** 10
    got = _eval_many(bsdf, wi, wo)[0]
    assert np.allclose(got, expected, rtol=EVAL_REL_TOL, atol=0.0), (got, expected)
    # And the density is the lobe itself, without ks.
    pdf = _eval_many(bsdf, wi, wo, "pdf")[0]
    assert math.isclose(pdf, expected[0] / ks[0], rel_tol=EVAL_REL_TOL)


def test_one_sided_below_the_horizon_is_black():
    """The plugin is one-sided (twosided supplies the back side): wi or wo below the shading
    plane gives eval = pdf = 0 and a zero sample weight."""
    bsdf = _phong(0.8, 0.5)
    below = np.array([_local(120.0, 10.0)])
    assert np.all(_eval_many(bsdf, _local(30.0), below) == 0.0)
    assert np.all(_eval_many(bsdf, _local(150.0), np.array([_local(30.0)])) == 0.0)
    ctx = mi.BSDFContext()
    si = _si(_local(150.0))
    _, weight = bsdf.sample(ctx, si, mi.Float(0.3) if JIT else 0.3, mi.Point2f(0.4, 0.6))
    assert np.all(np.array(weight) == 0.0)


def test_twosided_back_side_equals_front_side():
    """Seen from the back, `twosided` evaluates the plugin in the mirrored frame: the value at
    (wi, wo) with both z flipped equals the front value (docs/design.md two-sided shading)."""
    bsdf = mi.load_dict({"type": "twosided", "bsdf": {"type": PLUGIN_NAME, "ks": 0.7, "gloss": 0.8}})
    wi, wo = _local(35.0, 20.0), np.array([_local(25.0, 190.0)])
    front = _eval_many(bsdf, wi, wo)[0]
    back = _eval_many(bsdf, [wi[0], wi[1], -wi[2]], wo * np.array([1.0, 1.0, -1.0]))[0]
    assert front[0] > 0.0
    assert np.allclose(front, back, rtol=EVAL_REL_TOL)


# Midpoint quadrature of cos^10 over μ with 4000 cells: truncation ~1e-8 relative; float32 eval
# and a sum of 2.6e5 terms: ~1e-6. 1e-4 is the tolerance in units of ks (relative).
ALBEDO_QUADRATURE_TOL = 1e-4


def test_normal_incidence_lobe_integrates_to_ks():
    """At normal incidence r = n and the whole lobe is above the horizon, so
    ∫ eval dω = ks·∫ K_s dω = ks exactly (docs/design.md white furnace: 'ks when r = n')."""
    ks = [0.25, 0.5, 1.0]
    d, w = _hemisphere_grid(4000, 64)
    for gloss in (0.0, 0.9):
        integral = (_eval_many(_phong(ks, gloss), [0.0, 0.0, 1.0], d) * w[:, None]).sum(axis=0)
        assert np.allclose(integral, ks, rtol=ALBEDO_QUADRATURE_TOL), (gloss, integral)


# Sample weights are 0 or ks, so their mean is ks·p with binomial σ = ks·√(p(1−p)/N); 5σ keeps
# a false failure below 1e-6. Quadrature error of the reference (2000×256 midpoint cells of a
# smooth integrand with a kink at the horizon): below 1e-4 absolute, added to the bound.
SAMPLE_SIGMAS = 5.0
HORIZON_QUADRATURE_TOL = 1e-4


@pytest.mark.parametrize("gloss,theta_i", [(0.0, 70.0), (0.5, 80.0), (0.9, 85.0)])
def test_sampled_albedo_equals_clipped_lobe(gloss, theta_i):
    """At grazing incidence part of the lobe about r lies below the horizon; docs/design.md clips it
    there. The mean sample weight (sample()) must equal ks·∫_{n·ω>0} K_s dω, computed by
    quadrature of DESIGN's formula in numpy (not by the plugin), and the plugin's pdf must
    integrate to the same fraction."""
    s = phong_exponent(gloss)
    wi = _local(theta_i, 0.0)
    r = np.array([-wi[0], -wi[1], wi[2]])
    d, w = _hemisphere_grid(2000, 256)
    fraction = float(((s + 1.0) / (2.0 * math.pi) * np.maximum(d @ r, 0.0) ** s * w).sum())
    assert 0.2 < fraction < 0.99  # the case really clips the lobe
    bsdf = _phong(1.0, gloss)
    pdf_integral = float((_eval_many(bsdf, wi, d, "pdf") * w).sum())
    assert abs(pdf_integral - fraction) <= HORIZON_QUADRATURE_TOL * 10
    if not JIT:
        pytest.skip("scalar variant: the 1e6-sample estimate is run in the JIT variant only")
    n = 1_000_000
    sampler = mi.load_dict({"type": "independent"})
    sampler.seed(11, n)
    _, weight = bsdf.sample(mi.BSDFContext(), _si(wi, n), sampler.next_1d(), sampler.next_2d())
    mean = float(np.mean(np.array(weight)[0]))
    sigma = math.sqrt(fraction * (1.0 - fraction) / n)
    assert abs(mean - fraction) <= SAMPLE_SIGMAS * sigma + HORIZON_QUADRATURE_TOL, (mean, fraction, sigma)


@pytest.mark.parametrize("gloss,theta_i", [(0.0, 0.0), (0.9, 45.0), (0.75, 75.0)])
def test_sampling_density_chi2(gloss, theta_i, tmp_path, monkeypatch):
    """Pearson χ² test (Mitsuba's own `chi2` module) that sample() draws directions with the
    density pdf(): the histogram of 1e6 samples against the integrated pdf, 1 % level.
    (On failure the module writes chi2_data.py into the working directory: a temp folder.)"""
    if not JIT:
        pytest.skip("mitsuba.chi2 needs a JIT variant (vectorised histogram)")
    monkeypatch.chdir(tmp_path)
    from mitsuba.chi2 import BSDFAdapter, ChiSquareTest, SphericalDomain

    sample_func, pdf_func = BSDFAdapter(
        PLUGIN_NAME, {"type": PLUGIN_NAME, "ks": 1.0, "gloss": gloss}, wi=_local(theta_i, 30.0)
    )
    test = ChiSquareTest(domain=SphericalDomain(), sample_func=sample_func, pdf_func=pdf_func, sample_dim=3)
    assert test.run(0.01), test.messages


def test_bad_gloss_is_an_error_naming_the_parameter():
    """g = 1 belongs to `conductor`, g < 0 is meaningless: the plugin refuses both by name."""
    for bad in (1.0, -0.1):
        with pytest.raises(Exception, match="gloss"):
            _phong(0.5, bad)


# --- the render harness ---------------------------------------------------------------------


def _single_pixel_camera(origin, target):
    """A 9×9 camera whose central pixel centre looks exactly at `target`."""
    return {"origin": origin, "target": target, "up": [0.0, 1.0, 0.0], "fov_y_deg": 2.0, "width": 9, "height": 9}


def _analytic_scene(camera, shapes, env_value=1.0):
    d = {
        "type": "scene",
        "sensor": mr.sensor_dict(camera),
        "emitter": {"type": "constant", "radiance": {"type": "rgb", "value": env_value}},
    }
    d.update(shapes)
    return mi.load_dict(d)


def _pixel_samples(scene, integrator, spp, seed):
    """Mean and standard error of the centre pixel over `spp` samples, estimated from 16
    independent batches (each a full render_centres call with its own seed)."""
    batches = 16
    vals = np.array([mr.render_centres(scene, integrator, spp // batches, seed * 100 + b)[4, 4] for b in range(batches)])
    return vals.mean(axis=0), vals.std(axis=0, ddof=1) / math.sqrt(batches)


# Standard errors come from 16 batches (t-distribution with 15 dof: 5 sigma ≈ p < 2e-4).
FURNACE_SIGMAS = 5.0


def test_furnace_and_no_interreflection_under_a_sphere():
    """A point on a small diffuse square right below a sphere of radius R centred at height h,
    under a constant environment L = 1: the sphere hides a cap of half-angle asin(R/h) around
    the normal, whose cosine-weighted share is (R/h)², so with direct light only
    (max_depth = 2) the point shows kd·(1 − R²/h²) exactly. One bounce more (max_depth = 3)
    adds the light that the sphere's underside (lit from below, the square being small)
    reflects down: the check must see it, or it could not detect interreflection.
    Mitsuba's analytic `sphere` and `rectangle` shapes are used so the answer is exact."""
    kd, R, h = 0.6, 0.5, 1.0
    camera = _single_pixel_camera([2.0, 0.25, 0.0], [0.0, 0.0, 0.0])
    shapes = {
        "plane": {
            "type": "rectangle",
            "to_world": mi.ScalarTransform4f().rotate([1, 0, 0], -90).scale(0.3),
            "bsdf": {"type": "twosided", "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": kd}}},
        },
        "ball": {
            "type": "sphere",
            "center": [0.0, h, 0.0],
            "radius": R,
            "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": 0.9}},
        },
    }
    scene = _analytic_scene(camera, shapes)
    spp = 4096 if JIT else 512
    expected = kd * (1.0 - (R / h) ** 2)
    direct, se = _pixel_samples(scene, mr.direct_integrator(max_depth=2), spp, 1)
    assert np.all(np.abs(direct - expected) <= FURNACE_SIGMAS * se + 1e-6), (direct, expected, se)
    bounce, se3 = _pixel_samples(scene, mr.direct_integrator(max_depth=3), spp, 2)
    assert np.all(bounce - expected > FURNACE_SIGMAS * np.hypot(se, se3)), (bounce, expected)


# The mirror pixel is deterministic (a delta lobe, one camera ray): float32 only.
MIRROR_ABS_TOL = 1e-5


def test_furnace_mirror_and_diffuse_sphere():
    """Under L = 1 with nothing else in the scene, a diffuse sphere shows kd and a mirror
    sphere (conductor, material none, specular_reflectance ks) shows ks, at every pixel the
    pixel-centre rays hit (docs/design.md white furnace)."""
    camera = {"origin": [0.0, 0.0, 4.0], "target": [0.0, 0.0, 0.0], "up": [0, 1, 0], "fov_y_deg": 30.0, "width": 12, "height": 10}
    for material, expected in (
        (((0.0, 0.0, 0.0), (0.3, 0.6, 0.9), 1.0), np.array([0.3, 0.6, 0.9])),
        (((0.2, 0.5, 0.7), (0.0, 0.0, 0.0), 0.0), np.array([0.2, 0.5, 0.7])),
    ):
        shapes = {"ball": {"type": "sphere", "radius": 0.8, "bsdf": mr.bsdf_dict(material)}}
        scene = _analytic_scene(camera, shapes)
        hit, _, _, _ = mr.hit_info(scene)
        assert 20 < hit.sum() < hit.size
        img = mr.render_centres(scene, mr.direct_integrator(), 64, 3)
        vals = img[hit]
        if material[2] >= 1.0:
            assert np.all(np.abs(vals - expected) <= MIRROR_ABS_TOL), vals
        else:
            # The diffuse estimator is not exact per sample: pooled mean over the pixels.
            se = vals.std(axis=0, ddof=1) / math.sqrt(len(vals))
            assert np.all(np.abs(vals.mean(axis=0) - expected) <= FURNACE_SIGMAS * se + 1e-6)


# Angular agreement of Mitsuba's and docs/design.md's primary rays: float32 rounding of unit
# vectors (≤ ~2e-7 per component): 1e-6 as a chord length (radians).
CAMERA_CHORD_TOL = 1e-6


def test_camera_rays_follow_design():
    """`perspective` with fov_axis = y and look_at gives, through each pixel centre, exactly
    docs/design.md's ray (image rows from the top, camera +X to the right)."""
    import scenes

    scene = mr.load_scene({}, {}, scenes.CAMERA, constant=[1.0, 1.0, 1.0])
    _, d = mr.sensor_rays(scene)
    ref = mr.design_camera_rays(scenes.CAMERA)
    assert np.linalg.norm(d - ref, axis=-1).max() <= CAMERA_CHORD_TOL


def test_envmap_texel_centres_are_what_scenes_py_assumes(tmp_path):
    """scenes.py writes the Mitsuba environment with columns at u = (i + ½)/W and rows at
    v = j/(H − 1) (Mitsuba 3.9's `envmap`): one lit texel must read back in full exactly
    there, and half a texel off in u must read half of it (bilinear)."""
    import scenes

    w, h, i, j = 16, 9, 5, 3
    img = np.zeros((h, w, 3), np.float32)
    img[j, i] = 1.0
    path = tmp_path / "one.exr"
    scenes.write_exr(path, img)
    scene = mi.load_dict({"type": "scene", "env": {"type": "envmap", "filename": str(path)}})

    def at(u, v):
        phi, theta = 2.0 * math.pi * u, math.pi * v
        d = np.array([[math.sin(phi) * math.sin(theta), math.cos(theta), -math.cos(phi) * math.sin(theta)]])
        return mr.env_eval(scene, d)[0, 0]

    assert abs(at((i + 0.5) / w, j / (h - 1)) - 1.0) <= MIRROR_ABS_TOL
    assert abs(at(i / w, j / (h - 1)) - 0.5) <= MIRROR_ABS_TOL
