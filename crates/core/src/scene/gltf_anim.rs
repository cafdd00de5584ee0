//! glTF skins, morph targets and animations → [`crate::anim`]'s [`Rig`] and [`Deformer`]s.
//!
//! Every accessor is checked for the component type and shape the specification allows
//! before the `gltf` crate reads it (its readers panic on others): joints `VEC4` of unsigned
//! bytes or shorts, weights `VEC4` of floats or normalised unsigned bytes or shorts, inverse
//! bind matrices `MAT4` floats, key times `SCALAR` floats, translations and scales `VEC3`
//! floats, rotations `VEC4` floats or normalised integers, morph weights `SCALAR`, morph
//! displacements `VEC3` floats. Anything else is an error naming the skin, animation or mesh;
//! so are joint indices beyond the skin's joints, negative or non-finite weights, a vertex
//! whose four weights are all zero, and a node with two parents. Weights that do not sum to 1
//! are divided by their sum and counted in the report (`joint weights normalised`).
//!
//! The `gltf` crate's validation does not look at animation channel targets, and its
//! getters unwrap them: [`check_channels`] checks every channel's `target.path`, `target.node`
//! and sampler (with its accessors) against the document first, naming the element as the
//! JSON does (`animations[0].channels[0].target.node 9: the file has no nodes`). Per-vertex
//! reads check their indices against what the reader returned instead of indexing blindly.
//! A skin's inverse bind matrices are held to [`crate::anim::MAX_JOINT_SCALE`] (a larger one
//! would overflow the normal transform, [`crate::anim::Deformer::check_pose`]).

use crate::anim::{
    Animation, Channel, Deformer, Interpolation, Local, MorphTarget, Property, Rig, Sampler,
};
use glam::{Mat4, Quat, Vec3};

type Buffers<'a> = &'a [gltf::buffer::Data];

/// `Err` unless `a` has one of `types` and the shape `dims`; `what` names it.
fn expect(
    a: &gltf::Accessor,
    types: &[gltf::accessor::DataType],
    dims: gltf::accessor::Dimensions,
    what: &str,
) -> Result<(), String> {
    if types.contains(&a.data_type()) && a.dimensions() == dims {
        Ok(())
    } else {
        Err(format!(
            "{what} (accessor {}) is {:?} {:?}, expected {dims:?} of {types:?}",
            a.index(),
            a.data_type(),
            a.dimensions()
        ))
    }
}

/// Whether the file holds anything that moves or deforms a mesh.
pub fn has_motion(document: &gltf::Document) -> bool {
    document.skins().count() > 0
        || document.animations().count() > 0
        || document
            .meshes()
            .any(|m| m.primitives().any(|p| p.morph_targets().count() > 0))
}

/// Checks what the `gltf` crate's getters of animation channels unwrap: every channel's
/// `target.path` is one of the four properties, its `target.node` and `sampler` exist, and
/// that sampler's `input` and `output` accessors exist. Errors name the element by its JSON
/// path. Allocates nothing but the message; one pass over the channels.
pub fn check_channels(root: &gltf::json::Root) -> Result<(), String> {
    use gltf::json::validation::Checked;
    let (nodes, accessors) = (root.nodes.len(), root.accessors.len());
    let count = |n: usize, what: &str| match n {
        0 => format!("the file has no {what}s"),
        1 => format!("the file has 1 {what} (index 0)"),
        n => format!("the file has {n} {what}s (0 to {})", n - 1),
    };
    for (a, anim) in root.animations.iter().enumerate() {
        for (c, ch) in anim.channels.iter().enumerate() {
            let at = format!("animations[{a}].channels[{c}]");
            if matches!(ch.target.path, Checked::Invalid) {
                return Err(format!(
                    "{at}.target.path: not one of {}",
                    gltf::json::animation::VALID_PROPERTIES.join(", ")
                ));
            }
            let node = ch.target.node.value();
            if node >= nodes {
                return Err(format!("{at}.target.node {node}: {}", count(nodes, "node")));
            }
            let s = ch.sampler.value();
            let Some(sampler) = anim.samplers.get(s) else {
                return Err(format!(
                    "{at}.sampler {s}: animations[{a}] has {} sampler(s)",
                    anim.samplers.len()
                ));
            };
            for (field, index) in [("input", sampler.input), ("output", sampler.output)] {
                if index.value() >= accessors {
                    return Err(format!(
                        "animations[{a}].samplers[{s}].{field} {}: {}",
                        index.value(),
                        count(accessors, "accessor")
                    ));
                }
            }
        }
    }
    Ok(())
}

