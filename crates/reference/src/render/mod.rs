//! The Monte Carlo reference renderer of docs/design.md's shading model.
//!
//! For the first surface point `x` seen through each pixel, with shading normal `n`, view
//! direction `v` and mirror direction `r = reflect(−v, n)`, it estimates
//!
//! ```text
//! L_o = kd·∫_{n·ω>0} L(ω) V(x,ω) (n·ω)/π dω  +  ks·∫_{n·ω>0} L(ω) V(x,ω) K_s(r,ω) dω
//! K_s(r, ω) = (s+1)/(2π)·max(0, r·ω)^s,  s = 1/(1 − g)
//! ```
//!
//! with exact binary visibility `V` (a shadow ray against every mesh of the scene) and no
//! interreflection: occluded directions are black, as in the paper. `g = 1` is the perfect
//! mirror `ks·L(r)·V(x, r)` where `n·r > 0`, evaluated with one deterministic ray.
//!
//! Conventions (docs/design.md "Conventions"):
//! - pixel `(i, j)` is shaded along `camera.ray(i + 0.5, j + 0.5)`, one primary ray per
//!   pixel (no anti-aliasing), so that images line up with the real-time renderer's;
//! - shading normals are the interpolated vertex normals (renormalised; where they cancel
//!   to zero length the geometric normal stands in), flipped towards the viewer where
//!   `n·v < 0` (two-sided surfaces);
//! - `L(ω)` is the environment cube map's texel in direction `ω`, piecewise constant (see
//!   [`crate::sampling`]); the cube map is taken as placed, its rotation and scale already
//!   applied by the loader;
//! - a primary ray that hits nothing shows `L(ω)` or black ([`ReferenceSettings::show_background`]).
//!
//! Estimator: each sample draws one direction from the environment, one from the cosine lobe
//! (for the `kd` term) and one from the Phong lobe (for the `ks` term), and combines them per
//! term by the balance heuristic (multi-sample MIS, Veach 1997 §9.2): the environment sample
//! counts towards both terms with weights `p_env/(p_env + p_cos)` and
//! `p_env/(p_env + p_phong)`, each lobe sample towards its own term with the complementary
//! weight. As every density is positive wherever its term's integrand is (the environment
//! density has a uniform floor), the weights of each term sum to one and the estimator is
//! unbiased; [`Strategy`] switches to a single strategy for tests.
//!
//! Determinism: pixel `(i, j)` draws from its own PCG32 stream, seeded by `(seed, j·W + i)`,
//! and accumulates its samples in a fixed order, so the image is bit-identical for a given
//! seed whatever the number of threads.

use crate::accel::{offset_origin, Accel};
use crate::sampling::{
    balance_heuristic, cosine_pdf, phong_pdf, sample_cosine, sample_phong, uniform, EnvSampler,
    SamplingError,
};
use glam::Vec3;
use pemlight_core::image_io::RgbImage;
use pemlight_core::scene::{Mesh, Scene};
use pemlight_core::CubeMap;
use rand_pcg::Pcg32;
use rayon::prelude::*;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

#[cfg(test)]
mod tests;

/// Which sampling strategies the estimator uses.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Strategy {
    /// Environment and material lobes combined by the balance heuristic (the default).
    #[default]
    Mis,
    /// Environment samples only (weight 1 for both terms).
    EnvironmentOnly,
    /// Cosine-lobe samples for `kd`, Phong-lobe samples for `ks` (weight 1).
    MaterialOnly,
}

/// Settings of a reference render.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ReferenceSettings {
    /// Samples per pixel (≥ 1); each sample traces up to three shadow rays.
    pub spp: u32,
    /// Seed of the random streams: the same seed gives the same image, bit for bit.
    pub seed: u64,
    /// Worker threads; 0 uses rayon's default (all cores, or `RAYON_NUM_THREADS`).
    pub threads: usize,
    /// Whether primary rays that miss every mesh show the environment (else black).
    pub show_background: bool,
    /// Sampling strategies.
    pub strategy: Strategy,
    /// Trace shadow rays (binary visibility V); `false` renders the unshadowed image of the
    /// same shading model (V ≡ 1), which separates a real-time method's lighting error from
    /// its visibility error (`--no-visibility`).
    pub visibility: bool,
}

