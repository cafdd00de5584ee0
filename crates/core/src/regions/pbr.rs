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
//! - **Specular, wide lobes** (roughness from [`WIDE_START`] to [`WIDE_END`], blended in):
//!   a lobe several regions wide is served better by the regions themselves:
//!   `(F0·A + B) · Σ VIS_i q_i D_i / Σ q_i D¹_i` with `q_i = D(n·h_i) V(μ, n·l_i)`, the lobe's
//!   density at the region's light — a quadrature whose nodes are the regions, normalised
//!   like the diffuse term (exact under a constant environment).
//! - **Sheen**: the same quadrature with the Charlie lobe, `c_s · E_s(μ) · Σ VIS_i q_i D_i /
//!   Σ q_i D¹_i`, `q_i = D_c V_c` at `l_i`.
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

/// Roughness where the wide-lobe quadrature starts to blend in.
pub const WIDE_START: f32 = 0.6;
/// Roughness from which the specular lobe is the quadrature alone.
pub const WIDE_END: f32 = 0.85;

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

/// The blend weight of the wide-lobe quadrature at roughness `r`: 0 below [`WIDE_START`], 1
/// from [`WIDE_END`], smoothstep between (so that a roughness texture crossing the band
/// shows no seam).
pub fn wide_weight(r: f32) -> f32 {
    let t = ((r - WIDE_START) / (WIDE_END - WIDE_START)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

impl PbrPixel {
    /// The pixel's constants for material `point` at normal `n`, view `v`.
    pub fn new(n: Vec3, v: Vec3, point: PbrPoint, tables: &AlbedoTables) -> PbrPixel {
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
            wide: wide_weight(point.roughness),
        }
    }
}

/// What each lobe takes of one region's light, at the region's light direction `l`
/// (module docs).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RegionWeights {
    /// `1 − F_d(v·h)`, the diffuse lobe's Fresnel weight at `l`.
    pub fresnel: f32,
    /// The specular density `D V` at `l` (the wide-lobe quadrature; 0 where the lobe has
    /// none of it).
    pub specular: f32,
    /// The sheen density `D_c V_c` at `l` (0 without sheen).
    pub sheen: f32,
    /// The sheen's albedo scaling of the base layer at `l` (1 without sheen).
    pub scaling: f32,
}

/// The weights of the region whose light points along `l` (unit) at pixel `px`.
pub fn region_weights(px: &PbrPixel, l: Vec3, tables: &AlbedoTables) -> RegionWeights {
    let nl = px.n.dot(l).max(MIN_NL);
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

/// Running sums of a pixel's regions (the shader's accumulators).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PbrSums {
    /// The diffuse lobe.
    pub diffuse: Quadrature,
    /// The wide specular lobe.
    pub specular: Quadrature,
    /// The sheen.
    pub sheen: Quadrature,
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
    /// Its visibility.
    pub visibility: f32,
}

impl PbrSums {
    /// Adds one region.
    pub fn add(&mut self, px: &PbrPixel, reg: &PbrRegion, tables: &AlbedoTables) {
        let w = region_weights(px, reg.direction, tables);
        let t = &reg.terms;
        let vis = reg.visibility;
        self.diffuse.add(w.fresnel * w.scaling, w.fresnel, vis, t);
        self.specular
            .add(w.specular * w.scaling, w.specular, vis, t);
        self.sheen.add(w.sheen, w.sheen, vis, t);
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
        let (q_seen, q_all) = self.specular.means();
        let shared = self.shares.glossy(lobe, 1.0) * px.sheen_view_scaling;
        let shared_all = self.shares_unshadowed.glossy(lobe, 1.0) * px.sheen_view_scaling;
        let mix = |a: Rgb, b: Rgb| a * (1.0 - px.wide) + b * px.wide;
        let (s_seen, s_all) = self.sheen.means();
        let sheen_colour = px.point.sheen_color * px.sheen_albedo;
        PbrTerms {
            diffuse: [diffuse_colour * d_seen, diffuse_colour * d_all],
            specular: [
                px.specular_albedo * mix(shared, q_seen),
                px.specular_albedo * mix(shared_all, q_all),
            ],
            sheen: [sheen_colour * s_seen, sheen_colour * s_all],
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
