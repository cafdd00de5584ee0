//! The glTF 2.0 metallic-roughness BRDF (the specification's Appendix B) with the
//! `KHR_materials_sheen` layer, at one surface point (docs/design.md "The glTF model"):
//!
//! ```text
//! f = f_sheen + s(v, l) · (f_diffuse + f_specular)
//! f_diffuse  = (1 − m) · (1 − F_d(v·h)) · c / π            F_d = 0.04 + 0.96 (1 − v·h)⁵
//! f_specular = (F0 + (1 − F0)(1 − v·h)⁵) · D(h) · V(v, l)   F0 = mix(0.04, c, m)
//! f_sheen    = c_s · D_c(h) · V_c(v, l)
//! s(v, l)    = min(1 − max₃(c_s) E(n·v), 1 − max₃(c_s) E(n·l))
//! ```
//!
//! with `c` the base colour, `m` metallic, `D`, `V` the GGX lobe of `α = r²`
//! ([`super::ggx`]), `D_c`, `V_c` the Charlie sheen of `α_s = r_s²` ([`super::sheen`]) and `E`
//! its directional albedo ([`super::tables`]). The dielectric's `mix(diffuse, specular,
//! F_d)` and the metal's `specular · F(c)` mixed by `m` collapse into one Schlick Fresnel of
//! `F0 = mix(0.04, c, m)` on the specular lobe and `(1 − m)(1 − F_d)` on the diffuse one.
//! `r = 0` is the perfect mirror: its lobe is a delta along `reflect(−v, n)`
//! ([`mirror_reflectance`]) and [`brdf`] gives it no density.

use super::{ggx, sheen, tables};
use glam::{DVec3, Vec3};

/// The reflectance at normal incidence of the dielectric part: an index of refraction of
/// 1.5, `((1 − 1.5)/(1 + 1.5))² = 0.04`.
pub const DIELECTRIC_F0: f32 = 0.04;

/// A glTF material evaluated at one surface point: its factors times its textures there.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PbrPoint {
    /// Base colour `c`, linear RGB in [0, 1].
    pub base_color: Vec3,
    /// Metallic `m` ∈ [0, 1].
    pub metallic: f32,
    /// Perceptual roughness `r` ∈ [0, 1] (`α = r²`).
    pub roughness: f32,
    /// Sheen colour `c_s`, linear RGB in [0, 1]; zero turns the layer off.
    pub sheen_color: Vec3,
    /// Sheen roughness `r_s` ∈ [0, 1] (`α_s = r_s²`).
    pub sheen_roughness: f32,
}

impl PbrPoint {
    /// `F0 = mix(0.04, c, m)`.
    pub fn f0(&self) -> Vec3 {
        Vec3::splat(DIELECTRIC_F0).lerp(self.base_color, self.metallic)
    }

    /// The diffuse colour `(1 − m) c`.
    pub fn diffuse_color(&self) -> Vec3 {
        self.base_color * (1.0 - self.metallic)
    }

    /// `max₃(c_s)`, what the sheen's albedo scaling uses.
    pub fn sheen_max(&self) -> f32 {
        self.sheen_color.max_element().max(0.0)
    }

    /// Whether the sheen layer is on (`c_s` not zero).
    pub fn has_sheen(&self) -> bool {
        self.sheen_max() > 0.0
    }

    /// Whether the specular lobe is the perfect mirror (`r = 0`).
    pub fn is_mirror(&self) -> bool {
        self.roughness <= 0.0
    }

    /// The base layer's albedo scaling `s` at `n·v = nv`, `n·l = nl` (module docs; 1 without
    /// sheen).
    pub fn sheen_scaling(&self, nv: f64, nl: f64) -> f64 {
        if !self.has_sheen() {
            return 1.0;
        }
        let t = tables::albedo_tables();
        let e = |mu: f64| t.sheen(mu as f32, self.sheen_roughness) as f64;
        sheen::albedo_scaling(self.sheen_max() as f64, e(nv), e(nl))
    }
}

/// The three lobes of [`brdf`], each a BRDF value (per steradian, not yet times `n·l`), the
/// base layer's two already scaled by the sheen's albedo scaling.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Lobes {
    /// `s · f_diffuse`.
    pub diffuse: DVec3,
    /// `s · f_specular` (zero for the mirror, whose lobe is a delta).
    pub specular: DVec3,
    /// `f_sheen`.
    pub sheen: DVec3,
}