impl Default for ReferenceSettings {
    fn default() -> Self {
        ReferenceSettings {
            spp: 256,
            seed: 0,
            threads: 0,
            show_background: true,
            strategy: Strategy::Mis,
            visibility: true,
        }
    }
}

/// Errors of the reference renderer; each names the setting, mesh or input at fault.
#[derive(Debug, thiserror::Error)]
pub enum ReferenceError {
    /// A setting is out of range.
    #[error("invalid reference setting `{name}`: {message}")]
    Setting { name: &'static str, message: String },
    /// The camera cannot produce rays.
    #[error("invalid camera: {0}")]
    Camera(String),
    /// A mesh is malformed.
    #[error("mesh `{mesh}`: {message}")]
    Mesh { mesh: String, message: String },
    /// The environment cube map is malformed.
    #[error("environment: {0}")]
    Environment(#[from] SamplingError),
    /// The thread pool could not be started.
    #[error("cannot start {threads} render threads: {message}")]
    Threads { threads: usize, message: String },
}

/// Progress of a render, reported after every finished image row.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Progress {
    /// Rows finished so far.
    pub rows_done: usize,
    /// Rows in the image.
    pub rows_total: usize,
}

/// Per-pixel values at the exact pixel centres, beside the radiance.
#[derive(Clone, Debug, PartialEq)]
pub struct Aovs {
    /// World-space position of the shaded point (metres); zero where nothing was hit.
    pub position: RgbImage,
    /// Shading normal as used, after the two-sided flip (unit); zero where nothing was hit.
    pub normal: RgbImage,
    /// Whether the primary ray hit a mesh, row-major.
    pub hit: Vec<bool>,
    /// Standard error of each pixel's Monte Carlo estimate, per channel: the sample standard
    /// deviation over the pixel's samples divided by √spp (the deterministic mirror term adds
    /// none). NaN where spp = 1, which gives no estimate of the spread.
    pub std_error: RgbImage,
}

/// Counters and timings of a render.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RenderStats {
    /// Image width × height.
    pub width: usize,
    pub height: usize,
    /// Samples per pixel.
    pub spp: u32,
    /// Triangles in the acceleration structure.
    pub triangles: usize,
    /// Primary (camera) rays: one per pixel.
    pub primary_rays: u64,
    /// Visibility rays: shadow rays towards sampled directions and mirror rays.
    pub shadow_rays: u64,
    /// `primary_rays + shadow_rays`.
    pub rays_traced: u64,
    /// Seconds spent building the BVH and the environment sampler.
    pub setup_seconds: f64,
    /// Seconds spent rendering (wall clock, all threads).
    pub render_seconds: f64,
    /// `rays_traced / render_seconds`.
    pub rays_per_second: f64,
}

/// The result of a reference render.
#[derive(Clone, Debug, PartialEq)]
pub struct ReferenceImage {
    /// Linear Rec.709 radiance, rows from the top.
    pub image: RgbImage,
    /// Position, normal, hit mask and standard error.
    pub aovs: Aovs,
    /// Ray counts and timings.
    pub stats: RenderStats,
}

/// A scene prepared for rendering: validated, with its BVH and environment sampler built.
/// Build once, render as often as needed (different seeds, sample counts, strategies).
pub struct Renderer<'a> {
    scene: &'a Scene,
    env: &'a CubeMap,
    accel: Accel,
    /// The shadow casters alone, when some mesh is receiver-only (else `accel` serves).
    casters: Option<Accel>,
    sampler: EnvSampler,
    setup_seconds: f64,
}

