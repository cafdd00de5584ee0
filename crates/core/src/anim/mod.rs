//! Animated meshes without precomputation: glTF node animation (translation, rotation,
//! scale and morph-target weight channels with LINEAR, STEP and CUBICSPLINE interpolation),
//! linear-blend skinning with four joint influences per vertex, and morph targets.
//!
//! The pieces, in the order a frame uses them:
//!
//! 1. [`Rig::pose`] samples one [`Animation`] at a time `t` (looping over the animation's
//!    duration) into every node's world transform and morph weights ([`NodePose`]);
//! 2. [`Deformer::pose`] turns those into what one mesh needs: its joint matrices
//!    `world_from_joint · joint_from_bind` and morph weights, plus a box that holds every posed
//!    vertex ([`Pose`]); this is all that changes per frame, a few hundred bytes;
//! 3. [`skin_vertices`] (the CPU twin of the GPU kernel `pemlight_gpu::skin`) morphs and skins
//!    the bind-pose vertices:
//!    `p = p₀ + Σ_k w_k Δp_k`, `n = n₀ + Σ_k w_k Δn_k`, `M = Σ_i v_i J_{j_i}`,
//!    `p' = M·(p, 1)`, `n' = normalise(sign(det A)·cof(A)·n)` with `A` the linear part of `M`
//!    (the cofactor matrix is `det A · A⁻ᵀ`, the normal transform, without a division).
//!
//! **Range.** The normal transform multiplies two entries of `A` (the cofactors) and then
//! squares the result (the length), so in `f32` it overflows to a zero or NaN normal once the
//! entries pass about 10⁹; this happens on the GPU kernel as on the CPU. A pose is therefore
//! drawable only when [`Pose::check`] holds: the joint matrices' linear parts and the morph
//! weights keep `cof(A)·n` finite ([`MAX_NORMAL_PRODUCT`]) and the posed bounds are finite.
//! [`Deformer::finish`] refuses inverse bind matrices beyond [`MAX_JOINT_SCALE`] and normal
//! displacements longer than [`MAX_NORMAL_DISPLACEMENT`], the loaders refuse a rest pose that
//! fails the check (`scene::load`), and [`crate::scene::Scene::pose`] every other pose that
//! does, each naming the file. Such poses are refused rather than repaired: the renderer
//! poses on the GPU with the kernel above, and the CPU twin must give what it gives.
//!
//! **Cost.** [`Rig::pose`] is `O(nodes + Σ channels · log keys)` (a binary search per
//! channel); [`Deformer::pose`] and [`Pose::check`] are `O(joints · 8 + targets)`, independent
//! of the vertex count; [`skin_vertices`] is `O(vertices · (4 + targets))`. All are linear in
//! what the file holds, which the loaders bound by the file's size.
//!
//! A mesh that is not skinned but whose node (or an ancestor) is animated is a [`Deformer`]
//! with one joint, its own node, and an identity inverse bind matrix: one code path for all.
//!
//! Conventions: glTF's (its specification, §3.7 and §3.11): the skinned mesh's own node
//! transform is ignored, the joints' world transforms place it; times are seconds; rotations
//! are unit quaternions `[x, y, z, w]`, interpolated by spherical linear interpolation along
//! the shorter arc. Everything is finally moved by the scene's `world_from_object` (the root
//! of [`Rig`]).

use crate::scene::Aabb;
use glam::{Mat3, Mat4, Quat, Vec3, Vec4};

/// How a sampler interpolates between key frames (glTF `sampler.interpolation`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Interpolation {
    /// Linear; rotations by spherical linear interpolation.
    Linear,
    /// The value of the last key frame at or before `t`.
    Step,
    /// Cubic Hermite spline with in- and out-tangents stored beside every value.
    CubicSpline,
}

/// What a channel animates.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Property {
    /// The node's translation (3 components).
    Translation,
    /// The node's rotation (a quaternion, 4 components `x, y, z, w`).
    Rotation,
    /// The node's scale (3 components).
    Scale,
    /// The morph-target weights of the node's mesh (one per target).
    Weights,
}

