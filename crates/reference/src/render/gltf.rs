//! The glTF metallic-roughness model in the reference renderer (docs/design.md "Ground
//! truth"): the three lobes of [`pemlight_core::model::pbr::brdf`] estimated at one surface
//! point, each as its shadowed and its unshadowed radiance from the same samples, so that
//! the pixel can apply the occlusion texture the way the real-time method does
//! (`min(shadowed, ao · unshadowed)` per lobe, [`pemlight_core::regions::pbr`]).
//!
//! Sampling. One sample draws up to three directions:
//!
//! - one from the environment ([`crate::sampling::EnvSampler`]), which serves every lobe;
//! - one from the clamped cosine about the shading normal, which serves the **diffuse and
//!   sheen** lobes together (one term of the balance heuristic: `f_diffuse + f_sheen`). The
//!   diffuse lobe is Lambert's times a Fresnel weight and the sheen's albedo scaling, both
//!   within [0, 1] and slowly varying, so the cosine is its shape up to a bounded factor; the
//!   Charlie sheen leans towards grazing light but its visibility term bounds `f_sheen·(n·l)`
//!   (the specification's reason for that term), so the cosine estimator `π·f_sheen` stays
//!   bounded too, and what the cosine misses of a sheen peaked at the horizon the environment
//!   strategy covers;
//! - one from the GGX visible normals about the view (Heitz 2018,
//!   [`pemlight_core::model::ggx::sample_visible_normal`]), reflected into a light direction
//!   for the **specular** lobe: density `D_v(h)/(4 v·h)` over `l`.
//!
//! Each term combines its two strategies by the balance heuristic, as the Phong estimator
//! does (multi-sample MIS, Veach 1997 §9.2): the environment sample counts towards the
//! diffuse and sheen lobes with weight `p_env/(p_env + p_cos)` and towards the specular lobe
//! with `p_env/(p_env + p_vndf)`; the cosine and the visible-normal samples count towards
//! their own lobes with the complementary weights. [`super::Strategy::EnvironmentOnly`] and
//! [`super::Strategy::MaterialOnly`] keep one strategy per term with weight 1. Every density
//! is positive wherever its term's integrand is (the visible-normal proposal reaches every
//! light direction above the horizon: see [`MIN_PROPOSAL_NV`]), so the estimator is unbiased
//! under each strategy.
//!
//! Roughness 0 is the perfect mirror: one deterministic ray along the mirror direction
//! weighted by [`pemlight_core::model::pbr::mirror_reflectance`], like the Phong model's
//! `g = 1`. Emission (`SurfacePoint::Pbr::emissive`) is added by the pixel, unshadowed.

use super::{ReferenceSettings, Renderer, Strategy, Surface};
use crate::sampling::{sample_cosine, uniform};
use glam::{DVec3, Vec3};
use pemlight_core::model::ggx;
use pemlight_core::model::pbr::{self, Lobes, PbrPoint};
use pemlight_core::scene::material::{AlphaMode, Material};
use pemlight_core::scene::Mesh;
use rand_pcg::Pcg32;
use std::f64::consts::FRAC_1_PI;

/// Index of the diffuse lobe in [`LobeSample`]'s arrays.
pub(crate) const DIFFUSE: usize = 0;
/// Index of the specular lobe.
pub(crate) const SPECULAR: usize = 1;
/// Index of the sheen lobe.
pub(crate) const SHEEN: usize = 2;
/// Number of lobes.
pub(crate) const LOBES: usize = 3;

/// The least `n·v` of the view that the visible-normal proposal is built from (dimensionless
/// cosine). At a silhouette the two-sided rule can tilt the shading normal until `n·v` is 0
/// up to rounding, where the visible normals have no distribution; the proposal then uses
/// the view raised to this cosine above the tangent plane. Any view above the plane gives a
/// density that is positive for every light direction above it, and the estimator divides
/// by the density it sampled with, so the lobe stays unbiased; only its variance at such
/// grazing pixels depends on the choice.
pub(crate) const MIN_PROPOSAL_NV: f64 = 1e-4;

