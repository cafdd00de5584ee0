//! How to render a scene: the settings shared by `pemlight render` and `pemlight reference`
//! that are not part of the geometry (lights, PEM filter, shadows, render mode, display).
//! Each has a documented default ([`RenderSettings::default`]); the scene file's `[render]`
//! and `[shadows]` tables and the command-line flags override them
//! ([`super::file`]).

use crate::median_cut::SplitMode;
use crate::pem::FilterKind;
use crate::tonemap::ToneMapper;
use serde::Deserialize;

/// Default number of lights / PEMs (`--lights`).
pub const DEFAULT_LIGHTS: usize = 64;
/// Default shadow-map size in texels per side (`--shadow-map`).
pub const DEFAULT_SHADOW_MAP_SIZE: u32 = 512;
/// Default memory budget of the shadow maps in MiB (`--shadow-budget`): the moments atlas
/// and the depth pages together. 512 MiB holds 64 lights of 512² maps with contact
/// hardening at full resolution; past that, the largest maps are halved first
/// (`pemlight_core::vsm::atlas`).
pub const DEFAULT_SHADOW_BUDGET_MIB: u32 = 512;
/// Largest `--shadow-budget` in MiB (64 GiB).
pub const MAX_SHADOW_BUDGET_MIB: u32 = 65536;
/// Default light-bleeding reduction of the variance shadow maps (`--bleed`).
pub const DEFAULT_BLEED_REDUCTION: f32 = 0.2;
/// PEMs (and their shadow maps) per pass in the paper's multi-pass mode (paper §5
/// "Performance": "12 PEMs and their corresponding shadow maps per pass").
pub const DEFAULT_PEMS_PER_PASS: usize = 12;

/// Default samples per pixel of the real-time renderer ([`RenderSettings::msaa`]): four, the
/// count every WebGPU device can multisample in `Rgba16Float` and `Depth32Float`, so the
/// default works everywhere and stair-stepped silhouettes become 5 grey levels.
pub const DEFAULT_MSAA: u32 = 4;

/// The sample counts a multisampled target may have (`--msaa`, `render.msaa`).
pub const MSAA_COUNTS: [u32; 4] = [1, 2, 4, 8];

/// How the real-time renderer lights and shadows each region (`--shadows`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ShadowMode {
    /// The default: each region's light computed exactly where it can be
    /// ([`crate::regions`]): the diffuse term from the region's vector irradiance, the
    /// glossy term as the exact unshadowed lobe shared out among the regions by their PEMs;
    /// each region weighted by its variance shadow map.
    #[default]
    Regions,
    /// The paper's pipeline exactly: one variance shadow map per region, blurred by the
    /// region's solid angle, weighting that region's PEM looked up at the diffuse and the
    /// glossy level (`c = Σ_i VIS_i · PEM_i`). Also accepted as `pem`.
    #[serde(alias = "pem")]
    Paper,
    /// No visibility: every PEM unshadowed (plain image-based lighting).
    None,
    /// One direction-independent visibility (ambient occlusion) scaling the unshadowed
    /// lighting: the baseline of the paper's Fig. 6, which ignores where the light comes from.
    Ao,
    /// The N region lights as directional lights (power, direction) with their shadow maps,
    /// without PEMs: the classic many-lights approximation.
    Lights,
}

impl ShadowMode {
    /// Whether the mode reads the per-region shadow maps.
    pub fn uses_shadow_maps(self) -> bool {
        !matches!(self, ShadowMode::None)
    }
}

/// Texel format of the variance shadow maps (`--shadow-format`): the two moments
/// (depth, depth²).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ShadowFormat {
    /// Two 32-bit floats.
    #[default]
    Rg32f,
    /// Two 16-bit floats: half the memory, more light bleeding.
    Rg16f,
}

/// How the frame is put together (`--mode`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RenderMode {
    /// All PEMs and shadow maps in one shading pass.
    #[default]
    Single,
    /// The paper's multi-pass scheme: [`RenderSettings::pems_per_pass`] PEMs and shadow maps
    /// per pass, passes added up.
    PaperMultipass,
}

