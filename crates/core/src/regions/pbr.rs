//! The regions method for glTF materials (docs/design.md "The glTF model, by region"): the
//! CPU twin of the shader's glTF lighting, region by region.
//!
//! Each lobe's light is the product of what it reflects of a white environment — its
//! directional albedo, exact from [`crate::model::tables`] — and a visibility-weighted mean
//! of the environment's radiance over the lobe, taken region by region so that every
//! region's shadow map darkens exactly its own share:
//!
//! - **Diffuse.** `(1 − m) c · E_d(μ) · Σ VIS_i w_i D_i / Σ w_i D¹_i` with `E_d = 1 − (0.04 +
//!   0.96 T(μ))` the Fresnel-weighted Lambert lobe's albedo, `D_i` the region's exact diffuse
//!   term ([`super::region_terms`]), `D¹_i` the same under unit radiance
//!   ([`super::RegionTerms::unit`]) and `w_i = 1 − F_d(v·h_i)` the Fresnel weight at the
//!   region's light direction `l_i` (with the sheen's albedo scaling there). Under a
//!   constant environment the quotient is the radiance itself, so the white furnace holds
//!   to rounding; with F ≡ 0 it is the exact Lambert term of [`super`].
//! - **Specular, narrow and medium lobes** (the split sum, shared out by the PEMs):
//!   `(F0·A + B) · s_v · U(r, r) · shares`, `U` the environment prefiltered with the GGX lobe
//!   ([`super::ggx::GgxCube`]), the shares those of the Phong method
//!   ([`super::glossy::ShareSums::glossy`]) with PEM weights read at the level of the lobe's
//!   equivalent Phong exponent, and `s_v = 1 − max₃(c_s) E_s(μ)` the sheen's scaling (the
//!   specular lobe leaves about the mirror direction, where `n·l = μ`). `r = 0` reads the
//!   environment itself: the mirror.
//! - **Specular, wide lobes** (`α` from [`WIDE_START`] to [`WIDE_END`] times the regions'
//!   mean angular size `√(4π/N)`, blended in, [`wide_weight`]): a lobe several regions wide
//!   is served better by the regions themselves than by the split sum, whose lobe about r
//!   (n = v = r) is not the lobe of rough GGX at an oblique view:
//!   `Q = π Σ VIS_i F(v·h_i) q_i D_i` with `q_i = D(n·h_i) V(μ, c̄_i)`, the lobe at the
//!   region's light — a quadrature whose nodes are the regions, each region's light `π D_i`
//!   (its irradiance at n) weighted by the BRDF there, as a directional light of the
//!   region's power would be but with the region's own horizon clipping; `c̄_i` is the
//!   region's mean cosine ([`region_cosine`]). It is *not* normalised by the same sum
//!   under unit radiance as the diffuse term is: median cut cuts the dark part of an
//!   environment into a few large regions, where the point-sampled lobe is far from its
//!   mean over the region, and a normaliser taken under unit radiance is dominated by them
//!   (against the reference on the studio environment, rough gold came out up to twice too
//!   bright in places and the sheen 10–20 % too dark); weighted by their real radiance, the
//!   dark regions weigh what their light weighs. The price is the white furnace, which the
//!   quadrature then meets only to its sampling error: small where the lobe is wide
//!   against the regions (N = 256, r ≥ 0.7: within 2 %), large at the band's start at
//!   grazing views (N = 64, r = 0.4: 31 % on average, three times at worst) —
//!   `tests::white_furnace_of_the_quadrature_lobes` states the bound. Tried and measured
//!   worse: exact-furnace variants adding the residual `E − S` (`S` the sum under unit
//!   radiance) lit by the split sum's `U(r)` (a synthetic sky) or by the smaller of `U(r)`
//!   and the quadrature's own mean (the studio eval).
//! - **Sheen**: the same quadrature with the Charlie lobe, `c_s · π Σ VIS_i q_i D_i`,
//!   `q_i = D_c V_c` at `l_i` and `c̄_i`.
//!
//! The occlusion texture multiplies what the shadow maps cannot see, never what they
//! already darken: each lobe is `min(shadowed, ao · unshadowed)`
//! ([`PbrTerms::occluded`]).

use super::glossy::{Share, ShareSums};
use super::RegionTerms;
use crate::cube::Rgb;
use crate::model::pbr::{PbrPoint, DIELECTRIC_F0};
use crate::model::tables::AlbedoTables;
use crate::model::{ggx, sheen};
use glam::Vec3;