/// Key frames of one channel: `times` in seconds, strictly increasing, and per key `width`
/// values (for [`Interpolation::CubicSpline`] `3·width`: in-tangent, value, out-tangent).
#[derive(Clone, Debug, PartialEq)]
pub struct Sampler {
    /// Key times, seconds, finite and strictly increasing.
    pub times: Vec<f32>,
    /// The values, key after key.
    pub values: Vec<f32>,
    /// Components per value (3, 4, or the number of morph targets).
    pub width: usize,
    /// How values between keys are found.
    pub interpolation: Interpolation,
}

impl Sampler {
    /// Checks the layout: at least one key, finite strictly increasing times, finite values,
    /// `times.len() · width` values (three times that for cubic splines). `Err` says what.
    pub fn validate(&self) -> Result<(), String> {
        if self.times.is_empty() {
            return Err("a sampler without key frames".into());
        }
        if let Some(i) = self.times.iter().position(|t| !t.is_finite()) {
            return Err(format!("key time {i} is {} (not finite)", self.times[i]));
        }
        if let Some(i) = self.times.windows(2).position(|w| w[1] <= w[0]) {
            return Err(format!(
                "key times must increase: key {} at {} s follows {} s",
                i + 1,
                self.times[i + 1],
                self.times[i]
            ));
        }
        let per_key = match self.interpolation {
            Interpolation::CubicSpline => 3 * self.width,
            _ => self.width,
        };
        if self.width == 0 || self.values.len() != self.times.len() * per_key {
            return Err(format!(
                "{} values for {} key frames of {} components ({:?})",
                self.values.len(),
                self.times.len(),
                self.width,
                self.interpolation
            ));
        }
        if let Some(i) = self.values.iter().position(|v| !v.is_finite()) {
            return Err(format!("value {i} is {} (not finite)", self.values[i]));
        }
        Ok(())
    }

    /// The last key time.
    pub fn end(&self) -> f32 {
        self.times.last().copied().unwrap_or(0.0)
    }

    /// The value of key `k` (its middle element for cubic splines).
    fn value(&self, k: usize) -> &[f32] {
        let w = self.width;
        match self.interpolation {
            Interpolation::CubicSpline => &self.values[(3 * k + 1) * w..(3 * k + 2) * w],
            _ => &self.values[k * w..(k + 1) * w],
        }
    }

    /// The value at time `t` (clamped to the first and last keys) into `out` (`width`
    /// components). `rotation` interpolates quaternions (LINEAR: slerp along the shorter arc;
    /// CUBICSPLINE: the spline, normalised); otherwise component by component.
    pub fn sample(&self, t: f32, rotation: bool, out: &mut [f32]) {
        let w = self.width;
        let n = self.times.len();
        let first = self.times[0];
        if n == 1 || t <= first {
            out.copy_from_slice(self.value(0));
            return;
        }
        if t >= self.end() {
            out.copy_from_slice(self.value(n - 1));
            return;
        }
        // times[k] ≤ t < times[k + 1].
        let k = self.times.partition_point(|&x| x <= t) - 1;
        let (t0, t1) = (self.times[k], self.times[k + 1]);
        let dt = t1 - t0;
        let u = (t - t0) / dt;
        match self.interpolation {
            Interpolation::Step => out.copy_from_slice(self.value(k)),
            Interpolation::Linear if rotation => {
                let q = slerp(quat(self.value(k)), quat(self.value(k + 1)), u);
                out.copy_from_slice(&q.to_array());
            }
            Interpolation::Linear => {
                let (a, b) = (self.value(k), self.value(k + 1));
                for c in 0..w {
                    out[c] = a[c] + (b[c] - a[c]) * u;
                }
            }
            Interpolation::CubicSpline => {
                // Hermite basis (glTF specification, Appendix C).
                let (u2, u3) = (u * u, u * u * u);
                let h00 = 2.0 * u3 - 3.0 * u2 + 1.0;
                let h10 = u3 - 2.0 * u2 + u;
                let h01 = -2.0 * u3 + 3.0 * u2;
                let h11 = u3 - u2;
                let v = &self.values;
                for c in 0..w {
                    let p0 = v[(3 * k + 1) * w + c];
                    let m0 = v[(3 * k + 2) * w + c]; // out-tangent of key k
                    let p1 = v[(3 * (k + 1) + 1) * w + c];
                    let m1 = v[3 * (k + 1) * w + c]; // in-tangent of key k + 1
                    out[c] = h00 * p0 + h10 * dt * m0 + h01 * p1 + h11 * dt * m1;
                }
                if rotation {
                    let q = unit_quat(quat(out));
                    out.copy_from_slice(&q.to_array());
                }
            }
        }
    }
}