impl Lobes {
    /// The sum of the three.
    pub fn total(&self) -> DVec3 {
        self.diffuse + self.specular + self.sheen
    }
}

/// Schlick's Fresnel `F0 + (1 − F0)(1 − cos)⁵`.
pub fn schlick(f0: DVec3, cos: f64) -> DVec3 {
    let x = (1.0 - cos.clamp(0.0, 1.0)).powi(5);
    f0 + (DVec3::ONE - f0) * x
}

/// The BRDF of `p` for unit shading normal `n`, view `v` and light `l` (module docs); zero
/// where `l` is below the horizon. `v` is expected on the normal's side (the renderers turn
/// two-sided normals towards the viewer first); `n·v` is clamped to [0, 1].
pub fn brdf(p: &PbrPoint, n: DVec3, v: DVec3, l: DVec3) -> Lobes {
    let nl = n.dot(l);
    if nl <= 0.0 {
        return Lobes::default();
    }
    let nv = n.dot(v).clamp(0.0, 1.0);
    let h = (v + l).normalize_or_zero();
    let (vh, nh) = (v.dot(h).clamp(0.0, 1.0), n.dot(h));
    let x = (1.0 - vh).powi(5);
    let fd = DIELECTRIC_F0 as f64 + (1.0 - DIELECTRIC_F0 as f64) * x;
    let s = p.sheen_scaling(nv, nl);
    let diffuse = p.diffuse_color().as_dvec3() * ((1.0 - fd) * s / std::f64::consts::PI);
    let specular = if p.is_mirror() {
        DVec3::ZERO
    } else {
        let a = ggx::alpha(p.roughness);
        let f = schlick(p.f0().as_dvec3(), vh);
        f * (ggx::distribution(a, nh) * ggx::visibility(a, nv, nl) * s)
    };
    let sheen = if p.has_sheen() {
        let a = sheen::alpha(p.sheen_roughness);
        p.sheen_color.as_dvec3() * (sheen::distribution(a, nh) * sheen::visibility(a, nv, nl))
    } else {
        DVec3::ZERO
    };
    Lobes {
        diffuse,
        specular,
        sheen,
    }
}

