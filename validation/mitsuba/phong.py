"""The glossy lobe of pemlight's shading model as a Mitsuba 3 BSDF plugin.

docs/design.md "The shading model": the glossy term of

    L_o = kd · ∫ L V (n·ω)/π dω  +  ks · ∫_{n·ω>0} L V K_s(r, ω) dω,
    K_s(r, ω) = (s+1)/(2π) · max(0, r·ω)^s,   s = 1/(1 − g),

with r = reflect(−v, n) and NO extra cosine factor (the paper's Eq. 4 has none).
Mitsuba has no such lobe (its glossy BSDFs are microfacet models), so it is written here.

Mitsuba's `BSDF.eval` returns the BSDF times the foreshortening |cos θ_o|; the integrand of
the model is `L · V · ks · K_s`, so `eval` returns `ks · K_s(r, ω_o)` itself, and the
estimator `eval / pdf` of a sample drawn from `pdf = K_s` is exactly `ks` (or 0 where the
sampled direction falls below the horizon, which is how the model clips the lobe).

Sampling is exact for the lobe about r: `cos α = u₁^{1/(s+1)}`, `φ = 2π u₂` (the inverse CDF of
`(s+1)/(2π) cos^s α` over the hemisphere about r), so the density is `K_s(r, ω)`, which
integrates to 1 over the half-space r·ω > 0.

The plugin is one-sided (FrontSide) like Mitsuba's `diffuse` and `conductor`; scenes wrap it
in `twosided`, which flips the shading frame towards the viewer as docs/design.md's two-sided
shading does.

Call `register()` after `mitsuba.set_variant(...)`: the class derives from the variant's
`mi.BSDF`, so it is defined inside the function.
"""

PLUGIN_NAME = "pemlight_phong"


def phong_exponent(gloss):
    """Phong exponent `s = 1/(1 − g)` of docs/design.md for glossiness `g ∈ [0, 1)`.

    Raises ValueError naming the parameter for `g` outside [0, 1) (g = 1 is the mirror,
    which the scenes give to Mitsuba's `conductor`, not to this plugin).
    """
    g = float(gloss)
    if not 0.0 <= g < 1.0:  # also false for NaN
        raise ValueError(f"{PLUGIN_NAME}: parameter 'gloss' must be in [0, 1), got {gloss!r}")
    return 1.0 / (1.0 - g)


def register():
    """Defines the plugin class for the active Mitsuba variant and registers it as
    `pemlight_phong` (parameters: `ks` = a float or an RGB triple, `gloss` = g ∈ [0, 1)).
    Returns the class (tests instantiate it through `mi.load_dict`)."""
    import drjit as dr
    import mitsuba as mi

    class PemlightPhong(mi.BSDF):
        """`ks · K_s(r, ω)` with `K_s = (s+1)/(2π) max(0, r·ω)^s` (module docs)."""

        def __init__(self, props):
            mi.BSDF.__init__(self, props)
            ks = props["ks"] if "ks" in props else 1.0
            if isinstance(ks, (int, float)):
                ks = (float(ks),) * 3
            ks = tuple(float(c) for c in ks)
            if len(ks) != 3 or any(not (0.0 <= c <= 1.0) for c in ks):
                raise ValueError(f"{PLUGIN_NAME}: parameter 'ks' must be 1 or 3 values in [0, 1], got {ks!r}")
            self.ks_tuple = ks
            self.ks = mi.Color3f(*ks)
            self.gloss = float(props["gloss"]) if "gloss" in props else 0.0
            self.s = phong_exponent(self.gloss)
            flags = mi.BSDFFlags.GlossyReflection | mi.BSDFFlags.FrontSide
            self.m_components = [flags]
            self.m_flags = flags

        def _lobe(self, si, wo):
            """(K_s(r, wo), valid mask) in the local shading frame."""
            cos_i = mi.Frame3f.cos_theta(si.wi)
            cos_o = mi.Frame3f.cos_theta(wo)
            r = mi.reflect(si.wi)
            cos_alpha = dr.maximum(dr.dot(r, wo), 0.0)
            k = (self.s + 1.0) * dr.inv_two_pi * dr.power(cos_alpha, self.s)
            return k, (cos_i > 0.0) & (cos_o > 0.0)

        def sample(self, ctx, si, sample1, sample2, active=True):
            enabled = ctx.is_enabled(mi.BSDFFlags.GlossyReflection, 0)
            cos_i = mi.Frame3f.cos_theta(si.wi)
            r = mi.reflect(si.wi)
            # Inverse CDF of (s+1)/(2π) cos^s α about r (module docs).
            cos_a = dr.power(sample2.x, 1.0 / (self.s + 1.0))
            sin_a = dr.safe_sqrt(1.0 - cos_a * cos_a)
            sin_p, cos_p = dr.sincos(dr.two_pi * sample2.y)
            wo = mi.Frame3f(r).to_world(mi.Vector3f(cos_p * sin_a, sin_p * sin_a, cos_a))
            valid = active & enabled & (cos_i > 0.0) & (mi.Frame3f.cos_theta(wo) > 0.0)

            bs = dr.zeros(mi.BSDFSample3f)
            bs.wo = wo
            bs.pdf = dr.select(valid, (self.s + 1.0) * dr.inv_two_pi * dr.power(cos_a, self.s), 0.0)
            bs.eta = 1.0
            bs.sampled_type = mi.UInt32(+mi.BSDFFlags.GlossyReflection)
            bs.sampled_component = mi.UInt32(0)
            # eval / pdf = ks · K_s / K_s = ks wherever the sample is above the horizon.
            weight = dr.select(valid, self.ks, 0.0)
            return bs, weight

        def eval(self, ctx, si, wo, active=True):
            enabled = ctx.is_enabled(mi.BSDFFlags.GlossyReflection, 0)
            k, valid = self._lobe(si, wo)
            return dr.select(active & enabled & valid, self.ks * k, 0.0)

        def pdf(self, ctx, si, wo, active=True):
            enabled = ctx.is_enabled(mi.BSDFFlags.GlossyReflection, 0)
            k, valid = self._lobe(si, wo)
            return dr.select(active & enabled & valid, k, 0.0)

        def eval_pdf(self, ctx, si, wo, active=True):
            enabled = ctx.is_enabled(mi.BSDFFlags.GlossyReflection, 0)
            k, valid = self._lobe(si, wo)
            ok = active & enabled & valid
            return dr.select(ok, self.ks * k, 0.0), dr.select(ok, k, 0.0)

        def to_string(self):
            return f"PemlightPhong[ks={self.ks_tuple}, gloss={self.gloss}, s={self.s}]"

    mi.register_bsdf(PLUGIN_NAME, lambda props: PemlightPhong(props))
    return PemlightPhong