fn quat(v: &[f32]) -> Quat {
    Quat::from_xyzw(v[0], v[1], v[2], v[3])
}

/// `q` normalised, or the identity when it has no length.
fn unit_quat(q: Quat) -> Quat {
    let l = q.length();
    if l > 0.0 && l.is_finite() {
        q / l
    } else {
        Quat::IDENTITY
    }
}

/// Spherical linear interpolation from `a` (u = 0) to `b` (u = 1) along the shorter arc;
/// normalised linear interpolation where the two are within 0.03° (the sine vanishes).
pub fn slerp(a: Quat, b: Quat, u: f32) -> Quat {
    let (a, mut b) = (unit_quat(a), unit_quat(b));
    let mut d = a.dot(b);
    if d < 0.0 {
        b = -b;
        d = -d;
    }
    if d > 0.999_999_9 {
        return unit_quat(a + (b - a) * u);
    }
    let theta = d.clamp(-1.0, 1.0).acos();
    let s = theta.sin();
    let (wa, wb) = (((1.0 - u) * theta).sin() / s, (u * theta).sin() / s);
    unit_quat(a * wa + b * wb)
}

/// One channel: a node's property driven by a sampler.
#[derive(Clone, Debug, PartialEq)]
pub struct Channel {
    /// The node index.
    pub node: usize,
    /// What it drives.
    pub property: Property,
    /// Its key frames.
    pub sampler: Sampler,
}

/// A named animation (glTF `animations[i]`).
#[derive(Clone, Debug, PartialEq)]
pub struct Animation {
    /// Its name in the file, or `animation I`.
    pub name: String,
    /// Its channels.
    pub channels: Vec<Channel>,
}

impl Animation {
    /// Seconds from 0 to its last key frame; it loops over this span.
    pub fn duration(&self) -> f32 {
        self.channels
            .iter()
            .map(|c| c.sampler.end())
            .fold(0.0, f32::max)
    }

    /// `t` wrapped into `[0, duration)` (the animation loops); 0 for a zero duration.
    pub fn local_time(&self, t: f32) -> f32 {
        let d = self.duration();
        if d > 0.0 {
            t.rem_euclid(d)
        } else {
            0.0
        }
    }
}

/// A node's own transform, relative to its parent.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Local {
    /// A matrix (glTF `matrix`; such nodes are not animated, as the specification asks).
    Matrix(Mat4),
    /// Translation, rotation, scale: `T · R · S`.
    Trs {
        /// Translation.
        translation: Vec3,
        /// Unit rotation.
        rotation: Quat,
        /// Scale per axis.
        scale: Vec3,
    },
}

impl Local {
    /// The matrix `parent_from_node`.
    pub fn matrix(&self) -> Mat4 {
        match *self {
            Local::Matrix(m) => m,
            Local::Trs {
                translation,
                rotation,
                scale,
            } => Mat4::from_scale_rotation_translation(scale, rotation, translation),
        }
    }
}

/// The node hierarchy of one file with its animations: enough to place every node at any
/// time.
#[derive(Clone, Debug, PartialEq)]
pub struct Rig {
    /// Each node's parent.
    pub parents: Vec<Option<usize>>,
    /// Every node once, each after its parent.
    pub order: Vec<usize>,
    /// Each node's transform when no animation drives it.
    pub rest: Vec<Local>,
    /// Each node's morph weights when no animation drives them (the node's `weights`, else
    /// its mesh's, else empty).
    pub rest_weights: Vec<Vec<f32>>,
    /// `world_from_object` of the scene, the parent of every root node.
    pub root: Mat4,
    /// The file's animations.
    pub animations: Vec<Animation>,
}

