"""pemlight's glTF model as a Mitsuba 3 BSDF plugin, and the same model in numpy.

docs/design.md "The glTF model" (pemlight_core::model::pbr): the glTF 2.0 metallic-roughness
BRDF with KHR_materials_sheen,

    f = f_sheen + s(v, l) · (f_diffuse + f_specular)
    f_diffuse  = (1 − m) · (1 − F_d(v·h)) · c / π              F_d = 0.04 + 0.96 (1 − v·h)⁵
    f_specular = (F0 + (1 − F0)(1 − v·h)⁵) · D(h) · V(v, l)     F0 = mix(0.04, c, m)
    f_sheen    = c_s · D_c(h) · V_c(v, l)
    s(v, l)    = clamp(1 − max₃(c_s) · max(E(n·v), E(n·l)), 0, 1)

with D the GGX distribution of α = r², V its height-correlated Smith visibility
½ / (n·l √((n·v)²(1 − α²) + α²) + n·v √((n·l)²(1 − α²) + α²)), D_c the Charlie distribution
(2 + 1/α_s) sin^{1/α_s}(θ_h) / 2π of α_s = max(r_s², 10⁻³), V_c = 1 / ((1 + Λ(n·v) + Λ(n·l))
4 n·v n·l) with the specification's fitted Λ (n·v clamped to 10⁻⁶ there), and E the sheen's
directional albedo. E is a table of pemlight's (pemlight_core::model::tables, 32 × 32 nodes
in (μ, r_s), bilinear): the plugin reads the very numbers from gltf_data.json, which a test of
pemlight's keeps equal to the model (crates/reference/tests/mitsuba_gltf_data.rs), and
test_gltf.py recomputes the table here (`sheen_albedo_table`, the same Hammersley rule) and
checks that the two agree. Mitsuba has none of these lobes (its `principled` BSDF has another
sheen and another diffuse), so the model is written here, twice: in float64 numpy (`brdf_np`,
checked against pemlight's own BRDF values in gltf_data.json) and as the plugin
(`pemlight_gltf`), checked against the same values.

Mitsuba's `BSDF.eval` returns the BSDF times the foreshortening n·l, so `eval` returns
`f · n·l`. Sampling: with probability p_c the cosine-weighted hemisphere (for the diffuse and
sheen lobes), otherwise Mitsuba's own GGX visible-normal sampler reflected about the sampled
normal (density D_v(m)/(4 wo·m)); `pdf` is the mixture, so `sample`'s weight is `eval / pdf`
(test_gltf.py: χ² and the weights' mean against a quadrature of eval). p_c = ½ when the material
has a diffuse or sheen lobe, else 0.

The plugin is one-sided (FrontSide), like Mitsuba's `diffuse` and `conductor`; the scenes wrap
it in `twosided`. Roughness 0 (the mirror) is refused: the validation's mirror case is Mitsuba's
`conductor`.

Call `register()` after `mitsuba.set_variant(...)`.
"""

import json
import math
import os

import numpy as np

PLUGIN_NAME = "pemlight_gltf"
HERE = os.path.dirname(os.path.abspath(__file__))
DATA_FILE = os.path.join(HERE, "gltf_data.json")

DIELECTRIC_F0 = 0.04
# pemlight_core::model::sheen::MIN_ALPHA.
SHEEN_MIN_ALPHA = 1e-3
# The fit of the sheen's Λ (KHR_materials_sheen), (α = 0, α = 1) pairs mixed by (1 − α)².
SHEEN_FIT = ((21.5473, 25.3245), (3.82987, 3.32435), (0.19823, 0.16801), (-1.97760, -1.27393), (-4.32054, -4.85967))
# The least n·v of the sheen's visibility (pemlight_core::model::sheen::visibility).
SHEEN_MIN_NV = 1e-6
# Samples per node of pemlight's sheen table (pemlight_core::model::tables).
SHEEN_TABLE_SAMPLES = 4096

PARAMETERS = ("base_color", "metallic", "roughness", "sheen_color", "sheen_roughness")


def load_data(path=DATA_FILE):
    """gltf_data.json: {'table_size', 'sheen_albedo' (S² floats, entry j·S + i for roughness node
    j and cosine node i), 'brdf' (pemlight's BRDF values)}."""
    with open(path) as f:
        return json.load(f)


