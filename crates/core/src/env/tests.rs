//! Loading tests: every bad input of [`EnvError`] written into a temporary folder, the face
//! orientation of a face folder, [`load_environment`]'s options, and (when present) the
//! shared real data.

use super::*;
use crate::image_io::{write_exr, write_png_rgb8, RgbImage};
use glam::Vec3;
use std::path::{Path, PathBuf};

/// Writes a Radiance `.hdr` with the `image` crate.
fn write_hdr(path: &Path, img: &RgbImage) {
    let file = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let pixels: Vec<image::Rgb<f32>> = img.data.iter().map(|c| image::Rgb(c.to_array())).collect();
    image::codecs::hdr::HdrEncoder::new(file)
        .encode(&pixels, img.width, img.height)
        .unwrap();
}

/// Writes a half-float RGB OpenEXR with PIZ compression with the `exr` crate.
fn write_exr_f16_piz(path: &Path, img: &RgbImage) {
    use exr::prelude::*;
    let w = img.width;
    let pixels = SpecificChannels::rgb(|p: Vec2<usize>| {
        let c = img.data[p.y() * w + p.x()];
        (f16::from_f32(c.x), f16::from_f32(c.y), f16::from_f32(c.z))
    });
    let encoding = Encoding {
        compression: Compression::PIZ,
        ..Encoding::default()
    };
    Image::from_encoded_channels((img.width, img.height), encoding, pixels)
        .write()
        .to_file(path)
        .unwrap();
}

/// An image whose pixel `(x, y)` is `f(x, y)`.
fn image_of(width: usize, height: usize, f: impl Fn(usize, usize) -> Vec3) -> RgbImage {
    let mut img = RgbImage::filled(width, height, Vec3::ZERO);
    for y in 0..height {
        for x in 0..width {
            *img.get_mut(x, y) = f(x, y);
        }
    }
    img
}

/// A smooth test pattern of values exactly representable in RGBE and f16 (multiples of
/// 1/8 up to 2, largest channel at least 1 so the 8-bit RGBE mantissa holds them).
fn pattern(x: usize, y: usize) -> Vec3 {
    Vec3::new(1.0 + (x % 8) as f32 / 8.0, 0.5 + (y % 4) as f32 / 8.0, 0.25)
}

fn opts(face_size: usize) -> EnvOptions {
    EnvOptions {
        face_size,
        ..EnvOptions::default()
    }
}

fn file(path: &Path) -> EnvSource {
    EnvSource::File(path.to_path_buf())
}

/// The message of an error, for checking what it names.
fn message<T>(r: Result<T, EnvError>) -> (EnvError, String) {
    match r {
        Ok(_) => panic!("expected an error"),
        Err(e) => {
            let m = e.to_string();
            (e, m)
        }
    }
}

#[test]
fn defaults_are_as_documented() {
    let o = EnvOptions::default();
    assert_eq!(
        (o.face_size, o.rotate_deg, o.scale, o.sanitize),
        (256, 0.0, 1.0, false)
    );
}

#[test]
fn hdr_and_exr_equirects_load_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let img = image_of(16, 8, pattern);
    let hdr = dir.path().join("a.hdr");
    let exr32 = dir.path().join("b.EXR");
    let exr16 = dir.path().join("c.exr");
    write_hdr(&hdr, &img);
    write_exr(&exr32, &img).unwrap();
    write_exr_f16_piz(&exr16, &img);
    for path in [&hdr, &exr32, &exr16] {
        let (back, issues) = load_equirect(path, false).unwrap();
        assert!(issues.is_empty());
        assert_eq!((back.width, back.height), (16, 8), "{}", path.display());
        assert_eq!(back.data, img.data, "{}", path.display());
    }
    let (cube, report) = load_environment(&file(&hdr), &opts(8)).unwrap();
    assert_eq!(cube.size, 8);
    assert_eq!(
        report.layout,
        SourceLayout::Equirect {
            width: 16,
            height: 8
        }
    );
    assert_eq!(report.power, cube.total_power());
}

#[test]
fn missing_file_is_not_found() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("nope.hdr");
    let (e, m) = message(load_environment(&file(&path), &opts(8)));
    assert!(matches!(e, EnvError::NotFound { .. }), "{e:?}");
    assert!(m.contains("nope.hdr") && m.contains("not found"), "{m}");
}