/// GGX `α`, in units of the regions' mean angular size `√(4π/N)` (radians), where the
/// wide-lobe quadrature starts to blend in ([`wide_weight`]).
pub const WIDE_START: f32 = 0.1;
/// GGX `α`, in the same units, from which the specular lobe is the quadrature alone.
pub const WIDE_END: f32 = 0.25;

/// The least `n·l` at which a region's light direction is evaluated: a region whose light
/// lies below the horizon may still straddle it, and its part above is lit at grazing
/// incidence, not at none.
pub const MIN_NL: f32 = 0.02;

/// What a pixel's glTF lighting needs besides its regions.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PbrPixel {
    /// Unit shading normal (on the viewer's side).
    pub n: Vec3,
    /// Unit direction towards the viewer.
    pub v: Vec3,
    /// `n·v`, clamped to [10⁻⁴, 1].
    pub mu: f32,
    /// The material here.
    pub point: PbrPoint,
    /// `E_d(μ)`, the diffuse lobe's albedo without its colour.
    pub diffuse_albedo: f32,
    /// `F0·A + B`, the specular lobe's albedo.
    pub specular_albedo: Rgb,
    /// `E_s(μ)`, the sheen lobe's albedo without its colour.
    pub sheen_albedo: f32,
    /// `s_v = 1 − max₃(c_s) E_s(μ)`, the sheen's scaling of the specular lobe.
    pub sheen_view_scaling: f32,
    /// GGX `α` of the specular lobe (at least 10⁻⁴, where the quadrature uses it).
    pub alpha: f32,
    /// Charlie `α` of the sheen.
    pub sheen_alpha: f32,
    /// How much of the specular lobe comes from the wide-lobe quadrature (0 … 1).
    pub wide: f32,
}

