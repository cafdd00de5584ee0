//! Multisampling of the real-time renderer (`--msaa`): the resolved value of a pixel cut by a
//! straight edge is its covered area to within the sample count's resolution, samples change
//! only the pixels that an edge crosses, and the default scene's silhouettes have no
//! single-pixel dark specks (the two-sided normal, `pemlight_core::scene::two_sided_normal`).
//!
//! The sample counts tested are those the device can draw (lavapipe: 1 and 4; every device
//! can do 1 and 4); an unsupported count is an error naming `--msaa`
//! (`crates/cli/tests/clean_edges.rs`).

mod render_support;

use glam::{Vec3, Vec4};
use pemlight_core::image_io::RgbImage;
use pemlight_core::median_cut::SplitMode;
use pemlight_core::pem::FilterKind;
use pemlight_core::scene::settings::ShadowMode;
use pemlight_core::scene::{Camera, Mesh};
use pemlight_core::{CubeMap, Rgb};
use pemlight_gpu::render::{shade, Lighting, Renderer, RendererOptions};
use pemlight_gpu::{GpuContext, PemFormat};
use render_support::*;

/// Slope of the test edge, image pixels across per pixel down. An edge that moves by `s`
/// across a pixel changes the count of samples it covers by at most one more than a vertical
/// edge does when `s ≤ 1/(2N)`, so with Vulkan's standard sample positions (one sample in
/// each of N evenly spaced columns) a vertical edge's count is off the covered area by at
/// most 1/(2N), and this edge's by at most 1/(2N) + s ≤ 1/N for N ≤ 8.
const EDGE_SLOPE: f32 = 1.0 / 16.0;

/// Rounding allowed on top of 1/N (relative to the interior value): the frame is
/// `Rgba32Float`, or `Rgba16Float` (2⁻¹¹) where the device cannot multisample f32, and the
/// interior's PEM lookups of a constant environment agree to ~10⁻⁴.
const COVERAGE_ROUNDING: f32 = 2e-3;

/// Relative change allowed to an interior pixel by multisampling. The fragment runs at the
/// pixel centre either way, but lavapipe interpolates a multisampled primitive's attributes
/// with other rounding, which the glossy lobe amplifies. An edge pixel changes by a sizeable
/// fraction of its value.
const INTERIOR_TOL: f32 = 5e-3;

/// The sample counts `ctx` can draw.
fn supported_counts(ctx: &GpuContext) -> Vec<u32> {
    pemlight_core::scene::settings::MSAA_COUNTS
        .into_iter()
        .filter(|&n| shade::frame_color_format(ctx, Default::default(), n).is_ok())
        .collect()
}

fn msaa_options(mode: ShadowMode, msaa: u32) -> RendererOptions {
    RendererOptions {
        msaa,
        background: false,
        ..options(mode)
    }
}

/// A large matte quad in the plane z = 0, facing +Z, whose right edge is the line
/// x = 0.02 + EDGE_SLOPE·y (world units), seen head-on from (0, 0, 3): the plane is parallel
/// to the image, so the edge is a straight line of the same slope in pixels.
fn edge_scene() -> pemlight_core::scene::Scene {
    let edge = |y: f32| 0.02 + EDGE_SLOPE * y;
    let positions = vec![
        Vec3::new(-20.0, -20.0, 0.0),
        Vec3::new(edge(-20.0), -20.0, 0.0),
        Vec3::new(edge(20.0), 20.0, 0.0),
        Vec3::new(-20.0, 20.0, 0.0),
    ];
    let mesh = Mesh::new(
        "edge quad",
        positions,
        vec![Vec3::Z; 4],
        vec![[0, 1, 2], [0, 2, 3]],
        material(0.5, 0.0, 0.0),
    );
    scene(
        vec![mesh],
        camera(Vec3::new(0.0, 0.0, 3.0), Vec3::ZERO, 30.0),
    )
}

/// Pixel coordinates of world point `p` seen by `cam` (x right, y down, pixel (i, j) the
/// square [i, i+1) × [j, j+1)).
fn to_pixel(cam: &Camera, p: Vec3) -> (f32, f32) {
    let clip = cam.clip_from_view(0.1, 10.0) * cam.view_from_world() * Vec4::from((p, 1.0));
    let ndc = clip / clip.w;
    (
        (ndc.x + 1.0) * 0.5 * cam.width as f32,
        (1.0 - ndc.y) * 0.5 * cam.height as f32,
    )
}

/// The area of pixel (i, j) left of the line through `a` and `b` (pixel coordinates):
/// ∫ clamp(x_edge(y) − i, 0, 1) dy over the pixel's height, the integrand piecewise linear,
/// by the midpoint rule on 1000 rows (error below 10⁻⁶).
fn covered_area(a: (f32, f32), b: (f32, f32), i: usize, j: usize) -> f32 {
    let rows = 1000;
    let mut sum = 0.0f64;
    for k in 0..rows {
        let y = j as f64 + (k as f64 + 0.5) / rows as f64;
        let t = (y - a.1 as f64) / (b.1 - a.1) as f64;
        let x = a.0 as f64 + t * (b.0 - a.0) as f64;
        sum += (x - i as f64).clamp(0.0, 1.0);
    }
    (sum / rows as f64) as f32
}