#[test]
fn unknown_extension_lists_the_supported_ones() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("photo.jpg");
    std::fs::write(&path, b"not an image").unwrap();
    let (e, m) = message(load_environment(&file(&path), &opts(8)));
    assert!(matches!(e, EnvError::UnsupportedExtension { .. }), "{e:?}");
    for needle in [
        "photo.jpg",
        ".hdr",
        ".exr",
        "px, nx, py, ny, pz, nz",
        ".png",
    ] {
        assert!(m.contains(needle), "{needle:?} missing from {m}");
    }
}

#[test]
fn truncated_hdr_is_a_decode_error() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cut.hdr");
    write_hdr(&path, &image_of(32, 16, pattern));
    let bytes = std::fs::read(&path).unwrap();
    std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
    let (e, m) = message(load_environment(&file(&path), &opts(8)));
    assert!(matches!(e, EnvError::Decode { .. }), "{e:?}");
    assert!(
        m.contains("cut.hdr") && m.contains("truncated or corrupt"),
        "{m}"
    );
}

#[test]
fn random_bytes_and_truncated_exr_are_decode_errors() {
    let dir = tempfile::tempdir().unwrap();
    // Deterministic pseudo-random bytes (a 64-bit LCG), 4 KiB.
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let bytes: Vec<u8> = (0..4096)
        .map(|_| {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (state >> 56) as u8
        })
        .collect();
    let noise = dir.path().join("noise.exr");
    std::fs::write(&noise, bytes).unwrap();
    let cut = dir.path().join("cut.exr");
    write_exr(&cut, &image_of(32, 16, pattern)).unwrap();
    let valid = std::fs::read(&cut).unwrap();
    std::fs::write(&cut, &valid[..valid.len() * 2 / 3]).unwrap();
    for path in [noise, cut] {
        let (e, m) = message(load_environment(&file(&path), &opts(8)));
        assert!(matches!(e, EnvError::Decode { .. }), "{e:?}");
        assert!(
            m.contains(&*path.file_name().unwrap().to_string_lossy()),
            "{m}"
        );
    }
}

#[test]
fn zero_size_and_oversized_headers_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let header =
        |w: usize, h: usize| format!("#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y {h} +X {w}\n");
    let empty = dir.path().join("empty.hdr");
    std::fs::write(&empty, header(0, 0)).unwrap();
    let (e, m) = message(load_environment(&file(&empty), &opts(8)));
    assert!(matches!(e, EnvError::ZeroSize { .. }), "{e:?}");
    assert!(m.contains("empty.hdr") && m.contains("zero size"), "{m}");
    // A header claiming 10¹⁰ pixels is refused before anything is allocated for them.
    let huge = dir.path().join("huge.hdr");
    std::fs::write(&huge, header(100_000, 100_000)).unwrap();
    let (e, m) = message(load_environment(&file(&huge), &opts(8)));
    assert!(matches!(e, EnvError::TooLarge { .. }), "{e:?}");
    assert!(m.contains("huge.hdr"), "{m}");
}

/// A 4×2 f32 EXR with a NaN at pixel (1, 0), +∞ at (2, 1) and −3 at (3, 1).
fn bad_exr(path: &Path) {
    let mut img = image_of(4, 2, pattern);
    img.get_mut(1, 0).y = f32::NAN;
    img.get_mut(2, 1).x = f32::INFINITY;
    img.get_mut(3, 1).z = -3.0;
    write_exr(path, &img).unwrap();
}