impl std::fmt::Debug for Renderer<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Renderer")
            .field("accel", &self.accel)
            .field("env_size", &self.env.size)
            .finish()
    }
}

/// Renders `scene` under `env` (the environment cube map, as placed) with `settings`.
pub fn render(
    scene: &Scene,
    env: &CubeMap,
    settings: &ReferenceSettings,
) -> Result<ReferenceImage, ReferenceError> {
    Renderer::new(scene, env)?.render(settings)
}

/// Checks that every mesh can be shaded: indices in range, one normal (and one texture
/// coordinate, where there are any) per vertex, finite positions, a usable material.
pub(crate) fn validate_mesh(mesh: &Mesh) -> Result<(), ReferenceError> {
    let fail = |message: String| ReferenceError::Mesh {
        mesh: mesh.name.clone(),
        message,
    };
    let nv = mesh.positions.len();
    if mesh.normals.len() != nv {
        return Err(fail(format!(
            "{} normals for {nv} vertices (one per vertex expected)",
            mesh.normals.len()
        )));
    }
    if !mesh.uvs.is_empty() && mesh.uvs.len() != nv {
        return Err(fail(format!(
            "{} texture coordinates for {nv} vertices",
            mesh.uvs.len()
        )));
    }
    if let Some(t) = &mesh.kd_texture {
        if t.width == 0 || t.height == 0 || t.data.len() != t.width * t.height {
            return Err(fail(format!(
                "kd texture of {}×{} has {} texels",
                t.width,
                t.height,
                t.data.len()
            )));
        }
    }
    if let Some(i) = mesh.positions.iter().position(|p| !p.is_finite()) {
        return Err(fail(format!(
            "vertex {i} is not finite ({})",
            mesh.positions[i]
        )));
    }
    if let Some((t, idx)) = mesh
        .indices
        .iter()
        .enumerate()
        .find(|(_, idx)| idx.iter().any(|&i| i as usize >= nv))
    {
        return Err(fail(format!(
            "triangle {t} uses vertex {idx:?}, but there are only {nv} vertices"
        )));
    }
    let m = &mesh.material;
    if !m.kd.is_finite() || m.kd.min_element() < 0.0 {
        return Err(fail(format!("kd {} must be finite and non-negative", m.kd)));
    }
    if !m.ks.is_finite() || m.ks.min_element() < 0.0 {
        return Err(fail(format!("ks {} must be finite and non-negative", m.ks)));
    }
    if !(0.0..=1.0).contains(&m.gloss) {
        return Err(fail(format!("gloss {} must lie in [0, 1]", m.gloss)));
    }
    Ok(())
}

/// SplitMix64 finaliser (Steele, Lea and Flood 2014): a bijective 64-bit mix, used to turn
/// `(seed, pixel)` into well-spread PCG states.
#[inline]
fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The random stream of pixel number `pixel` (row-major) for `seed`: a PCG32 whose state
/// mixes both and whose stream (increment) is the pixel number.
fn pixel_rng(seed: u64, pixel: u64) -> Pcg32 {
    Pcg32::new(splitmix64(splitmix64(seed) ^ pixel), pixel)
}

/// What one pixel produced.
#[derive(Clone, Copy, Debug, Default)]
struct PixelOut {
    radiance: Vec3,
    std_error: Vec3,
    position: Vec3,
    normal: Vec3,
    hit: bool,
    shadow_rays: u64,
}

/// The shading frame at a hit.
struct Surface {
    /// World-space point.
    p: Vec3,
    /// Geometric normal (unit, as wound).
    ng: Vec3,
    /// Shading normal, flipped towards the viewer.
    n: Vec3,
    /// Unit mirror direction `reflect(−v, n)`.
    r: Vec3,
    kd: Vec3,
    ks: Vec3,
    gloss: f32,
    /// Whether shadows fall on it (false for a caster-only mesh).
    receives: bool,
}