/// What one sample of a glTF point adds to each lobe: its radiance with the shadow rays'
/// visibility and its radiance unshadowed times the occlusion texture's `ao`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct LobeSample {
    /// Shadowed radiance per lobe (diffuse, specular, sheen).
    pub shadowed: [Vec3; LOBES],
    /// `ao ·` unshadowed radiance per lobe.
    pub occluded: [Vec3; LOBES],
}

impl LobeSample {
    /// Adds `o` lobe by lobe.
    pub fn add(&mut self, o: &LobeSample) {
        for i in 0..LOBES {
            self.shadowed[i] += o.shadowed[i];
            self.occluded[i] += o.occluded[i];
        }
    }
}

/// A glTF surface point prepared for sampling: the material there, the local frame of its
/// shading normal and the view.
#[derive(Clone, Copy, Debug)]
pub(crate) struct GltfSurface {
    /// The BRDF's parameters (factors times textures).
    pub point: PbrPoint,
    /// The occlusion texture's `ao` ∈ [0, 1] (1 without).
    pub occlusion: f32,
    /// Emitted radiance.
    pub emissive: Vec3,
    /// Unit shading normal (after the two-sided rule) and the frame `(t, b, n)` about it.
    n: DVec3,
    t: DVec3,
    b: DVec3,
    /// Unit direction towards the viewer, `n·v ≥ 0`.
    v: DVec3,
    /// The view the visible-normal proposal is built from, in the local frame
    /// ([`MIN_PROPOSAL_NV`]).
    v_proposal: DVec3,
    /// GGX `α = r²`.
    alpha: f64,
    /// Which lobes are there: the diffuse (a non-black diffuse colour), the specular as a
    /// lobe (roughness above 0; the mirror is a delta, handled apart) and the sheen.
    has: [bool; LOBES],
}

impl GltfSurface {
    /// The point `point` with unit shading normal `n` (on the viewer's side) seen from the
    /// unit direction `v`.
    pub fn new(point: PbrPoint, occlusion: f32, emissive: Vec3, n: Vec3, v: Vec3) -> Self {
        let n = n.as_dvec3().normalize();
        let (t, b) = n.any_orthonormal_pair();
        let v = v.as_dvec3().normalize();
        let local = DVec3::new(v.dot(t), v.dot(b), v.dot(n));
        let v_proposal = if local.z >= MIN_PROPOSAL_NV {
            local
        } else {
            let tangent = DVec3::new(local.x, local.y, 0.0).normalize_or(DVec3::X);
            let s = (1.0 - MIN_PROPOSAL_NV * MIN_PROPOSAL_NV).sqrt();
            tangent * s + DVec3::Z * MIN_PROPOSAL_NV
        };
        GltfSurface {
            point,
            occlusion,
            emissive,
            n,
            t,
            b,
            v,
            v_proposal,
            alpha: ggx::alpha(point.roughness),
            has: [
                point.diffuse_color().max_element() > 0.0,
                !point.is_mirror(),
                point.has_sheen(),
            ],
        }
    }

    /// The three lobes of the BRDF towards the unit direction `l` (zero below the horizon).
    fn brdf(&self, l: DVec3) -> Lobes {
        pbr::brdf(&self.point, self.n, self.v, l)
    }

    /// `n·v`.
    fn n_dot_v(&self) -> f64 {
        self.n.dot(self.v).clamp(0.0, 1.0)
    }

    fn local_of(&self, w: DVec3) -> DVec3 {
        DVec3::new(w.dot(self.t), w.dot(self.b), w.dot(self.n))
    }

    fn world_of(&self, l: DVec3) -> DVec3 {
        l.x * self.t + l.y * self.b + l.z * self.n
    }

    /// The density (sr⁻¹) of the visible-normal proposal at the local light direction `l`:
    /// `D_v(h)/(4 v·h)` with `h` the half vector of the proposal's view and `l`; zero below
    /// the horizon, where the specular lobe is zero.
    fn specular_pdf_local(&self, l: DVec3) -> f64 {
        if l.z <= 0.0 {
            return 0.0;
        }
        let h = (self.v_proposal + l).normalize_or_zero();
        let vh = self.v_proposal.dot(h);
        if vh <= 0.0 {
            return 0.0;
        }
        ggx::visible_normal_pdf(self.alpha, self.v_proposal, h) / (4.0 * vh)
    }