/// Shadow settings (`[shadows]` in a scene file).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShadowSettings {
    /// Lighting and visibility mode; default [`ShadowMode::Regions`].
    pub mode: ShadowMode,
    /// Apply the shadow maps (`--no-visibility` turns them off: every region fully visible,
    /// to measure a mode's lighting error apart from its visibility error); default on.
    pub visibility: bool,
    /// Shadow-map size per side in texels, 16..=16384; default [`DEFAULT_SHADOW_MAP_SIZE`].
    pub map_size: u32,
    /// Moment format; default [`ShadowFormat::Rg32f`].
    pub format: ShadowFormat,
    /// Memory budget of all shadow maps (moments and depth) in MiB, 1..=65536; default
    /// [`DEFAULT_SHADOW_BUDGET_MIB`].
    pub budget_mib: u32,
    /// Blur the shadow maps by the region's solid angle (soft shadows, paper §3.3); default on.
    pub blur: bool,
    /// Factor on the blur kernel derived from the solid angle, > 0; default 1.
    pub blur_scale: f32,
    /// Contact-hardening penumbrae in the regions method: sharp where the blocker touches
    /// the receiver, the full blur where it is far (`--no-contact-shadows` turns it off);
    /// default on.
    pub contact: bool,
    /// Light-bleeding reduction of the VSM test (the amount cut off the Chebyshev bound and
    /// rescaled, Lauritzen 2007), in [0, 1); default [`DEFAULT_BLEED_REDUCTION`].
    pub bleed_reduction: f32,
}

impl Default for ShadowSettings {
    fn default() -> Self {
        ShadowSettings {
            mode: ShadowMode::Regions,
            visibility: true,
            map_size: DEFAULT_SHADOW_MAP_SIZE,
            format: ShadowFormat::Rg32f,
            budget_mib: DEFAULT_SHADOW_BUDGET_MIB,
            blur: true,
            blur_scale: 1.0,
            contact: true,
            bleed_reduction: DEFAULT_BLEED_REDUCTION,
        }
    }
}

/// Everything about rendering a [`super::Scene`] that is not geometry.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RenderSettings {
    /// Number of lights / PEMs N ≥ 1; default [`DEFAULT_LIGHTS`].
    pub lights: usize,
    /// Median-cut scheme; default [`SplitMode::Global`].
    pub split: SplitMode,
    /// PEM pyramid filter; default [`FilterKind::SqrtCos`] (the paper's choice, §5).
    pub filter: FilterKind,
    /// Shadows.
    pub shadows: ShadowSettings,
    /// Single pass or the paper's multi-pass; default [`RenderMode::Single`].
    pub mode: RenderMode,
    /// PEMs per pass in [`RenderMode::PaperMultipass`], ≥ 1; default [`DEFAULT_PEMS_PER_PASS`].
    pub pems_per_pass: usize,
    /// Show the environment where primary rays miss; default on.
    pub background: bool,
    /// Samples per pixel of the real-time renderer's multisampled colour and depth targets
    /// (1, 2, 4 or 8; 1 is one sample at the pixel centre, no anti-aliasing); default
    /// [`DEFAULT_MSAA`].
    pub msaa: u32,
    /// Exposure in stops (the image is multiplied by `2^exposure` before the tone map);
    /// default 0.
    pub exposure: f32,
    /// Tone-mapping curve; default [`ToneMapper::PbrNeutral`].
    pub tonemap: ToneMapper,
    /// Replace NaN, infinite and negative environment texels by 0 instead of failing
    /// (`--sanitize`); default off.
    pub sanitize: bool,
}

impl Default for RenderSettings {
    fn default() -> Self {
        RenderSettings {
            lights: DEFAULT_LIGHTS,
            split: SplitMode::Global,
            filter: FilterKind::SqrtCos,
            shadows: ShadowSettings::default(),
            mode: RenderMode::Single,
            pems_per_pass: DEFAULT_PEMS_PER_PASS,
            background: true,
            msaa: DEFAULT_MSAA,
            exposure: 0.0,
            tonemap: ToneMapper::PbrNeutral,
            sanitize: false,
        }
    }
}

impl RenderSettings {
    /// The options [`crate::env::load_environment`] needs for `scene`'s environment.
    pub fn env_options(&self, scene: &super::Scene) -> crate::env::EnvOptions {
        crate::env::EnvOptions {
            face_size: scene.face_size,
            rotate_deg: scene.env.rotate_deg,
            scale: scene.env.scale,
            sanitize: self.sanitize,
        }
    }
}

/// Parses a unit-variant enum by its serde name (`"pem"`, `"paper-multipass"`,
/// `"global"`, …), so that flags and scene files accept exactly the same words. The error
/// lists the accepted names.
pub fn parse_name<T: serde::de::DeserializeOwned>(s: &str) -> Result<T, String> {
    use serde::de::value::{Error, StrDeserializer};
    use serde::de::IntoDeserializer;
    let d: StrDeserializer<'_, Error> = s.into_deserializer();
    T::deserialize(d).map_err(|e| e.to_string())
}
