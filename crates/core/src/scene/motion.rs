//! What moves in a scene: glTF rigs with their animations and the meshes they skin, morph or
//! carry ([`crate::anim`]), and mesh sequences ([`super::sequence`]).
//!
//! A scene lists its animations ([`Scene::animations`]: every glTF file's, in load order,
//! with names and durations) and gives, for any time `t` and a chosen animation, either what
//! the GPU needs per mesh ([`Scene::pose`]: joint matrices and morph weights for a skinned
//! mesh, vertices for a sequence frame) or the posed vertices themselves, computed on the
//! CPU ([`Scene::posed_vertices`]). The chosen animation drives its own file's rig; every
//! other rig stays at rest. Sequences always play, and so does the built-in scene's knot
//! ([`Motion::knot`]: its vertices at `t` are [`super::procedural::default_knot`]'s).

use super::sequence::FrameSequence;
use super::tangents::{skin_tangents, BindTangents};
use super::{Scene, SceneError};
use crate::anim::{skin_vertices, Deformer, Pose, Rig};
use glam::{Vec3, Vec4};
use std::path::PathBuf;
use std::sync::Arc;

/// What one loaded glTF file brings that moves: its rig, and the deformer of each of its
/// meshes that moves (by index into the file's meshes).
#[derive(Clone, Debug, PartialEq)]
pub struct FileMotion {
    /// The file's node hierarchy and animations.
    pub rig: Rig,
    /// `(mesh index in the file's meshes, deformer)`.
    pub deformed: Vec<(usize, Deformer)>,
    /// `(mesh index in the file's meshes, bind-pose tangents)` of the deformed meshes with a
    /// normal texture.
    pub tangents: Vec<(usize, BindTangents)>,
}

/// A scene mesh moved by a rig.
#[derive(Clone, Debug, PartialEq)]
pub struct SkinnedMesh {
    /// Index into [`Scene::meshes`].
    pub mesh: usize,
    /// Index into [`Motion::rigs`].
    pub rig: usize,
    /// Its bind pose, joints, weights and morph targets.
    pub deformer: Arc<Deformer>,
    /// Its bind-pose tangents, where a normal texture needs them (posed by
    /// [`super::tangents::skin_tangents`]).
    pub tangents: Option<Arc<BindTangents>>,
    /// The glTF file it comes from (for errors).
    pub file: PathBuf,
}

/// A scene mesh that is a sequence of frame files.
#[derive(Clone, Debug, PartialEq)]
pub struct SequenceMesh {
    /// Index into [`Scene::meshes`].
    pub mesh: usize,
    /// The checked sequence.
    pub sequence: Arc<FrameSequence>,
}

/// One animation a scene can play.
#[derive(Clone, Debug, PartialEq)]
pub struct AnimationInfo {
    /// Its name in the file (or `animation I`).
    pub name: String,
    /// Seconds from 0 to its last key frame (it loops over them).
    pub duration: f32,
    /// The file it comes from.
    pub file: PathBuf,
    /// Index into [`Motion::rigs`].
    pub rig: usize,
    /// Index into that rig's animations.
    pub index: usize,
}

/// Everything that moves in a scene (module docs). Empty for a static scene.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Motion {
    /// One rig per glTF file with skins, morph targets or animations.
    pub rigs: Vec<Arc<Rig>>,
    /// Meshes the rigs move.
    pub skinned: Vec<SkinnedMesh>,
    /// Meshes that are sequences.
    pub sequences: Vec<SequenceMesh>,
    /// Every rig's animations, in load order.
    pub animations: Vec<AnimationInfo>,
    /// The animation the scene plays (`--animation`; the first one by default).
    pub selected: Option<usize>,
    /// The time the scene's meshes were posed at (`--time`, seconds).
    pub time: f32,
    /// The built-in scene's knot (an index into [`Scene::meshes`]), which deforms with time
    /// ([`super::procedural::default_knot`]); `None` in scenes of files.
    pub knot: Option<usize>,
}

/// A posed mesh: its index in [`Scene::meshes`], world-space positions and unit normals.
pub type PosedMesh = (usize, Vec<Vec3>, Vec<Vec3>);

/// How one mesh changes for a frame.
#[derive(Clone, Debug, PartialEq)]
pub enum MeshUpdate {
    /// A mesh moved by a rig: pose its deformer (on the GPU, `Renderer::pose_mesh`, or with
    /// [`skin_vertices`]).
    Skinned {
        /// Index into [`Scene::meshes`].
        mesh: usize,
        /// Joint matrices and morph weights.
        pose: Pose,
    },
    /// A mesh whose vertices are given (a sequence frame).
    Vertices {
        /// Index into [`Scene::meshes`].
        mesh: usize,
        /// World-space positions.
        positions: Vec<Vec3>,
        /// Unit normals.
        normals: Vec<Vec3>,
        /// Tangents (xyz unit, w the handedness) where the mesh has a normal texture,
        /// generated for this frame the way the loader made the first frame's
        /// ([`super::tangents`]); `None` for a mesh without.
        tangents: Option<Vec<Vec4>>,
    },
}

