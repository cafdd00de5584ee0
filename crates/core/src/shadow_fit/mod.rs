//! Where a light's shadow map spends its texels: the orthographic view of each light fitted
//! to the shadow casters that can darken a receiver the camera sees.
//!
//! # The fit
//!
//! A directional light sees the scene along `−l` (`l` points towards the light). In its view
//! space a caster `c` can only darken points inside its own footprint (the rectangle its
//! bounds project to), and only points of receivers the camera sees matter. So the window
//! of light `i` is
//!
//! ```text
//! W = ∪_c  footprint(c) ∩ ( ∪_{r visible, c can shadow r} footprint(visible part of r) )
//! ```
//!
//! with the visible part of a receiver its bounds clipped by the camera's view frustum
//! ([`Hexahedron::intersection_points`]). A flat caster (every vertex in one plane,
//! [`flat_plane`]) cannot shadow itself, nor any receiver wholly on the side of its plane
//! that faces the light: a ground under an object is no caster for the lights above it, and
//! costs the map nothing, while it still blocks the lights from below. A large ground
//! therefore no longer dilutes the map: the window is the object's footprint, whatever the
//! ground's size. Receiver-only meshes ([`ShadowRole::Receiver`]) never cast; caster-only
//! meshes ([`ShadowRole::Caster`]) are not receivers.
//!
//! The window is padded by the blur's reach (three σ of the widest penumbra, in metres) so
//! that a penumbra near the window's edge is not cut. Its depth range is that of the casters'
//! bounds clipped to the window's prism; receivers outside it are clamped by the shading
//! pass (in front of every caster: lit; behind: tested at the far plane, where an empty
//! texel also lies, so the moments stay consistent).
//!
//! # Stability
//!
//! The light's view frame depends on `l` alone (it is centred on the world origin), the
//! window's sides are rounded up to the next of a geometric series of ratio
//! `2^(1/`[`SIZE_STEPS_PER_OCTAVE`]`)`, and its corner is snapped to the texel grid that
//! size gives — to the grid of the coarsest MIP level the shading reads from the map
//! ([`FitGrid::snap_texels`]), since a window moved by one level-0 texel moves a level-k
//! texel by a fraction of itself and resamples every blurred moment. A small camera or mesh
//! move then leaves the fit unchanged or moves the window by whole texels of every level
//! read, so every world point keeps the same texel footprint and the shadows do not
//! shimmer; only when the size crosses a step do the texels change (by 2^(1/4)), and then
//! only the penumbra can move. The depth range is rounded the same way, its ends snapped to
//! 1/[`DEPTH_SNAP_STEPS`] of the rounded range.

use crate::scene::{Aabb, ShadowRole};
use glam::{Mat4, Vec2, Vec3, Vec4};

/// Window sizes are rounded up to `2^(k / SIZE_STEPS_PER_OCTAVE)` metres (module docs): at
/// most 19 % of a side is spent on rounding.
pub const SIZE_STEPS_PER_OCTAVE: f32 = 4.0;
/// The ends of the depth range are snapped to this fraction of the rounded range.
pub const DEPTH_SNAP_STEPS: f32 = 64.0;
/// Texels of padding on each side of the window beyond the blur's reach: the bilinear
/// lookup reads one texel past a point, and the snap may move the window by one.
pub const PAD_TEXELS: f32 = 2.0;
/// A mesh is flat when every vertex lies within this fraction of its bounds' diagonal of
/// the plane of its largest triangle.
pub const FLAT_TOLERANCE: f32 = 1e-5;
/// Bounds are widened by this fraction of their diagonal (and at least [`MIN_EXTENT`])
/// before clipping, so that a flat box (a ground) is a proper solid.
pub const BOX_INFLATION: f32 = 1e-4;
/// The smallest window side or depth range, metres.
pub const MIN_EXTENT: f32 = 1e-6;

/// An oriented plane `normal · x = offset`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plane {
    /// Unit normal.
    pub normal: Vec3,
    /// Signed distance of the plane from the origin along `normal`.
    pub offset: f32,
}

impl Plane {
    /// Signed distance of `p` from the plane.
    pub fn distance(&self, p: Vec3) -> f32 {
        self.normal.dot(p) - self.offset
    }
}

