//! GPU data of the regions method (`--shadows regions`, the default; the maths is
//! [`pemlight_core::regions`]): one [`GpuRegion`] per region with its vector irradiance,
//! the corners of its spherical quadrilaterals and its cells ([`GpuCell`], for the diffuse
//! term of a region that straddles the horizon), and per material the prefiltered
//! unshadowed glossy lobe `U_s` as a small cube texture.

use super::error::RenderError;
use crate::context::GpuContext;
use pemlight_core::model::Lobe;
use pemlight_core::regions::RegionLight;
use pemlight_core::CubeMap;

/// One region (`GpuRegion` in `shade/bindings.wgsl`).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct GpuRegion {
    /// `∫_R L_red(ω) ω dω` (xyz) and the region's mean red radiance (w).
    pub red: [f32; 4],
    /// The same for green.
    pub green: [f32; 4],
    /// The same for blue.
    pub blue: [f32; 4],
    /// Axis (xyz) and `sin` of the angular radius (w) of a cone holding the region: the
    /// region is wholly above n's horizon when `n·axis ≥ w`, wholly below when `≤ −w`.
    pub cone: [f32; 4],
    /// Index of the region's first quadrilateral in the corner buffer (4 corners each).
    pub first_quad: u32,
    /// Number of quadrilaterals (one per face the region covers).
    pub quad_count: u32,
    /// Index of the region's first cell in the cell buffer.
    pub first_cell: u32,
    /// Number of cells ([`pemlight_core::regions::RegionLight::cells`]).
    pub cell_count: u32,
    /// Face coordinates (those of `Face::direction`) of the texel edges where the cells'
    /// columns begin, the first `cells_x` of them ([`pemlight_core::regions::CellGrid`]).
    pub cell_u: [f32; 4],
    /// The same for the cells' rows.
    pub cell_v: [f32; 4],
    /// Face coordinate where the last column ends.
    pub cell_u_end: f32,
    /// Face coordinate where the last row ends.
    pub cell_v_end: f32,
    /// Columns (bits 0–7) and rows (bits 8–15) of cells on each face; cell (face q, row j,
    /// column i) is `first_cell + (q · rows + j) · columns + i`.
    pub cell_grid: u32,
    /// The face (layer index) of quadrilateral q in bits 3q to 3q + 2.
    pub faces: u32,
    /// `Φ_R = ∫_R ω dω`, the region's vector solid angle (xyz,
    /// [`pemlight_core::regions::RegionLight::vector_solid_angle`]) and its solid angle
    /// `Ω_R` (w, [`pemlight_core::regions::RegionLight::solid_angle`]).
    pub solid: [f32; 4],
}

/// The cell-grid fields of [`GpuRegion`] for `grid`.
fn gpu_grid(grid: &pemlight_core::regions::CellGrid) -> ([f32; 4], [f32; 4], f32, f32, u32, u32) {
    let (cols, rows) = (grid.x_edges.len() - 1, grid.y_edges.len() - 1);
    let first = |edges: &[usize]| -> [f32; 4] {
        std::array::from_fn(|k| edges.get(k).map_or(0.0, |&e| grid.coordinate(e)))
    };
    let faces = grid
        .faces
        .iter()
        .enumerate()
        .fold(0u32, |bits, (q, f)| bits | (f.index() as u32) << (3 * q));
    (
        first(&grid.x_edges[..cols]),
        first(&grid.y_edges[..rows]),
        grid.coordinate(grid.x_edges[cols]),
        grid.coordinate(grid.y_edges[rows]),
        cols as u32 | (rows as u32) << 8,
        faces,
    )
}

/// One cell of a region (`GpuCell` in `shade/bindings.wgsl`; [`pemlight_core::regions::RegionCell`]).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct GpuCell {
    /// `∫_c L_red(ω) ω dω` (xyz) and the cell's mean red radiance (w).
    pub red: [f32; 4],
    /// The same for green.
    pub green: [f32; 4],
    /// The same for blue.
    pub blue: [f32; 4],
    /// Unit corner directions in order around the cell (xyz; w = 0).
    pub corners: [[f32; 4]; 4],
}

/// Everything the shading pass needs of the regions ([`region_data`]).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RegionData {
    /// One entry per region, in light order.
    pub regions: Vec<GpuRegion>,
    /// The regions' quadrilaterals' corners (`vec4` per corner, w = 0), four per quad.
    pub corners: Vec<[f32; 4]>,
    /// The regions' cells, region after region.
    pub cells: Vec<GpuCell>,
}

/// The glossy lookup of a material (`MeshUniforms::glossy_kind`).
pub const GLOSSY_NONE: u32 = 0;
/// Prefiltered Phong lobe from the mesh's glossy cube.
pub const GLOSSY_PHONG: u32 = 1;
/// Perfect mirror: the environment texel along r.
pub const GLOSSY_MIRROR: u32 = 2;
/// A Phong lobe wide enough for the regions' moments
/// ([`pemlight_core::regions::glossy::moment_glossy`]): no prefiltered cube.
pub const GLOSSY_MOMENT: u32 = 3;