/// What the perfect mirror (`r = 0`) reflects along `reflect(−v, n)`: Schlick's Fresnel at
/// `n·v` times the base layer's albedo scaling at `n·l = n·v`. The mirror's radiance is this
/// times the environment (and its visibility) along the mirror direction.
pub fn mirror_reflectance(p: &PbrPoint, nv: f64) -> DVec3 {
    let nv = nv.clamp(0.0, 1.0);
    schlick(p.f0().as_dvec3(), nv) * p.sheen_scaling(nv, nv)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn point(c: f32, m: f32, r: f32) -> PbrPoint {
        PbrPoint {
            base_color: Vec3::splat(c),
            metallic: m,
            roughness: r,
            sheen_color: Vec3::ZERO,
            sheen_roughness: 0.0,
        }
    }

    fn hemisphere(nt: usize, np: usize, f: impl Fn(DVec3) -> f64) -> f64 {
        let (dt, dp) = (0.5 * PI / nt as f64, 2.0 * PI / np as f64);
        let mut sum = 0.0;
        for i in 0..nt {
            let t = (i as f64 + 0.5) * dt;
            for j in 0..np {
                let p = (j as f64 + 0.5) * dp;
                let l = DVec3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos());
                sum += f(l) * t.sin() * dt * dp;
            }
        }
        sum
    }

    /// Appendix B's two materials as written there: the dielectric `mix(diffuse, specular,
    /// F_d)` and the metal `specular · (c + (1 − c)(1 − v·h)⁵)`, mixed by `m`, against the
    /// collapsed form of [`brdf`].
    #[test]
    fn brdf_is_the_specifications_mix() {
        let n = DVec3::Z;
        let v = DVec3::new(0.6, 0.0, 0.8);
        let l = DVec3::new(-0.3, 0.5, 0.81).normalize();
        for (c, m, r) in [(0.8f32, 0.0f32, 0.5f32), (0.3, 1.0, 0.2), (0.6, 0.4, 0.9)] {
            let p = point(c, m, r);
            let got = brdf(&p, n, v, l).total();
            let h = (v + l).normalize();
            let vh = v.dot(h);
            let x = (1.0 - vh).powi(5);
            let a = ggx::alpha(r);
            let spec = ggx::distribution(a, n.dot(h)) * ggx::visibility(a, n.dot(v), n.dot(l));
            let fr = 0.04 + 0.96 * x;
            let dielectric = (1.0 - fr) * c as f64 / PI + fr * spec;
            let metal = spec * (c as f64 + (1.0 - c as f64) * x);
            let want = (1.0 - m as f64) * dielectric + m as f64 * metal;
            // 10⁻⁶ relative: the point's colours (F0, the diffuse colour) are f32.
            assert!((got.x - want).abs() < 1e-6 * want, "{got} {want}");
        }
    }

    /// White furnaces by quadrature: the diffuse lobe of a white dielectric reflects
    /// `1 − (0.04 + 0.96 T(μ))`, the specular one `F0·A + B` (the tables), with the grid of
    /// [`super::super::tables`]'s own test. Tolerance 3·10⁻³: table interpolation between
    /// nodes (the cosines here are not nodes) plus the quadrature.
    #[test]
    fn lobes_reflect_their_tabulated_albedo() {
        let t = tables::albedo_tables();
        for (mu, r) in [(0.9f64, 0.4f32), (0.4, 0.7), (0.15, 1.0)] {
            let v = DVec3::new((1.0 - mu * mu).sqrt(), 0.0, mu);
            for m in [0.0f32, 1.0] {
                let p = point(1.0, m, r);
                let diffuse = hemisphere(1500, 360, |l| brdf(&p, DVec3::Z, v, l).diffuse.x * l.z);
                let specular = hemisphere(1500, 360, |l| brdf(&p, DVec3::Z, v, l).specular.x * l.z);
                let want_d = (1.0 - m) * (1.0 - (0.04 + 0.96 * t.diffuse_fresnel(mu as f32)));
                let want_s = t.specular_albedo(mu as f32, r, p.f0()).x;
                assert!(
                    (diffuse - want_d as f64).abs() < 3e-3,
                    "μ = {mu}, r = {r}, m = {m}: diffuse {diffuse} against {want_d}"
                );
                assert!(
                    (specular - want_s as f64).abs() < 3e-3,
                    "μ = {mu}, r = {r}, m = {m}: specular {specular} against {want_s}"
                );
            }
        }
    }

    /// The sheen layer: its albedo is `c_s·E(μ)` and it dims the base by at most `max₃(c_s)
    /// E`; base and sheen together never reflect more than the base alone plus the sheen's
    /// albedo, nor more than a white environment gives (energy conservation of the layering).
    #[test]
    fn sheen_layer_scales_the_base() {
        let t = tables::albedo_tables();
        let mu = 0.5f64;
        let v = DVec3::new((1.0 - mu * mu).sqrt(), 0.0, mu);
        let mut p = point(0.9, 0.0, 0.6);
        p.sheen_color = Vec3::splat(1.0);
        p.sheen_roughness = 0.5;
        let sheen = hemisphere(1500, 360, |l| brdf(&p, DVec3::Z, v, l).sheen.x * l.z);
        let want = t.sheen(mu as f32, 0.5) as f64;
        assert!((sheen - want).abs() < 2e-3, "{sheen} against {want}");
        let total = hemisphere(1500, 360, |l| brdf(&p, DVec3::Z, v, l).total().x * l.z);
        let base = hemisphere(1500, 360, |l| {
            brdf(&point(0.9, 0.0, 0.6), DVec3::Z, v, l).total().x * l.z
        });
        assert!(total <= 1.0 + 1e-3, "{total}");
        assert!(
            total <= base + sheen + 1e-9 && total > sheen,
            "{total} {base} {sheen}"
        );
    }

    /// The mirror: Fresnel at normal incidence is F0, at grazing incidence 1.
    #[test]
    fn mirror_reflects_schlick() {
        let p = point(0.5, 1.0, 0.0);
        assert!((mirror_reflectance(&p, 1.0) - DVec3::splat(0.5)).length() < 1e-12);
        assert!((mirror_reflectance(&p, 0.0) - DVec3::ONE).length() < 1e-12);
        let d = point(0.5, 0.0, 0.0);
        assert!((mirror_reflectance(&d, 1.0).x - 0.04).abs() < 1e-7);
        assert_eq!(brdf(&d, DVec3::Z, DVec3::Z, DVec3::Z).specular, DVec3::ZERO);
    }
}