    /// The density of the visible-normal proposal at the world direction `w` (unit).
    fn specular_pdf(&self, w: DVec3) -> f64 {
        self.specular_pdf_local(self.local_of(w))
    }

    /// A light direction (world, unit) drawn from the visible-normal proposal with two
    /// uniform numbers, and its density; the density is 0 where the reflected direction
    /// falls below the horizon (the sample then contributes nothing).
    fn sample_specular(&self, u: [f64; 2]) -> (DVec3, f64) {
        let h = ggx::sample_visible_normal(self.alpha, self.v_proposal, u);
        let l = 2.0 * self.v_proposal.dot(h) * h - self.v_proposal;
        (self.world_of(l).normalize(), self.specular_pdf_local(l))
    }
}

/// Whether the point at barycentrics `(b1, b2)` of triangle `tri` of `mesh` is there: false
/// where an alpha-masked glTF material's alpha (its factor times the base-colour texture's
/// alpha, read at LOD 0 as [`Mesh::surface_at`] reads it) is below the cutoff. Reads the
/// base-colour texture only, since alpha is all that is asked.
pub(crate) fn alpha_keeps(mesh: &Mesh, tri: usize, b1: f32, b2: f32) -> bool {
    let (Material::Pbr(p), mode @ AlphaMode::Mask { .. }) =
        (&mesh.material, mesh.material.alpha_mode())
    else {
        return true;
    };
    let alpha = match &mesh.textures.base_color {
        None => p.alpha,
        Some(t) => {
            let a = mesh.attributes_at(tri, b1, b2);
            let uv = if t.texcoord == 1 { a.uv1 } else { a.uv0 };
            p.alpha * t.sample(uv, 0.0).w
        }
    };
    mode.keeps(alpha)
}