#[test]
fn non_finite_and_negative_texels_are_reported_or_sanitised() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("nan.exr");
    bad_exr(&path);
    let (e, m) = message(load_environment(&file(&path), &opts(8)));
    match e {
        EnvError::BadTexels { issues, .. } => {
            assert_eq!((issues.nan, issues.inf, issues.negative), (1, 1, 1));
            assert_eq!(
                issues.first,
                Some(TexelPos {
                    face: None,
                    x: 1,
                    y: 0
                })
            );
        }
        other => panic!("{other:?}"),
    }
    for needle in [
        "nan.exr",
        "1 NaN",
        "1 infinite",
        "1 negative",
        "pixel 1,0",
        "--sanitize",
    ] {
        assert!(m.contains(needle), "{needle:?} missing from {m}");
    }
    // With sanitising the texels become 0 and the report counts them.
    let (img, issues) = load_equirect(&path, true).unwrap();
    assert_eq!((issues.nan, issues.inf, issues.negative), (1, 1, 1));
    for (x, y) in [(1, 0), (2, 1), (3, 1)] {
        assert_eq!(img.get(x, y), Vec3::ZERO);
    }
    assert_eq!(img.get(0, 0), pattern(0, 0));
    let sanitize = EnvOptions {
        sanitize: true,
        ..opts(8)
    };
    let (cube, report) = load_environment(&file(&path), &sanitize).unwrap();
    assert_eq!(report.replaced, issues);
    assert!(cube
        .data
        .iter()
        .all(|c| c.is_finite() && c.min_element() >= 0.0));
}

#[test]
fn half_float_nan_and_inf_are_caught_too() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("half.exr");
    let mut img = image_of(8, 4, pattern);
    img.get_mut(5, 2).z = f32::NAN;
    // 1e6 is above half-float's maximum of 65504 and becomes +∞ in f16.
    img.get_mut(6, 3).x = 1e6;
    write_exr_f16_piz(&path, &img);
    let (e, _) = message(load_equirect(&path, false));
    match e {
        EnvError::BadTexels { issues, .. } => {
            assert_eq!((issues.nan, issues.inf, issues.negative), (1, 1, 0));
            assert_eq!(issues.first.map(|p| (p.x, p.y)), Some((5, 2)));
        }
        other => panic!("{other:?}"),
    }
}

/// Distinct colours per face, so that a face stored under the wrong name shows.
fn face_colour(face: Face) -> Vec3 {
    [
        Vec3::new(1.0, 0.0, 0.0),
        Vec3::new(0.0, 1.0, 0.0),
        Vec3::new(0.0, 0.0, 1.0),
        Vec3::new(1.0, 1.0, 0.0),
        Vec3::new(0.0, 1.0, 1.0),
        Vec3::new(1.0, 0.0, 1.0),
    ][face.index()]
}

/// Writes the face `face` as `name.ext` in `dir`: `.hdr`, `.exr` or an 8-bit sRGB `.png`.
fn write_face(dir: &Path, face: Face, ext: &str, img: &RgbImage) -> PathBuf {
    let path = dir.join(format!("{}.{ext}", face.short_name()));
    match ext {
        "hdr" => write_hdr(&path, img),
        "exr" => write_exr(&path, img).unwrap(),
        "png" => {
            let bytes: Vec<u8> = img
                .data
                .iter()
                .flat_map(|c| {
                    c.to_array()
                        .map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8)
                })
                .collect();
            write_png_rgb8(&path, img.width as u32, img.height as u32, &bytes).unwrap();
        }
        _ => unreachable!("test helper called with {ext}"),
    }
    path
}

/// Six faces of `size` in their colours, mixing the three formats (px, nx as .hdr; py, ny
/// as .exr; pz, nz as .png), with a white top-left pixel on px.
fn write_faces(dir: &Path, size: usize) {
    for face in Face::ALL {
        let ext = ["hdr", "hdr", "exr", "exr", "png", "png"][face.index()];
        let mut img = RgbImage::filled(size, size, face_colour(face));
        if face == Face::PosX {
            *img.get_mut(0, 0) = Vec3::ONE;
        }
        write_face(dir, face, ext, &img);
    }
}

