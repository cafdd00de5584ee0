//! Small analytic scenes for the tests: spheres, quads, cameras.

use glam::Vec3;
use pemlight_core::scene::{Camera, EnvSpec, Material, Mesh, Scene};
use std::f32::consts::PI;

/// A UV sphere of `stacks × slices` quads (the poles as triangle fans), counter-clockwise
/// seen from outside. `smooth`: shared vertices with the analytic normals; otherwise every
/// triangle has its own three vertices carrying its face normal (a convex polyhedron whose
/// shading normals equal its geometric normals).
pub fn sphere(
    centre: Vec3,
    radius: f32,
    stacks: usize,
    slices: usize,
    smooth: bool,
    material: Material,
) -> Mesh {
    let point = |st: usize, sl: usize| -> Vec3 {
        let theta = PI * st as f32 / stacks as f32;
        let phi = 2.0 * PI * (sl % slices) as f32 / slices as f32;
        Vec3::new(
            theta.sin() * phi.cos(),
            theta.cos(),
            -theta.sin() * phi.sin(),
        )
    };
    // Faces as unit-sphere corner triples.
    let mut faces: Vec<[Vec3; 3]> = Vec::new();
    for st in 0..stacks {
        for sl in 0..slices {
            let (a, b) = (point(st, sl), point(st, sl + 1));
            let (c, d) = (point(st + 1, sl), point(st + 1, sl + 1));
            if st != 0 {
                faces.push([a, c, b]);
            }
            if st + 1 != stacks {
                faces.push([b, c, d]);
            }
        }
    }
    let mut positions = Vec::new();
    let mut normals = Vec::new();
    let mut indices = Vec::new();
    for f in faces {
        let ng = (f[1] - f[0]).cross(f[2] - f[0]).normalize();
        let base = positions.len() as u32;
        for &u in &f {
            positions.push(centre + radius * u);
            normals.push(if smooth { u } else { ng });
        }
        indices.push([base, base + 1, base + 2]);
    }
    Mesh::new("sphere", positions, normals, indices, material)
}

/// The quad with corners `c0, c1, c2, c3` (counter-clockwise seen from its front), as two
/// triangles with the face normal at every vertex.
pub fn quad(name: &str, corners: [Vec3; 4], material: Material) -> Mesh {
    let n = (corners[1] - corners[0])
        .cross(corners[2] - corners[0])
        .normalize();
    Mesh::new(
        name,
        corners.to_vec(),
        vec![n; 4],
        vec![[0, 1, 2], [0, 2, 3]],
        material,
    )
}

/// The horizontal square `[−h, h]²` at height `y`, facing +Y.
pub fn floor(name: &str, half: f32, y: f32, material: Material) -> Mesh {
    quad(
        name,
        [
            Vec3::new(-half, y, half),
            Vec3::new(half, y, half),
            Vec3::new(half, y, -half),
            Vec3::new(-half, y, -half),
        ],
        material,
    )
}

/// A look-at camera with +Y up.
pub fn camera(origin: Vec3, target: Vec3, fov_y_deg: f32, width: u32, height: u32) -> Camera {
    Camera {
        origin,
        target,
        up: Vec3::Y,
        fov_y_deg,
        width,
        height,
    }
}

/// A scene of `meshes` seen by `camera`; the environment is passed to the renderer
/// separately, so the spec is the default.
pub fn scene(meshes: Vec<Mesh>, camera: Camera) -> Scene {
    Scene::new(meshes, camera, EnvSpec::default())
}

/// A material.
pub fn material(kd: Vec3, ks: Vec3, gloss: f32) -> Material {
    Material::phong(kd, ks, gloss)
}

/// A glTF material of one colour without sheen, emission or textures.
pub fn pbr(base_color: Vec3, metallic: f32, roughness: f32) -> Material {
    Material::Pbr(pemlight_core::scene::Pbr::new(
        base_color, metallic, roughness,
    ))
}

/// Gives a quad made by [`quad`] or [`floor`] texture coordinates (u from its first corner
/// to its second, v from its second to its third, so that `u` runs along `c1 − c0`) and the
/// matching tangents (`c1 − c0`, handedness +1).
pub fn with_uvs(mut mesh: Mesh) -> Mesh {
    use glam::{Vec2, Vec4};
    mesh.uvs = vec![
        Vec2::new(0.0, 0.0),
        Vec2::new(1.0, 0.0),
        Vec2::new(1.0, 1.0),
        Vec2::new(0.0, 1.0),
    ];
    let t = (mesh.positions[1] - mesh.positions[0]).normalize();
    mesh.tangents = vec![Vec4::new(t.x, t.y, t.z, 1.0); 4];
    mesh
}

/// A texture of `width × height` texels in `color_space`, read with the nearest texel when
/// magnified (the reference reads level 0 with the magnification filter).
pub fn texture(
    width: usize,
    height: usize,
    texels: Vec<[u8; 4]>,
    color_space: pemlight_core::scene::texture::ColorSpace,
) -> pemlight_core::scene::texture::TextureRef {
    use pemlight_core::scene::texture::{Filter, Texture, TextureRef};
    let t = Texture::new("test texture", width, height, texels, color_space)
        .expect("test texture sizes match");
    let mut r = TextureRef::new(std::sync::Arc::new(t));
    r.sampler.mag = Filter::Nearest;
    r
}
