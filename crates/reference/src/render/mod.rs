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
//! - the pixel filter is a box over the pixel square ([`PixelFilter::Box`], the default):
//!   sample `k` of pixel `(i, j)` traces its own primary ray `camera.ray(i + u, j + v)`,
//!   `(u, v)` jittered uniformly in its stratum of the square (an `⌊√spp⌋ × ⌊spp/⌊√spp⌋⌋`
//!   grid; samples beyond the grid uniform over the square), so the pixel converges to the
//!   mean radiance over its square — what the real-time renderer's multisampling resolves
//!   (`--msaa`, the mean of its samples over the pixel). [`PixelFilter::Center`] traces every
//!   sample along `camera.ray(i + 0.5, j + 0.5)` (no anti-aliasing), matching `--msaa 1`;
//! - the AOVs (position, normal) are those of the ray through the pixel centre whatever the
//!   filter; the hit mask is the pixel's coverage, the fraction of its primary rays that hit
//!   a mesh ([`Aovs::coverage`]), and a pixel is in the mask when at least half of them do
//!   ([`Aovs::hit`]; with the centre filter, exactly when the centre ray hits);
//! - shading normals are the interpolated vertex normals (renormalised; where they cancel
//!   to zero length the geometric normal stands in), on the side of the triangle the viewer
//!   sees and tilted to grazing where they still face away, at silhouettes
//!   ([`pemlight_core::scene::two_sided_normal`], two-sided surfaces);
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

/// Where a pixel's primary rays go (`pemlight reference --pixel-filter`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PixelFilter {
    /// Each sample through its own stratified, jittered point of the pixel square: the box
    /// filter that multisampling resolves with (the default).
    #[default]
    Box,
    /// Every sample through the pixel centre: no anti-aliasing (`--msaa 1`'s counterpart).
    Center,
}

impl PixelFilter {
    /// The flag value: `box` or `center`.
    pub fn as_str(self) -> &'static str {
        match self {
            PixelFilter::Box => "box",
            PixelFilter::Center => "center",
        }
    }
}