impl Renderer<'_> {
    /// The perfect mirror of a glTF point of roughness 0: one deterministic ray along the
    /// mirror direction r, weighted by [`pbr::mirror_reflectance`], where `n·r > 0`. Zero for
    /// other roughness.
    pub(super) fn gltf_mirror(
        &self,
        s: &Surface,
        g: &GltfSurface,
        settings: &ReferenceSettings,
        shadow_rays: &mut u64,
    ) -> LobeSample {
        let mut out = LobeSample::default();
        if !g.point.is_mirror() || !self.lobes[SPECULAR] || s.n.dot(s.r) <= 0.0 {
            return out;
        }
        let le = self.radiance(s.r);
        if le == Vec3::ZERO {
            return out;
        }
        let c = (pbr::mirror_reflectance(&g.point, g.n_dot_v()) * le.as_dvec3()).as_vec3();
        *shadow_rays += settings.visibility as u64;
        if self.visible(s, s.r, settings) {
            out.shadowed[SPECULAR] = c;
        }
        out.occluded[SPECULAR] = c * g.occlusion;
        out
    }

    /// Adds light of radiance `le` arriving from the unit direction `w` with the per-lobe
    /// factors `c` (BRDF × cosine × MIS weight / density) to `acc`: shadowed where the shadow
    /// ray towards `w` is free, and `ao ·` unshadowed always. Traces no ray when every lobe's
    /// share is zero.
    #[allow(clippy::too_many_arguments)]
    fn add_light(
        &self,
        s: &Surface,
        g: &GltfSurface,
        w: Vec3,
        le: Vec3,
        c: [DVec3; LOBES],
        settings: &ReferenceSettings,
        shadow_rays: &mut u64,
        acc: &mut LobeSample,
    ) {
        let contrib: [Vec3; LOBES] = std::array::from_fn(|i| {
            if self.lobes[i] {
                (c[i] * le.as_dvec3()).as_vec3()
            } else {
                Vec3::ZERO
            }
        });
        if contrib.iter().all(|&x| x == Vec3::ZERO) {
            return;
        }
        *shadow_rays += settings.visibility as u64;
        let visible = self.visible(s, w, settings);
        for (i, &c) in contrib.iter().enumerate() {
            if visible {
                acc.shadowed[i] += c;
            }
            acc.occluded[i] += c * g.occlusion;
        }
    }

    /// One sample of the glTF lobes at `s` (module docs): the environment, the cosine and
    /// the visible-normal strategies, each with its MIS weight. The mirror (roughness 0) is
    /// not part of it ([`Renderer::gltf_mirror`]).
    pub(super) fn gltf_sample(
        &self,
        s: &Surface,
        g: &GltfSurface,
        settings: &ReferenceSettings,
        rng: &mut Pcg32,
        shadow_rays: &mut u64,
    ) -> LobeSample {
        let mut acc = LobeSample::default();
        // The two terms of the balance heuristic: diffuse + sheen (cosine), specular (VNDF).
        let cosine_term = g.has[DIFFUSE] || g.has[SHEEN];
        let specular_term = g.has[SPECULAR];
        if !cosine_term && !specular_term {
            return acc;
        }
        let strategy = settings.strategy;
        let mis = strategy == Strategy::Mis;

        if strategy != Strategy::MaterialOnly {
            let (w, pe, texel) = self.sampler.sample(rng);
            let le = self.env.data[texel];
            let wd = w.as_dvec3().normalize();
            let cos = g.n.dot(wd);
            if cos > 0.0 && pe > 0.0 && le != Vec3::ZERO {
                let pe = pe as f64;
                let f = g.brdf(wd);
                let wa = if mis && cosine_term {
                    balance_heuristic_f64(pe, cos * FRAC_1_PI)
                } else {
                    1.0
                };
                let wb = if mis && specular_term {
                    balance_heuristic_f64(pe, g.specular_pdf(wd))
                } else {
                    1.0
                };
                let k = cos / pe;
                let c = [
                    f.diffuse * (k * wa),
                    f.specular * (k * wb),
                    f.sheen * (k * wa),
                ];
                self.add_light(s, g, w, le, c, settings, shadow_rays, &mut acc);
            }
        }

        if strategy != Strategy::EnvironmentOnly {
            if cosine_term {
                // f·(n·l)/p with p = (n·l)/π: the estimate is π·f times the weight.
                let (w, pc) = sample_cosine(s.n, uniform(rng), uniform(rng));
                let le = self.radiance(w);
                let wd = w.as_dvec3().normalize();
                let cos = g.n.dot(wd);
                if pc > 0.0 && cos > 0.0 && le != Vec3::ZERO {
                    let wa = if mis {
                        balance_heuristic_f64(cos * FRAC_1_PI, self.sampler.pdf(w) as f64)
                    } else {
                        1.0
                    };
                    let f = g.brdf(wd);
                    let k = std::f64::consts::PI * wa;
                    let c = [f.diffuse * k, DVec3::ZERO, f.sheen * k];
                    self.add_light(s, g, w, le, c, settings, shadow_rays, &mut acc);
                }
            }
            if specular_term {
                let u = [uniform(rng) as f64, uniform(rng) as f64];
                let (l, pv) = g.sample_specular(u);
                let cos = g.n.dot(l);
                if pv > 0.0 && cos > 0.0 {
                    let w = l.as_vec3().normalize();
                    let le = self.radiance(w);
                    if le != Vec3::ZERO {
                        let wb = if mis {
                            balance_heuristic_f64(pv, self.sampler.pdf(w) as f64)
                        } else {
                            1.0
                        };
                        let f = g.brdf(l);
                        let c = [DVec3::ZERO, f.specular * (cos / pv * wb), DVec3::ZERO];
                        self.add_light(s, g, w, le, c, settings, shadow_rays, &mut acc);
                    }
                }
            }
        }
        acc
    }
}

/// The balance heuristic `p/(p + q)` ([`crate::sampling::balance_heuristic`]) in f64.
#[inline]
fn balance_heuristic_f64(p: f64, q: f64) -> f64 {
    if p + q > 0.0 {
        p / (p + q)
    } else {
        0.0
    }
}
