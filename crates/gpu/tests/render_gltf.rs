//! glTF materials on a device: the white furnace of every lobe in every lighting method, the
//! regions method against its CPU twin, textures read as their CPU twin reads them, normal
//! textures, alpha masks (in the pre-pass and the shadow maps) and emission. Small on purpose
//! (64×64 images, faces of 32). Each test prints why and passes when there is no device
//! (unless `PEMLIGHT_REQUIRE_GPU=1`).

mod render_support;

use glam::{Vec2, Vec3, Vec4};
use pemlight_core::image_io::RgbImage;
use pemlight_core::model::tables::albedo_tables;
use pemlight_core::regions::pbr::PbrPixel;
use pemlight_core::scene::settings::ShadowMode;
use pemlight_core::scene::surface::SurfacePoint;
use pemlight_core::scene::texture::{ColorSpace, Texture, TextureRef};
use pemlight_core::scene::{AlphaMode, Material, Mesh, Pbr, Scene};
use pemlight_core::{CubeMap, Rgb};
use pemlight_gpu::render::cpu_twin::{
    cast, geometric_normal, pixel_ray, read_pyramids, shade_gltf_regions_unshadowed, shading_frame,
    surface_at, GltfLighting,
};
use pemlight_gpu::render::fixtures::{quad, uv_sphere};
use pemlight_gpu::render::{Frame, Lighting, Renderer, RendererOptions};
use pemlight_gpu::GpuContext;
use render_support::*;
use std::sync::Arc;

fn render(ctx: &GpuContext, scene: &Scene, lighting: &Lighting, options: RendererOptions) -> Frame {
    Renderer::new(ctx, scene, lighting, options)
        .expect("renderer")
        .render(ctx)
        .expect("frame")
}

fn unshadowed(mode: ShadowMode) -> RendererOptions {
    let mut o = options(mode);
    o.shadows.visibility = false;
    o
}

fn gltf(base: f32, metallic: f32, roughness: f32) -> Material {
    Material::Pbr(Pbr::new(Vec3::splat(base), metallic, roughness))
}

/// White-furnace tolerance, relative. The diffuse lobe and the split sum shared out by the
/// PEMs are their tabulated albedo times a quotient that is exactly the (constant) radiance
/// (the roughness values lie below the wide-lobe band at N = 24; the wide lobes' quadrature
/// meets the furnace only to its sampling error, `pemlight_core::regions::pbr`, tested on
/// the CPU, and the GPU follows its twin, `unshadowed_gltf_regions_match_the_cpu_twin`), so
/// what remains is f32
/// rounding of sums over 24 regions (10⁻⁵), the half-float store of the GGX ladder (1 is
/// exact in half floats) and the table lookup, the same arithmetic on both sides: 10⁻³.
const FURNACE_TOL: f32 = 1e-3;

/// Under L ≡ 1 with nothing in the way, every pixel of a glTF sphere is what the BRDF's lobes
/// reflect of a white environment: `(1 − m) c E_d(μ) + F0·A(μ, r) + B(μ, r)`, the tables of
/// `pemlight_core::model::tables` at the pixel's `μ = n·v`, for roughness from the mirror to
/// the wide-lobe band, dielectric and metal.
#[test]
fn white_furnace_gives_every_lobes_albedo() {
    let Some(ctx) = ctx() else { return };
    let lighting = lighting(&ctx, CubeMap::filled(FACE, Rgb::ONE), 24);
    let cam = camera(Vec3::new(0.0, 0.0, 4.0), Vec3::ZERO, 40.0);
    let tables = albedo_tables();
    let cases = [
        gltf(0.8, 0.0, 0.0),
        gltf(0.8, 0.0, 0.2),
        gltf(0.5, 1.0, 0.1),
        gltf(0.9, 1.0, 0.25),
    ];
    for material in cases {
        let p = *material.as_pbr().unwrap();
        let s = scene(vec![uv_sphere(Vec3::ZERO, 1.0, 48, 64, material)], cam);
        let frame = render(&ctx, &s, &lighting, unshadowed(ShadowMode::Regions));
        let (w, h) = (cam.width, cam.height);
        let (mut hits, mut worst) = (0, 0.0f32);
        for j in 0..h {
            for i in 0..w {
                let (o, d) = pixel_ray(&cam, i, j);
                let Some(hit) = cast(&s, o, d) else { continue };
                let (pos, normal) = surface_at(&s.meshes[0], &hit);
                let ng = geometric_normal(&s.meshes[0], &hit);
                let v = (cam.origin - pos).normalize();
                let (n, _) = shading_frame(normal, ng, v);
                let px = PbrPixel::new(n, v, p.point(), 24, tables);
                let expect = p.point().diffuse_color() * px.diffuse_albedo
                    + px.specular_albedo * px.sheen_view_scaling
                    + p.sheen_color * px.sheen_albedo;
                let got = frame.image.get(i as usize, j as usize);
                let err = ((got - expect).abs() / expect.max(Rgb::splat(1e-3))).max_element();
                worst = worst.max(err);
                hits += 1;
            }
        }
        assert!(hits > 1000, "the sphere covers the image: {hits}");
        assert!(
            worst <= FURNACE_TOL,
            "{p:?}: worst relative error {worst} against the lobes' albedo"
        );
    }
}