impl<'a> Renderer<'a> {
    /// Validates `scene` and `env` and builds the BVH over every triangle and the
    /// environment's alias table.
    pub fn new(scene: &'a Scene, env: &'a CubeMap) -> Result<Renderer<'a>, ReferenceError> {
        let cam = &scene.camera;
        if cam.width == 0 || cam.height == 0 {
            return Err(ReferenceError::Camera(format!(
                "image size {}×{} has no pixels",
                cam.width, cam.height
            )));
        }
        let (right, up, forward) = cam.basis();
        let fov_ok = cam.fov_y_deg > 0.0 && cam.fov_y_deg < 180.0;
        if !(right.is_finite() && up.is_finite() && forward.is_finite() && fov_ok) {
            return Err(ReferenceError::Camera(format!(
                "origin {}, target {}, up {}, fov {}° do not define a view \
                 (origin = target, up parallel to the view, or fov outside (0°, 180°))",
                cam.origin, cam.target, cam.up, cam.fov_y_deg
            )));
        }
        let start = Instant::now();
        let sampler = EnvSampler::new(env)?;
        let accel = Accel::new(scene)?;
        // Shadow rays see only the casters (a receiver-only mesh casts no shadow).
        let casters = if scene.meshes.iter().all(|m| m.shadows.casts()) {
            None
        } else {
            Some(Accel::of_meshes(scene, |m| m.shadows.casts())?)
        };
        Ok(Renderer {
            scene,
            env,
            accel,
            casters,
            sampler,
            setup_seconds: start.elapsed().as_secs_f64(),
        })
    }

    /// Renders with `settings`.
    pub fn render(&self, settings: &ReferenceSettings) -> Result<ReferenceImage, ReferenceError> {
        self.render_with_progress(settings, &|_| {})
    }

    /// Renders with `settings`, calling `progress` (from worker threads) after every row.
    pub fn render_with_progress(
        &self,
        settings: &ReferenceSettings,
        progress: &(dyn Fn(Progress) + Sync),
    ) -> Result<ReferenceImage, ReferenceError> {
        if settings.spp == 0 {
            return Err(ReferenceError::Setting {
                name: "spp",
                message: "at least one sample per pixel is needed".into(),
            });
        }
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(settings.threads)
            .build()
            .map_err(|e| ReferenceError::Threads {
                threads: settings.threads,
                message: e.to_string(),
            })?;
        let (w, h) = (
            self.scene.camera.width as usize,
            self.scene.camera.height as usize,
        );
        let done = AtomicUsize::new(0);
        let start = Instant::now();
        let rows: Vec<Vec<PixelOut>> = pool.install(|| {
            (0..h)
                .into_par_iter()
                .map(|j| {
                    let row = (0..w).map(|i| self.pixel(i, j, settings)).collect();
                    let rows_done = done.fetch_add(1, Ordering::Relaxed) + 1;
                    progress(Progress {
                        rows_done,
                        rows_total: h,
                    });
                    row
                })
                .collect()
        });
        let render_seconds = start.elapsed().as_secs_f64();

        let mut image = RgbImage::filled(w, h, Vec3::ZERO);
        let mut position = image.clone();
        let mut normal = image.clone();
        let mut std_error = image.clone();
        let mut hit = vec![false; w * h];
        let mut shadow_rays = 0u64;
        for (k, px) in rows.iter().flatten().enumerate() {
            image.data[k] = px.radiance;
            position.data[k] = px.position;
            normal.data[k] = px.normal;
            std_error.data[k] = px.std_error;
            hit[k] = px.hit;
            shadow_rays += px.shadow_rays;
        }
        let primary_rays = (w * h) as u64;
        let rays_traced = primary_rays + shadow_rays;
        Ok(ReferenceImage {
            image,
            aovs: Aovs {
                position,
                normal,
                hit,
                std_error,
            },
            stats: RenderStats {
                width: w,
                height: h,
                spp: settings.spp,
                triangles: self.accel.triangle_count(),
                primary_rays,
                shadow_rays,
                rays_traced,
                setup_seconds: self.setup_seconds,
                render_seconds,
                rays_per_second: rays_traced as f64 / render_seconds.max(1e-9),
            },
        })
    }

    /// Environment radiance `L(ω)`: the texel that `ω` falls in.
    #[inline]
    fn radiance(&self, w: Vec3) -> Vec3 {
        self.env.data[self.sampler.lookup(w).0]
    }

    /// Whether direction `w` is unoccluded from the surface point (a shadow ray to the
    /// distant environment, started off the surface).
    #[inline]
    fn visible(&self, s: &Surface, w: Vec3, settings: &ReferenceSettings) -> bool {
        let casters = self.casters.as_ref().unwrap_or(&self.accel);
        !settings.visibility
            || !s.receives
            || !casters.occluded(offset_origin(s.p, s.ng, w), w, 0.0)
    }

    /// The shading frame at a primary hit seen along `d`.
    fn surface(&self, hit: &crate::accel::Hit, d: Vec3) -> Surface {
        let mesh = &self.scene.meshes[hit.mesh];
        let [i0, i1, i2] = mesh.indices[hit.tri].map(|i| i as usize);
        let (b1, b2) = (hit.b1, hit.b2);
        let b0 = 1.0 - b1 - b2;
        let [p0, p1, p2] = [i0, i1, i2].map(|i| mesh.positions[i]);
        let p = p0 * b0 + p1 * b1 + p2 * b2;
        let ng = (p1 - p0).cross(p2 - p0).normalize();
        let ns = mesh.normals[i0] * b0 + mesh.normals[i1] * b1 + mesh.normals[i2] * b2;
        let ns = if ns.is_finite() && ns.length_squared() > 1e-12 {
            ns.normalize()
        } else {
            ng
        };
        let v = -d;
        let n = if ns.dot(v) < 0.0 { -ns } else { ns };
        let r = (2.0 * n.dot(v) * n - v).normalize();
        Surface {
            p,
            ng,
            n,
            r,
            kd: mesh.kd_at(hit.tri, b1, b2),
            ks: mesh.material.ks,
            gloss: mesh.material.gloss,
            receives: mesh.shadows.receives(),
        }
    }

    /// Shades pixel `(i, j)`.
    fn pixel(&self, i: usize, j: usize, settings: &ReferenceSettings) -> PixelOut {
        let cam = &self.scene.camera;
        let (o, d) = cam.ray(i as f32 + 0.5, j as f32 + 0.5);
        let Some(hit) = self.accel.intersect(o, d, 0.0, f32::INFINITY) else {
            let radiance = if settings.show_background {
                self.radiance(d)
            } else {
                Vec3::ZERO
            };
            return PixelOut {
                radiance,
                ..PixelOut::default()
            };
        };
        let s = self.surface(&hit, d);
        let mut out = PixelOut {
            position: s.p,
            normal: s.n,
            hit: true,
            ..PixelOut::default()
        };

        // The perfect mirror (g = 1): one deterministic ray along r.
        let mut mirror = Vec3::ZERO;
        let is_mirror = s.gloss >= 1.0;
        if is_mirror && s.ks.max_element() > 0.0 && s.n.dot(s.r) > 0.0 {
            out.shadow_rays += settings.visibility as u64;
            if self.visible(&s, s.r, settings) {
                mirror = s.ks * self.radiance(s.r);
            }
        }

        let mut rng = pixel_rng(settings.seed, (j * cam.width as usize + i) as u64);
        let mut sum = [0.0f64; 3];
        let mut sum_sq = [0.0f64; 3];
        for _ in 0..settings.spp {
            let f = self.sample(&s, is_mirror, settings, &mut rng, &mut out);
            for c in 0..3 {
                let x = f[c] as f64;
                sum[c] += x;
                sum_sq[c] += x * x;
            }
        }
        let n = settings.spp as f64;
        let mean = Vec3::from_array(sum.map(|x| (x / n) as f32));
        out.radiance = mean + mirror;
        out.std_error = if settings.spp > 1 {
            Vec3::from_array(std::array::from_fn(|c| {
                let var = ((sum_sq[c] - sum[c] * sum[c] / n) / (n - 1.0)).max(0.0);
                (var / n).sqrt() as f32
            }))
        } else {
            Vec3::NAN
        };
        out
    }

    /// One sample of the two Monte Carlo terms (diffuse, and glossy unless a mirror).
    fn sample(
        &self,
        s: &Surface,
        is_mirror: bool,
        settings: &ReferenceSettings,
        rng: &mut Pcg32,
        out: &mut PixelOut,
    ) -> Vec3 {
        let diffuse = s.kd.max_element() > 0.0;
        let glossy = !is_mirror && s.ks.max_element() > 0.0;
        if !diffuse && !glossy {
            return Vec3::ZERO;
        }
        let exponent = pemlight_core::model::Lobe::from_gloss(s.gloss).exponent() as f32;
        let strategy = settings.strategy;
        let mis = strategy == Strategy::Mis;
        let mut f = Vec3::ZERO;

        if strategy != Strategy::MaterialOnly {
            let (w, pe, texel) = self.sampler.sample(rng);
            let cos = s.n.dot(w);
            let le = self.env.data[texel];
            if cos > 0.0 && pe > 0.0 && le != Vec3::ZERO {
                // Σ_terms weight · BSDF-lobe value, each lobe with its own MIS weight.
                let mut lobe = Vec3::ZERO;
                if diffuse {
                    let pc = cosine_pdf(s.n, w);
                    let wt = if mis { balance_heuristic(pe, pc) } else { 1.0 };
                    lobe += s.kd * (pc * wt);
                }
                if glossy {
                    let pp = phong_pdf(s.r, exponent, w);
                    let wt = if mis { balance_heuristic(pe, pp) } else { 1.0 };
                    lobe += s.ks * (pp * wt);
                }
                if lobe != Vec3::ZERO {
                    out.shadow_rays += settings.visibility as u64;
                    if self.visible(s, w, settings) {
                        f += le * lobe / pe;
                    }
                }
            }
        }

        if strategy != Strategy::EnvironmentOnly {
            if diffuse {
                // kd·L·(n·ω)/π over the density (n·ω)/π: the estimate is kd·L·weight.
                let (w, pc) = sample_cosine(s.n, uniform(rng), uniform(rng));
                let le = self.radiance(w);
                if pc > 0.0 && le != Vec3::ZERO {
                    let wt = if mis {
                        balance_heuristic(pc, self.sampler.pdf(w))
                    } else {
                        1.0
                    };
                    out.shadow_rays += settings.visibility as u64;
                    if self.visible(s, w, settings) {
                        f += le * s.kd * wt;
                    }
                }
            }
            if glossy {
                // ks·L·K_s over the density K_s: the estimate is ks·L·weight, zero below the
                // horizon of n.
                let (w, pp) = sample_phong(s.r, exponent, uniform(rng), uniform(rng));
                let le = self.radiance(w);
                if pp > 0.0 && s.n.dot(w) > 0.0 && le != Vec3::ZERO {
                    let wt = if mis {
                        balance_heuristic(pp, self.sampler.pdf(w))
                    } else {
                        1.0
                    };
                    out.shadow_rays += settings.visibility as u64;
                    if self.visible(s, w, settings) {
                        f += le * s.ks * wt;
                    }
                }
            }
        }
        f
    }
}

#[cfg(test)]
mod unit_tests {
    use super::*;

    #[test]
    fn pixel_streams_differ_between_pixels_and_seeds() {
        use rand::Rng;
        let a = pixel_rng(0, 0).next_u64();
        let b = pixel_rng(0, 1).next_u64();
        let c = pixel_rng(1, 0).next_u64();
        assert!(a != b && a != c && b != c);
        assert_eq!(a, pixel_rng(0, 0).next_u64());
    }
}
