//! The Monte Carlo reference renderer of docs/design.md's shading models: the paper's
//! Phong model and glTF's metallic-roughness model with sheen.
//!
//! For the first surface point `x` seen through each pixel, with shading normal `n`, view
//! direction `v` and mirror direction `r = reflect(−v, n)`, it estimates, for a **Phong**
//! material,
//!
//! ```text
//! L_o = kd·∫_{n·ω>0} L(ω) V(x,ω) (n·ω)/π dω  +  ks·∫_{n·ω>0} L(ω) V(x,ω) K_s(r,ω) dω
//! K_s(r, ω) = (s+1)/(2π)·max(0, r·ω)^s,  s = 1/(1 − g)
//! ```
//!
//! and for a **glTF** material, lobe by lobe (diffuse, specular, sheen of
//! [`pemlight_core::model::pbr::brdf`], each with the sheen's albedo scaling),
//!
//! ```text
//! L_o = L_e + Σ_lobes min(S_lobe, ao·U_lobe)
//! S_lobe = ∫_{n·ω>0} L(ω) V(x,ω) f_lobe(v, ω) (n·ω) dω     U_lobe = the same with V ≡ 1
//! ```
//!
//! with exact binary visibility `V` (a shadow ray against every mesh of the scene that casts
//! shadows) and no interreflection: occluded directions are black, as in the paper. `g = 1`
//! (Phong) and roughness 0 (glTF) are the perfect mirror, evaluated with one deterministic
//! ray along r: `ks·L(r)·V(x, r)`, respectively `mirror_reflectance·L(r)·V(x, r)`, where
//! `n·r > 0`. `L_e` is the glTF material's emission, added unshadowed; `ao` is its
//! occlusion texture, which darkens only what the shadow rays do not
//! ([`pemlight_core::regions::pbr`]: the real-time method's rule).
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
//!   to zero length the geometric normal stands in), bent by a glTF material's normal
//!   texture ([`Mesh::shading_normal`]), then put on the side of the triangle the viewer
//!   sees and tilted to grazing where they still face away, at silhouettes
//!   ([`pemlight_core::scene::two_sided_normal`], two-sided surfaces);
//! - textures (base colour, metallic-roughness, normal, occlusion, emission, sheen) are read
//!   at MIP level 0 with their sampler's magnification filter ([`Mesh::surface_at`] at LOD
//!   0): the reference point-samples each texture at the hit, and its pixel filter averages
//!   the hits, so a texture finer than the pixels is averaged by the box filter's samples
//!   rather than by a MIP level;
//! - alpha masks: a point of a glTF material in `AlphaMode::Mask` whose alpha (factor times
//!   the base-colour texture) is below the cutoff is not there: primary and shadow rays pass
//!   through it ([`Accel::intersect_where`]); scenes without masks trace as before;
//! - `L(ω)` is the environment cube map's texel in direction `ω`, piecewise constant (see
//!   [`crate::sampling`]); the cube map is taken as placed, its rotation and scale already
//!   applied by the loader;
//! - a primary ray that hits nothing shows `L(ω)` or black ([`ReferenceSettings::show_background`]).
//!
//! Estimator, Phong: each sample draws one direction from the environment, one from the
//! cosine lobe (for the `kd` term) and one from the Phong lobe (for the `ks` term), and
//! combines them per term by the balance heuristic (multi-sample MIS, Veach 1997 §9.2): the
//! environment sample counts towards both terms with weights `p_env/(p_env + p_cos)` and
//! `p_env/(p_env + p_phong)`, each lobe sample towards its own term with the complementary
//! weight. As every density is positive wherever its term's integrand is (the environment
//! density has a uniform floor), the weights of each term sum to one and the estimator is
//! unbiased; [`Strategy`] switches to a single strategy for tests.
//!
//! Estimator, glTF (`render/gltf.rs`): the same scheme with the cosine serving the diffuse
//! and sheen lobes and the GGX visible normals the specular one. The occlusion rule is
//! applied after averaging: per pixel and lobe the samples' shadowed radiance and their
//! `ao·unshadowed` radiance (the same directions, without the shadow ray) are summed apart,
//! and the pixel takes the per-channel minimum of the two means. With the box filter each sample's primary
//! hit has its own `ao`, which multiplies that sample's unshadowed radiance before the sum.
//! Without an occlusion texture (`ao = 1`) every sample's shadowed radiance is at most its
//! unshadowed one, so the minimum is the shadowed mean.
//!
//! Determinism: pixel `(i, j)` draws from its own PCG32 stream, seeded by `(seed, j·W + i)`,
//! and accumulates its samples in a fixed order, so the image is bit-identical for a given
//! seed whatever the number of threads.