/// Every node's world transform and morph weights at one instant.
#[derive(Clone, Debug, PartialEq)]
pub struct NodePose {
    /// `world_from_node` per node (the rig's root included).
    pub world: Vec<Mat4>,
    /// Morph weights per node.
    pub weights: Vec<Vec<f32>>,
}

impl Rig {
    /// A rig from parents and rest transforms; `Err` for a parent index out of range, a node
    /// with a parent chain that loops, or mismatched lengths.
    pub fn new(
        parents: Vec<Option<usize>>,
        rest: Vec<Local>,
        rest_weights: Vec<Vec<f32>>,
        root: Mat4,
        animations: Vec<Animation>,
    ) -> Result<Rig, String> {
        let n = parents.len();
        if rest.len() != n || rest_weights.len() != n {
            return Err(format!(
                "{n} parents, {} transforms and {} weight lists",
                rest.len(),
                rest_weights.len()
            ));
        }
        if let Some((i, p)) = parents
            .iter()
            .enumerate()
            .find_map(|(i, p)| p.filter(|&p| p >= n).map(|p| (i, p)))
        {
            return Err(format!("node {i} has parent {p}, but there are {n} nodes"));
        }
        // Depth-first from the roots: a node never reached sits on a loop.
        let mut children = vec![Vec::new(); n];
        for (i, p) in parents.iter().enumerate() {
            if let Some(p) = p {
                children[*p].push(i);
            }
        }
        let mut order = Vec::with_capacity(n);
        let mut stack: Vec<usize> = (0..n).filter(|&i| parents[i].is_none()).collect();
        stack.reverse();
        while let Some(i) = stack.pop() {
            order.push(i);
            stack.extend(children[i].iter().rev());
        }
        if order.len() != n {
            let mut seen = vec![false; n];
            for &i in &order {
                seen[i] = true;
            }
            let lost = seen.iter().position(|s| !s).unwrap_or(0);
            return Err(format!("node {lost} is its own ancestor (a cycle)"));
        }
        for (a, anim) in animations.iter().enumerate() {
            for (c, ch) in anim.channels.iter().enumerate() {
                if ch.node >= n {
                    return Err(format!(
                        "animation {a} channel {c} targets node {}, but there are {n}",
                        ch.node
                    ));
                }
                if matches!(rest[ch.node], Local::Matrix(_)) && ch.property != Property::Weights {
                    return Err(format!(
                        "animation {a} channel {c} animates node {}, which has a matrix \
                         (animated nodes must use translation/rotation/scale)",
                        ch.node
                    ));
                }
                ch.sampler
                    .validate()
                    .map_err(|e| format!("animation {a} channel {c}: {e}"))?;
            }
        }
        Ok(Rig {
            parents,
            order,
            rest,
            rest_weights,
            root,
            animations,
        })
    }

    /// Per node, whether it or one of its ancestors is moved by some animation's
    /// translation, rotation or scale channel (one pass over the channels and the nodes).
    pub fn moving_nodes(&self) -> Vec<bool> {
        let mut moving = vec![false; self.parents.len()];
        for c in self.animations.iter().flat_map(|a| &a.channels) {
            if c.property != Property::Weights {
                moving[c.node] = true;
            }
        }
        for &i in &self.order {
            if let Some(p) = self.parents[i] {
                moving[i] |= moving[p];
            }
        }
        moving
    }