fn constant_lighting(ctx: &GpuContext) -> Lighting {
    Lighting::new(
        ctx,
        CubeMap::filled(FACE, Rgb::ONE),
        1,
        SplitMode::Global,
        &FilterKind::SqrtCos,
        PemFormat::Rgba16Float,
    )
    .expect("lighting builds")
}

/// Each pixel that the quad's edge cuts resolves to the quad's value times its covered
/// area, to within 1/N (derivation at [`EDGE_SLOPE`]) plus rounding; pixels entirely on one
/// side are the quad's value or black. With N > 1 most cut pixels come out between the two,
/// which one sample per pixel cannot do.
#[test]
fn resolved_edge_pixels_are_their_covered_area() {
    let Some(ctx) = ctx() else { return };
    let lighting = constant_lighting(&ctx);
    let s = edge_scene();
    let cam = s.camera;
    let a = to_pixel(&cam, Vec3::new(0.02 - EDGE_SLOPE, -1.0, 0.0));
    let b = to_pixel(&cam, Vec3::new(0.02 + EDGE_SLOPE, 1.0, 0.0));
    for n in supported_counts(&ctx) {
        let frame = Renderer::new(&ctx, &s, &lighting, msaa_options(ShadowMode::None, n))
            .unwrap()
            .render(&ctx)
            .unwrap();
        let img = &frame.image;
        // The quad's value: a pixel far inside it.
        let inside = img.get(2, (IMAGE / 2) as usize).x;
        assert!(inside > 0.0, "the quad is lit");
        let (mut cut, mut between, mut worst) = (0, 0, 0.0f32);
        for j in 0..IMAGE as usize {
            for i in 0..IMAGE as usize {
                let area = covered_area(a, b, i, j);
                let got = img.get(i, j).x / inside;
                let err = (got - area).abs();
                let tol = 1.0 / n as f32 + COVERAGE_ROUNDING;
                let tol = if area == 0.0 || area == 1.0 {
                    COVERAGE_ROUNDING
                } else {
                    tol
                };
                assert!(
                    err <= tol,
                    "--msaa {n}: pixel ({i}, {j}) resolves to {got} of the quad's value, \
                     covered area {area} (tolerance {tol})"
                );
                if area > 0.0 && area < 1.0 {
                    cut += 1;
                    worst = worst.max(err);
                    if got > COVERAGE_ROUNDING && got < 1.0 - COVERAGE_ROUNDING {
                        between += 1;
                    }
                }
            }
        }
        assert!(cut >= IMAGE as usize, "--msaa {n}: the edge cuts every row");
        if n > 1 {
            assert!(
                between * 2 > cut,
                "--msaa {n}: only {between} of {cut} cut pixels lie between the two sides"
            );
        } else {
            assert_eq!(between, 0, "one sample per pixel gives no partial pixel");
        }
        eprintln!("--msaa {n}: {cut} cut pixels, worst |value − area| {worst:.4}");
    }
}

