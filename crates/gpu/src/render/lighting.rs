//! The once-per-environment half of the pipeline (docs/design.md "Pipeline" steps 1–2): the
//! median-cut lights, their PEMs on the GPU and the calibration λ(g) of the pyramid, bundled
//! so that several renderers (say, `--shadows pem` beside its baselines) share one build.

use super::error::RenderError;
use crate::context::GpuContext;
use crate::error::GpuError;
use crate::pem::{GpuSparsePems, PemFormat};
use pemlight_core::median_cut::{median_cut, LightSet, SplitMode};
use pemlight_core::model::Lobe;
use pemlight_core::pem::{calibrate, Calibration, FilterKind, PyramidSpec, Weighting};
use pemlight_core::regions::ggx::GgxCube;
use pemlight_core::regions::{glossy::prefilter_phong, region_lights, RegionLight};
use pemlight_core::CubeMap;
use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock};

/// The texel weighting of the pyramids the renderer builds: solid-angle weights conserve
/// each region's energy through the levels (`pemlight_core::pem::energy_drift`), where the
/// paper's plain 2×2 mean lets a light at a cube corner gain energy.
pub const WEIGHTING: Weighting = Weighting::SolidAngle;

/// Lights, PEMs and calibration of one environment.
pub struct Lighting {
    /// The (unmasked) environment cube: what misses show, and the source of the PEMs.
    pub cube: CubeMap,
    /// The median-cut regions and their lights, in PEM order.
    pub lights: LightSet,
    /// The N PEMs, stored sparsely ([`crate::pem::sparse`]).
    pub pems: GpuSparsePems,
    /// λ(g) of the pyramid: `calibration.level_for_gloss(g)` is the MIP level of glossiness g.
    pub calibration: Calibration,
    /// The pyramid's filter, weighting and precision.
    pub spec: PyramidSpec,
    /// Each region's vector irradiance, mean radiance and corners, in light order (the
    /// regions method, [`pemlight_core::regions`]).
    pub regions: Vec<RegionLight>,
    /// Prefiltered unshadowed glossy lobes `U_s`, by the bits of the exponent s, made on
    /// first use ([`Lighting::prefiltered`]).
    prefiltered: Mutex<HashMap<u64, Arc<CubeMap>>>,
    /// The environment prefiltered with the GGX lobe at a ladder of roughness values, made
    /// on first use ([`Lighting::ggx`]).
    ggx: OnceLock<Arc<GgxCube>>,
    /// The ladder on the device, uploaded on first use ([`Lighting::gpu_ggx`]).
    gpu_ggx: Mutex<Option<Arc<super::material::GpuGgxCube>>>,
}

impl std::fmt::Debug for Lighting {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Lighting")
            .field("face_size", &self.cube.size)
            .field("lights", &self.lights.lights.len())
            .field("spec", &self.spec)
            .finish_non_exhaustive()
    }
}

impl Lighting {
    /// Cuts `cube` into `n` regions (`split`), builds their PEMs with `filter` on the GPU in
    /// `format`, and calibrates the pyramid at the cube's face size.
    ///
    /// The face size is checked before the median cut (`--face`, a power of two within the
    /// device's texture dimension); the sparse PEMs put no limit on N beyond their buffers'
    /// bytes, which the build checks against the device's storage-binding limit.
    pub fn new(
        ctx: &GpuContext,
        cube: CubeMap,
        n: usize,
        split: SplitMode,
        filter: &FilterKind,
        format: PemFormat,
    ) -> Result<Lighting, RenderError> {
        let max_dim = ctx.device.limits().max_texture_dimension_2d as usize;
        if !cube.size.is_power_of_two() {
            return Err(GpuError::FaceNotPowerOfTwo { face: cube.size }.into());
        }
        if cube.size > max_dim {
            return Err(GpuError::FaceExceedsLimit {
                face: cube.size,
                limit: "max_texture_dimension_2d",
                value: max_dim as u64,
                needed: cube.size as u64,
                max_face: 1 << max_dim.max(1).ilog2(),
            }
            .into());
        }
        if n == 0 {
            return Err(GpuError::NoLights.into());
        }
        let lights = median_cut(&cube, n, split)?;
        let spec = PyramidSpec {
            taps: filter.taps(),
            weighting: WEIGHTING,
            storage: format.storage(),
        };
        let pems = GpuSparsePems::build(ctx, &cube, &lights.region_map(), n, &spec, format)?;
        // λ(g) depends only on the face size, the taps and the weighting (and the code, which
        // the cache key's fingerprint covers): tens of seconds at face 256, so it is cached
        // on disk (pemlight_core::cache).
        let key = format!(
            "face={} taps={:?} weighting={:?}",
            cube.size, spec.taps, spec.weighting
        );
        let calibration = pemlight_core::cache::get_or_compute(None, "calibration", &key, || {
            calibrate(cube.size, &spec.taps, spec.weighting)
        });
        let regions = region_lights(&cube, &lights);
        Ok(Lighting {
            cube,
            lights,
            pems,
            calibration,
            spec,
            regions,
            prefiltered: Mutex::new(HashMap::new()),
            ggx: OnceLock::new(),
            gpu_ggx: Mutex::new(None),
        })
    }