#[test]
fn face_folder_keeps_the_vulkan_orientation() {
    let dir = tempfile::tempdir().unwrap();
    write_faces(dir.path(), 4);
    let (cube, report) = load_environment(&file(dir.path()), &opts(4)).unwrap();
    assert_eq!(report.layout, SourceLayout::CubeFaces { size: 4 });
    // Each face's colour is seen along its axis.
    let axes = [Vec3::X, -Vec3::X, Vec3::Y, -Vec3::Y, Vec3::Z, -Vec3::Z];
    for (face, axis) in Face::ALL.into_iter().zip(axes) {
        assert_eq!(cube.sample_nearest(axis), face_colour(face), "{face:?}");
    }
    // The top-left pixel of px.hdr looks where the Vulkan table puts the corner
    // (s = −z, t = −y on +X: a = b = −1 is (1, +1, +1)), its texel centre at a = b = −¾.
    let corner = Vec3::new(1.0, 0.75, 0.75).normalize();
    assert_eq!(cube.sample_nearest(corner), Vec3::ONE);
    assert!((cube.texel_direction(Face::PosX, 0, 0) - corner).length() < 1e-6);
    // Only that texel is white.
    assert_eq!(cube.data.iter().filter(|c| **c == Vec3::ONE).count(), 1);
}

#[test]
fn face_folder_resamples_rotates_and_scales() {
    let dir = tempfile::tempdir().unwrap();
    write_faces(dir.path(), 8);
    let o = EnvOptions {
        face_size: 4,
        rotate_deg: 90.0,
        scale: 2.0,
        sanitize: false,
    };
    let (cube, _) = load_environment(&file(dir.path()), &o).unwrap();
    assert_eq!(cube.size, 4);
    // rotate_y(+X, 90°) = −Z: the px colour, doubled, is now seen along −Z (face centre,
    // away from the white corner texel and the bilinear blend at face borders).
    let c = cube.sample_nearest(-Vec3::Z);
    assert!((c - 2.0 * face_colour(Face::PosX)).length() < 1e-5, "{c}");
    let c = cube.sample_nearest(Vec3::Y);
    assert!((c - 2.0 * face_colour(Face::PosY)).length() < 1e-5, "{c}");
}

#[test]
fn png_faces_are_decoded_from_srgb() {
    let dir = tempfile::tempdir().unwrap();
    for face in Face::ALL {
        let path = dir.path().join(format!("{}.png", face.short_name()));
        write_png_rgb8(&path, 2, 2, &[188; 12]).unwrap();
    }
    let (cube, _) = load_cube_faces(dir.path(), false).unwrap();
    // IEC 61966-2-1: ((188/255 + 0.055)/1.055)^2.4.
    let want = ((188.0f32 / 255.0 + 0.055) / 1.055).powf(2.4);
    const TOL: f32 = 1e-6; // f32 rounding of powf
    assert!(
        (cube.data[0].x - want).abs() < TOL,
        "{} vs {want}",
        cube.data[0].x
    );
}

#[test]
fn face_folder_errors_name_the_face() {
    // A missing face.
    let dir = tempfile::tempdir().unwrap();
    write_faces(dir.path(), 4);
    std::fs::remove_file(dir.path().join("nz.png")).unwrap();
    let (e, m) = message(load_environment(&file(dir.path()), &opts(4)));
    assert!(
        matches!(e, EnvError::MissingFace { face: "nz", .. }),
        "{e:?}"
    );
    assert!(m.contains("nz.hdr") && m.contains("nz.png"), "{m}");

    // Faces of different sizes.
    let dir = tempfile::tempdir().unwrap();
    write_faces(dir.path(), 4);
    write_face(
        dir.path(),
        Face::NegY,
        "exr",
        &RgbImage::filled(8, 8, Vec3::ONE),
    );
    let (e, m) = message(load_environment(&file(dir.path()), &opts(4)));
    assert!(matches!(e, EnvError::FaceSizeMismatch { .. }), "{e:?}");
    assert!(
        m.contains("ny.exr") && m.contains("8x8") && m.contains("px is 4x4"),
        "{m}"
    );

    // A face that is not square.
    let dir = tempfile::tempdir().unwrap();
    write_faces(dir.path(), 4);
    write_face(
        dir.path(),
        Face::PosZ,
        "png",
        &RgbImage::filled(4, 2, Vec3::ONE),
    );
    let (e, m) = message(load_environment(&file(dir.path()), &opts(4)));
    assert!(matches!(e, EnvError::FaceNotSquare { .. }), "{e:?}");
    assert!(m.contains("pz.png") && m.contains("4x2"), "{m}");

    // Bad texels on a face: the face is part of the position.
    let dir = tempfile::tempdir().unwrap();
    write_faces(dir.path(), 4);
    let mut img = RgbImage::filled(4, 4, Vec3::ONE);
    img.get_mut(2, 3).x = f32::NAN;
    write_face(dir.path(), Face::NegY, "exr", &img);
    let (e, m) = message(load_environment(&file(dir.path()), &opts(4)));
    assert!(matches!(e, EnvError::BadTexels { .. }), "{e:?}");
    assert!(
        m.contains("ny.exr") && m.contains("face ny, pixel 2,3"),
        "{m}"
    );
    let (_, issues) = load_cube_faces(dir.path(), true).unwrap();
    assert_eq!(issues.first.and_then(|p| p.face), Some(Face::NegY));
}