    /// Every node at time `t` of animation `animation` (looping; `None`: the rest pose).
    /// Channels override the rest transform's part they drive; a weights channel whose
    /// width differs from the node's rest weights replaces them.
    pub fn pose(&self, animation: Option<usize>, t: f32) -> NodePose {
        let mut local = self.rest.clone();
        let mut weights = self.rest_weights.clone();
        if let Some(anim) = animation.and_then(|a| self.animations.get(a)) {
            let lt = anim.local_time(t);
            let mut buf = Vec::new();
            for ch in &anim.channels {
                buf.resize(ch.sampler.width, 0.0);
                let rotation = ch.property == Property::Rotation;
                ch.sampler.sample(lt, rotation, &mut buf);
                if ch.property == Property::Weights {
                    weights[ch.node] = buf.clone();
                    continue;
                }
                let (mut tr, mut ro, mut sc) = match local[ch.node] {
                    Local::Trs {
                        translation,
                        rotation,
                        scale,
                    } => (translation, rotation, scale),
                    // Rig::new refuses channels on matrix nodes.
                    Local::Matrix(m) => {
                        let (s, r, t) = m.to_scale_rotation_translation();
                        (t, r, s)
                    }
                };
                match ch.property {
                    Property::Translation => tr = Vec3::new(buf[0], buf[1], buf[2]),
                    Property::Rotation => ro = unit_quat(quat(&buf)),
                    Property::Scale => sc = Vec3::new(buf[0], buf[1], buf[2]),
                    Property::Weights => {}
                }
                local[ch.node] = Local::Trs {
                    translation: tr,
                    rotation: ro,
                    scale: sc,
                };
            }
        }
        let mut world = vec![Mat4::IDENTITY; self.parents.len()];
        for &i in &self.order {
            let parent = self.parents[i].map_or(self.root, |p| world[p]);
            world[i] = parent * local[i].matrix();
        }
        NodePose { world, weights }
    }
}

/// One morph target of a mesh: per-vertex displacements.
#[derive(Clone, Debug, PartialEq)]
pub struct MorphTarget {
    /// Position displacements, one per vertex.
    pub positions: Vec<Vec3>,
    /// Normal displacements, one per vertex, or empty when the target has none.
    pub normals: Vec<Vec3>,
}

/// What a mesh needs to be posed: bind-pose vertices in the mesh's own space, up to four
/// joint influences per vertex, morph targets, and which nodes drive them.
#[derive(Clone, Debug, PartialEq)]
pub struct Deformer {
    /// Bind-pose positions (mesh space).
    pub positions: Vec<Vec3>,
    /// Bind-pose unit normals (mesh space).
    pub normals: Vec<Vec3>,
    /// Four joint indices per vertex, into [`Deformer::joint_nodes`].
    pub joints: Vec<[u32; 4]>,
    /// Four weights per vertex, non-negative, summing to 1.
    pub weights: Vec<[f32; 4]>,
    /// The node of each joint.
    pub joint_nodes: Vec<usize>,
    /// `joint_from_bind` of each joint (glTF's inverse bind matrices).
    pub inverse_bind: Vec<Mat4>,
    /// Morph targets (may be empty).
    pub targets: Vec<MorphTarget>,
    /// The node whose morph weights drive the targets.
    pub morph_node: usize,
    /// Per joint: the bounds of the bind positions of the vertices it influences, and per
    /// target the largest displacement per axis among them (filled by [`Deformer::finish`]).
    pub joint_bounds: Vec<(Aabb, Vec<Vec3>)>,
}

/// Largest magnitude of an entry of an inverse bind matrix's linear part (2³⁰ ≈ 1.07·10⁹):
/// with all entries of a joint matrix at most `L`, the cofactors are at most `2L²`, and
/// [`MAX_NORMAL_PRODUCT`] allows `L²` up to 2⁶⁰, so no single matrix beyond this can ever be
/// posed. Real files stay near 1 (metres to millimetres: 10³).
pub const MAX_JOINT_SCALE: f32 = (1u64 << 30) as f32;

/// Longest accepted normal displacement of a morph target: 16. Displacements between unit
/// normals are at most 2 long; the margin is for exporters that store unnormalised normals.
/// A longer one makes the morphed normal so long that its square overflows.
pub const MAX_NORMAL_DISPLACEMENT: f32 = 16.0;