    /// `U_s`, the environment prefiltered with the Phong lobe of `lobe`
    /// ([`prefilter_phong`]), computed once per exponent and shared by every renderer and
    /// material of this lighting.
    pub fn prefiltered(&self, lobe: Lobe) -> Arc<CubeMap> {
        let key = lobe.exponent().to_bits();
        let cached = self
            .prefiltered
            .lock()
            .ok()
            .and_then(|m| m.get(&key).cloned());
        if let Some(c) = cached {
            return c;
        }
        let cube = Arc::new(prefilter_phong(&self.cube, lobe));
        if let Ok(mut m) = self.prefiltered.lock() {
            m.insert(key, cube.clone());
        }
        cube
    }

    /// The environment prefiltered with the GGX lobe ([`GgxCube`]), computed once and shared
    /// by every renderer and glTF material of this lighting.
    pub fn ggx(&self) -> Arc<GgxCube> {
        self.ggx
            .get_or_init(|| Arc::new(GgxCube::new(&self.cube)))
            .clone()
    }

    /// The GGX ladder on the device (computed and uploaded once, shared by every renderer of
    /// this lighting).
    pub(crate) fn gpu_ggx(
        &self,
        ctx: &GpuContext,
    ) -> Result<Arc<super::material::GpuGgxCube>, RenderError> {
        let mut slot = self.gpu_ggx.lock().map_err(|_| {
            RenderError::from(GpuError::InvalidInput {
                parameter: "lighting",
                reason: "the GGX ladder's lock was poisoned by a panic".into(),
            })
        })?;
        if let Some(g) = slot.as_ref() {
            return Ok(g.clone());
        }
        let g = Arc::new(super::material::upload_ggx_cube(ctx, &self.ggx())?);
        *slot = Some(g.clone());
        Ok(g)
    }

    /// The tables the glTF lobes read ([`super::material::GpuTables`]).
    pub fn tables(&self) -> super::material::GpuTables {
        let ladder: Vec<f32> = pemlight_core::regions::ggx::ladder(self.cube.size)
            .iter()
            .map(|s| s.1)
            .collect();
        super::material::GpuTables::new(&ladder, &self.ggx_levels())
    }

    /// The PEM levels of a GGX lobe of perceptual roughness `j/(S − 1)` for each node j of
    /// the albedo tables' grid (S = [`pemlight_core::model::tables::TABLE_SIZE`]):
    /// `(calibrated, shares)`, the calibrated level of the lobe's equivalent Phong exponent
    /// ([`pemlight_core::model::ggx::equivalent_phong_exponent`]; what the paper's pipeline
    /// looks up) and that level widened for narrow lobes as the Phong shares are
    /// ([`super::regions::share_level`]); node 0 is the mirror. The shader interpolates both
    /// linearly in roughness.
    pub fn ggx_levels(&self) -> (Vec<f32>, Vec<f32>) {
        pemlight_core::model::ggx::node_exponents()
            .iter()
            .map(|&exponent| {
                if exponent.is_infinite() {
                    return (0.0, super::regions::share_level(0.0, Lobe::Mirror));
                }
                let level = self.calibration.level_for_exponent(exponent);
                (
                    level,
                    super::regions::share_level(level, Lobe::Phong { exponent }),
                )
            })
            .unzip()
    }

    /// Number of lights (PEMs).
    pub fn len(&self) -> usize {
        self.lights.lights.len()
    }

    /// Whether there are no lights (never, after [`Lighting::new`]).
    pub fn is_empty(&self) -> bool {
        self.lights.lights.is_empty()
    }
}