/// A posed mesh with its tangents: [`Motion::posed`].
#[derive(Clone, Debug, PartialEq)]
pub struct Posed {
    /// Index into [`Scene::meshes`].
    pub mesh: usize,
    /// World-space positions.
    pub positions: Vec<Vec3>,
    /// Unit normals.
    pub normals: Vec<Vec3>,
    /// Tangents where the mesh has them (a normal texture), `None` otherwise.
    pub tangents: Option<Vec<Vec4>>,
}

impl Motion {
    /// Adds a glTF file's motion whose meshes start at scene mesh `first_mesh`.
    pub fn add_file(&mut self, file: &std::path::Path, motion: FileMotion, first_mesh: usize) {
        let rig = self.rigs.len();
        for (index, a) in motion.rig.animations.iter().enumerate() {
            self.animations.push(AnimationInfo {
                name: a.name.clone(),
                duration: a.duration(),
                file: file.to_path_buf(),
                rig,
                index,
            });
        }
        let mut tangents = motion.tangents;
        for (m, d) in motion.deformed {
            let t = tangents
                .iter()
                .position(|(tm, _)| *tm == m)
                .map(|i| Arc::new(tangents.swap_remove(i).1));
            self.skinned.push(SkinnedMesh {
                mesh: first_mesh + m,
                rig,
                deformer: Arc::new(d),
                tangents: t,
                file: file.to_path_buf(),
            });
        }
        self.rigs.push(Arc::new(motion.rig));
    }

    /// How every moving mesh changes at time `t` (seconds) under `animation` (an index into
    /// [`Motion::animations`]; `None`: every rig at rest). Sequence frames are read from
    /// their files (errors name the file). A skinned pose that cannot be drawn
    /// ([`Pose::check`]: joint matrices scaling beyond the range of the normal transform) is
    /// an error naming the glTF file, the mesh and the time.
    pub fn pose(&self, animation: Option<usize>, t: f32) -> Result<Vec<MeshUpdate>, SceneError> {
        let chosen = animation.and_then(|a| self.animations.get(a));
        let nodes: Vec<_> = self
            .rigs
            .iter()
            .enumerate()
            .map(|(r, rig)| {
                let anim = chosen.filter(|a| a.rig == r).map(|a| a.index);
                rig.pose(anim, t)
            })
            .collect();
        let mut out = Vec::new();
        for s in &self.skinned {
            let Some(rig) = nodes.get(s.rig) else {
                return Err(SceneError::Gltf {
                    path: s.file.clone(),
                    message: format!("skinned mesh {}: no rig {}", s.mesh, s.rig),
                });
            };
            let pose = s.deformer.pose(rig);
            pose.check().map_err(|message| SceneError::Gltf {
                path: s.file.clone(),
                message: format!("skinned mesh {} at t = {t} s: {message}", s.mesh),
            })?;
            out.push(MeshUpdate::Skinned { mesh: s.mesh, pose });
        }
        for s in &self.sequences {
            let frame = s
                .sequence
                .load_frame_with_tangents(s.sequence.frame_at(t))?;
            out.push(MeshUpdate::Vertices {
                mesh: s.mesh,
                positions: frame.0,
                normals: frame.1,
                tangents: frame.2,
            });
        }
        if let Some(mesh) = self.knot {
            let knot = super::procedural::default_knot(t);
            out.push(MeshUpdate::Vertices {
                mesh,
                positions: knot.positions,
                normals: knot.normals,
                tangents: None,
            });
        }
        Ok(out)
    }

    /// The posed positions and normals of every moving mesh at time `t` under `animation`
    /// (as [`Motion::pose`]), skinned on the CPU: `(mesh index, positions, normals)`.
    pub fn posed_vertices(
        &self,
        animation: Option<usize>,
        t: f32,
    ) -> Result<Vec<PosedMesh>, SceneError> {
        Ok(self
            .posed(animation, t)?
            .into_iter()
            .map(|p| (p.mesh, p.positions, p.normals))
            .collect())
    }