/// Bound on `L²·(1 + D·W)` for a drawable pose, 2⁶⁰ (≈ 1.15·10¹⁸): `L` the largest magnitude
/// of an entry of the joint matrices' linear parts, `D` = [`MAX_NORMAL_DISPLACEMENT`], `W` the
/// sum of the morph weights' magnitudes. The morphed normal `n` is at most `1 + D·W` long, the
/// blended linear part has entries at most `L` (the weights sum to 1), each cofactor column is
/// at most `2√3·L²` long, so `|cof(A)·n| ≤ 6L²|n| ≤ 6·2⁶⁰` and its squared length, which the
/// length is computed from, at most `36·2¹²⁰ ≈ 4.8·10³⁷`, below `f32::MAX` (3.4·10³⁸) with a
/// factor 7 to spare for the GPU's order of operations.
pub const MAX_NORMAL_PRODUCT: f32 = (1u64 << 60) as f32;

/// Everything that changes per frame for one mesh.
#[derive(Clone, Debug, PartialEq)]
pub struct Pose {
    /// `world_from_bind` per joint: `world_from_joint · joint_from_bind`.
    pub joint_matrices: Vec<Mat4>,
    /// The morph weights, one per target.
    pub morph_weights: Vec<f32>,
    /// A box holding every posed vertex (conservative: the joints' posed bounds).
    pub bounds: Aabb,
}

impl Pose {
    /// Whether this pose can be drawn (module docs, "Range"): finite joint matrices whose
    /// linear parts and morph weights keep `L²·(1 + D·W)` within [`MAX_NORMAL_PRODUCT`], and
    /// finite, non-empty bounds (they hold every posed vertex, so the positions are finite
    /// too). `Err` says which limit and by how much. `O(joints · 16 + targets)`.
    pub fn check(&self) -> Result<(), String> {
        let mut largest = 0.0f32;
        for (i, m) in self.joint_matrices.iter().enumerate() {
            if !m.is_finite() {
                return Err(format!("joint matrix {i} is not finite"));
            }
            for c in [m.x_axis, m.y_axis, m.z_axis] {
                largest = largest.max(c.truncate().abs().max_element());
            }
        }
        if let Some(i) = self.morph_weights.iter().position(|w| !w.is_finite()) {
            return Err(format!("morph weight {i} is not finite"));
        }
        let w: f32 = self.morph_weights.iter().map(|w| w.abs()).sum();
        let product = largest * largest * (1.0 + MAX_NORMAL_DISPLACEMENT * w);
        // NaN cannot arise (every input is finite), but is refused too.
        if product.is_nan() || product > MAX_NORMAL_PRODUCT {
            return Err(format!(
                "the joint matrices scale by up to {largest:e} with morph weights summing to \
                 {w:e} in magnitude: (scale)²·(1 + {MAX_NORMAL_DISPLACEMENT}·weights) = \
                 {product:e} exceeds 2^60, beyond which the normal transform overflows f32"
            ));
        }
        let b = &self.bounds;
        if b.is_empty() || !(b.min.is_finite() && b.max.is_finite()) {
            return Err(format!(
                "the posed vertices reach beyond f32 (bounds {:?} to {:?})",
                b.min, b.max
            ));
        }
        Ok(())
    }
}