#[test]
fn bad_options_name_their_flag() {
    for size in [0usize, 24, 2 * MAX_FACE_SIZE] {
        let (e, m) = message(load_environment(&EnvSource::Default, &opts(size)));
        assert!(matches!(e, EnvError::FaceSizeNotPowerOfTwo { .. }), "{e:?}");
        assert!(m.contains(&format!("--face {size}")), "{m}");
    }
    for scale in [0.0f32, -1.0, f32::NAN, f32::INFINITY] {
        let o = EnvOptions { scale, ..opts(8) };
        let (e, m) = message(load_environment(&EnvSource::Default, &o));
        assert!(matches!(e, EnvError::BadScale { .. }), "{e:?}");
        assert!(m.contains("--env-scale"), "{m}");
    }
    let o = EnvOptions {
        rotate_deg: f32::NAN,
        ..opts(8)
    };
    let (e, m) = message(load_environment(&EnvSource::Default, &o));
    assert!(matches!(e, EnvError::BadRotation { .. }), "{e:?}");
    assert!(m.contains("--env-rotate"), "{m}");
}

#[test]
fn black_maps_have_nothing_to_light_with() {
    let (e, m) = message(load_environment(&EnvSource::Constant(Vec3::ZERO), &opts(8)));
    assert!(matches!(e, EnvError::AllBlack { .. }), "{e:?}");
    assert!(m.contains("nothing to light with"), "{m}");
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("black.hdr");
    write_hdr(&path, &RgbImage::filled(16, 8, Vec3::ZERO));
    let (e, m) = message(load_environment(&file(&path), &opts(8)));
    assert!(matches!(e, EnvError::AllBlack { .. }), "{e:?}");
    assert!(m.contains("black.hdr"), "{m}");
    // One lit texel is enough.
    let mut cube = CubeMap::filled(2, Vec3::ZERO);
    assert!(check_not_black(&cube, "x").is_err());
    cube.get_mut(Face::NegZ, 1, 1).z = 1e-30;
    assert!(check_not_black(&cube, "x").is_ok());
}

#[test]
fn constants_are_validated_and_scaled() {
    let (cube, report) = load_environment(
        &EnvSource::Constant(Vec3::new(1.0, 0.5, 0.25)),
        &EnvOptions {
            scale: 2.0,
            rotate_deg: 45.0,
            ..opts(4)
        },
    )
    .unwrap();
    assert!(cube.data.iter().all(|c| *c == Vec3::new(2.0, 1.0, 0.5)));
    assert_eq!(report.layout, SourceLayout::Constant);
    // 4π·2 for the red channel, from the exact solid angles.
    assert!((report.power[0] / (8.0 * std::f64::consts::PI) - 1.0).abs() < 1e-6);
    for bad in [Vec3::new(-1.0, 1.0, 1.0), Vec3::new(f32::NAN, 1.0, 1.0)] {
        let (e, _) = message(load_environment(&EnvSource::Constant(bad), &opts(4)));
        assert!(matches!(e, EnvError::BadConstant { .. }), "{e:?}");
    }
    let o = EnvOptions {
        scale: 1e10,
        ..opts(4)
    };
    let (e, m) = message(load_environment(
        &EnvSource::Constant(Vec3::splat(1e30)),
        &o,
    ));
    assert!(matches!(e, EnvError::ScaleOverflow { .. }), "{e:?}");
    assert!(m.contains("--env-scale"), "{m}");
}