/// The plane of a mesh all of whose vertices lie in one (within [`FLAT_TOLERANCE`] of the
/// bounds' diagonal), or `None`. The plane is spanned from the first vertex by the vertex
/// farthest from it and the vertex farthest from their line; it needs no triangles, so an
/// animated mesh can be checked from its new positions alone.
pub fn flat_plane(positions: &[Vec3]) -> Option<Plane> {
    let &p0 = positions.first()?;
    let farthest = |f: &dyn Fn(Vec3) -> f32| {
        positions
            .iter()
            .copied()
            .max_by(|a, b| f(*a).total_cmp(&f(*b)))
    };
    let a = farthest(&|p| (p - p0).length_squared())?;
    let axis = (a - p0).normalize_or_zero();
    let b = farthest(&|p| {
        let d = p - p0;
        (d - axis * d.dot(axis)).length_squared()
    })?;
    let normal = (a - p0).cross(b - p0).normalize_or_zero();
    if normal == Vec3::ZERO || !normal.is_finite() {
        return None;
    }
    let plane = Plane {
        normal,
        offset: normal.dot(p0),
    };
    let mut bounds = Aabb::EMPTY;
    positions.iter().for_each(|&p| bounds.grow(p));
    let tol = FLAT_TOLERANCE * bounds.extent().length();
    positions
        .iter()
        .all(|&p| plane.distance(p).abs() <= tol)
        .then_some(plane)
}

/// What the fit needs of one mesh.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FitMesh {
    /// World bounds of its current positions.
    pub bounds: Aabb,
    /// Whether it casts shadows and receives them.
    pub role: ShadowRole,
    /// Its plane when it is flat ([`flat_plane`]).
    pub plane: Option<Plane>,
}

/// A convex hexahedron by its eight corners; corner `k` lies on the "high" side of axis `a`
/// when bit `a` of `k` is set (a box: `x`, `y`, `z`; a view frustum: clip `x`, `y`, `z`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hexahedron {
    /// The corners, indexed by their side bits.
    pub corners: [Vec3; 8],
}

impl Hexahedron {
    /// The box `b` widened by [`BOX_INFLATION`] (module docs).
    pub fn from_aabb(b: Aabb) -> Hexahedron {
        let grow = (BOX_INFLATION * b.extent().length()).max(MIN_EXTENT);
        let (lo, hi) = (b.min - Vec3::splat(grow), b.max + Vec3::splat(grow));
        Hexahedron {
            corners: std::array::from_fn(|k| {
                Vec3::new(
                    if k & 1 == 0 { lo.x } else { hi.x },
                    if k & 2 == 0 { lo.y } else { hi.y },
                    if k & 4 == 0 { lo.z } else { hi.z },
                )
            }),
        }
    }

    /// The view frustum of `clip_from_world` (wgpu clip space: x, y ∈ [−1, 1], z ∈ [0, 1]).
    pub fn from_clip(clip_from_world: Mat4) -> Hexahedron {
        let world_from_clip = clip_from_world.inverse();
        Hexahedron {
            corners: std::array::from_fn(|k| {
                world_from_clip.project_point3(Vec3::new(
                    if k & 1 == 0 { -1.0 } else { 1.0 },
                    if k & 2 == 0 { -1.0 } else { 1.0 },
                    if k & 4 == 0 { 0.0 } else { 1.0 },
                ))
            }),
        }
    }

    /// Maps every corner by `m` (an affine map keeps the hexahedron convex).
    pub fn transformed(&self, m: Mat4) -> Hexahedron {
        Hexahedron {
            corners: self.corners.map(|c| m.transform_point3(c)),
        }
    }

    /// The twelve edges as corner pairs (corners differing in one bit).
    fn edges() -> impl Iterator<Item = (usize, usize)> {
        (0..8usize).flat_map(|k| {
            (0..3)
                .map(move |a| (k, k | (1 << a)))
                .filter(|&(i, j)| i != j)
        })
    }

    /// The six face planes as `(n, w)` with unit inward `n`: inside is `n·p + w ≥ 0`.
    fn planes(&self) -> [Vec4; 6] {
        let centre = self.corners.iter().copied().sum::<Vec3>() / 8.0;
        std::array::from_fn(|f| {
            let (axis, side) = (f / 2, f % 2);
            let face: Vec<Vec3> = (0..8)
                .filter(|k| (k >> axis) & 1 == side)
                .map(|k| self.corners[k])
                .collect();
            // Newell's normal of the quadrilateral (corners in bit order are 0, 1, 3, 2
            // around the face).
            let ring = [face[0], face[1], face[3], face[2]];
            let mut n = Vec3::ZERO;
            for i in 0..4 {
                let (a, b) = (ring[i], ring[(i + 1) % 4]);
                n += Vec3::new(
                    (a.y - b.y) * (a.z + b.z),
                    (a.z - b.z) * (a.x + b.x),
                    (a.x - b.x) * (a.y + b.y),
                );
            }
            let n = n.normalize_or_zero();
            let mid = ring.iter().copied().sum::<Vec3>() / 4.0;
            let n = if n.dot(centre - mid) < 0.0 { -n } else { n };
            n.extend(-n.dot(mid))
        })
    }