/// GPU against the CPU twin of the unshadowed glTF regions method
/// (`cpu_twin::shade_gltf_regions_unshadowed`): the same regions, PEM values and GGX ladder;
/// what differs is the hardware's filtering (8 fractional bits of bilinear and level weights:
/// 2⁻⁹ of the blended texels' range, as in `render_regions.rs`), the half-float store of the
/// GGX ladder (2⁻¹¹) and f32 evaluation order: 1 % of the pixel plus 10⁻³ of the mean.
const PARITY_REL_TOL: f32 = 1e-2;

#[test]
fn unshadowed_gltf_regions_match_the_cpu_twin() {
    let Some(ctx) = ctx() else { return };
    let lighting = lighting(&ctx, test_environment(), 12);
    let pyramids = read_pyramids(&ctx, &lighting.pems).expect("read PEMs back");
    let ggx = lighting.ggx();
    let (_, share_levels) = lighting.ggx_levels();
    let twin = GltfLighting {
        regions: &lighting.regions,
        pems: &pyramids,
        env: &lighting.cube,
        ggx: &ggx,
        share_levels: &share_levels,
    };
    let mut sheen = Pbr::new(Vec3::new(0.5, 0.3, 0.2), 0.0, 0.9);
    sheen.sheen_color = Vec3::splat(0.8);
    sheen.sheen_roughness = 0.4;
    for material in [
        gltf(0.6, 0.0, 0.0),
        gltf(0.6, 0.0, 0.25),
        gltf(0.8, 1.0, 0.6),
        gltf(0.5, 0.0, 1.0),
        Material::Pbr(sheen),
    ] {
        let s = scene(
            vec![
                uv_sphere(Vec3::ZERO, 1.0, 48, 64, material),
                quad(0.0, -1.0, 0.0, 3.0, gltf(0.5, 0.0, 0.7)),
            ],
            camera(Vec3::new(1.0, 1.5, 4.0), Vec3::new(0.0, -0.3, 0.0), 50.0),
        );
        let frame = render(&ctx, &s, &lighting, unshadowed(ShadowMode::Regions));
        let cam = s.camera;
        let (w, h) = (cam.width as usize, cam.height as usize);
        let mean = frame
            .image
            .data
            .iter()
            .map(|c| c.max_element())
            .sum::<f32>()
            / (w * h) as f32;
        let cover = coverage(&s);
        let inside = interior(&cover, w, h);
        let mut expected = RgbImage::filled(w, h, Rgb::ZERO);
        let (mut checked, mut failures) = (0, Vec::new());
        for j in 1..h - 1 {
            for i in 1..w - 1 {
                if cover[j * w + i].is_none() || !inside[j * w + i] {
                    continue;
                }
                let (o, d) = pixel_ray(&cam, i as u32, j as u32);
                let hit = cast(&s, o, d).expect("hit");
                let mesh = &s.meshes[hit.mesh];
                let (p, normal) = surface_at(mesh, &hit);
                let p_mat = mesh.material.as_pbr().unwrap().point();
                let expect = shade_gltf_regions_unshadowed(
                    &twin,
                    normal,
                    geometric_normal(mesh, &hit),
                    (cam.origin - p).normalize(),
                    p_mat,
                    1.0,
                    Rgb::ZERO,
                );
                *expected.get_mut(i, j) = expect;
                let got = frame.image.get(i, j);
                let tol = PARITY_REL_TOL * expect.max_element() + 1e-3 * mean;
                if (got - expect).abs().max_element() > tol {
                    failures.push((i, j, got, expect));
                }
                checked += 1;
            }
        }
        assert!(checked > 500, "enough interior pixels: {checked}");
        if !failures.is_empty() {
            let name = format!("gltf_twin_r{}", material.as_pbr().unwrap().roughness);
            let got = save(&format!("{name}_gpu"), &frame.image);
            let want = save(&format!("{name}_twin"), &expected);
            panic!(
                "{} of {checked} pixels differ from the twin (images {} and {}), first {:?}",
                failures.len(),
                got.display(),
                want.display(),
                &failures[..failures.len().min(5)]
            );
        }
    }
}