impl Deformer {
    /// Checks the per-vertex data against the joints and fills [`Deformer::joint_bounds`].
    /// `Err` names the first bad vertex: a joint index beyond the joints, a weight that is
    /// negative or not finite, weights summing to 0, or attribute counts that differ; or the
    /// first inverse bind matrix with an entry of its linear part beyond [`MAX_JOINT_SCALE`],
    /// or normal displacement longer than [`MAX_NORMAL_DISPLACEMENT`] (module docs, "Range").
    /// Weights that do not sum to 1 are normalised (exporters round them); returns how many
    /// vertices were.
    pub fn finish(&mut self) -> Result<usize, String> {
        let n = self.positions.len();
        let j = self.joint_nodes.len();
        if self.normals.len() != n || self.joints.len() != n || self.weights.len() != n {
            return Err(format!(
                "{n} positions, {} normals, {} joint sets and {} weight sets",
                self.normals.len(),
                self.joints.len(),
                self.weights.len()
            ));
        }
        if self.inverse_bind.len() != j || j == 0 {
            return Err(format!(
                "{j} joints and {} inverse bind matrices (one per joint, at least one)",
                self.inverse_bind.len()
            ));
        }
        if let Some(i) = self.inverse_bind.iter().position(|m| !m.is_finite()) {
            return Err(format!("inverse bind matrix {i} is not finite"));
        }
        for (i, m) in self.inverse_bind.iter().enumerate() {
            let largest = [m.x_axis, m.y_axis, m.z_axis]
                .iter()
                .map(|c| c.truncate().abs().max_element())
                .fold(0.0f32, f32::max);
            if largest > MAX_JOINT_SCALE {
                return Err(format!(
                    "inverse bind matrix {i} has an entry of {largest:e} in its linear part, \
                     beyond 2^30 ({MAX_JOINT_SCALE:e}): the normal transform would overflow \
                     f32 (zero normals)"
                ));
            }
        }
        for (k, t) in self.targets.iter().enumerate() {
            let bad_count =
                t.positions.len() != n || !(t.normals.is_empty() || t.normals.len() == n);
            if bad_count {
                return Err(format!(
                    "morph target {k} has {} position and {} normal displacements for {n} \
                     vertices",
                    t.positions.len(),
                    t.normals.len()
                ));
            }
            if let Some(v) = t
                .positions
                .iter()
                .chain(&t.normals)
                .position(|d| !d.is_finite())
            {
                return Err(format!("morph target {k}: displacement {v} is not finite"));
            }
            if let Some((v, d)) = t
                .normals
                .iter()
                .enumerate()
                .find(|(_, d)| d.length().is_nan() || d.length() > MAX_NORMAL_DISPLACEMENT)
            {
                return Err(format!(
                    "morph target {k}: normal displacement {v} is {:e} long, beyond \
                     {MAX_NORMAL_DISPLACEMENT} (displacements between unit normals are at \
                     most 2)",
                    d.length()
                ));
            }
        }
        let mut normalised = 0;
        for v in 0..n {
            let w = self.weights[v];
            if let Some(&bad) = w.iter().find(|x| !(x.is_finite() && **x >= 0.0)) {
                return Err(format!(
                    "vertex {v}: joint weight {bad} (weights must be finite and ≥ 0)"
                ));
            }
            for (i, &ji) in self.joints[v].iter().enumerate() {
                if w[i] > 0.0 && ji as usize >= j {
                    return Err(format!(
                        "vertex {v}: joint index {ji} with weight {}, but the skin has {j} \
                         joints",
                        w[i]
                    ));
                }
            }
            let sum: f32 = w.iter().sum();
            if sum <= 0.0 {
                return Err(format!("vertex {v}: its four joint weights are all 0"));
            }
            if (sum - 1.0).abs() > WEIGHT_SUM_TOLERANCE {
                normalised += 1;
            }
            // Unused slots point at joint 0 so that no index is out of range anywhere.
            for (j, &x) in self.joints[v].iter_mut().zip(&w) {
                if x == 0.0 {
                    *j = 0;
                }
            }
            self.weights[v] = w.map(|x| x / sum);
        }
        let t = self.targets.len();
        let mut bounds = vec![(Aabb::EMPTY, vec![Vec3::ZERO; t]); j];
        for v in 0..n {
            for i in 0..4 {
                if self.weights[v][i] > 0.0 {
                    let b = &mut bounds[self.joints[v][i] as usize];
                    b.0.grow(self.positions[v]);
                    for (k, target) in self.targets.iter().enumerate() {
                        b.1[k] = b.1[k].max(target.positions[v].abs());
                    }
                }
            }
        }
        self.joint_bounds = bounds;
        Ok(normalised)
    }