/// The node hierarchy, rest transforms and animations of `document`, under `root`. The
/// animation channels are checked first ([`check_channels`]).
pub fn read_rig(document: &gltf::Document, buffers: Buffers, root: Mat4) -> Result<Rig, String> {
    check_channels(document.as_json())?;
    let n = document.nodes().count();
    let mut parents = vec![None; n];
    for node in document.nodes() {
        for child in node.children() {
            let c = child.index();
            let Some(slot) = parents.get_mut(c) else {
                return Err(format!(
                    "nodes[{}].children: node {c}, but the file has {n} nodes",
                    node.index()
                ));
            };
            if let Some(p) = *slot {
                return Err(format!(
                    "node {c} is a child of both node {p} and node {} (glTF nodes have one \
                     parent)",
                    node.index()
                ));
            }
            *slot = Some(node.index());
        }
    }
    let mut rest = Vec::with_capacity(n);
    let mut rest_weights = Vec::with_capacity(n);
    for node in document.nodes() {
        rest.push(match node.transform() {
            gltf::scene::Transform::Matrix { matrix } => {
                Local::Matrix(Mat4::from_cols_array_2d(&matrix))
            }
            gltf::scene::Transform::Decomposed {
                translation,
                rotation,
                scale,
            } => {
                let q = Quat::from_array(rotation);
                let l = q.length();
                Local::Trs {
                    translation: Vec3::from(translation),
                    rotation: if l > 0.0 && l.is_finite() {
                        q / l
                    } else {
                        Quat::IDENTITY
                    },
                    scale: Vec3::from(scale),
                }
            }
        });
        let targets = node
            .mesh()
            .and_then(|m| m.primitives().map(|p| p.morph_targets().count()).max())
            .unwrap_or(0);
        let mut w: Vec<f32> = node
            .weights()
            .or_else(|| node.mesh().and_then(|m| m.weights()))
            .map(<[f32]>::to_vec)
            .unwrap_or_default();
        w.resize(targets.max(w.len()), 0.0);
        if let Some(i) = w.iter().position(|x| !x.is_finite()) {
            return Err(format!(
                "node {}: morph weight {i} is not finite",
                node.index()
            ));
        }
        rest_weights.push(w);
    }
    if let Some(i) = rest.iter().position(|l| match l {
        Local::Matrix(m) => !m.is_finite(),
        Local::Trs {
            translation,
            rotation,
            scale,
        } => !(translation.is_finite() && rotation.is_finite() && scale.is_finite()),
    }) {
        return Err(format!("node {i}: its transform is not finite"));
    }
    let mut animations = Vec::new();
    for anim in document.animations() {
        animations.push(read_animation(&anim, buffers)?);
    }
    Rig::new(parents, rest, rest_weights, root, animations)
}

