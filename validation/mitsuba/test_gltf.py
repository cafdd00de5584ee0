"""Tests of the glTF plugin (gltf_brdf.py) against pemlight's own numbers (gltf_data.json,
written and kept current by crates/reference/tests/mitsuba_gltf_data.rs) and known answers, so
that the validation's glTF side is checked before it judges pemlight.

Run: `validation/mitsuba/.venv/bin/python -m pytest validation/mitsuba` (conftest.py picks the
variant and registers the plugin). Every tolerance is named next to its test with its reason.
"""

import math

import drjit as dr
import mitsuba as mi
import numpy as np
import pytest

import gltf_brdf as g

JIT = not mi.variant().startswith("scalar")
DATA = g.load_data()
TABLE = np.asarray(DATA["sheen_albedo"], dtype=np.float64)
SIZE = int(DATA["table_size"])
LOBES = ("diffuse", "specular", "sheen")


def _params(case):
    return {k: case[k] for k in g.PARAMETERS}


def _plugin(params):
    d = {"type": g.PLUGIN_NAME}
    for k, v in params.items():
        d[k] = [float(x) for x in v] if isinstance(v, (list, tuple)) else float(v)
    return mi.load_dict(d)


def _local(theta_deg, phi_deg=0.0):
    t, p = math.radians(theta_deg), math.radians(phi_deg)
    return [math.sin(t) * math.cos(p), math.sin(t) * math.sin(p), math.cos(t)]


def _eval_many(bsdf, wi, wo, what="eval"):
    """The plugin's eval or pdf at local directions `wo` (M, 3) for one `wi`: (M, 3) or (M,)."""
    ctx = mi.BSDFContext()
    wi = [float(x) for x in wi]
    if JIT:
        si = dr.zeros(mi.SurfaceInteraction3f, len(wo))
        si.wi = mi.Vector3f(*wi)
        w = mi.Vector3f(wo[:, 0], wo[:, 1], wo[:, 2])
        if what == "eval":
            return np.array(bsdf.eval(ctx, si, w)).T
        return np.array(bsdf.pdf(ctx, si, w))
    si = mi.SurfaceInteraction3f()
    si.wi = mi.Vector3f(*wi)
    rows = []
    for d in wo:
        w = mi.Vector3f(*[float(x) for x in d])
        rows.append(np.array(bsdf.eval(ctx, si, w)) if what == "eval" else float(bsdf.pdf(ctx, si, w)))
    return np.array(rows)


def _hemisphere_grid(n_mu, n_phi):
    """Midpoint grid over the upper hemisphere in (μ = cos θ, φ): directions (M, 3) and the
    solid angle of each cell."""
    mu = (np.arange(n_mu) + 0.5) / n_mu
    phi = 2.0 * math.pi * (np.arange(n_phi) + 0.5) / n_phi
    mu, phi = np.meshgrid(mu, phi, indexing="ij")
    st = np.sqrt(1.0 - mu * mu)
    d = np.stack([st * np.cos(phi), st * np.sin(phi), mu], axis=-1).reshape(-1, 3)
    return d, np.full(d.shape[0], (1.0 / n_mu) * (2.0 * math.pi / n_phi))


# pemlight evaluates the BRDF in f64 but takes F0, the diffuse colour, max₃ of the sheen colour
# and the sheen table's interpolation in f32; the numpy model does all of it in f64. Measured
# difference 5e-7 relative; 1e-5 leaves a margin and is far below any wrong term (a missing
# Fresnel factor, a visibility without its correlation: ≥ 1e-2).
NUMPY_REL_TOL = 1e-5
# The plugin runs in float32: measured 8.5e-7 relative against pemlight (the GGX distribution
# is written with sin² θ_h so that narrow lobes keep their precision at the peak); 1e-5.
PLUGIN_REL_TOL = 1e-5
# Where a lobe is (nearly) zero, relative errors mean nothing: absolute allowance (sr⁻¹).
BRDF_ABS_TOL = 1e-9