#[test]
fn default_source_is_the_procedural_map() {
    let (cube, report) = load_environment(&EnvSource::Default, &opts(8)).unwrap();
    assert_eq!(cube, default_environment(8));
    assert_eq!(report.layout, SourceLayout::Procedural);
    assert_eq!(report.description, "default");
    // Rotating by 90° moves the key light's azimuth from 135° to 45° (rotate_y takes +Z,
    // azimuth 180°, to +X, azimuth 90°): (sin 45° cos 50°, sin 50°, −cos 45° cos 50°).
    let o = EnvOptions {
        rotate_deg: 90.0,
        ..opts(16)
    };
    let (rotated, _) = load_environment(&EnvSource::Default, &o).unwrap();
    let moved = Vec3::new(0.4545, 0.7660, -0.4545).normalize();
    assert!(crate::cube::rotate_y(DEFAULT_LIGHTS[0].direction(), 90.0).angle_between(moved) < 1e-3);
    let brightest = (0..rotated.data.len())
        .max_by(|&a, &b| {
            crate::cube::luminance(rotated.data[a])
                .total_cmp(&crate::cube::luminance(rotated.data[b]))
        })
        .unwrap();
    let (n, s) = (16 * 16, 16);
    let face = Face::from_index(brightest / n).unwrap();
    let d = rotated.texel_direction(face, brightest % s, (brightest % n) / s);
    assert!(
        d.angle_between(moved) < 4f32.to_radians() + 2.0 / 16.0,
        "{d} vs {moved}"
    );
}

/// The environment folder of the data, when `files` are in it; else `None` after the skip is
/// recorded (or the test fails, with `PEMLIGHT_REQUIRE_DATA=1`):
/// [`crate::test_data::require`].
fn data_dir(test: &str, files: &[&str]) -> Option<PathBuf> {
    let files: Vec<String> = files.iter().map(|f| format!("env/{f}")).collect();
    let files: Vec<&str> = files.iter().map(String::as_str).collect();
    crate::test_data::require(&format!("pemlight-core::env::tests::{test}"), &files)
        .map(|d| d.join("env"))
}

/// `Σ Y·ΔΩ` of an equirect image with `ΔΩ = (2π/W)(π/H) sin θ` at pixel centres.
fn luminous_power(img: &RgbImage) -> f64 {
    use std::f64::consts::{PI, TAU};
    let mut p = 0.0;
    for y in 0..img.height {
        let theta = PI * (y as f64 + 0.5) / img.height as f64;
        let d_omega = TAU / img.width as f64 * PI / img.height as f64 * theta.sin();
        for x in 0..img.width {
            p += crate::cube::luminance(img.get(x, y)) as f64 * d_omega;
        }
    }
    p
}

/// Power kept by equirect → cube resampling of real maps: the sin θ quadrature errs by
/// O(1/H²) ≈ 1e-5; what remains is the sampling of bilinear tents around a sun's texels at
/// ≥ 2 sub-samples per source texel (see `resample::supersampling`), which averages over
/// the few hundred texels of a real sun to well under 1 % (with one sub-sample per texel,
/// park.hdr lost 3.5 % at 32² faces, which this catches).
const REAL_POWER_REL_TOL: f64 = 0.01;