/// The region, corner and cell buffers of `regions`.
pub fn region_data(regions: &[RegionLight]) -> RegionData {
    let mut corners = Vec::new();
    let mut cells = Vec::new();
    let rgb = |v: &[glam::Vec3; 3], m: pemlight_core::Rgb| {
        [
            [v[0].x, v[0].y, v[0].z, m.x],
            [v[1].x, v[1].y, v[1].z, m.y],
            [v[2].x, v[2].y, v[2].z, m.z],
        ]
    };
    let gpu = regions
        .iter()
        .map(|r| {
            let first_quad = (corners.len() / 4) as u32;
            for q in &r.quads {
                corners.extend(q.iter().map(|c| [c.x, c.y, c.z, 0.0]));
            }
            let first_cell = cells.len() as u32;
            cells.extend(r.cells.iter().map(|c| {
                let [red, green, blue] = rgb(&c.vector_irradiance, c.mean_radiance);
                GpuCell {
                    red,
                    green,
                    blue,
                    corners: c.quad.map(|q| [q.x, q.y, q.z, 0.0]),
                }
            }));
            let all: Vec<glam::Vec3> = r.quads.iter().flatten().copied().collect();
            let mut axis = all.iter().fold(glam::Vec3::ZERO, |a, &c| a + c);
            axis = if axis.length_squared() > 1e-12 {
                axis.normalize()
            } else {
                glam::Vec3::Y
            };
            let min_cos = all
                .iter()
                .map(|c| c.dot(axis))
                .fold(1.0f32, f32::min)
                .clamp(-1.0, 1.0);
            // sin of the radius, padded so the cone test never claims more than the corners
            // would; a cone of radius ≥ 90° (min_cos ≤ 0) decides nothing (w > 1).
            let sin_radius = if min_cos > 0.0 {
                ((1.0 - min_cos * min_cos).sqrt() + 1e-5).min(1.0)
            } else {
                2.0
            };
            let [red, green, blue] = rgb(&r.vector_irradiance, r.mean_radiance);
            let (cell_u, cell_v, cell_u_end, cell_v_end, cell_grid, faces) = gpu_grid(&r.grid);
            GpuRegion {
                cell_u,
                cell_v,
                cell_u_end,
                cell_v_end,
                cell_grid,
                faces,
                red,
                green,
                blue,
                cone: [axis.x, axis.y, axis.z, sin_radius],
                first_quad,
                quad_count: r.quads.len() as u32,
                first_cell,
                cell_count: r.cells.len() as u32,
                solid: [
                    r.vector_solid_angle.x,
                    r.vector_solid_angle.y,
                    r.vector_solid_angle.z,
                    r.solid_angle,
                ],
            }
        })
        .collect();
    RegionData {
        regions: gpu,
        corners,
        cells,
    }
}

/// MIP levels the regions method reads the glossy shares of narrow lobes above the
/// calibrated λ(g): a share lookup a level wider than the lobe spreads a small bright
/// region's (a sun's) share over the whole of the lobe's tail, where the exact lobe `U_s`
/// still sees it, so that the sun's shadow takes its highlight's tail with it. Wide lobes read
/// the pyramid's coarse levels, whose footprints already cover their tails, and keep λ(g).
pub const SHARE_LEVEL_OFFSET: f32 = 1.0;

/// The PEM level of the glossy shares of `lobe` for its calibrated level `level` (the
/// sampler clamps it to the pyramid): `level + SHARE_LEVEL_OFFSET · t` with t rising from 0 at
/// s ≤ 10 (g ≤ 0.9) to 1 at s ≥ 100 (g ≥ 0.99) linearly in log s, and 1 for the mirror.
pub fn share_level(level: f32, lobe: Lobe) -> f32 {
    let t = (lobe.exponent().log10() - 1.0).clamp(0.0, 1.0) as f32;
    level + SHARE_LEVEL_OFFSET * t
}

/// The largest value stored unscaled in the half-float glossy cube.
const HALF_HEADROOM: f32 = 32768.0;

/// A material's prefiltered glossy cube on the device.
pub(crate) struct GlossyCube {
    /// Cube view of the texture.
    pub view: wgpu::TextureView,
    /// The factor the texels are stored multiplied by (a power of two, so that the
    /// brightest stays below half-float's maximum).
    pub scale: f32,
    /// Bytes on the device.
    pub bytes: u64,
}

/// The factor a cube of largest component `max` is stored multiplied by in half floats.
pub fn half_scale(max: f32) -> f32 {
    if max > HALF_HEADROOM {
        (2f32).powi(-((max / HALF_HEADROOM).log2().ceil() as i32))
    } else {
        1.0
    }
}