def test_numpy_model_is_pemlights():
    """brdf_np gives pemlight's three lobes at every material and direction pair of
    gltf_data.json (dielectrics, metals, sheens of roughness 0.05 to 0.8, views and lights from
    normal to grazing)."""
    assert len(DATA["brdf"]) >= 50
    for case in DATA["brdf"]:
        n = np.array([0.0, 0.0, 1.0])
        got = g.brdf_np_dirs(_params(case), n, np.array(case["v"]), np.array(case["l"]), TABLE, SIZE)
        for name, lobe in zip(LOBES, got):
            want = np.array(case[name])
            assert np.allclose(lobe, want, rtol=NUMPY_REL_TOL, atol=BRDF_ABS_TOL), (name, case, lobe)


def test_plugin_eval_is_pemlights():
    """The plugin's eval is pemlight's BRDF (the sum of its lobes) times n·l, at every case of
    gltf_data.json the plugin accepts (roughness > 0)."""
    checked = 0
    for case in DATA["brdf"]:
        params = _params(case)
        if params["roughness"] <= 0.0:
            continue
        want = sum(np.array(case[k]) for k in LOBES) * case["l"][2]
        got = _eval_many(_plugin(params), case["v"], np.array([case["l"]]))[0]
        assert np.allclose(got, want, rtol=PLUGIN_REL_TOL, atol=BRDF_ABS_TOL), (case, got, want)
        checked += 1
    assert checked >= 50


# The table is stored in f32 (6e-8 relative) and both sides evaluate exp, pow and the fit in
# f64 with their own libm (a few ulps): 1e-6 relative. Entries below float32's normal range
# (1e-38, the smoothest sheens seen from the normal) keep only absolute precision.
TABLE_REL_TOL = 1e-6
TABLE_ABS_TOL = 1e-37


def test_sheen_table_recomputed_here_agrees():
    """The sheen albedo table the plugin reads from gltf_data.json is the one this module
    computes by pemlight's rule (4096 Hammersley points per node, uniform over the hemisphere):
    the same numbers in both renderers."""
    ours = g.sheen_albedo_table(SIZE)
    assert TABLE.shape == ours.shape == (SIZE * SIZE,)
    bad = ~np.isclose(ours, TABLE, rtol=TABLE_REL_TOL, atol=TABLE_ABS_TOL)
    assert not bad.any(), [(int(k), ours[k], TABLE[k]) for k in np.nonzero(bad)[0][:5]]
    # And it is the sheen's albedo: E(0.5) at r_s = 1 by a quadrature independent of it.
    d, w = _hemisphere_grid(2000, 256)
    v = np.array([math.sqrt(0.75), 0.0, 0.5])
    p = {"base_color": (0.0,) * 3, "metallic": 0.0, "roughness": 1.0, "sheen_color": (1.0,) * 3, "sheen_roughness": 1.0}
    sheen = g.brdf_np_dirs(p, np.array([0.0, 0.0, 1.0]), v, d, TABLE, SIZE)[2][:, 0]
    e = float((sheen * d[:, 2] * w).sum())
    assert abs(e - g.table_lookup(TABLE, SIZE, 0.5, 1.0)) < 2e-3, e  # table interpolation + grid


MATERIALS = {
    "dielectric": {"base_color": (0.8, 0.35, 0.25), "metallic": 0.0, "roughness": 0.5, "sheen_color": (0.0,) * 3, "sheen_roughness": 0.0},
    "metal": {"base_color": (0.6, 0.75, 0.95), "metallic": 1.0, "roughness": 0.25, "sheen_color": (0.0,) * 3, "sheen_roughness": 0.0},
    "sheen": {"base_color": (0.5, 0.2, 0.15), "metallic": 0.0, "roughness": 0.6, "sheen_color": (1.0, 0.7, 0.5), "sheen_roughness": 0.3},
}