#[test]
fn real_environment_maps_load() {
    const TEST: &str = "real_environment_maps_load";
    const EQUIRECT: [&str; 2] = ["park.hdr", "studio_small_09_1k.exr"];
    let pisa_faces = ["px", "nx", "py", "ny", "pz", "nz"].map(|f| format!("cube/pisa/{f}.hdr"));
    let pisa_faces: Vec<&str> = pisa_faces.iter().map(String::as_str).collect();
    // Two parts that skip (or fail) independently: the equirectangular maps and the six faces.
    let equirect = data_dir(TEST, &EQUIRECT);
    let faces = data_dir(TEST, &pisa_faces);
    let check = |cube: &CubeMap, what: &str| {
        assert_eq!(cube.data.len(), 6 * cube.size * cube.size, "{what}");
        assert!(
            cube.data
                .iter()
                .all(|c| c.is_finite() && c.min_element() >= 0.0),
            "{what}"
        );
    };
    if let Some(env) = &equirect {
        for name in EQUIRECT {
            let path = env.join(name);
            let (img, _) = load_equirect(&path, false).unwrap();
            let (cube, report) = load_environment(&file(&path), &opts(128)).unwrap();
            assert_eq!(
                report.layout,
                SourceLayout::Equirect {
                    width: 1024,
                    height: 512
                },
                "{name}"
            );
            assert_eq!(cube.size, 128);
            check(&cube, name);
            // Power survives resampling, even park's sun (69 % of its power in 0.1 % of texels),
            // at the face size used and at a small one.
            let want = luminous_power(&img);
            let small = resample::equirect_to_cube(&img, 32, 0.0, 1.0);
            for cube in [&cube, &small] {
                let size = cube.size;
                let p = cube.total_power();
                let got = 0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2];
                assert!(
                    (got / want - 1.0).abs() < REAL_POWER_REL_TOL,
                    "{name} at {size}: {got} vs {want}"
                );
            }
        }
    }
    let Some(env) = faces else { return };
    let pisa = env.join("cube/pisa");
    let (cube, report) = load_environment(&file(&pisa), &opts(256)).unwrap();
    assert_eq!(report.layout, SourceLayout::CubeFaces { size: 256 });
    check(&cube, "pisa");
    let (small, _) = load_environment(&file(&pisa), &opts(32)).unwrap();
    assert_eq!(small.size, 32);
    check(&small, "pisa at 32");
}

// ---------------------------------------------------------------------------------------
// Hostile headers: declared sizes are checked against the bytes present before
// anything is allocated for them. Each built in a few bytes; the shared files are in
// `tests/bad_input.rs`.

/// Time a refused hostile header may take to load, in seconds: the refusals happen before any
/// pixel is decoded (microseconds); before the fix these took 0.2 s to 3.4 s in a release build
/// and allocated gigabytes, and a debug test run beside others on two cores needs slack.
const HOSTILE_TIME_BUDGET: std::time::Duration = std::time::Duration::from_secs(2);

/// Loads `path` as an environment map, expecting a [`EnvError::Decode`] naming it within
/// [`HOSTILE_TIME_BUDGET`]; returns the message.
fn refused_quickly(path: &Path) -> String {
    let start = std::time::Instant::now();
    let (e, m) = message(load_equirect(path, false));
    assert!(
        start.elapsed() < HOSTILE_TIME_BUDGET,
        "took {:?}",
        start.elapsed()
    );
    assert!(matches!(e, EnvError::Decode { .. }), "{e:?}");
    assert!(
        m.contains(&*path.file_name().unwrap().to_string_lossy()),
        "{m}"
    );
    m
}

/// A scan-line OpenEXR file of three half-float channels with `compression` (the OpenEXR
/// code: 0 none, 2 ZIPS, 6 B44) and the data window `(x_min, y_min, x_max, y_max)` stored as
/// given, followed by `tail`.
fn exr_bytes(compression: u8, window: [i32; 4], tail: &[u8]) -> Vec<u8> {
    let mut b = vec![0x76, 0x2f, 0x31, 0x01, 2, 0, 0, 0];
    let mut attr = |name: &str, kind: &str, value: &[u8]| {
        for s in [name, kind] {
            b.extend_from_slice(s.as_bytes());
            b.push(0);
        }
        b.extend_from_slice(&(value.len() as i32).to_le_bytes());
        b.extend_from_slice(value);
    };
    let mut channels = Vec::new();
    for name in ["B", "G", "R"] {
        channels.extend_from_slice(name.as_bytes());
        channels.push(0);
        channels.extend_from_slice(&1i32.to_le_bytes()); // half
        channels.extend_from_slice(&[0, 0, 0, 0]); // pLinear, reserved
        channels.extend_from_slice(&1i32.to_le_bytes());
        channels.extend_from_slice(&1i32.to_le_bytes());
    }
    channels.push(0);
    let window: Vec<u8> = window.iter().flat_map(|v| v.to_le_bytes()).collect();
    attr("channels", "chlist", &channels);
    attr("compression", "compression", &[compression]);
    attr("dataWindow", "box2i", &window);
    attr("displayWindow", "box2i", &window);
    attr("lineOrder", "lineOrder", &[0]);
    attr("pixelAspectRatio", "float", &1f32.to_le_bytes());
    attr("screenWindowCenter", "v2f", &[0; 8]);
    attr("screenWindowWidth", "float", &1f32.to_le_bytes());
    b.push(0);
    b.extend_from_slice(tail);
    b
}