/// A 2 × 2 texture of `texels` in `cs`, read with the default sampler from set 0.
fn texture(texels: [[u8; 4]; 4], cs: ColorSpace) -> TextureRef {
    TextureRef::new(Arc::new(
        Texture::new("test texture", 2, 2, texels.to_vec(), cs).unwrap(),
    ))
}

/// A quad facing +Z at z = 0, [−1, 1]², texture coordinates spanning [0, 1]² (v down the
/// image), tangent +X.
fn textured_quad(material: Material) -> Mesh {
    let mut m = Mesh::new(
        "textured quad",
        vec![
            Vec3::new(-1.0, 1.0, 0.0),
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::new(1.0, -1.0, 0.0),
            Vec3::new(-1.0, -1.0, 0.0),
        ],
        vec![Vec3::Z; 4],
        vec![[0, 3, 2], [0, 2, 1]],
        material,
    );
    m.uvs = vec![
        Vec2::new(0.0, 0.0),
        Vec2::new(1.0, 0.0),
        Vec2::new(1.0, 1.0),
        Vec2::new(0.0, 1.0),
    ];
    m.tangents = vec![Vec4::new(1.0, 0.0, 0.0, 1.0); 4];
    m
}

/// Under a white furnace the textured material's pixels follow the textures as the CPU twin
/// reads them (`Mesh::surface_at` at level of detail 0: the quad is magnified, 64 pixels over
/// 2 texels): base colour (sRGB) and metallic-roughness (linear B and G) change the lobes'
/// albedo texel by texel, the occlusion texture darkens to `ao` (nothing else darkens in a
/// furnace), emission adds. Tolerance: FURNACE_TOL of the pixel plus the hardware's 8 bits of
/// bilinear weight, 2⁻⁹ of the texels' range for each of the four textures a pixel's value
/// follows (at most 1 each in a white furnace): 2⁻⁷ absolute. The roughness texels (G, at
/// most 80/255) stay below the wide-lobe band at N = 12, where the furnace is exact.
#[test]
fn textures_are_read_as_their_twin_reads_them() {
    let Some(ctx) = ctx() else { return };
    let lighting = lighting(&ctx, CubeMap::filled(FACE, Rgb::ONE), 12);
    let mut pbr = Pbr::new(Vec3::ONE, 1.0, 1.0);
    pbr.emissive = Vec3::new(0.1, 0.0, 0.05);
    pbr.occlusion_strength = 1.0;
    let mut q = textured_quad(Material::Pbr(pbr));
    q.textures.base_color = Some(texture(
        [
            [255, 64, 0, 255],
            [0, 255, 64, 255],
            [64, 0, 255, 255],
            [200, 200, 200, 255],
        ],
        ColorSpace::Srgb,
    ));
    q.textures.metallic_roughness = Some(texture(
        [
            [0, 60, 0, 0],
            [0, 80, 255, 0],
            [0, 30, 60, 0],
            [0, 70, 255, 0],
        ],
        ColorSpace::Linear,
    ));
    q.textures.occlusion = Some(texture(
        [[255; 4], [128, 0, 0, 0], [60, 0, 0, 0], [255; 4]],
        ColorSpace::Linear,
    ));
    q.textures.emissive = Some(texture(
        [[255; 4], [0, 0, 0, 255], [255; 4], [128, 128, 128, 255]],
        ColorSpace::Srgb,
    ));
    let cam = camera(Vec3::new(0.0, 0.0, 2.2), Vec3::ZERO, 50.0);
    let s = scene(vec![q], cam);
    let frame = render(&ctx, &s, &lighting, unshadowed(ShadowMode::Regions));
    let tables = albedo_tables();
    let (mut checked, mut worst) = (0, 0.0f32);
    for j in 0..cam.height {
        for i in 0..cam.width {
            let (o, d) = pixel_ray(&cam, i, j);
            let Some(hit) = cast(&s, o, d) else { continue };
            let mesh = &s.meshes[0];
            let a = mesh.attributes_at(hit.triangle, hit.b1, hit.b2);
            let SurfacePoint::Pbr {
                point,
                occlusion,
                emissive,
                ..
            } = mesh.surface_at(&a, 0.0)
            else {
                panic!("a glTF quad")
            };
            let (pos, normal) = surface_at(mesh, &hit);
            let v = (cam.origin - pos).normalize();
            let (n, _) = shading_frame(normal, geometric_normal(mesh, &hit), v);
            let px = PbrPixel::new(n, v, point, 12, tables);
            let lit = point.diffuse_color() * px.diffuse_albedo + px.specular_albedo;
            let expect = lit * occlusion + emissive;
            let got = frame.image.get(i as usize, j as usize);
            let err = (got - expect).abs().max_element()
                - FURNACE_TOL * expect.max_element()
                - 2f32.powi(-7);
            worst = worst.max(err);
            checked += 1;
        }
    }
    assert!(checked > 1500, "the quad covers the image: {checked}");
    assert!(worst <= 0.0, "an error {worst} above the tolerance");
}