@pytest.mark.parametrize("name,theta_i", [("dielectric", 0.0), ("dielectric", 60.0), ("metal", 30.0), ("metal", 80.0), ("sheen", 45.0)])
def test_sampling_density_chi2(name, theta_i, tmp_path, monkeypatch):
    """Pearson χ² test (Mitsuba's own `chi2` module) that sample() draws directions with the
    density pdf(): the histogram of 1e6 samples against the integrated pdf, 1 % level. The
    pdf is integrated over each of the 101 × 202 cells on a 16 × 16 grid (the module's default
    4 × 4 misses a fifth of the metal's narrow peak, α = 0.06, and would fail a right sampler)."""
    if not JIT:
        pytest.skip("mitsuba.chi2 needs a JIT variant (vectorised histogram)")
    monkeypatch.chdir(tmp_path)
    from mitsuba.chi2 import BSDFAdapter, ChiSquareTest, SphericalDomain

    params = MATERIALS[name]
    extra = {"type": g.PLUGIN_NAME}
    extra.update({k: list(v) if isinstance(v, tuple) else v for k, v in params.items()})
    sample_func, pdf_func = BSDFAdapter(g.PLUGIN_NAME, extra, wi=_local(theta_i, 30.0))
    test = ChiSquareTest(domain=SphericalDomain(), sample_func=sample_func, pdf_func=pdf_func, sample_dim=3, ires=16)
    assert test.run(0.01), test.messages


# The mean of N sample weights estimates ∫ eval dω with a standard error measured from the
# weights themselves; 5 σ keeps a false failure below 1e-6. The quadrature of eval (4000 × 512
# midpoint cells, lobes of α ≥ 0.06 spanning tens of cells) is good to ~1e-4 relative, allowed
# on top.
SAMPLE_SIGMAS = 5.0
ALBEDO_QUADRATURE_REL = 5e-4


@pytest.mark.parametrize("name,theta_i", [("dielectric", 40.0), ("metal", 70.0), ("sheen", 20.0), ("sheen", 80.0)])
def test_sample_weights_estimate_the_albedo(name, theta_i):
    """sample()'s weights are eval/pdf: their mean is the directional albedo ∫ eval dω, computed
    here by quadrature of eval; the pdf integrates to one over the hemisphere (less what the
    visible-normal reflections send below it)."""
    if not JIT:
        pytest.skip("scalar variant: the 1e6-sample estimate is run in the JIT variant only")
    bsdf = _plugin(MATERIALS[name])
    wi = _local(theta_i, 0.0)
    d, w = _hemisphere_grid(4000, 512)
    albedo = (_eval_many(bsdf, wi, d) * w[:, None]).sum(axis=0)
    pdf_mass = float((_eval_many(bsdf, wi, d, "pdf") * w).sum())
    assert 0.5 < pdf_mass <= 1.0 + 1e-3, pdf_mass
    n = 1_000_000
    sampler = mi.load_dict({"type": "independent"})
    sampler.seed(5, n)
    si = dr.zeros(mi.SurfaceInteraction3f, n)
    si.wi = mi.Vector3f(*wi)
    _, weight = bsdf.sample(mi.BSDFContext(), si, sampler.next_1d(), sampler.next_2d())
    weight = np.array(weight).T
    mean = weight.mean(axis=0)
    sigma = weight.std(axis=0, ddof=1) / math.sqrt(n)
    assert np.all(np.abs(mean - albedo) <= SAMPLE_SIGMAS * sigma + ALBEDO_QUADRATURE_REL * albedo), (mean, albedo, sigma)


def test_bad_parameters_are_errors_naming_them():
    """Out-of-range factors and roughness 0 (the mirror is Mitsuba's conductor) are refused by
    name."""
    base = dict(MATERIALS["dielectric"])
    for name, value in (("metallic", 1.5), ("roughness", 0.0), ("sheen_roughness", -0.1), ("base_color", (0.5, 2.0, 0.5))):
        bad = dict(base)
        bad[name] = value
        with pytest.raises(Exception, match=name):
            _plugin(bad)


def test_twosided_back_side_equals_front_side():
    """Seen from the back, `twosided` evaluates the plugin in the mirrored frame."""
    d = {"type": g.PLUGIN_NAME}
    d.update({k: list(v) if isinstance(v, tuple) else v for k, v in MATERIALS["sheen"].items()})
    bsdf = mi.load_dict({"type": "twosided", "bsdf": d})
    wi, wo = _local(35.0, 20.0), np.array([_local(25.0, 190.0)])
    front = _eval_many(bsdf, wi, wo)[0]
    back = _eval_many(bsdf, [wi[0], wi[1], -wi[2]], wo * np.array([1.0, 1.0, -1.0]))[0]
    assert front[0] > 0.0
    assert np.allclose(front, back, rtol=PLUGIN_REL_TOL)