    /// [`Motion::posed_vertices`] with the tangents of the meshes that have them: skinned
    /// and morphed meshes' bind-pose tangents posed with them
    /// ([`super::tangents::skin_tangents`]), sequence frames' generated per frame.
    pub fn posed(&self, animation: Option<usize>, t: f32) -> Result<Vec<Posed>, SceneError> {
        let updates = self.pose(animation, t)?;
        let mut out = Vec::with_capacity(updates.len());
        for u in updates {
            out.push(match u {
                MeshUpdate::Skinned { mesh, pose } => {
                    let Some(s) = self.skinned.iter().find(|s| s.mesh == mesh) else {
                        continue;
                    };
                    let (p, n) = skin_vertices(&s.deformer, &pose);
                    let tangents = s
                        .tangents
                        .as_ref()
                        .map(|b| skin_tangents(&s.deformer, &pose, b, &n));
                    Posed {
                        mesh,
                        positions: p,
                        normals: n,
                        tangents,
                    }
                }
                MeshUpdate::Vertices {
                    mesh,
                    positions,
                    normals,
                    tangents,
                } => Posed {
                    mesh,
                    positions,
                    normals,
                    tangents,
                },
            });
        }
        Ok(out)
    }

    /// Whether anything changes over time: an animation is chosen, a sequence plays, or the
    /// built-in knot deforms.
    pub fn moves(&self) -> bool {
        self.selected.is_some() || !self.sequences.is_empty() || self.knot.is_some()
    }

    /// Whether mesh `index` changes over time (skinned, morphed, carried by a rig, a
    /// sequence or the knot).
    pub fn moves_mesh(&self, index: usize) -> bool {
        self.skinned.iter().any(|s| s.mesh == index)
            || self.sequences.iter().any(|s| s.mesh == index)
            || self.knot == Some(index)
    }

    /// How long the motion takes before it repeats, seconds, for a time slider: the chosen
    /// animation's duration; else the longest sequence's (frames / fps); else the knot's
    /// sway period; `None` when nothing moves or an animation has no length.
    pub fn period(&self, animation: Option<usize>) -> Option<f32> {
        if let Some(a) = animation.and_then(|a| self.animations.get(a)) {
            return (a.duration > 0.0).then_some(a.duration);
        }
        let longest = self
            .sequences
            .iter()
            .map(|s| s.sequence.len() as f32 / s.sequence.fps)
            .fold(0.0f32, f32::max);
        if longest > 0.0 {
            return Some(longest);
        }
        self.knot.map(|_| super::procedural::KNOT_SWAY_PERIOD_S)
    }

    /// The animation `choice` names: its index in [`Motion::animations`], or its name (exact,
    /// else case-insensitive). `Err` lists the animations there are.
    pub fn find(&self, choice: &str) -> Result<usize, String> {
        let list = || {
            if self.animations.is_empty() {
                "the scene has no animations".to_string()
            } else {
                let names: Vec<String> = self
                    .animations
                    .iter()
                    .enumerate()
                    .map(|(i, a)| format!("{i}: {:?} ({:.3} s)", a.name, a.duration))
                    .collect();
                format!("the scene's animations are {}", names.join(", "))
            }
        };
        if let Ok(i) = choice.trim().parse::<usize>() {
            return if i < self.animations.len() {
                Ok(i)
            } else {
                Err(format!("no animation {i}: {}", list()))
            };
        }
        self.animations
            .iter()
            .position(|a| a.name == choice)
            .or_else(|| {
                self.animations
                    .iter()
                    .position(|a| a.name.eq_ignore_ascii_case(choice))
            })
            .ok_or_else(|| format!("no animation named {choice:?}: {}", list()))
    }
}

impl Scene {
    /// The animations the scene can play (every glTF file's, in load order).
    pub fn animations(&self) -> &[AnimationInfo] {
        &self.motion.animations
    }

    /// How every moving mesh changes at time `t` (seconds) under `animation` (an index into
    /// [`Scene::animations`]; `None`: every rig at rest): [`Motion::pose`].
    pub fn pose(&self, animation: Option<usize>, t: f32) -> Result<Vec<MeshUpdate>, SceneError> {
        self.motion.pose(animation, t)
    }

    /// The posed positions and normals of every moving mesh: [`Motion::posed_vertices`].
    pub fn posed_vertices(
        &self,
        animation: Option<usize>,
        t: f32,
    ) -> Result<Vec<PosedMesh>, SceneError> {
        self.motion.posed_vertices(animation, t)
    }

    /// Poses the scene's meshes at time `t` of its chosen animation
    /// ([`Motion::selected`]) on the CPU, and records the time.
    pub fn set_time(&mut self, t: f32) -> Result<(), SceneError> {
        for p in self.motion.posed(self.motion.selected, t)? {
            let Some(m) = self.meshes.get_mut(p.mesh) else {
                continue;
            };
            m.positions = p.positions;
            m.normals = p.normals;
            if let Some(tangents) = p.tangents {
                m.tangents = tangents;
            }
        }
        self.motion.time = t;
        Ok(())
    }
}