mod gltf;

use crate::accel::{offset_origin, Accel, Hit};
use crate::sampling::{
    balance_heuristic, cosine_pdf, phong_pdf, sample_cosine, sample_phong, uniform, EnvSampler,
    SamplingError,
};
use glam::{DVec3, Vec3};
use gltf::{GltfSurface, LobeSample, LOBES};
use pemlight_core::image_io::RgbImage;
use pemlight_core::scene::material::AlphaMode;
use pemlight_core::scene::surface::SurfacePoint;
use pemlight_core::scene::{Mesh, Scene};
use pemlight_core::CubeMap;
use rand_pcg::Pcg32;
use rayon::prelude::*;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

#[cfg(test)]
mod gltf_tests;
#[cfg(test)]
mod tests;

/// Which sampling strategies the estimator uses.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Strategy {
    /// Environment and material lobes combined by the balance heuristic (the default).
    #[default]
    Mis,
    /// Environment samples only (weight 1 for every term).
    EnvironmentOnly,
    /// The material's own samples only (weight 1): cosine-lobe samples for Phong's `kd` and
    /// for glTF's diffuse and sheen lobes, Phong-lobe samples for `ks`, GGX visible-normal
    /// samples for glTF's specular lobe.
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
    /// its visibility error (`--no-visibility`). A glTF occlusion texture still applies
    /// there: each lobe is `min(U, ao·U) = ao·U`, as the real-time method computes it with
    /// every visibility 1.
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
    /// Per scene mesh: whether its material is alpha-masked (its hits are filtered).
    masked: Vec<bool>,
    /// Whether any mesh is (else rays are traced without a hit filter).
    any_masked: bool,
    /// Which glTF lobes contribute (diffuse, specular, sheen): all of them, except in tests
    /// that isolate one lobe.
    lobes: [bool; LOBES],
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
    /// The material there.
    shading: Shading,
    /// Whether shadows fall on it (false for a caster-only mesh).
    receives: bool,
}

/// A Phong material at a point.
#[derive(Clone, Copy, Debug)]
struct PhongPoint {
    kd: Vec3,
    ks: Vec3,
    gloss: f32,
}

/// The material at a hit, by model.
enum Shading {
    Phong(PhongPoint),
    Gltf(GltfSurface),
}

/// What a pixel's samples add up to.
#[derive(Default)]
struct PixelAcc {
    /// Every sample's value outside the occlusion rule (misses, Phong hits, emission): all of
    /// a pixel without glTF hits.
    plain: Moments,
    /// Sums over the samples of each glTF lobe's shadowed radiance, per channel.
    shadowed: [DVec3; LOBES],
    /// Sums of each glTF lobe's `ao · unshadowed` radiance.
    occluded: [DVec3; LOBES],
    /// From the first glTF sample on: the moments of every sample's total for each choice of
    /// branch per lobe (bit i set: lobe i's occluded branch), so that the standard error is
    /// that of the estimate the minimum picks. Before it, every total equals `plain`, so the
    /// first glTF sample starts them as copies of it.
    totals: Option<Box<[Moments; 1 << LOBES]>>,
}

impl PixelAcc {
    /// A sample outside the occlusion rule.
    fn add_plain(&mut self, f: Vec3) {
        self.plain.add(f);
        if let Some(t) = &mut self.totals {
            for m in t.iter_mut() {
                m.add(f);
            }
        }
    }

    /// A sample of a glTF hit: `plain` (its emission) and its lobes.
    fn add_gltf(&mut self, plain: Vec3, l: &LobeSample) {
        let before = &self.plain;
        let totals = self
            .totals
            .get_or_insert_with(|| Box::new(std::array::from_fn(|_| before.clone())));
        self.plain.add(plain);
        for i in 0..LOBES {
            self.shadowed[i] += l.shadowed[i].as_dvec3();
            self.occluded[i] += l.occluded[i].as_dvec3();
        }
        for (c, m) in totals.iter_mut().enumerate() {
            let mut f = plain;
            for i in 0..LOBES {
                f += if c >> i & 1 == 1 {
                    l.occluded[i]
                } else {
                    l.shadowed[i]
                };
            }
            m.add(f);
        }
    }