/// The blend weight of the wide-lobe quadrature at roughness `r` with `regions` regions: in
/// units of the regions' mean angular size `s = √(4π/N)`, 0 for `α = r²` below
/// [`WIDE_START`]`·s`, 1 from [`WIDE_END`]`·s`, smoothstep between (so that a roughness
/// texture crossing the band shows no seam).
///
/// The quadrature's error grows as its lobe narrows against the regions (its nodes), the
/// split sum's as the lobe widens (its lobe about r is that of n = v = r), so the band is
/// set in units of `s`: against the brute-force lobe integral on a synthetic sky the two
/// errors crossed near `α = 0.43 s` at both N = 64 and N = 256. Against the reference on the
/// studio environment (teapot and garment, gold r = 0.1–0.5) the quadrature did better
/// lower still, and a band from 0.1 s to 0.25 s did best of the three tried (0.05–0.15,
/// 0.1–0.25, 0.3–0.6); blended, the two estimates' errors partly cancel. N = 64 blends from
/// r = 0.21 to 0.33, N = 256 from r = 0.15 to 0.24.
pub fn wide_weight(r: f32, regions: usize) -> f32 {
    let size = (4.0 * std::f32::consts::PI / regions.max(1) as f32).sqrt();
    let alpha = r * r;
    let t = ((alpha - WIDE_START * size) / ((WIDE_END - WIDE_START) * size)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

impl PbrPixel {
    /// The pixel's constants for material `point` at normal `n`, view `v`, lit by `regions`
    /// regions.
    pub fn new(
        n: Vec3,
        v: Vec3,
        point: PbrPoint,
        regions: usize,
        tables: &AlbedoTables,
    ) -> PbrPixel {
        let mu = n.dot(v).clamp(1e-4, 1.0);
        let t = tables.diffuse_fresnel(mu);
        let e_sheen = tables.sheen(mu, point.sheen_roughness);
        let smax = point.sheen_max();
        PbrPixel {
            n,
            v,
            mu,
            point,
            diffuse_albedo: 1.0 - (DIELECTRIC_F0 + (1.0 - DIELECTRIC_F0) * t),
            specular_albedo: tables.specular_albedo(mu, point.roughness, point.f0()),
            sheen_albedo: e_sheen,
            sheen_view_scaling: (1.0 - smax * e_sheen).clamp(0.0, 1.0),
            alpha: (point.roughness * point.roughness).max(1e-4),
            sheen_alpha: sheen::alpha(point.sheen_roughness) as f32,
            wide: wide_weight(point.roughness, regions),
        }
    }
}

/// What each lobe takes of one region's light, at the region's light direction `l`
/// (module docs).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RegionWeights {
    /// `1 − F_d(v·h)`, the diffuse lobe's Fresnel weight at `l`.
    pub fresnel: f32,
    /// `(1 − v·h)⁵`, Schlick's Fresnel factor at `l`.
    pub schlick: f32,
    /// The specular density `D V` at `l` (the wide-lobe quadrature; 0 where the lobe has
    /// none of it).
    pub specular: f32,
    /// The sheen density `D_c V_c` at `l` (0 without sheen).
    pub sheen: f32,
    /// The sheen's albedo scaling of the base layer at `l` (1 without sheen).
    pub scaling: f32,
}

/// The cosine `n·l` at which a region's lobe weights are evaluated: the radiance-weighted
/// mean of `n·ω` over the region's part above the horizon,
/// `c̄ = π ΣD / (ΣL̄ · Ω · a)` (sums over the channels; `D` the region's diffuse term, `L̄`
/// its mean radiance, `Ω` its solid angle, `a` its fraction above the horizon, the power
/// above taken as `a` of the whole), in [[`MIN_NL`], 1]. A region without light uses the
/// same mean under unit radiance, `π D¹ / (Ω a)`.
///
/// The lobes' weights `q = D·V` carry the masking term's `1/(n·l)`, which the region's
/// cosine-weighted light `D` cancels: `π q(l) D ≈ ∫_R f (n·ω) L dω` holds when the cosine in
/// `q` is the one `D` averages. The cosine at the region's light direction is not, for a
/// region that is large or straddles the horizon: its light may lie at grazing incidence
/// (or below, clamped) while its light comes in well above, and the weight would be many
/// times too large.
pub fn region_cosine(terms: &RegionTerms, mean_radiance: Rgb, solid_angle: f32) -> f32 {
    let footprint = solid_angle * terms.above;
    if footprint <= 0.0 {
        return MIN_NL;
    }
    let power = mean_radiance.element_sum() * footprint;
    let c = if power > 0.0 {
        std::f32::consts::PI * terms.diffuse.element_sum() / power
    } else {
        std::f32::consts::PI * terms.unit / footprint
    };
    if c.is_finite() {
        c.clamp(MIN_NL, 1.0)
    } else {
        MIN_NL
    }
}

/// The weights of the region whose light points along `l` (unit) at pixel `px`, with `nl`
/// the region's cosine (in [[`MIN_NL`], 1], as [`region_cosine`] gives it).
pub fn region_weights(px: &PbrPixel, l: Vec3, nl: f32, tables: &AlbedoTables) -> RegionWeights {
    let h = (px.v + l).normalize_or(px.n);
    let vh = px.v.dot(h).clamp(0.0, 1.0);
    let nh = px.n.dot(h);
    // (1 − v·h)⁵ as the shader multiplies it out.
    let a1 = 1.0 - vh;
    let a2 = a1 * a1;
    let x = a2 * a2 * a1;
    let fd = 1.0 - (DIELECTRIC_F0 + (1.0 - DIELECTRIC_F0) * x);
    let scaling = if px.point.has_sheen() {
        let e = tables.sheen(nl, px.point.sheen_roughness);
        (1.0 - px.point.sheen_max() * px.sheen_albedo.max(e)).clamp(0.0, 1.0)
    } else {
        1.0
    };
    let specular = if px.wide > 0.0 {
        let a = px.alpha as f64;
        (ggx::distribution(a, nh as f64) * ggx::visibility(a, px.mu as f64, nl as f64)) as f32
    } else {
        0.0
    };
    let sheen_density = if px.point.has_sheen() {
        let a = px.sheen_alpha as f64;
        (sheen::distribution(a, nh as f64) * sheen::visibility(a, px.mu as f64, nl as f64)) as f32
    } else {
        0.0
    };
    RegionWeights {
        fresnel: fd,
        schlick: x,
        specular,
        sheen: sheen_density,
        scaling,
    }
}

/// One lobe's running quadrature: `Σ VIS q D`, `Σ q D` and `Σ q D¹` (module docs).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Quadrature {
    /// `Σ VIS_i q_i D_i`.
    pub seen: Rgb,
    /// `Σ q_i D_i`.
    pub all: Rgb,
    /// `Σ q'_i D¹_i` (`q'` the weight without the sheen's scaling of the base layer).
    pub unit: f32,
}

impl Quadrature {
    fn add(&mut self, q: f32, q_unit: f32, vis: f32, t: &RegionTerms) {
        self.seen += t.diffuse * (q * vis);
        self.all += t.diffuse * q;
        self.unit += q_unit * t.unit;
    }

    /// `(shadowed, unshadowed)` mean radiance over the lobe.
    pub fn means(&self) -> (Rgb, Rgb) {
        if self.unit > 0.0 {
            (self.seen / self.unit, self.all / self.unit)
        } else {
            (Rgb::ZERO, Rgb::ZERO)
        }
    }
}