/// A normal texture bends the shading normal as a tilted surface would be: a flat quad whose
/// normal texture leans every texel by 30° about its tangent's axis shades exactly like the
/// quad tilted by 30° without one, in an environment that is not constant (unshadowed, both
/// on the device; 1 % of the pixel plus 10⁻³ of the mean: the 8-bit texel gives the normal to
/// about 0.5°, the two images' rasterisation differs only in position).
#[test]
fn a_normal_texture_tilts_the_shading() {
    let Some(ctx) = ctx() else { return };
    let lighting = lighting(&ctx, test_environment(), 12);
    let m = gltf(0.7, 0.0, 0.5);
    let tilt = 30f32.to_radians();
    // Tangent space (sin, 0, cos) → texel ((sin + 1)/2, ½, (cos + 1)/2).
    let texel = [
        ((tilt.sin() + 1.0) * 127.5).round() as u8,
        128,
        ((tilt.cos() + 1.0) * 127.5).round() as u8,
        255,
    ];
    let mut bent = textured_quad(m);
    bent.textures.normal = Some(texture([texel; 4], ColorSpace::Linear));
    let mut tilted = textured_quad(m);
    // The tangent-space tilt towards +X: the normal (sin, 0, cos) in world space.
    let n = Vec3::new(tilt.sin(), 0.0, tilt.cos());
    tilted.normals = vec![n; 4];
    tilted.tangents.clear();
    let cam = camera(Vec3::new(0.3, 0.2, 2.4), Vec3::ZERO, 50.0);
    let a = render(
        &ctx,
        &scene(vec![bent], cam),
        &lighting,
        unshadowed(ShadowMode::Regions),
    );
    let b = render(
        &ctx,
        &scene(vec![tilted], cam),
        &lighting,
        unshadowed(ShadowMode::Regions),
    );
    let mean =
        b.image.data.iter().map(|c| c.max_element()).sum::<f32>() / b.image.data.len() as f32;
    let mut checked = 0;
    for (k, (x, y)) in a.image.data.iter().zip(&b.image.data).enumerate() {
        if y.max_element() == 0.0 {
            continue;
        }
        let tol = 1e-2 * y.max_element() + 1e-3 * mean;
        assert!(
            (*x - *y).abs().max_element() <= tol,
            "pixel {k}: bent {x} against tilted {y}"
        );
        checked += 1;
    }
    assert!(checked > 1500, "{checked}");
    // And the texture does something: the flat quad without it differs.
    let flat = render(
        &ctx,
        &scene(vec![textured_quad(m)], cam),
        &lighting,
        unshadowed(ShadowMode::Regions),
    );
    let differs = flat
        .image
        .data
        .iter()
        .zip(&b.image.data)
        .filter(|(f, t)| (**f - **t).abs().max_element() > 0.05 * t.max_element())
        .count();
    assert!(differs > 500, "the tilt shows: {differs} pixels differ");
}