/// The sub-pixel position of sample `k` of `spp` ([`PixelFilter::Box`]) from two uniform
/// numbers in [0, 1): stratified on an `nx × ny` grid, `nx = ⌊√spp⌋`, `ny = ⌊spp/nx⌋`, the
/// samples beyond the grid uniform over the square. Every stratum has the same area, so the
/// mean of the grid's samples and that of the others both estimate the box integral without
/// bias.
pub fn jitter(k: u32, spp: u32, u: f32, v: f32) -> (f32, f32) {
    let nx = (spp as f64).sqrt().floor().max(1.0) as u32;
    let ny = spp / nx;
    if k >= nx * ny {
        return (u, v);
    }
    let (cx, cy) = (k % nx, k / nx);
    (
        ((cx as f32 + u) / nx as f32).min(1.0 - f32::EPSILON),
        ((cy as f32 + v) / ny as f32).min(1.0 - f32::EPSILON),
    )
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
    /// Where the primary rays go: the box filter by default, or the pixel centre.
    #[serde(default)]
    pub pixel_filter: PixelFilter,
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
            pixel_filter: PixelFilter::Box,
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

/// Per-pixel values beside the radiance: position and normal at the exact pixel centres,
/// coverage and standard error over the pixel's samples.
#[derive(Clone, Debug, PartialEq)]
pub struct Aovs {
    /// World-space position of the point the centre ray hits (metres); zero where it hits
    /// nothing.
    pub position: RgbImage,
    /// Shading normal there, after the two-sided rule (unit); zero where nothing was hit.
    pub normal: RgbImage,
    /// Fraction of the pixel's primary rays that hit a mesh, in [0, 1], row-major: the share
    /// of the pixel square the meshes cover ([`PixelFilter::Box`]), or 0/1 whether the centre
    /// ray hits ([`PixelFilter::Center`]).
    pub coverage: Vec<f32>,
    /// The hit mask: `coverage ≥ ½`, the pixels mostly covered by meshes (with the centre
    /// filter, the pixels whose centre ray hits). The eval compares methods over it.
    pub hit: Vec<bool>,
    /// Standard error of each pixel's Monte Carlo estimate, per channel: the sample standard
    /// deviation over the pixel's samples divided by √spp (the deterministic mirror term of
    /// the centre filter adds none). NaN where spp = 1, which gives no estimate of the
    /// spread. Stratified box-filter samples are not independent, which makes this an upper
    /// bound there.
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
    /// Primary (camera) rays: one per pixel with the centre filter, spp + 1 (the samples'
    /// and the centre ray of the AOVs) with the box filter.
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

/// Checks that every mesh can be shaded: the rules every renderer applies
/// ([`Mesh::validate`]), the error naming the mesh.
pub(crate) fn validate_mesh(mesh: &Mesh) -> Result<(), ReferenceError> {
    mesh.validate().map_err(|message| ReferenceError::Mesh {
        mesh: mesh.name.clone(),
        message,
    })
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
    coverage: f32,
    primary_rays: u64,
    shadow_rays: u64,
}

/// The shading frame at a hit.
struct Surface {
    /// World-space point.
    p: Vec3,
    /// Geometric normal (unit, as wound).
    ng: Vec3,
    /// Shading normal, on the viewer's side ([`pemlight_core::scene::two_sided_normal`]).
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
        let mut coverage = vec![0.0; w * h];
        let mut shadow_rays = 0u64;
        let mut primary_rays = 0u64;
        for (k, px) in rows.iter().flatten().enumerate() {
            image.data[k] = px.radiance;
            position.data[k] = px.position;
            normal.data[k] = px.normal;
            std_error.data[k] = px.std_error;
            coverage[k] = px.coverage;
            shadow_rays += px.shadow_rays;
            primary_rays += px.primary_rays;
        }
        let hit = coverage.iter().map(|&c| c >= 0.5).collect();
        let rays_traced = primary_rays + shadow_rays;
        Ok(ReferenceImage {
            image,
            aovs: Aovs {
                position,
                normal,
                coverage,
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
        let n = pemlight_core::scene::two_sided_normal(ns, ng, v);
        let r = (2.0 * n.dot(v) * n - v).normalize();
        let attrs = mesh.attributes_at(hit.tri, b1, b2);
        let (kd, ks, gloss) = match mesh.surface_at(&attrs, 0.0) {
            pemlight_core::scene::surface::SurfacePoint::Phong { kd, ks, gloss } => (kd, ks, gloss),
            pemlight_core::scene::surface::SurfacePoint::Pbr { point, .. } => {
                (point.diffuse_color(), point.f0(), 1.0 - point.roughness)
            }
        };
        Surface {
            p,
            ng,
            n,
            r,
            kd,
            ks,
            gloss,
            receives: mesh.shadows.receives(),
        }
    }

    /// Shades pixel `(i, j)` with the settings' pixel filter.
    fn pixel(&self, i: usize, j: usize, settings: &ReferenceSettings) -> PixelOut {
        match settings.pixel_filter {
            PixelFilter::Center => self.pixel_centre(i, j, settings),
            PixelFilter::Box => self.pixel_box(i, j, settings),
        }
    }

    /// The random stream of pixel `(i, j)`.
    fn rng(&self, i: usize, j: usize, settings: &ReferenceSettings) -> Pcg32 {
        let w = self.scene.camera.width as usize;
        pixel_rng(settings.seed, (j * w + i) as u64)
    }

    /// Environment radiance seen by a primary ray that misses (or black).
    fn miss(&self, d: Vec3, settings: &ReferenceSettings) -> Vec3 {
        if settings.show_background {
            self.radiance(d)
        } else {
            Vec3::ZERO
        }
    }

    /// The mirror term (g = 1) at `s`: one deterministic ray along r.
    fn mirror(&self, s: &Surface, settings: &ReferenceSettings, out: &mut PixelOut) -> Vec3 {
        if s.gloss >= 1.0 && s.ks.max_element() > 0.0 && s.n.dot(s.r) > 0.0 {
            out.shadow_rays += settings.visibility as u64;
            if self.visible(s, s.r, settings) {
                return s.ks * self.radiance(s.r);
            }
        }
        Vec3::ZERO
    }

    /// Pixel `(i, j)` with every sample through its centre ([`PixelFilter::Center`]).
    fn pixel_centre(&self, i: usize, j: usize, settings: &ReferenceSettings) -> PixelOut {
        let cam = &self.scene.camera;
        let (o, d) = cam.ray(i as f32 + 0.5, j as f32 + 0.5);
        let Some(hit) = self.accel.intersect(o, d, 0.0, f32::INFINITY) else {
            return PixelOut {
                radiance: self.miss(d, settings),
                primary_rays: 1,
                ..PixelOut::default()
            };
        };
        let s = self.surface(&hit, d);
        let mut out = PixelOut {
            position: s.p,
            normal: s.n,
            coverage: 1.0,
            primary_rays: 1,
            ..PixelOut::default()
        };
        let mirror = self.mirror(&s, settings, &mut out);
        let is_mirror = s.gloss >= 1.0;

        let mut rng = self.rng(i, j, settings);
        let mut acc = Moments::default();
        for _ in 0..settings.spp {
            acc.add(self.sample(&s, is_mirror, settings, &mut rng, &mut out));
        }
        out.radiance = acc.mean(settings.spp) + mirror;
        out.std_error = acc.std_error(settings.spp);
        out
    }

    /// Pixel `(i, j)` box-filtered ([`PixelFilter::Box`]): each sample traces its own
    /// jittered primary ray ([`jitter`]) and shades what it hits, or shows the background;
    /// the AOVs come from one more ray through the centre.
    fn pixel_box(&self, i: usize, j: usize, settings: &ReferenceSettings) -> PixelOut {
        let cam = &self.scene.camera;
        let mut out = PixelOut {
            primary_rays: settings.spp as u64 + 1,
            ..PixelOut::default()
        };
        let (o, d) = cam.ray(i as f32 + 0.5, j as f32 + 0.5);
        if let Some(hit) = self.accel.intersect(o, d, 0.0, f32::INFINITY) {
            let s = self.surface(&hit, d);
            out.position = s.p;
            out.normal = s.n;
        }
        let mut rng = self.rng(i, j, settings);
        let mut acc = Moments::default();
        let mut hits = 0u32;
        for k in 0..settings.spp {
            let (u, v) = jitter(k, settings.spp, uniform(&mut rng), uniform(&mut rng));
            let (o, d) = cam.ray(i as f32 + u, j as f32 + v);
            let f = match self.accel.intersect(o, d, 0.0, f32::INFINITY) {
                None => self.miss(d, settings),
                Some(hit) => {
                    hits += 1;
                    let s = self.surface(&hit, d);
                    let mirror = self.mirror(&s, settings, &mut out);
                    mirror + self.sample(&s, s.gloss >= 1.0, settings, &mut rng, &mut out)
                }
            };
            acc.add(f);
        }
        out.coverage = hits as f32 / settings.spp as f32;
        out.radiance = acc.mean(settings.spp);
        out.std_error = acc.std_error(settings.spp);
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

/// Running sums of a pixel's sample values, per channel, in f64.
#[derive(Default)]
struct Moments {
    sum: [f64; 3],
    sum_sq: [f64; 3],
}

impl Moments {
    fn add(&mut self, f: Vec3) {
        for c in 0..3 {
            let x = f[c] as f64;
            self.sum[c] += x;
            self.sum_sq[c] += x * x;
        }
    }

    /// The mean of `n` samples.
    fn mean(&self, n: u32) -> Vec3 {
        Vec3::from_array(self.sum.map(|x| (x / n as f64) as f32))
    }

    /// The standard error of the mean of `n` samples; NaN for one sample.
    fn std_error(&self, n: u32) -> Vec3 {
        if n < 2 {
            return Vec3::NAN;
        }
        let n = n as f64;
        Vec3::from_array(std::array::from_fn(|c| {
            let var = ((self.sum_sq[c] - self.sum[c] * self.sum[c] / n) / (n - 1.0)).max(0.0);
            (var / n).sqrt() as f32
        }))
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