/// One lobe's quadrature over the regions' light: `π Σ VIS_i f_i D_i` and `π Σ f_i D_i`
/// (module docs).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LightSums {
    /// With the regions' visibility.
    pub seen: Rgb,
    /// Without.
    pub all: Rgb,
}

impl LightSums {
    fn add(&mut self, f: Rgb, vis: f32, t: &RegionTerms) {
        let light = t.diffuse * f * std::f32::consts::PI;
        self.seen += light * vis;
        self.all += light;
    }
}

/// Running sums of a pixel's regions (the shader's accumulators).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PbrSums {
    /// The diffuse lobe.
    pub diffuse: Quadrature,
    /// The wide specular lobe.
    pub specular: LightSums,
    /// The sheen.
    pub sheen: LightSums,
    /// The PEM shares of the specular lobe, with the regions' visibility.
    pub shares: ShareSums,
    /// The same with every visibility 1.
    pub shares_unshadowed: ShareSums,
}

/// One region's part at a pixel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PbrRegion {
    /// Its diffuse terms at the pixel's normal.
    pub terms: RegionTerms,
    /// Its light direction (unit).
    pub direction: Vec3,
    /// Its PEM weight `w_i = PEM_i(r, λ)` (the shares; zero where the lobe is all
    /// quadrature).
    pub weight: Rgb,
    /// Its mean radiance `L̄_i`.
    pub mean_radiance: Rgb,
    /// Its solid angle `Ω_i`.
    pub solid_angle: f32,
    /// Its visibility.
    pub visibility: f32,
}

impl PbrSums {
    /// Adds one region.
    pub fn add(&mut self, px: &PbrPixel, reg: &PbrRegion, tables: &AlbedoTables) {
        let t = &reg.terms;
        let nl = region_cosine(t, reg.mean_radiance, reg.solid_angle);
        let w = region_weights(px, reg.direction, nl, tables);
        let vis = reg.visibility;
        self.diffuse.add(w.fresnel * w.scaling, w.fresnel, vis, t);
        if w.specular > 0.0 {
            let f0 = px.point.f0();
            let fresnel = f0 + (Rgb::ONE - f0) * w.schlick;
            self.specular
                .add(fresnel * (w.specular * w.scaling), vis, t);
        }
        if w.sheen > 0.0 {
            self.sheen.add(px.point.sheen_color * w.sheen, vis, t);
        }
        let share = Share {
            visibility: vis,
            above: t.above,
            weight: reg.weight,
            mean_radiance: reg.mean_radiance,
        };
        self.shares.add(&share);
        self.shares_unshadowed.add(&Share {
            visibility: 1.0,
            ..share
        });
    }

    /// The lobes of the pixel from the sums and the prefiltered lobe `lobe = U(r, r)` (the
    /// environment texel along r for the mirror).
    pub fn finish(&self, px: &PbrPixel, lobe: Rgb) -> PbrTerms {
        let (d_seen, d_all) = self.diffuse.means();
        let diffuse_colour = px.point.diffuse_color() * px.diffuse_albedo;
        let shared = self.shares.glossy(lobe, 1.0) * px.sheen_view_scaling;
        let shared_all = self.shares_unshadowed.glossy(lobe, 1.0) * px.sheen_view_scaling;
        let mix = |a: Rgb, b: Rgb| px.specular_albedo * a * (1.0 - px.wide) + b * px.wide;
        PbrTerms {
            diffuse: [diffuse_colour * d_seen, diffuse_colour * d_all],
            specular: [
                mix(shared, self.specular.seen),
                mix(shared_all, self.specular.all),
            ],
            sheen: [self.sheen.seen, self.sheen.all],
        }
    }
}

/// The three lobes of a pixel, each `[shadowed, unshadowed]`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PbrTerms {
    /// Diffuse.
    pub diffuse: [Rgb; 2],
    /// Specular.
    pub specular: [Rgb; 2],
    /// Sheen.
    pub sheen: [Rgb; 2],
}

impl PbrTerms {
    /// The pixel's reflected light with ambient occlusion `ao`: each lobe
    /// `min(shadowed, ao · unshadowed)` per channel, summed (module docs). Without an
    /// occlusion texture (`ao = 1`) the shadowed light, since it never exceeds the
    /// unshadowed one.
    pub fn occluded(&self, ao: f32) -> Rgb {
        let lobe = |l: &[Rgb; 2]| l[0].min(l[1] * ao);
        lobe(&self.diffuse) + lobe(&self.specular) + lobe(&self.sheen)
    }
}

#[cfg(test)]
mod tests;