#[test]
fn exr_header_without_its_pixels_is_refused_before_decoding() {
    let dir = tempfile::tempdir().unwrap();
    // 16384² uncompressed: 16384 chunks need a 128 KiB offset table alone (was: 3 GiB filled).
    let path = dir.path().join("big.exr");
    std::fs::write(&path, exr_bytes(0, [0, 0, 16383, 16383], &[0; 64])).unwrap();
    let m = refused_quickly(&path);
    assert!(m.contains("bytes"), "{m}");
    // A 2²⁸-pixel-wide ZIPS line needs at least 1.5 GiB / 1032 bytes (was: 908 MiB resident).
    let wide = dir.path().join("wide.exr");
    std::fs::write(&wide, exr_bytes(2, [0, 0, (1 << 28) - 1, 0], &[0; 64])).unwrap();
    refused_quickly(&wide);
}

#[test]
fn inverted_exr_data_window_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    // The exr crate swaps the corners into a 4096² window (a B44 file like this asked for
    // 16 GiB); OpenEXR refuses min > max, and so do we.
    let path = dir.path().join("inverted.exr");
    std::fs::write(&path, exr_bytes(6, [4095, 4095, 0, 0], &[0; 256])).unwrap();
    let m = refused_quickly(&path);
    assert!(m.contains("inverted"), "{m}");
    // The same header the right way round and small, with its pixels, loads: the checks do
    // not refuse what a real file holds.
    let ok = dir.path().join("ok.exr");
    let img = image_of(8, 4, pattern);
    write_exr(&ok, &img).unwrap();
    assert_eq!(load_equirect(&ok, false).unwrap().0.data, img.data);
}

#[test]
fn hdr_header_without_its_scanlines_is_refused_before_allocating() {
    let dir = tempfile::tempdir().unwrap();
    // 30 bytes declaring 16384² (was: 3 GiB allocated and filled before the error).
    let path = dir.path().join("big.hdr");
    std::fs::write(&path, "#?RADIANCE\n\n-Y 16384 +X 16384\n").unwrap();
    let m = refused_quickly(&path);
    assert!(m.contains("scanline 0"), "{m}");
}

#[test]
fn hdr_run_length_chain_that_overflows_is_an_error() {
    // Old-style RLE: a pixel, then eight chained run markers (1, 1, 1, 0): the `image` crate's
    // run multiplier reaches 256⁸ and overflows (a panic in a debug build).
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("chain.hdr");
    let mut bytes = b"#?RADIANCE\n\n-Y 1 +X 16\n".to_vec();
    bytes.extend_from_slice(&[10, 10, 10, 128]);
    for _ in 0..8 {
        bytes.extend_from_slice(&[1, 1, 1, 0]);
    }
    std::fs::write(&path, bytes).unwrap();
    refused_quickly(&path);
}

#[test]
fn png_face_declaring_more_than_it_holds_is_refused() {
    // An 8-bit RGB PNG header of 16384² with an empty zlib stream: 768 MiB of rows that
    // deflate cannot fit in 70 bytes.
    let png = crate::input::png_declaring(16384, 16384);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("px.png");
    std::fs::write(&path, png).unwrap();
    let start = std::time::Instant::now();
    let (e, m) = message(load_cube_faces(dir.path(), false));
    assert!(
        start.elapsed() < HOSTILE_TIME_BUDGET,
        "took {:?}",
        start.elapsed()
    );
    assert!(matches!(e, EnvError::Decode { .. }), "{e:?}");
    assert!(m.contains("px.png") && m.contains("16384x16384"), "{m}");
}

#[test]
fn devices_are_refused_as_environment_maps() {
    #[cfg(unix)]
    {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("zero.hdr");
        std::os::unix::fs::symlink("/dev/zero", &path).unwrap();
        let (e, m) = message(load_equirect(&path, false));
        assert!(matches!(e, EnvError::Input(_)), "{e:?}");
        assert!(m.contains("zero.hdr"), "{m}");
    }
}