    /// Scale of the hexahedron (its longest corner-to-corner distance), metres.
    fn scale(&self) -> f32 {
        (self.corners[7] - self.corners[0])
            .length()
            .max((self.corners[6] - self.corners[1]).length())
            .max((self.corners[5] - self.corners[2]).length())
            .max((self.corners[4] - self.corners[3]).length())
    }

    /// The corners of the intersection of two convex hexahedra (empty when they do not
    /// meet): the corners of each inside the other, and the points where an edge of one
    /// crosses a face of the other. Their bounds are the intersection's bounds.
    pub fn intersection_points(&self, other: &Hexahedron) -> Vec<Vec3> {
        let tol = 1e-5 * self.scale().max(other.scale());
        let (pa, pb) = (self.planes(), other.planes());
        let inside =
            |p: Vec3, planes: &[Vec4; 6]| planes.iter().all(|q| q.truncate().dot(p) + q.w >= -tol);
        let mut out = Vec::new();
        for (h, others) in [(self, &pb), (other, &pa)] {
            out.extend(h.corners.iter().copied().filter(|&c| inside(c, others)));
            for (i, j) in Hexahedron::edges() {
                let (a, b) = (h.corners[i], h.corners[j]);
                for q in others {
                    let (da, db) = (q.truncate().dot(a) + q.w, q.truncate().dot(b) + q.w);
                    if (da < 0.0) != (db < 0.0) {
                        let p = a + (b - a) * (da / (da - db));
                        if inside(p, others) {
                            out.push(p);
                        }
                    }
                }
            }
        }
        out.retain(|p| p.is_finite());
        out
    }
}

/// A rectangle of a light's view plane.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rect {
    /// Lower corner.
    pub min: Vec2,
    /// Upper corner.
    pub max: Vec2,
}

impl Rect {
    /// The empty rectangle, identity of [`Rect::union`].
    pub const EMPTY: Rect = Rect {
        min: Vec2::splat(f32::INFINITY),
        max: Vec2::splat(f32::NEG_INFINITY),
    };

    /// The bounds of `points`' x and y.
    pub fn of(points: impl IntoIterator<Item = Vec3>) -> Rect {
        points.into_iter().fold(Rect::EMPTY, |r, p| Rect {
            min: r.min.min(p.truncate()),
            max: r.max.max(p.truncate()),
        })
    }

    /// Whether it holds no point.
    pub fn is_empty(&self) -> bool {
        !(self.min.x <= self.max.x && self.min.y <= self.max.y)
    }

    /// The smallest rectangle holding both.
    pub fn union(self, o: Rect) -> Rect {
        Rect {
            min: self.min.min(o.min),
            max: self.max.max(o.max),
        }
    }

    /// The common part (empty when they do not meet).
    pub fn intersect(self, o: Rect) -> Rect {
        Rect {
            min: self.min.max(o.min),
            max: self.max.min(o.max),
        }
    }

    /// Whether the two share a point.
    pub fn overlaps(&self, o: &Rect) -> bool {
        !self.intersect(*o).is_empty()
    }
}

/// The view frame of a light shining from `direction` (towards the light): centred on the
/// world origin, so that it depends on the direction alone (module docs, "Stability"); it
/// looks along `−direction`, so points nearer the light have larger view z.
pub fn light_view(direction: Vec3) -> Mat4 {
    let l = direction.normalize();
    let up = if l.y.abs() < 0.99 { Vec3::Y } else { Vec3::X };
    Mat4::look_at_rh(l, Vec3::ZERO, up)
}

/// `x` rounded up to the series `2^(k/SIZE_STEPS_PER_OCTAVE)` (module docs).
pub fn round_up_size(x: f32) -> f32 {
    let x = x.max(MIN_EXTENT);
    let k = (SIZE_STEPS_PER_OCTAVE * x.log2() - 1e-4).ceil();
    (k / SIZE_STEPS_PER_OCTAVE).exp2().max(x)
}