    /// The pixel's value and standard error over `n` samples: the plain mean plus, per lobe
    /// and channel, the smaller of the shadowed and the `ao · unshadowed` means.
    fn finish(&self, n: u32) -> (Vec3, Vec3) {
        let Some(totals) = &self.totals else {
            return (self.plain.mean(n), self.plain.std_error(n));
        };
        let (mut value, mut error) = (Vec3::ZERO, Vec3::ZERO);
        for ch in 0..3 {
            let mut sum = self.plain.sum[ch];
            let mut combo = 0;
            for i in 0..LOBES {
                let (s, o) = (self.shadowed[i][ch], self.occluded[i][ch]);
                if o < s {
                    combo |= 1 << i;
                    sum += o;
                } else {
                    sum += s;
                }
            }
            value[ch] = (sum / n as f64) as f32;
            error[ch] = totals[combo].std_error(n)[ch];
        }
        (value, error)
    }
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
        let masked: Vec<bool> = scene
            .meshes
            .iter()
            .map(|m| matches!(m.material.alpha_mode(), AlphaMode::Mask { .. }))
            .collect();
        Ok(Renderer {
            scene,
            env,
            accel,
            casters,
            sampler,
            any_masked: masked.iter().any(|&m| m),
            masked,
            lobes: [true; LOBES],
            setup_seconds: start.elapsed().as_secs_f64(),
        })
    }

    /// Keeps only the glTF lobes marked in `lobes` (diffuse, specular, sheen): how the
    /// tests isolate one lobe. The sampling is unchanged (each term's weights still sum to
    /// one), so each lobe's image is its own unbiased estimate.
    #[cfg(test)]
    pub(crate) fn only_lobes(mut self, lobes: [bool; LOBES]) -> Self {
        self.lobes = lobes;
        self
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

    /// Whether the candidate hit `h` is there: false at points of an alpha-masked material
    /// whose alpha is below its cutoff.
    #[inline]
    fn present(&self, h: &Hit) -> bool {
        !self.masked[h.mesh] || gltf::alpha_keeps(&self.scene.meshes[h.mesh], h.tri, h.b1, h.b2)
    }

    /// The closest hit of a primary ray, through alpha-masked points.
    #[inline]
    fn intersect(&self, o: Vec3, d: Vec3) -> Option<Hit> {
        if self.any_masked {
            self.accel
                .intersect_where(o, d, 0.0, f32::INFINITY, |h| self.present(h))
        } else {
            self.accel.intersect(o, d, 0.0, f32::INFINITY)
        }
    }

    /// Whether direction `w` is unoccluded from the surface point (a shadow ray to the
    /// distant environment, started off the surface, through alpha-masked points).
    #[inline]
    fn visible(&self, s: &Surface, w: Vec3, settings: &ReferenceSettings) -> bool {
        if !settings.visibility || !s.receives {
            return true;
        }
        let casters = self.casters.as_ref().unwrap_or(&self.accel);
        let o = offset_origin(s.p, s.ng, w);
        if self.any_masked {
            !casters.occluded_where(o, w, 0.0, |h| self.present(h))
        } else {
            !casters.occluded(o, w, 0.0)
        }
    }

    /// The shading frame at a primary hit seen along `d`.
    fn surface(&self, hit: &Hit, d: Vec3) -> Surface {
        let mesh = &self.scene.meshes[hit.mesh];
        let [i0, i1, i2] = mesh.indices[hit.tri].map(|i| i as usize);
        let (b1, b2) = (hit.b1, hit.b2);
        let b0 = 1.0 - b1 - b2;
        let [p0, p1, p2] = [i0, i1, i2].map(|i| mesh.positions[i]);
        let p = p0 * b0 + p1 * b1 + p2 * b2;
        let ng = (p1 - p0).cross(p2 - p0).normalize();
        let attrs = mesh.attributes_at(hit.tri, b1, b2);
        let ns = attrs.normal;
        // The interpolated normal (bent by a normal texture), or the geometric normal where
        // the vertex normals cancel.
        let ns = match mesh.shading_normal(&attrs, 0.0) {
            n if ns.is_finite() && ns.length_squared() > 1e-12 && n != Vec3::ZERO => n,
            _ => ng,
        };
        let v = -d;
        let n = pemlight_core::scene::two_sided_normal(ns, ng, v);
        let r = (2.0 * n.dot(v) * n - v).normalize();
        let shading = match mesh.surface_at(&attrs, 0.0) {
            SurfacePoint::Phong { kd, ks, gloss } => Shading::Phong(PhongPoint { kd, ks, gloss }),
            SurfacePoint::Pbr {
                point,
                occlusion,
                emissive,
                ..
            } => Shading::Gltf(GltfSurface::new(point, occlusion, emissive, n, v)),
        };
        Surface {
            p,
            ng,
            n,
            r,
            shading,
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

    /// The Phong mirror term (g = 1) at `s`: one deterministic ray along r.
    fn mirror(
        &self,
        s: &Surface,
        m: &PhongPoint,
        settings: &ReferenceSettings,
        out: &mut PixelOut,
    ) -> Vec3 {
        if m.gloss >= 1.0 && m.ks.max_element() > 0.0 && s.n.dot(s.r) > 0.0 {
            out.shadow_rays += settings.visibility as u64;
            if self.visible(s, s.r, settings) {
                return m.ks * self.radiance(s.r);
            }
        }
        Vec3::ZERO
    }

    /// Pixel `(i, j)` with every sample through its centre ([`PixelFilter::Center`]).
    fn pixel_centre(&self, i: usize, j: usize, settings: &ReferenceSettings) -> PixelOut {
        let cam = &self.scene.camera;
        let (o, d) = cam.ray(i as f32 + 0.5, j as f32 + 0.5);
        let Some(hit) = self.intersect(o, d) else {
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
        let mut rng = self.rng(i, j, settings);
        let mut acc = PixelAcc::default();
        match &s.shading {
            Shading::Phong(m) => {
                let mirror = self.mirror(&s, m, settings, &mut out);
                let is_mirror = m.gloss >= 1.0;
                for _ in 0..settings.spp {
                    acc.add_plain(self.sample(&s, m, is_mirror, settings, &mut rng, &mut out));
                }
                let (value, error) = acc.finish(settings.spp);
                out.radiance = value + mirror;
                out.std_error = error;
            }
            Shading::Gltf(g) => {
                // The mirror is deterministic: traced once, part of every sample.
                let mirror = self.gltf_mirror(&s, g, settings, &mut out.shadow_rays);
                for _ in 0..settings.spp {
                    let mut l = self.gltf_sample(&s, g, settings, &mut rng, &mut out.shadow_rays);
                    l.add(&mirror);
                    acc.add_gltf(g.emissive, &l);
                }
                (out.radiance, out.std_error) = acc.finish(settings.spp);
            }
        }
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
        if let Some(hit) = self.intersect(o, d) {
            let s = self.surface(&hit, d);
            out.position = s.p;
            out.normal = s.n;
        }
        let mut rng = self.rng(i, j, settings);
        let mut acc = PixelAcc::default();
        let mut hits = 0u32;
        for k in 0..settings.spp {
            let (u, v) = jitter(k, settings.spp, uniform(&mut rng), uniform(&mut rng));
            let (o, d) = cam.ray(i as f32 + u, j as f32 + v);
            let Some(hit) = self.intersect(o, d) else {
                acc.add_plain(self.miss(d, settings));
                continue;
            };
            hits += 1;
            let s = self.surface(&hit, d);
            match &s.shading {
                Shading::Phong(m) => {
                    let mirror = self.mirror(&s, m, settings, &mut out);
                    let f = self.sample(&s, m, m.gloss >= 1.0, settings, &mut rng, &mut out);
                    acc.add_plain(mirror + f);
                }
                Shading::Gltf(g) => {
                    let mut l = self.gltf_mirror(&s, g, settings, &mut out.shadow_rays);
                    l.add(&self.gltf_sample(&s, g, settings, &mut rng, &mut out.shadow_rays));
                    acc.add_gltf(g.emissive, &l);
                }
            }
        }
        out.coverage = hits as f32 / settings.spp as f32;
        (out.radiance, out.std_error) = acc.finish(settings.spp);
        out
    }

    /// One sample of the two Monte Carlo terms of a Phong point (diffuse, and glossy unless a
    /// mirror).
    fn sample(
        &self,
        s: &Surface,
        m: &PhongPoint,
        is_mirror: bool,
        settings: &ReferenceSettings,
        rng: &mut Pcg32,
        out: &mut PixelOut,
    ) -> Vec3 {
        let diffuse = m.kd.max_element() > 0.0;
        let glossy = !is_mirror && m.ks.max_element() > 0.0;
        if !diffuse && !glossy {
            return Vec3::ZERO;
        }
        let exponent = pemlight_core::model::Lobe::from_gloss(m.gloss).exponent() as f32;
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
                    lobe += m.kd * (pc * wt);
                }
                if glossy {
                    let pp = phong_pdf(s.r, exponent, w);
                    let wt = if mis { balance_heuristic(pe, pp) } else { 1.0 };
                    lobe += m.ks * (pp * wt);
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
                        f += le * m.kd * wt;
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
                        f += le * m.ks * wt;
                    }
                }
            }
        }
        f
    }
}

/// Running sums of a pixel's sample values, per channel, in f64.
#[derive(Clone, Default)]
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