/// Pixels whose 3×3 neighbourhood one surface covers shade with multisampling within the
/// range their neighbourhood spans without it (the same value where the fragment runs once
/// per pixel at its centre; the mean over the pixel's samples where it runs per sample), up
/// to [`INTERIOR_TOL`] (plus half-float rounding where the multisampled frame is
/// `Rgba16Float`); only pixels that an edge crosses change beyond that.
#[test]
fn multisampling_changes_only_edge_pixels() {
    let Some(ctx) = ctx() else { return };
    let lighting = lighting(&ctx, test_environment(), 8);
    let s = scene(
        vec![
            pemlight_gpu::render::fixtures::uv_sphere(
                Vec3::new(0.0, 1.0, 0.0),
                1.0,
                24,
                32,
                material(0.5, 0.3, 0.8),
            ),
            pemlight_gpu::render::fixtures::quad(0.0, 0.0, 0.0, 3.0, material(0.5, 0.0, 0.0)),
        ],
        camera(Vec3::new(0.5, 2.5, 4.5), Vec3::new(0.0, 0.8, 0.0), 45.0),
    );
    let cover = coverage(&s);
    let inside = interior(&cover, IMAGE as usize, IMAGE as usize);
    // Unshadowed: the shadow test turns a rounding of the light-space depth into a step.
    let mut base = options(ShadowMode::Regions);
    base.shadows.visibility = false;
    let one = Renderer::new(&ctx, &s, &lighting, base)
        .unwrap()
        .render(&ctx)
        .unwrap()
        .image;
    for n in supported_counts(&ctx).into_iter().filter(|&n| n > 1) {
        let mut r =
            Renderer::new(&ctx, &s, &lighting, RendererOptions { msaa: n, ..base }).unwrap();
        let exact = r.color_format() == wgpu::TextureFormat::Rgba32Float;
        let many = r.render(&ctx).unwrap().image;
        let (mut same, mut edge_changed) = (0, 0);
        for (k, (&a, &b)) in one.data.iter().zip(&many.data).enumerate() {
            if inside[k] {
                let tol = if exact {
                    INTERIOR_TOL
                } else {
                    INTERIOR_TOL + 2f32.powi(-10)
                };
                // Devices that shade every sample (lavapipe does) average the shading over
                // the pixel instead of taking it at the centre: where it varies fast (a
                // bright region crossing the horizon) the pixel moves within the range its
                // 3×3 neighbourhood spans at one sample, never outside it. A broken resolve
                // (a sample of the background, of black, a lost sample) would leave it.
                let (x, y) = (k % IMAGE as usize, k / IMAGE as usize);
                let (mut lo, mut hi) = (a, a);
                for dy in 0..3 {
                    for dx in 0..3 {
                        let c = one.data[(y + dy - 1) * IMAGE as usize + x + dx - 1];
                        lo = lo.min(c);
                        hi = hi.max(c);
                    }
                }
                let slack = tol * a.max_element();
                let ok = (b - lo).min_element() >= -slack && (hi - b).min_element() >= -slack;
                assert!(
                    ok,
                    "--msaa {n}: interior pixel {k} changed: {a} → {b}, outside its \
                     neighbourhood's [{lo}, {hi}]"
                );
                same += 1;
            } else if a != b {
                edge_changed += 1;
            }
        }
        assert!(same > 1000, "--msaa {n}: {same} interior pixels");
        assert!(
            edge_changed > 20,
            "--msaa {n}: only {edge_changed} edge pixels changed"
        );
    }
}

/// The test's limit and its reason, as data beside the test (`render_msaa.json`).
fn speck_limits() -> (usize, f32) {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/render_msaa.json");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    (
        v["max_silhouette_specks"].as_u64().unwrap() as usize,
        v["speck_ratio"].as_f64().unwrap() as f32,
    )
}

/// Pixels darker than `ratio` times the darkest of their 8 neighbours (linear luminance),
/// as (x, y, luminance, darkest neighbour).
fn dark_specks(img: &RgbImage, ratio: f32) -> Vec<(usize, usize, f32, f32)> {
    let lum = |c: Rgb| 0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z;
    let (w, h) = (img.width, img.height);
    let mut out = Vec::new();
    for y in 1..h - 1 {
        for x in 1..w - 1 {
            let v = lum(img.get(x, y));
            let mut darkest = f32::INFINITY;
            for (dx, dy) in [
                (-1, -1),
                (0, -1),
                (1, -1),
                (-1, 0),
                (1, 0),
                (-1, 1),
                (0, 1),
                (1, 1),
            ] {
                let (nx, ny) = ((x as i32 + dx) as usize, (y as i32 + dy) as usize);
                darkest = darkest.min(lum(img.get(nx, ny)));
            }
            if v < ratio * darkest {
                out.push((x, y, v, darkest));
            }
        }
    }
    out
}

/// The default scene (`pemlight render` with no arguments: the knot on its ground under the
/// built-in sky, 960×540, 64 lights, 256² faces, 512² shadow maps) at one sample per pixel:
/// no dark single-pixel specks on the knot's silhouettes. The old two-sided rule flipped
/// interpolated normals that face away from the camera on front-facing silhouette triangles
/// into the surface; 22 pixels then came out darker than a third of all their neighbours.
#[test]
fn default_scene_silhouettes_have_no_dark_specks() {
    let Some(ctx) = ctx() else { return };
    let (max_specks, ratio) = speck_limits();
    let s = pemlight_core::scene::procedural::default_scene(0.0);
    let (cube, _) =
        pemlight_core::env::load_environment(&s.env.source, &Default::default()).unwrap();
    let settings = pemlight_core::scene::settings::RenderSettings::default();
    let lighting = Lighting::new(
        &ctx,
        cube,
        settings.lights,
        settings.split,
        &settings.filter,
        PemFormat::Rgba16Float,
    )
    .unwrap();
    let o = RendererOptions {
        msaa: 1,
        ..RendererOptions::from_settings(&settings)
    };
    let img = Renderer::new(&ctx, &s, &lighting, o)
        .unwrap()
        .render(&ctx)
        .unwrap()
        .image;
    let specks = dark_specks(&img, ratio);
    if specks.len() > max_specks {
        let path = save("default_scene_specks", &img);
        panic!(
            "{} dark specks (at most {max_specks}), first {:?}; image {}",
            specks.len(),
            &specks[..specks.len().min(8)],
            path.display()
        );
    }
}