/// Uploads `cube` as an `Rgba16Float` cube texture (labelled `label`).
pub(crate) fn upload_glossy_cube(
    ctx: &GpuContext,
    label: &str,
    cube: &CubeMap,
) -> Result<GlossyCube, RenderError> {
    let s = cube.size as u32;
    let bytes = 6 * s as u64 * s as u64 * 8;
    let max = cube
        .data
        .iter()
        .map(|c| c.max_element())
        .fold(0.0f32, f32::max);
    let scale = half_scale(max);
    let texels: Vec<[half::f16; 4]> = cube
        .data
        .iter()
        .map(|c| {
            let c = *c * scale;
            [
                half::f16::from_f32(c.x),
                half::f16::from_f32(c.y),
                half::f16::from_f32(c.z),
                half::f16::ONE,
            ]
        })
        .collect();
    let texture = crate::plumbing::upload_texture(
        ctx,
        label,
        wgpu::TextureFormat::Rgba16Float,
        [s, s, 6],
        &[bytemuck::cast_slice(&texels)],
        wgpu::TextureUsages::TEXTURE_BINDING,
    )?;
    let view = texture.create_view(&wgpu::TextureViewDescriptor {
        label: Some(&format!("{label} view")),
        dimension: Some(wgpu::TextureViewDimension::Cube),
        ..Default::default()
    });
    Ok(GlossyCube { view, scale, bytes })
}

/// The glossy kind of a material with lobe `lobe` and glossy weight `ks` in the regions
/// method.
pub fn glossy_kind(lobe: Lobe, has_glossy: bool) -> u32 {
    match (has_glossy, lobe) {
        (false, _) => GLOSSY_NONE,
        (true, Lobe::Mirror) => GLOSSY_MIRROR,
        (true, Lobe::Phong { exponent })
            if exponent <= pemlight_core::regions::glossy::MOMENT_MAX_EXPONENT =>
        {
            GLOSSY_MOMENT
        }
        (true, Lobe::Phong { .. }) => GLOSSY_PHONG,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn share_level_widens_only_narrow_lobes() {
        assert_eq!(share_level(3.0, Lobe::from_gloss(0.0)), 3.0);
        assert_eq!(share_level(3.0, Lobe::Phong { exponent: 10.0 }), 3.0);
        assert!((share_level(1.0, Lobe::Phong { exponent: 100.0 }) - 2.0).abs() < 1e-6);
        assert_eq!(share_level(0.0, Lobe::Mirror), 1.0);
        let mid = share_level(
            0.0,
            Lobe::Phong {
                exponent: 10f64.powf(1.5),
            },
        );
        assert!((mid - 0.5).abs() < 1e-6, "{mid}");
    }

    #[test]
    fn half_scale_keeps_the_brightest_texel_finite() {
        assert_eq!(half_scale(100.0), 1.0);
        for max in [4e4f32, 1.4e5, 3e6] {
            let s = half_scale(max);
            assert!(
                max * s <= HALF_HEADROOM && max * s > HALF_HEADROOM / 2.0,
                "{max}: {s}"
            );
            assert_eq!(s.log2().fract(), 0.0);
        }
    }

    #[test]
    fn region_cone_holds_every_corner() {
        use pemlight_core::median_cut::{median_cut, SplitMode};
        use pemlight_core::Rgb;
        let cube = CubeMap::from_fn(8, |f, x, y| Rgb::splat(1.0 + (f.index() * x + y) as f32));
        for n in [3, 6, 40] {
            let set = median_cut(&cube, n, SplitMode::Global).unwrap();
            let regions = pemlight_core::regions::region_lights(&cube, &set);
            let RegionData {
                regions: gpu,
                corners,
                cells,
            } = region_data(&regions);
            assert_eq!(
                corners.len(),
                4 * regions.iter().map(|r| r.quads.len()).sum::<usize>()
            );
            assert_eq!(
                cells.len(),
                regions.iter().map(|r| r.cells.len()).sum::<usize>()
            );
            for (g, r) in gpu.iter().zip(&regions) {
                let first = g.first_cell as usize;
                for (c, want) in cells[first..first + g.cell_count as usize]
                    .iter()
                    .zip(&r.cells)
                {
                    assert_eq!(c.corners[2][..3], want.quad[2].to_array());
                    assert_eq!(c.green[3], want.mean_radiance.y);
                }
            }
            for (g, r) in gpu.iter().zip(&regions) {
                let axis = glam::Vec3::from_slice(&g.cone[..3]);
                for c in r.quads.iter().flatten() {
                    // Every corner within the cone: cos(angle) ≥ cos(radius).
                    let cos_r = (1.0 - g.cone[3].min(1.0).powi(2)).sqrt();
                    assert!(g.cone[3] > 1.0 || c.dot(axis) >= cos_r - 1e-6);
                }
            }
        }
    }
}
