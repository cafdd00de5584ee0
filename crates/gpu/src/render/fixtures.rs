//! Small analytic meshes for the renderer's tests and benchmarks: a UV sphere, an axis-aligned
//! box and a horizontal quad, with exact normals, so that expected values can be derived by
//! hand.

use glam::{Vec2, Vec3};
use pemlight_core::scene::{Material, Mesh};

/// A UV sphere of `radius` about `centre` with `rings` latitude bands and `segments`
/// longitude segments; normals are the exact radial directions, triangles counter-clockwise
/// seen from outside.
pub fn uv_sphere(centre: Vec3, radius: f32, rings: u32, segments: u32, material: Material) -> Mesh {
    let (rings, segments) = (rings.max(2), segments.max(3));
    let mut positions = Vec::new();
    let mut normals = Vec::new();
    let mut uvs = Vec::new();
    for r in 0..=rings {
        let theta = std::f32::consts::PI * r as f32 / rings as f32;
        for s in 0..=segments {
            let phi = std::f32::consts::TAU * s as f32 / segments as f32;
            let n = Vec3::new(
                theta.sin() * phi.cos(),
                theta.cos(),
                -theta.sin() * phi.sin(),
            );
            positions.push(centre + radius * n);
            normals.push(n);
            uvs.push(Vec2::new(
                s as f32 / segments as f32,
                r as f32 / rings as f32,
            ));
        }
    }
    let row = segments + 1;
    let mut indices = Vec::new();
    for r in 0..rings {
        for s in 0..segments {
            let a = r * row + s;
            let b = a + row;
            if r > 0 {
                indices.push([a, b, a + 1]);
            }
            if r + 1 < rings {
                indices.push([a + 1, b, b + 1]);
            }
        }
    }
    let mut mesh = Mesh::new("uv sphere", positions, normals, indices, material);
    mesh.uvs = uvs;
    mesh
}

/// A horizontal square of half-size `half` at height `y` about `(cx, cz)`, normal +Y.
pub fn quad(cx: f32, y: f32, cz: f32, half: f32, material: Material) -> Mesh {
    let positions = vec![
        Vec3::new(cx - half, y, cz - half),
        Vec3::new(cx - half, y, cz + half),
        Vec3::new(cx + half, y, cz + half),
        Vec3::new(cx + half, y, cz - half),
    ];
    let mut mesh = Mesh::new(
        "quad",
        positions,
        vec![Vec3::Y; 4],
        vec![[0, 1, 2], [0, 2, 3]],
        material,
    );
    mesh.uvs = vec![
        Vec2::new(0.0, 0.0),
        Vec2::new(0.0, 1.0),
        Vec2::new(1.0, 1.0),
        Vec2::new(1.0, 0.0),
    ];
    mesh
}

/// An axis-aligned box from `min` to `max` with flat faces (four vertices each, outward
/// normals, counter-clockwise seen from outside).
pub fn axis_box(min: Vec3, max: Vec3, material: Material) -> Mesh {
    let mut positions = Vec::new();
    let mut normals = Vec::new();
    let mut indices = Vec::new();
    let corner = |i: usize| {
        Vec3::new(
            if i & 1 == 0 { min.x } else { max.x },
            if i & 2 == 0 { min.y } else { max.y },
            if i & 4 == 0 { min.z } else { max.z },
        )
    };
    // Each face: its normal and four corner indices counter-clockwise seen from outside.
    let faces: [(Vec3, [usize; 4]); 6] = [
        (Vec3::X, [1, 3, 7, 5]),
        (-Vec3::X, [0, 4, 6, 2]),
        (Vec3::Y, [2, 6, 7, 3]),
        (-Vec3::Y, [0, 1, 5, 4]),
        (Vec3::Z, [4, 5, 7, 6]),
        (-Vec3::Z, [0, 2, 3, 1]),
    ];
    for (n, c) in faces {
        let base = positions.len() as u32;
        for i in c {
            positions.push(corner(i));
            normals.push(n);
        }
        indices.push([base, base + 1, base + 2]);
        indices.push([base, base + 2, base + 3]);
    }
    Mesh::new("box", positions, normals, indices, material)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Triangles wind counter-clockwise seen from outside: the geometric normal agrees with
    /// the vertex normals.
    #[test]
    fn fixtures_wind_outwards() {
        let m = Material::default();
        for mesh in [
            uv_sphere(Vec3::new(1.0, 2.0, 3.0), 0.5, 6, 8, m),
            quad(0.0, 0.0, 0.0, 1.0, m),
            axis_box(Vec3::ZERO, Vec3::ONE, m),
        ] {
            for tri in &mesh.indices {
                let [a, b, c] = tri.map(|i| mesh.positions[i as usize]);
                let g = (b - a).cross(c - a);
                let n: Vec3 = tri.iter().map(|&i| mesh.normals[i as usize]).sum();
                assert!(g.dot(n) > 0.0, "{} {tri:?}", mesh.name);
            }
        }
    }
}