fn read_animation(anim: &gltf::Animation, buffers: Buffers) -> Result<Animation, String> {
    use gltf::accessor::{DataType as D, Dimensions};
    let name = anim
        .name()
        .filter(|s| !s.is_empty())
        .map(str::to_string)
        .unwrap_or_else(|| format!("animation {}", anim.index()));
    let get = |b: gltf::Buffer| buffers.get(b.index()).map(|d| d.0.as_slice());
    let mut channels = Vec::new();
    for (c, ch) in anim.channels().enumerate() {
        let what = format!("animation {} ({name}) channel {c}", anim.index());
        let sampler = ch.sampler();
        let property = match ch.target().property() {
            gltf::animation::Property::Translation => Property::Translation,
            gltf::animation::Property::Rotation => Property::Rotation,
            gltf::animation::Property::Scale => Property::Scale,
            gltf::animation::Property::MorphTargetWeights => Property::Weights,
        };
        expect(
            &sampler.input(),
            &[D::F32],
            Dimensions::Scalar,
            &format!("{what}: input"),
        )?;
        let out = sampler.output();
        let ints = [D::F32, D::I8, D::U8, D::I16, D::U16];
        match property {
            Property::Translation | Property::Scale => expect(
                &out,
                &[D::F32],
                Dimensions::Vec3,
                &format!("{what}: output"),
            )?,
            Property::Rotation => {
                expect(&out, &ints, Dimensions::Vec4, &format!("{what}: output"))?
            }
            Property::Weights => {
                expect(&out, &ints, Dimensions::Scalar, &format!("{what}: output"))?
            }
        }
        let reader = ch.reader(get);
        let times: Vec<f32> = reader
            .read_inputs()
            .ok_or_else(|| format!("{what}: key times cannot be read"))?
            .collect();
        use gltf::animation::util::ReadOutputs;
        let values: Vec<f32> = match reader
            .read_outputs()
            .ok_or_else(|| format!("{what}: values cannot be read"))?
        {
            ReadOutputs::Translations(it) | ReadOutputs::Scales(it) => it.flatten().collect(),
            ReadOutputs::Rotations(r) => r.into_f32().flatten().collect(),
            ReadOutputs::MorphTargetWeights(w) => w.into_f32().collect(),
        };
        let interpolation = match sampler.interpolation() {
            gltf::animation::Interpolation::Linear => Interpolation::Linear,
            gltf::animation::Interpolation::Step => Interpolation::Step,
            gltf::animation::Interpolation::CubicSpline => Interpolation::CubicSpline,
        };
        let per_key = if interpolation == Interpolation::CubicSpline {
            3
        } else {
            1
        };
        let width = match property {
            Property::Translation | Property::Scale => 3,
            Property::Rotation => 4,
            Property::Weights => {
                let keys = times.len() * per_key;
                if keys == 0 || !values.len().is_multiple_of(keys) {
                    return Err(format!(
                        "{what}: {} morph weights do not divide into {} key frames",
                        values.len(),
                        times.len()
                    ));
                }
                values.len() / keys
            }
        };
        let sampler = Sampler {
            times,
            values,
            width,
            interpolation,
        };
        sampler.validate().map_err(|e| format!("{what}: {e}"))?;
        channels.push(Channel {
            node: ch.target().node().index(),
            property,
            sampler,
        });
    }
    Ok(Animation { name, channels })
}