/// The texel grid a light's view is fitted to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FitGrid {
    /// The map's edge, texels.
    pub map_size: u32,
    /// The window's corner moves in steps of this many texels (a power of two): the texel
    /// of the coarsest MIP level the map's shading reads, so that a moved window keeps
    /// every world point's footprint at that level too ("Stability").
    pub snap_texels: u32,
}

impl FitGrid {
    /// A grid of `map_size` texels whose corner moves by single texels.
    pub fn texels(map_size: u32) -> FitGrid {
        FitGrid {
            map_size,
            snap_texels: 1,
        }
    }
}

/// A light's fitted orthographic view.
#[derive(Clone, Debug, PartialEq)]
pub struct ShadowFit {
    /// World → light clip coordinates: x, y ∈ [−1, 1] over the window, depth in [0, 1].
    pub light_from_world: Mat4,
    /// World-space width and height of the window, metres.
    pub extent: Vec2,
    /// World-space depth range, metres.
    pub depth_range: f32,
    /// Whether any caster can shadow a visible receiver (`false`: the map is empty).
    pub casts: bool,
    /// Per mesh, whether to draw it into this light's map (a caster that meets the window
    /// and its depth range).
    pub draw: Vec<bool>,
}

/// Fits the view of a light shining from `direction` (module docs). `frustum` is the
/// camera's view volume (`None`: every receiver is wholly visible), `grid` the map's texel
/// grid and `reach` the blur's reach in metres (three σ of its penumbra).
pub fn fit_light(
    direction: Vec3,
    meshes: &[FitMesh],
    frustum: Option<&Hexahedron>,
    grid: FitGrid,
    reach: f32,
) -> ShadowFit {
    let FitGrid {
        map_size,
        snap_texels,
    } = grid;
    let l = direction.normalize();
    let view_from_world = light_view(l);
    let boxes: Vec<Hexahedron> = meshes
        .iter()
        .map(|m| Hexahedron::from_aabb(m.bounds))
        .collect();
    let to_view = |pts: &[Vec3]| -> Vec<Vec3> {
        pts.iter()
            .map(|&p| view_from_world.transform_point3(p))
            .collect()
    };
    // Visible footprint of every receiver.
    let seen: Vec<Option<Rect>> = meshes
        .iter()
        .zip(&boxes)
        .map(|(m, b)| {
            if !m.role.receives() || m.bounds.is_empty() {
                return None;
            }
            let pts = match frustum {
                Some(f) => b.intersection_points(f),
                None => b.corners.to_vec(),
            };
            let r = Rect::of(to_view(&pts));
            (!r.is_empty()).then_some(r)
        })
        .collect();
    // Every caster's footprint and depth interval.
    let foot: Vec<(Rect, f32, f32)> = boxes
        .iter()
        .map(|b| {
            let v = to_view(&b.corners);
            let (lo, hi) = v
                .iter()
                .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), p| {
                    (lo.min(p.z), hi.max(p.z))
                });
            (Rect::of(v), lo, hi)
        })
        .collect();
    let mut window = Rect::EMPTY;
    let mut relevant = vec![false; meshes.len()];
    for (c, mc) in meshes.iter().enumerate() {
        if !mc.role.casts() || mc.bounds.is_empty() {
            continue;
        }
        let mut shadowed = Rect::EMPTY;
        for (r, seen_r) in seen.iter().enumerate() {
            let Some(seen_r) = seen_r else { continue };
            if let Some(plane) = mc.plane {
                if r == c || on_lit_side(plane, l, &boxes[r]) {
                    continue;
                }
            }
            shadowed = shadowed.union(*seen_r);
        }
        let w = foot[c].0.intersect(shadowed);
        if !w.is_empty() {
            window = window.union(w);
            relevant[c] = true;
        }
    }
    let casts = !window.is_empty();
    if !casts {
        // Nothing can shadow what the camera sees: fit every caster (or every mesh), so
        // that the map is still a valid view; the shading pass finds it empty.
        window = (0..meshes.len())
            .filter(|&c| meshes[c].role.casts() || !meshes.iter().any(|m| m.role.casts()))
            .fold(Rect::EMPTY, |w, c| w.union(foot[c].0));
        if window.is_empty() {
            window = Rect {
                min: Vec2::splat(-1.0),
                max: Vec2::splat(1.0),
            };
        }
    }
    // Pad by the blur's reach and a few texels, then round and snap (module docs).
    let size = (window.max - window.min).max(Vec2::splat(MIN_EXTENT));
    let pad = Vec2::splat(reach.max(0.0)) + size * (PAD_TEXELS / map_size.max(1) as f32);
    let (lo, hi) = (window.min - pad, window.max + pad);
    let texels = map_size.max(1) as f32;
    // The corner snaps to cells of `snap` texels; at most half the map (module docs).
    let snap = snap_texels.clamp(1, (map_size / 2).max(1)) as f32;
    let snap = |lo: f32, hi: f32| {
        // One cell of slack, `side · (1 − snap/texels) ≥ hi − lo`, so that snapping the
        // corner down keeps `hi` inside.
        let side = round_up_size((hi - lo) / (1.0 - snap / texels).max(0.5) + MIN_EXTENT);
        let cell = side / texels * snap;
        let start = (lo / cell).floor() * cell;
        (start, start + side)
    };
    let (x0, x1) = snap(lo.x, hi.x);
    let (y0, y1) = snap(lo.y, hi.y);
    let win = Rect {
        min: Vec2::new(x0, y0),
        max: Vec2::new(x1, y1),
    };
    // Depth: the relevant casters' bounds clipped to the window's prism.
    let (z_all_lo, z_all_hi) = foot
        .iter()
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), f| {
            (a.min(f.1), b.max(f.2))
        });
    let mut z = (f32::INFINITY, f32::NEG_INFINITY);
    if z_all_lo.is_finite() && z_all_hi.is_finite() {
        let prism = Hexahedron {
            corners: std::array::from_fn(|k| {
                Vec3::new(
                    if k & 1 == 0 { x0 } else { x1 },
                    if k & 2 == 0 { y0 } else { y1 },
                    if k & 4 == 0 {
                        z_all_lo - 1.0
                    } else {
                        z_all_hi + 1.0
                    },
                )
            }),
        };
        for c in (0..meshes.len()).filter(|&c| relevant[c] || (!casts && meshes[c].role.casts())) {
            let b = boxes[c].transformed(view_from_world);
            for p in b.intersection_points(&prism) {
                z = (z.0.min(p.z), z.1.max(p.z));
            }
        }
    }
    if z.0
        .partial_cmp(&z.1)
        .is_none_or(|o| o == std::cmp::Ordering::Greater)
    {
        z = (-1.0, 1.0);
    }
    let range = (z.1 - z.0).max(MIN_EXTENT);
    let side = round_up_size(range * (1.0 + 2.0 / DEPTH_SNAP_STEPS));
    let step = side / DEPTH_SNAP_STEPS;
    let z_lo = (z.0 / step).floor() * step;
    let z_hi = z_lo + side;
    // View space looks along −z: the nearest point has the largest z.
    let clip_from_view = Mat4::orthographic_rh(x0, x1, y0, y1, -z_hi, -z_lo);
    let draw = meshes
        .iter()
        .enumerate()
        .map(|(m, mesh)| {
            mesh.role.casts()
                && !mesh.bounds.is_empty()
                && foot[m].0.overlaps(&win)
                && foot[m].2 >= z_lo
                && foot[m].1 <= z_hi
        })
        .collect();
    ShadowFit {
        light_from_world: clip_from_view * view_from_world,
        extent: Vec2::new(x1 - x0, y1 - y0),
        depth_range: z_hi - z_lo,
        casts,
        draw,
    }
}

