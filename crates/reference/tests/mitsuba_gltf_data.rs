//! The numbers the Mitsuba validation's glTF plugin shares with pemlight
//! (`validation/mitsuba/gltf_data.json`, read by `validation/mitsuba/gltf_brdf.py`):
//!
//! - the sheen's directional albedo table `E(μ, r_s)` of `pemlight_core::model::tables`, which
//!   the sheen's albedo scaling of the base layer reads: the plugin must scale by the same
//!   numbers, so it reads them from here (and its own tests recompute them in Python and
//!   check that they agree);
//! - BRDF values of `pemlight_core::model::pbr::brdf` (diffuse, specular, sheen) at chosen
//!   materials and directions, against which the plugin's evaluation is tested.
//!
//! This test fails when the file is not what the model gives today; run it with
//! `PEMLIGHT_WRITE_MITSUBA_DATA=1` to rewrite the file (then rerun the validation).

use glam::{DVec3, Vec3};
use pemlight_core::model::pbr::{brdf, PbrPoint};
use pemlight_core::model::tables::{albedo_tables, TABLE_SIZE};
use serde::Serialize;
use std::path::PathBuf;

/// The file's contents.
#[derive(Serialize)]
struct Data {
    /// What the file is.
    about: String,
    /// Nodes per side of the table (`μ_i = i/(S−1)`, evaluated at 10⁻⁴ for i = 0;
    /// `r_j = j/(S−1)`), read by bilinear interpolation between nodes.
    table_size: usize,
    /// `E(μ_i, r_j)` at entry `j·S + i` (f32, as pemlight stores it).
    sheen_albedo: Vec<f32>,
    /// BRDF values.
    brdf: Vec<BrdfCase>,
}

/// One material and pair of directions (local frame, the normal +Z) with the three lobes of
/// the BRDF there (per steradian, without the cosine).
#[derive(Serialize)]
struct BrdfCase {
    base_color: [f32; 3],
    metallic: f32,
    roughness: f32,
    sheen_color: [f32; 3],
    sheen_roughness: f32,
    v: [f64; 3],
    l: [f64; 3],
    diffuse: [f64; 3],
    specular: [f64; 3],
    sheen: [f64; 3],
}

fn path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../validation/mitsuba/gltf_data.json")
}

/// A unit direction at polar angle `theta` and azimuth `phi` (degrees) about +Z.
fn dir(theta: f64, phi: f64) -> DVec3 {
    let (t, p) = (theta.to_radians(), phi.to_radians());
    DVec3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos())
}

fn data() -> Data {
    // (base colour, metallic, roughness, sheen colour, sheen roughness), one a line.
    #[rustfmt::skip]
    let materials = [
        (Vec3::new(0.8, 0.35, 0.25), 0.0, 0.5, Vec3::ZERO, 0.0),
        (Vec3::new(0.3, 0.5, 0.8), 0.0, 0.25, Vec3::ZERO, 0.0),
        (Vec3::new(0.9, 0.6, 0.4), 1.0, 0.45, Vec3::ZERO, 0.0),
        (Vec3::new(0.6, 0.75, 0.95), 1.0, 0.2, Vec3::ZERO, 0.0),
        (Vec3::new(0.7, 0.7, 0.7), 0.4, 0.9, Vec3::ZERO, 0.0),
        (Vec3::new(0.5, 0.2, 0.15), 0.0, 0.6, Vec3::new(1.0, 0.7, 0.5), 0.3),
        (Vec3::new(0.2, 0.3, 0.6), 0.0, 0.7, Vec3::new(0.8, 0.8, 1.0), 0.8),
        (Vec3::new(0.3, 0.3, 0.3), 0.0, 0.8, Vec3::splat(0.9), 0.5),
        (Vec3::new(0.9, 0.5, 0.1), 1.0, 0.35, Vec3::new(0.4, 0.2, 0.6), 0.05),
    ];
    let directions = [
        (dir(0.0, 0.0), dir(0.0, 0.0)),
        (dir(30.0, 0.0), dir(30.0, 180.0)),
        (dir(40.0, 10.0), dir(25.0, 200.0)),
        (dir(60.0, 0.0), dir(45.0, 90.0)),
        (dir(75.0, 30.0), dir(80.0, 200.0)),
        (dir(85.0, 0.0), dir(10.0, 0.0)),
        (dir(20.0, 0.0), dir(88.0, 135.0)),
    ];
    let mut cases = Vec::new();
    for &(base_color, metallic, roughness, sheen_color, sheen_roughness) in &materials {
        let p = PbrPoint {
            base_color,
            metallic,
            roughness,
            sheen_color,
            sheen_roughness,
        };
        for &(v, l) in &directions {
            let f = brdf(&p, DVec3::Z, v, l);
            cases.push(BrdfCase {
                base_color: base_color.to_array(),
                metallic,
                roughness,
                sheen_color: sheen_color.to_array(),
                sheen_roughness,
                v: v.to_array(),
                l: l.to_array(),
                diffuse: f.diffuse.to_array(),
                specular: f.specular.to_array(),
                sheen: f.sheen.to_array(),
            });
        }
    }
    Data {
        about: "pemlight's glTF model, shared with the Mitsuba plugin (gltf_brdf.py); written by \
                crates/reference/tests/mitsuba_gltf_data.rs with PEMLIGHT_WRITE_MITSUBA_DATA=1"
            .into(),
        table_size: TABLE_SIZE,
        sheen_albedo: albedo_tables().sheen.clone(),
        brdf: cases,
    }
}

#[test]
fn mitsuba_gltf_data_is_what_the_model_gives() {
    let want = serde_json::to_string_pretty(&data()).unwrap() + "\n";
    let path = path();
    if std::env::var_os("PEMLIGHT_WRITE_MITSUBA_DATA").is_some() {
        let tmp = path.with_extension("json.partial");
        std::fs::write(&tmp, &want).unwrap();
        std::fs::rename(&tmp, &path).unwrap();
        return;
    }
    let have = std::fs::read_to_string(&path).unwrap_or_else(|e| {
        panic!(
            "{}: {e}; write it with PEMLIGHT_WRITE_MITSUBA_DATA=1",
            path.display()
        )
    });
    // The text itself: serde_json writes the shortest decimal that reads back as the same
    // f32 (f64), so equal text is equal numbers, whatever a reader's float parsing does.
    assert!(
        have == want,
        "{} is not what the model gives today: rewrite it with PEMLIGHT_WRITE_MITSUBA_DATA=1 \
         cargo test -p pemlight-reference --test mitsuba_gltf_data, then rerun \
         validation/mitsuba/run.sh",
        path.display()
    );
}