/// The [`Deformer`] of one triangle primitive placed by `node`, for the mesh-space vertices
/// `kept` (the file's vertex index of each vertex the loader kept) with their `positions` and
/// `normals` (mesh space). A skinned primitive (its node has a skin, and it has `JOINTS_0` and
/// `WEIGHTS_0`) gets the skin's joints; any other gets one joint, `node` itself. Returns the
/// deformer and how many vertices' weights were normalised.
pub fn read_deformer(
    primitive: &gltf::Primitive,
    node: &gltf::Node,
    buffers: Buffers,
    kept: &[u32],
    positions: Vec<Vec3>,
    normals: Vec<Vec3>,
) -> Result<(Deformer, usize), String> {
    use gltf::accessor::{DataType as D, Dimensions};
    use gltf::mesh::Semantic;
    let get = |b: gltf::Buffer| buffers.get(b.index()).map(|d| d.0.as_slice());
    let reader = primitive.reader(get);
    let file_count = primitive.get(&Semantic::Positions).map_or(0, |a| a.count());
    // The kept vertices' entries of a per-vertex array read from the file (`what` names
    // it); an error when the reader returned fewer elements than the file's vertices.
    fn pick<T: Copy>(v: &[T], kept: &[u32], what: &str) -> Result<Vec<T>, String> {
        kept.iter()
            .map(|&i| {
                v.get(i as usize).copied().ok_or_else(|| {
                    format!("{what}: {} elements read, vertex {i} has none", v.len())
                })
            })
            .collect()
    }
    let count_check = |a: &gltf::Accessor, what: &str| {
        if a.count() == file_count {
            Ok(())
        } else {
            Err(format!(
                "{what} has {} elements for {file_count} vertices",
                a.count()
            ))
        }
    };

    let skinned = match (
        node.skin(),
        primitive.get(&Semantic::Joints(0)),
        primitive.get(&Semantic::Weights(0)),
    ) {
        (Some(skin), Some(ja), Some(wa)) => Some((skin, ja, wa)),
        _ => None,
    };
    let skin_index = skinned.as_ref().map(|(skin, _, _)| skin.index());
    let (joints, weights, joint_nodes, inverse_bind) = match skinned {
        Some((skin, ja, wa)) => {
            expect(&ja, &[D::U8, D::U16], Dimensions::Vec4, "JOINTS_0")?;
            expect(&wa, &[D::F32, D::U8, D::U16], Dimensions::Vec4, "WEIGHTS_0")?;
            count_check(&ja, "JOINTS_0")?;
            count_check(&wa, "WEIGHTS_0")?;
            let j: Vec<[u16; 4]> = reader
                .read_joints(0)
                .ok_or("JOINTS_0 cannot be read")?
                .into_u16()
                .collect();
            let w: Vec<[f32; 4]> = reader
                .read_weights(0)
                .ok_or("WEIGHTS_0 cannot be read")?
                .into_f32()
                .collect();
            let joints: Vec<[u32; 4]> = pick(&j, kept, "JOINTS_0")?
                .into_iter()
                .map(|j| j.map(u32::from))
                .collect();
            let joint_nodes: Vec<usize> = skin.joints().map(|n| n.index()).collect();
            let what = format!("skin {}", skin.index());
            let inverse_bind = match skin.inverse_bind_matrices() {
                Some(a) => {
                    expect(
                        &a,
                        &[D::F32],
                        Dimensions::Mat4,
                        &format!("{what}: inverseBindMatrices"),
                    )?;
                    if a.count() < joint_nodes.len() {
                        return Err(format!(
                            "{what}: {} inverse bind matrices for {} joints",
                            a.count(),
                            joint_nodes.len()
                        ));
                    }
                    let sr = skin.reader(get);
                    sr.read_inverse_bind_matrices()
                        .ok_or(format!("{what}: inverse bind matrices cannot be read"))?
                        .take(joint_nodes.len())
                        .map(|m| Mat4::from_cols_array_2d(&m))
                        .collect()
                }
                None => vec![Mat4::IDENTITY; joint_nodes.len()],
            };
            (
                joints,
                pick(&w, kept, "WEIGHTS_0")?,
                joint_nodes,
                inverse_bind,
            )
        }
        None => (
            vec![[0; 4]; kept.len()],
            vec![[1.0, 0.0, 0.0, 0.0]; kept.len()],
            vec![node.index()],
            vec![Mat4::IDENTITY],
        ),
    };

    let mut targets = Vec::new();
    for (k, t) in primitive.morph_targets().enumerate() {
        let what = format!("morph target {k}");
        // TANGENT too: the reader reads it as three floats whatever its type.
        for (a, part) in [
            (t.positions(), "POSITION"),
            (t.normals(), "NORMAL"),
            (t.tangents(), "TANGENT"),
        ] {
            if let Some(a) = a {
                expect(&a, &[D::F32], Dimensions::Vec3, &format!("{what} {part}"))?;
                count_check(&a, &format!("{what} {part}"))?;
            }
        }
    }
    for (k, (p, n, _)) in reader.read_morph_targets().enumerate() {
        let take = |v: Option<Vec<[f32; 3]>>, part: &str| -> Result<Vec<Vec3>, String> {
            match v {
                Some(v) => Ok(pick(&v, kept, &format!("morph target {k} {part}"))?
                    .into_iter()
                    .map(Vec3::from)
                    .collect()),
                None => Ok(Vec::new()),
            }
        };
        let p = take(p.map(Iterator::collect), "POSITION")?;
        let n = take(n.map(Iterator::collect), "NORMAL")?;
        let p = if p.is_empty() {
            vec![Vec3::ZERO; kept.len()]
        } else {
            p
        };
        if p.len() != kept.len() {
            return Err(format!("morph target {k}: displacements cannot be read"));
        }
        targets.push(MorphTarget {
            positions: p,
            normals: n,
        });
    }
    let mut d = Deformer {
        positions,
        normals,
        joints,
        weights,
        joint_nodes,
        inverse_bind,
        targets,
        morph_node: node.index(),
        joint_bounds: Vec::new(),
    };
    let normalised = d.finish().map_err(|e| match skin_index {
        Some(s) => format!("skin {s}: {e}"),
        None => e,
    })?;
    Ok((d, normalised))
}