def check_material(params):
    """The material's parameters as floats, or ValueError naming the parameter out of range:
    colours of three values in [0, 1], scalars in [0, 1], roughness above 0."""
    out = {}
    for name in PARAMETERS:
        value = params.get(name, (0.0, 0.0, 0.0) if name == "sheen_color" else 0.0)
        if name.endswith("color"):
            if isinstance(value, (int, float)):
                value = (float(value),) * 3
            value = tuple(float(c) for c in value)
            ok = len(value) == 3 and all(0.0 <= c <= 1.0 for c in value)
        else:
            value = float(value)
            ok = 0.0 <= value <= 1.0
        if not ok:
            raise ValueError(f"{PLUGIN_NAME}: parameter '{name}' must be in [0, 1], got {value!r}")
        out[name] = value
    if out["roughness"] <= 0.0:
        raise ValueError(
            f"{PLUGIN_NAME}: parameter 'roughness' must be above 0 (the mirror is Mitsuba's conductor), "
            f"got {out['roughness']!r}"
        )
    return out


# --- the model in float64 numpy --------------------------------------------------------------


def ggx_distribution(alpha, nh):
    a2 = alpha * alpha
    d = nh * nh * (a2 - 1.0) + 1.0
    return np.where(nh > 0.0, a2 / (math.pi * d * d), 0.0)


def ggx_visibility(alpha, nv, nl):
    a2 = alpha * alpha
    den = nl * np.sqrt(nv * nv * (1.0 - a2) + a2) + nv * np.sqrt(nl * nl * (1.0 - a2) + a2)
    with np.errstate(divide="ignore"):
        return np.where((nv >= 0.0) & (nl > 0.0) & (den > 0.0), 0.5 / np.where(den > 0.0, den, 1.0), 0.0)


def sheen_alpha(sheen_roughness):
    r = min(max(float(np.float32(sheen_roughness)), 0.0), 1.0)
    return max(r * r, SHEEN_MIN_ALPHA)


def charlie_distribution(alpha, nh):
    inv = 1.0 / alpha
    sin2 = np.maximum(1.0 - nh * nh, 0.0)
    return (2.0 + inv) * sin2 ** (0.5 * inv) / (2.0 * math.pi)


def _sheen_fit(x, alpha):
    t = (1.0 - alpha) ** 2
    a, b, c, d, e = (lo + (hi - lo) * t for lo, hi in SHEEN_FIT)
    return a / (1.0 + b * x**c) + d * x + e


def sheen_lambda(alpha, cos):
    c = np.abs(cos)
    return np.where(c < 0.5, np.exp(_sheen_fit(c, alpha)), np.exp(2.0 * _sheen_fit(0.5, alpha) - _sheen_fit(1.0 - c, alpha)))


def sheen_visibility(alpha, nv, nl):
    nv_c = np.maximum(nv, SHEEN_MIN_NV)
    nl_c = np.where(nl > 0.0, nl, 1.0)
    v = 1.0 / ((1.0 + sheen_lambda(alpha, nv_c) + sheen_lambda(alpha, nl_c)) * 4.0 * nv_c * nl_c)
    return np.where((nv >= 0.0) & (nl > 0.0), v, 0.0)


def hammersley(k, n):
    """The k-th of n Hammersley points, ((k + ½)/n, base-2 radical inverse of k over 32 bits)
    (pemlight_core::model::tables::hammersley)."""
    k = np.asarray(k, dtype=np.uint64)
    bits = np.zeros_like(k)
    for b in range(32):
        bits |= ((k >> np.uint64(b)) & np.uint64(1)) << np.uint64(31 - b)
    return (k.astype(np.float64) + 0.5) / n, bits.astype(np.float64) / 4294967296.0