    /// The pose of this mesh in `nodes`: joint matrices, morph weights (the morph node's,
    /// padded with zeros or cut to the number of targets) and bounds.
    pub fn pose(&self, nodes: &NodePose) -> Pose {
        let joint_matrices: Vec<Mat4> = self
            .joint_nodes
            .iter()
            .zip(&self.inverse_bind)
            .map(|(&node, ibm)| nodes.world[node] * *ibm)
            .collect();
        let w = &nodes.weights[self.morph_node];
        let morph_weights: Vec<f32> = (0..self.targets.len())
            .map(|k| w.get(k).copied().unwrap_or(0.0))
            .collect();
        let mut bounds = Aabb::EMPTY;
        for ((b, reach), m) in self.joint_bounds.iter().zip(&joint_matrices) {
            if b.is_empty() {
                continue;
            }
            let pad: Vec3 = reach
                .iter()
                .zip(&morph_weights)
                .map(|(r, w)| *r * w.abs())
                .sum();
            let (lo, hi) = (b.min - pad, b.max + pad);
            for c in 0..8 {
                let p = Vec3::new(
                    if c & 1 == 0 { lo.x } else { hi.x },
                    if c & 2 == 0 { lo.y } else { hi.y },
                    if c & 4 == 0 { lo.z } else { hi.z },
                );
                bounds.grow(m.transform_point3(p));
            }
        }
        Pose {
            joint_matrices,
            morph_weights,
            bounds,
        }
    }
}

/// Joint weights whose sum differs from 1 by more than this are counted as normalised in the
/// load report (they are always divided by their sum). 2⁻⁸: the rounding of 8-bit normalised
/// weights, which exporters store.
pub const WEIGHT_SUM_TOLERANCE: f32 = 1.0 / 256.0;

/// The normal of the cofactor transform `sign(det A)·cof(A)·n`, normalised; +Y where it has
/// no length (a joint scaled to nothing). `A`'s columns are `a`, `b`, `c`. Unit for every
/// pose that passes [`Pose::check`]; beyond it (entries of `A` past about 10⁹) the length
/// overflows and the result is zero or NaN, as on the GPU (module docs, "Range").
pub fn transform_normal(a: Vec3, b: Vec3, c: Vec3, n: Vec3) -> Vec3 {
    let cof = Mat3::from_cols(b.cross(c), c.cross(a), a.cross(b));
    let det = a.dot(b.cross(c));
    let m = cof * n;
    let m = if det < 0.0 { -m } else { m };
    let l = m.length();
    if l > 1e-30 {
        m / l
    } else {
        Vec3::Y
    }
}

/// The CPU twin of the GPU skinning kernel (`pemlight_gpu::skin`): the posed world-space
/// positions and unit normals of `deformer` in `pose` (module docs), with the kernel's
/// order of operations.
pub fn skin_vertices(deformer: &Deformer, pose: &Pose) -> (Vec<Vec3>, Vec<Vec3>) {
    let n = deformer.positions.len();
    let mut positions = Vec::with_capacity(n);
    let mut normals = Vec::with_capacity(n);
    for v in 0..n {
        let mut p = deformer.positions[v];
        let mut nn = deformer.normals[v];
        for (t, &w) in deformer.targets.iter().zip(&pose.morph_weights) {
            p += w * t.positions[v];
            if !t.normals.is_empty() {
                nn += w * t.normals[v];
            }
        }
        let (j, w) = (deformer.joints[v], deformer.weights[v]);
        let m = |i: usize| pose.joint_matrices[j[i] as usize];
        let cols = |c: usize| {
            m(0).col(c) * w[0] + m(1).col(c) * w[1] + m(2).col(c) * w[2] + m(3).col(c) * w[3]
        };
        let (c0, c1, c2, c3): (Vec4, Vec4, Vec4, Vec4) = (cols(0), cols(1), cols(2), cols(3));
        let posed = c0 * p.x + c1 * p.y + c2 * p.z + c3;
        positions.push(posed.truncate());
        normals.push(transform_normal(
            c0.truncate(),
            c1.truncate(),
            c2.truncate(),
            nn,
        ));
    }
    (positions, normals)
}

#[cfg(test)]
mod tests;