/// An alpha mask removes what is below its cutoff from the image and from the shadow maps.
/// A card above a ground under light from above (the +Y face lit): seen from below its edge,
/// the ground under the card is in its shadow when the card is opaque (alpha 0.8: the card
/// hides about a third of the lit face from there, so at most 80 % of the light of the
/// unshadowed ground remains), and lit when the card is masked
/// out (alpha 0.2 < 0.5) — within 10 % of the frame with the same card masked out and a
/// receiver only (which the shadow maps never draw; the difference left is the shadow maps'
/// plan, which the card's role changes: the ground's self-shadowing of the lights below it),
/// where the masked-out card itself does not show either.
#[test]
fn an_alpha_mask_cuts_geometry_and_shadows() {
    use pemlight_core::scene::ShadowRole;
    let Some(ctx) = ctx() else { return };
    // The −Z face dimly lit: the background behind the card, and something for its
    // underside to reflect.
    let env = faces_lit(&[
        (pemlight_core::Face::PosY, Rgb::splat(4.0)),
        (pemlight_core::Face::NegZ, Rgb::splat(0.5)),
    ]);
    let lighting = lighting(&ctx, env, 12);
    let cam = camera(Vec3::new(0.0, 0.0, 3.5), Vec3::new(0.0, -1.0, 0.0), 50.0);
    let ground = quad(0.0, -1.0, 0.0, 3.0, gltf(0.6, 0.0, 0.8));
    let card = |alpha: f32, role: ShadowRole| {
        let mut pbr = Pbr::new(Vec3::splat(0.7), 0.0, 0.6);
        pbr.alpha_mode = AlphaMode::Mask { cutoff: 0.5 };
        pbr.alpha = alpha;
        let mut q = quad(0.0, 0.5, 0.0, 0.6, Material::Pbr(pbr));
        q.uvs = vec![Vec2::ZERO; q.positions.len()];
        q.shadows = role;
        q
    };
    let frame = |alpha: f32, role: ShadowRole| {
        render(
            &ctx,
            &scene(vec![ground.clone(), card(alpha, role)], cam),
            &lighting,
            options(ShadowMode::Regions),
        )
        .image
    };
    // The pixels that see the ground under the card.
    let alone = scene(vec![ground.clone()], cam);
    let card_only = scene(vec![card(1.0, ShadowRole::Both)], cam);
    let mut under = Vec::new();
    let mut card_pixels = Vec::new();
    for j in 0..cam.height {
        for i in 0..cam.width {
            let (o, d) = pixel_ray(&cam, i, j);
            let k = (j * cam.width + i) as usize;
            if cast(&card_only, o, d).is_some() {
                card_pixels.push(k);
                continue;
            }
            if let Some(hit) = cast(&alone, o, d) {
                let (p, _) = surface_at(&alone.meshes[0], &hit);
                if p.x.abs() < 0.4 && p.z.abs() < 0.4 {
                    under.push(k);
                }
            }
        }
    }
    assert!(
        under.len() > 50 && card_pixels.len() > 50,
        "{} {}",
        under.len(),
        card_pixels.len()
    );
    let mean = |img: &RgbImage, px: &[usize]| {
        px.iter().map(|&k| img.data[k].max_element()).sum::<f32>() / px.len() as f32
    };
    let masked = frame(0.2, ShadowRole::Both);
    let receiver = frame(0.2, ShadowRole::Receiver);
    let opaque = frame(0.8, ShadowRole::Both);
    let (m, r, o) = (
        mean(&masked, &under),
        mean(&receiver, &under),
        mean(&opaque, &under),
    );
    assert!(
        (m - r).abs() <= 0.1 * r,
        "the masked-out card casts no shadow: {m} under it against {r}"
    );
    assert!(
        o <= 0.8 * r,
        "the opaque card casts one: {o} under it against {r}"
    );
    // Where the card would be, the masked frame shows what lies behind it, as the receiver's.
    let (mc, rc) = (mean(&masked, &card_pixels), mean(&receiver, &card_pixels));
    assert!(
        (mc - rc).abs() <= 0.1 * rc,
        "the masked-out card does not show: {mc} against {rc}"
    );
    assert!(
        (mean(&opaque, &card_pixels) - rc).abs() > 0.1 * rc,
        "the opaque card shows"
    );
}

/// A texture wider than the device's largest 2-D texture is refused when the renderer is
/// made, naming the mesh, the slot, the texture and the limit (a request larger than the
/// device allows: an error, not a device loss).
#[test]
fn a_texture_beyond_the_device_is_refused_by_name() {
    let Some(ctx) = ctx() else { return };
    let lighting = lighting(&ctx, CubeMap::filled(FACE, Rgb::ONE), 6);
    let max = ctx.device.limits().max_texture_dimension_2d as usize;
    let wide = Texture::new(
        "wide.png",
        max + 1,
        1,
        vec![[255; 4]; max + 1],
        ColorSpace::Srgb,
    )
    .expect("a CPU texture of any size");
    let mut q = textured_quad(gltf(0.5, 0.0, 0.5));
    q.name = "shirt".into();
    q.textures.base_color = Some(TextureRef::new(Arc::new(wide)));
    let cam = camera(Vec3::new(0.0, 0.0, 2.2), Vec3::ZERO, 50.0);
    let e = match Renderer::new(
        &ctx,
        &scene(vec![q], cam),
        &lighting,
        options(ShadowMode::Regions),
    ) {
        Ok(_) => panic!("a texture beyond the device's limit was accepted"),
        Err(e) => e.to_string(),
    };
    for needle in [
        "shirt",
        "base colour",
        "wide.png",
        "max_texture_dimension_2d",
    ] {
        assert!(e.contains(needle), "{needle}: {e}");
    }
}