def sheen_albedo(mu, alpha, samples=SHEEN_TABLE_SAMPLES):
    """E(μ) of the sheen of α: ∫ D_c V_c (n·l) dl by uniform hemisphere samples on the
    Hammersley set, as pemlight_core::model::tables::sheen_albedo computes it."""
    v = np.array([math.sqrt(max(1.0 - mu * mu, 0.0)), 0.0, mu])
    u1, u2 = hammersley(np.arange(samples), samples)
    z = u1
    s = np.sqrt(np.maximum(1.0 - z * z, 0.0))
    l = np.stack([s * np.cos(2.0 * math.pi * u2), s * np.sin(2.0 * math.pi * u2), z], axis=-1)
    h = v + l
    h /= np.linalg.norm(h, axis=-1, keepdims=True)
    f = charlie_distribution(alpha, h[:, 2]) * sheen_visibility(alpha, mu, l[:, 2])
    return float(np.sum(f * l[:, 2]) * 2.0 * math.pi / samples)


def sheen_albedo_table(size):
    """pemlight's sheen table recomputed: node (i, j) at μ = max(i/(S−1), 10⁻⁴) and sheen
    roughness j/(S−1) (rounded to float32 as pemlight passes it), entry j·S + i."""
    out = np.empty(size * size)
    for j in range(size):
        alpha = sheen_alpha(j / (size - 1))
        for i in range(size):
            out[j * size + i] = sheen_albedo(max(i / (size - 1), 1e-4), alpha)
    return out


def table_lookup(table, size, mu, r):
    """pemlight_core::model::tables::lookup: bilinear between the nodes k/(S−1), arguments
    clamped to [0, 1]."""
    table = np.asarray(table, dtype=np.float64)

    def cell(x):
        x = np.clip(np.nan_to_num(np.asarray(x, dtype=np.float64), nan=0.0), 0.0, 1.0) * (size - 1)
        k = np.minimum(np.floor(x), size - 2).astype(np.int64)
        return k, x - k

    i, ti = cell(mu)
    j, tj = cell(r)

    def row(jj):
        return table[jj * size + i] * (1.0 - ti) + table[jj * size + i + 1] * ti

    return row(j) * (1.0 - tj) + row(j + 1) * tj


def brdf_np(params, nv, nl, vh, nh, table, size):
    """The three lobes (diffuse, specular, sheen), each (..., 3), per steradian (no cosine), at
    the cosines n·v, n·l, v·h, n·h (arrays of one shape); zero where n·l ≤ 0."""
    c = np.asarray(params["base_color"], dtype=np.float64)
    m = float(params["metallic"])
    cs = np.asarray(params["sheen_color"], dtype=np.float64)
    nv = np.clip(np.asarray(nv, dtype=np.float64), 0.0, 1.0)
    nl = np.asarray(nl, dtype=np.float64)
    vh = np.clip(np.asarray(vh, dtype=np.float64), 0.0, 1.0)
    nh = np.asarray(nh, dtype=np.float64)
    up = (nl > 0.0)[..., None]
    x = (1.0 - vh) ** 5
    fd = DIELECTRIC_F0 + (1.0 - DIELECTRIC_F0) * x
    cmax = max(float(cs.max()), 0.0)
    if cmax > 0.0:
        rs = params["sheen_roughness"]
        e = np.maximum(table_lookup(table, size, nv, rs), table_lookup(table, size, nl, rs))
        s = np.clip(1.0 - cmax * e, 0.0, 1.0)
    else:
        s = np.ones_like(nl)
    diffuse = (c * (1.0 - m)) * ((1.0 - fd) * s / math.pi)[..., None]
    alpha = min(max(float(np.float32(params["roughness"])), 0.0), 1.0) ** 2
    f0 = DIELECTRIC_F0 + (c - DIELECTRIC_F0) * m
    fresnel = f0 + (1.0 - f0) * x[..., None]
    specular = fresnel * (ggx_distribution(alpha, nh) * ggx_visibility(alpha, nv, nl) * s)[..., None]
    if cmax > 0.0:
        a = sheen_alpha(params["sheen_roughness"])
        sheen = cs * (charlie_distribution(a, nh) * sheen_visibility(a, nv, nl))[..., None]
    else:
        sheen = np.zeros_like(diffuse)
    zero = np.zeros_like(diffuse)
    return np.where(up, diffuse, zero), np.where(up, specular, zero), np.where(up, sheen, zero)


def brdf_np_dirs(params, n, v, l, table, size):
    """brdf_np at unit directions (..., 3): normal n, view v, light l."""
    h = v + l
    h = h / np.maximum(np.linalg.norm(h, axis=-1, keepdims=True), 1e-300)
    dot = lambda a, b: np.sum(a * b, axis=-1)  # noqa: E731
    return brdf_np(params, dot(n, v), dot(n, l), dot(v, h), dot(n, h), table, size)