/// Whether the box `b` lies wholly on the side of `plane` that a light from `l` shines on
/// (a ray from such a point towards the light never crosses the plane).
fn on_lit_side(plane: Plane, l: Vec3, b: &Hexahedron) -> bool {
    let s = plane.normal.dot(l);
    if s == 0.0 {
        return true;
    }
    let tol = 1e-5 * b.scale();
    b.corners
        .iter()
        .all(|&p| s.signum() * plane.distance(p) >= -tol - BOX_INFLATION * b.scale())
}

/// Bounds of the meshes that set the typical occluder distance of the penumbra: the
/// casters that are not flat (a ground's size says nothing about how far an object's
/// shadows are cast), else every caster, else every mesh.
pub fn occluder_bounds(meshes: &[FitMesh]) -> Aabb {
    let pick = |f: &dyn Fn(&FitMesh) -> bool| {
        meshes
            .iter()
            .filter(|m| f(m))
            .fold(Aabb::EMPTY, |b, m| b.union(m.bounds))
    };
    let b = pick(&|m| m.role.casts() && m.plane.is_none());
    if !b.is_empty() {
        return b;
    }
    let b = pick(&|m| m.role.casts());
    if !b.is_empty() {
        return b;
    }
    pick(&|_| true)
}

#[cfg(test)]
mod tests;
