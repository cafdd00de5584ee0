//! Tone mapping of linear Rec.709 radiance to display sRGB.
//!
//! The default operator is Khronos PBR Neutral (Khronos 3D Commerce, 2024), chosen because
//! it leaves base colours below its knee untouched, so a white-furnace kd reads back as kd.

use crate::Rgb;

/// Which tone-mapping curve maps linear radiance (after exposure) to [0, 1].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ToneMapper {
    /// Khronos PBR Neutral.
    #[default]
    PbrNeutral,
    /// Narkowicz's fit of the ACES filmic curve.
    Aces,
    /// Clamp to [0, 1]: no compression.
    Clamp,
}

/// Khronos PBR Neutral, from the reference in the Khronos specification
/// (start of compression 0.8 − 0.04, desaturation 0.15).
pub fn pbr_neutral(c: Rgb) -> Rgb {
    const START: f32 = 0.8 - 0.04;
    const DESAT: f32 = 0.15;
    let x = c.min_element();
    let offset = if x < 0.08 { x - 6.25 * x * x } else { 0.04 };
    let c = c - Rgb::splat(offset);
    let peak = c.max_element();
    if peak < START {
        return c;
    }
    let d = 1.0 - START;
    let new_peak = 1.0 - d * d / (peak + d - START);
    let c = c * (new_peak / peak);
    let g = 1.0 - 1.0 / (DESAT * (peak - new_peak) + 1.0);
    c.lerp(Rgb::splat(new_peak), g)
}

/// Narkowicz 2015 ACES approximation, per channel.
pub fn aces(c: Rgb) -> Rgb {
    let f = |x: f32| ((x * (2.51 * x + 0.03)) / (x * (2.43 * x + 0.59) + 0.14)).clamp(0.0, 1.0);
    Rgb::new(f(c.x), f(c.y), f(c.z))
}

/// sRGB opto-electronic transfer function of one linear channel in [0, 1].
pub fn srgb_encode(x: f32) -> f32 {
    let x = x.clamp(0.0, 1.0);
    if x <= 0.003_130_8 {
        12.92 * x
    } else {
        1.055 * x.powf(1.0 / 2.4) - 0.055
    }
}

impl ToneMapper {
    /// Linear radiance → display-referred sRGB bytes, after multiplying by `2^exposure`.
    /// Non-finite or negative input maps to black.
    pub fn to_srgb8(self, c: Rgb, exposure: f32) -> [u8; 3] {
        let c = if c.is_finite() {
            c.max(Rgb::ZERO)
        } else {
            Rgb::ZERO
        };
        let c = c * exposure.exp2();
        let m = match self {
            ToneMapper::PbrNeutral => pbr_neutral(c),
            ToneMapper::Aces => aces(c),
            ToneMapper::Clamp => c,
        };
        let q = |x: f32| (srgb_encode(x) * 255.0 + 0.5) as u8;
        [q(m.x), q(m.y), q(m.z)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn neutral_keeps_mid_tones_and_compresses_highlights() {
        // Below the knee the operator only subtracts its small toe offset (0.04 for x ≥ 0.08).
        let c = pbr_neutral(Rgb::new(0.5, 0.3, 0.2));
        assert!((c - Rgb::new(0.46, 0.26, 0.16)).length() < 1e-6, "{c}");
        let hi = pbr_neutral(Rgb::splat(1000.0));
        assert!(hi.max_element() <= 1.0 && hi.min_element() > 0.99, "{hi}");
    }

    #[test]
    fn srgb_curve_end_points() {
        assert_eq!(srgb_encode(0.0), 0.0);
        assert!((srgb_encode(1.0) - 1.0).abs() < 1e-6);
        // 18 % grey encodes to about 118/255.
        assert!((srgb_encode(0.18) * 255.0 - 118.0).abs() < 1.0);
    }

    #[test]
    fn non_finite_is_black() {
        let t = ToneMapper::PbrNeutral;
        assert_eq!(t.to_srgb8(Rgb::new(f32::NAN, 1.0, 1.0), 0.0), [0, 0, 0]);
    }
}