# --- the plugin --------------------------------------------------------------------------------


def register(data=None):
    """Defines the plugin class for the active Mitsuba variant and registers it as
    `pemlight_gltf` (parameters: `base_color`, `sheen_color` = a float or an RGB triple,
    `metallic`, `roughness` (> 0), `sheen_roughness` = floats in [0, 1]). Returns the class."""
    import drjit as dr
    import mitsuba as mi

    data = data or load_data()
    size = int(data["table_size"])
    table_values = [float(x) for x in data["sheen_albedo"]]
    jit = not mi.variant().startswith("scalar")
    np_table = np.array(table_values)

    def lookup(table, mu, r):
        """tables::lookup in the variant's float type."""
        if not jit:
            return mi.Float(float(table_lookup(np_table, size, float(mu), r)))

        def cell(x):
            x = dr.clip(x, 0.0, 1.0) * (size - 1)
            k = dr.minimum(dr.floor(x), size - 2)
            return mi.UInt32(k), x - k

        i, ti = cell(mu)
        j, tj = cell(mi.Float(r))

        def row(jj):
            a = dr.gather(mi.Float, table, jj * size + i)
            b = dr.gather(mi.Float, table, jj * size + i + 1)
            return dr.lerp(a, b, ti)

        return dr.lerp(row(j), row(j + 1), tj)

    class PemlightGltf(mi.BSDF):
        """The glTF metallic-roughness BRDF with sheen (module docs)."""

        def __init__(self, props):
            mi.BSDF.__init__(self, props)
            p = check_material({k: props[k] for k in PARAMETERS if k in props})
            self.params = p
            self.c = mi.Color3f(*p["base_color"])
            self.m = p["metallic"]
            self.alpha = float(np.float32(p["roughness"])) ** 2
            self.cs = mi.Color3f(*p["sheen_color"])
            self.cs_max = max(p["sheen_color"])
            self.rs = p["sheen_roughness"]
            self.alpha_s = sheen_alpha(self.rs)
            self.f0 = mi.Color3f(*(DIELECTRIC_F0 + (ci - DIELECTRIC_F0) * self.m for ci in p["base_color"]))
            self.table = mi.Float(table_values) if jit else None
            has_cosine_lobe = (1.0 - self.m) * max(p["base_color"]) > 0.0 or self.cs_max > 0.0
            self.p_cos = 0.5 if has_cosine_lobe else 0.0
            self.distr = mi.MicrofacetDistribution(mi.MicrofacetType.GGX, self.alpha, True)
            flags = mi.BSDFFlags.GlossyReflection | mi.BSDFFlags.DiffuseReflection | mi.BSDFFlags.FrontSide
            self.m_components = [flags]
            self.m_flags = flags

        def _ggx_d(self, nh, sin2):
            # (n·h)²(α² − 1) + 1 written as (n·h)² α² + sin² θ_h, which keeps float32's precision
            # at the peak of a narrow lobe (where 1 − (n·h)² cancels).
            a2 = self.alpha * self.alpha
            d = nh * nh * a2 + sin2
            return dr.select(nh > 0.0, a2 / (dr.pi * d * d), 0.0)

        def _ggx_v(self, nv, nl):
            a2 = self.alpha * self.alpha
            den = nl * dr.sqrt(nv * nv * (1.0 - a2) + a2) + nv * dr.sqrt(nl * nl * (1.0 - a2) + a2)
            return dr.select(den > 0.0, 0.5 / den, 0.0)

        def _fit(self, x):
            t = (1.0 - self.alpha_s) ** 2
            a, b, c, d, e = (lo + (hi - lo) * t for lo, hi in SHEEN_FIT)
            return a / (1.0 + b * dr.power(x, c)) + d * x + e

        def _lambda(self, cos):
            c = dr.abs(cos)
            return dr.select(c < 0.5, dr.exp(self._fit(c)), dr.exp(2.0 * self._fit(0.5) - self._fit(1.0 - c)))

        def _value(self, si, wo):
            """f · n·l (module docs) and the mask where it is defined."""
            nv = dr.clip(mi.Frame3f.cos_theta(si.wi), 0.0, 1.0)
            nl = mi.Frame3f.cos_theta(wo)
            valid = (mi.Frame3f.cos_theta(si.wi) > 0.0) & (nl > 0.0)
            h = dr.normalize(si.wi + wo)
            vh = dr.clip(dr.dot(si.wi, h), 0.0, 1.0)
            nh = mi.Frame3f.cos_theta(h)
            sin2 = h.x * h.x + h.y * h.y
            x = dr.power(1.0 - vh, 5.0)
            fd = DIELECTRIC_F0 + (1.0 - DIELECTRIC_F0) * x
            if self.cs_max > 0.0:
                e = dr.maximum(lookup(self.table, nv, self.rs), lookup(self.table, nl, self.rs))
                s = dr.clip(1.0 - self.cs_max * e, 0.0, 1.0)
            else:
                s = mi.Float(1.0)
            value = self.c * ((1.0 - self.m) * (1.0 - fd) * s * dr.inv_pi)
            value += (self.f0 + (1.0 - self.f0) * x) * (self._ggx_d(nh, sin2) * self._ggx_v(nv, nl) * s)
            if self.cs_max > 0.0:
                inv = 1.0 / self.alpha_s
                d_c = (2.0 + inv) * dr.power(sin2, 0.5 * inv) * dr.inv_two_pi
                nv_c = dr.maximum(nv, SHEEN_MIN_NV)
                v_c = 1.0 / ((1.0 + self._lambda(nv_c) + self._lambda(nl)) * 4.0 * nv_c * nl)
                value += self.cs * (d_c * v_c)
            return value * nl, valid

        def _pdf(self, si, wo):
            nl = mi.Frame3f.cos_theta(wo)
            p = self.p_cos * dr.maximum(nl, 0.0) * dr.inv_pi
            if self.p_cos < 1.0:
                m = dr.normalize(si.wi + wo)
                wom = dr.dot(wo, m)
                pm = self.distr.pdf(si.wi, m)
                p += (1.0 - self.p_cos) * dr.select(wom > 0.0, pm / (4.0 * wom), 0.0)
            return p

        def sample(self, ctx, si, sample1, sample2, active=True):
            enabled = ctx.is_enabled(mi.BSDFFlags.GlossyReflection, 0)
            cos_i = mi.Frame3f.cos_theta(si.wi)
            wo_cos = mi.warp.square_to_cosine_hemisphere(sample2)
            m, _ = self.distr.sample(si.wi, sample2)
            wo_ggx = mi.reflect(si.wi, m)
            wo = dr.select(sample1 < self.p_cos, wo_cos, wo_ggx)
            value, valid = self._value(si, wo)
            pdf = self._pdf(si, wo)
            ok = active & enabled & (cos_i > 0.0) & valid & (pdf > 0.0)
            bs = dr.zeros(mi.BSDFSample3f)
            bs.wo = wo
            bs.pdf = dr.select(ok, pdf, 0.0)
            bs.eta = 1.0
            bs.sampled_type = mi.UInt32(+mi.BSDFFlags.GlossyReflection)
            bs.sampled_component = mi.UInt32(0)
            return bs, dr.select(ok, value / pdf, 0.0)

        def eval(self, ctx, si, wo, active=True):
            enabled = ctx.is_enabled(mi.BSDFFlags.GlossyReflection, 0)
            value, valid = self._value(si, wo)
            return dr.select(active & enabled & valid, value, 0.0)

        def pdf(self, ctx, si, wo, active=True):
            enabled = ctx.is_enabled(mi.BSDFFlags.GlossyReflection, 0)
            ok = active & enabled & (mi.Frame3f.cos_theta(si.wi) > 0.0) & (mi.Frame3f.cos_theta(wo) > 0.0)
            return dr.select(ok, self._pdf(si, wo), 0.0)

        def eval_pdf(self, ctx, si, wo, active=True):
            return self.eval(ctx, si, wo, active), self.pdf(ctx, si, wo, active)

        def to_string(self):
            return f"PemlightGltf[{self.params}]"

    mi.register_bsdf(PLUGIN_NAME, lambda props: PemlightGltf(props))
    return PemlightGltf
