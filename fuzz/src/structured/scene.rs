//! Scene TOML: valid keys of the schema (`crates/core/src/scene/file.rs`) with hostile values.
//! The document is parsed into tables; an edit sets a key of the schema (creating its table)
//! to an edge value of its kind — zero, negative, denormal, huge, ±∞ and NaN (TOML has them),
//! integers past `u32` and `usize`, paths that escape the folder, name devices, or are
//! sequence patterns with absurd widths — or, less often, a value of another kind; removes a
//! key; adds or duplicates a `[[mesh]]`; or takes a whole table from another corpus entry. The
//! result is written back with the `toml` crate, so it always parses.

use super::{float, int_near, pick};
use crate::mutate::Rng;
use toml::{Table, Value};

/// What a key holds.
#[derive(Clone, Copy)]
enum Kind {
    Float,
    Int,
    Bool,
    Path,
    /// One of the strings given.
    Enum(&'static [&'static str]),
    /// A number or `[x, y, z]`.
    ScalarOr3,
    /// `[x, y, z]`, or `"auto"` where `auto` is set.
    Triple {
        auto: bool,
    },
    Quad,
    /// A number or `"auto"`.
    FloatOrAuto,
}

const SHADOW_ROLES: &[&str] = &["both", "caster", "receiver", "neither"];

/// Every key of the schema, with what it holds (`mesh` is an array of tables; `material`
/// and `transform` tables of their own).
const KEYS: &[(&str, Kind)] = &[
    ("environment.file", Kind::Path),
    ("environment.constant", Kind::ScalarOr3),
    ("environment.rotate_deg", Kind::Float),
    ("environment.scale", Kind::Float),
    ("environment.face_size", Kind::Int),
    ("environment.sanitize", Kind::Bool),
    ("mesh.path", Kind::Path),
    ("mesh.transform.translate", Kind::Triple { auto: false }),
    ("mesh.transform.rotate_deg", Kind::Triple { auto: false }),
    ("mesh.transform.quaternion", Kind::Quad),
    ("mesh.transform.scale", Kind::ScalarOr3),
    ("mesh.material.kd", Kind::ScalarOr3),
    ("mesh.material.ks", Kind::ScalarOr3),
    ("mesh.material.gloss", Kind::Float),
    ("mesh.shadows", Kind::Enum(SHADOW_ROLES)),
    ("mesh.fps", Kind::Float),
    ("ground.enabled", Kind::Bool),
    ("ground.height", Kind::FloatOrAuto),
    ("ground.size", Kind::Float),
    ("ground.material.kd", Kind::ScalarOr3),
    ("ground.material.gloss", Kind::Float),
    ("ground.shadows", Kind::Enum(SHADOW_ROLES)),
    ("camera.origin", Kind::Triple { auto: true }),
    ("camera.target", Kind::Triple { auto: true }),
    ("camera.up", Kind::Triple { auto: false }),
    ("camera.fov_y_deg", Kind::Float),
    ("camera.width", Kind::Int),
    ("camera.height", Kind::Int),
    ("render.lights", Kind::Int),
    ("render.split", Kind::Enum(&["global", "paper", "median"])),
    (
        "render.filter",
        Kind::Enum(&[
            "sqrtcos",
            "none",
            "gauss",
            "gauss:0",
            "gauss:1e9",
            "gauss:nan",
            "gauss:-1",
            "box",
            "cos",
            "fitted",
        ]),
    ),
    (
        "render.mode",
        Kind::Enum(&["single", "paper-multipass", "multi"]),
    ),
    ("render.pems_per_pass", Kind::Int),
    ("render.background", Kind::Bool),
    ("render.msaa", Kind::Int),
    ("render.exposure", Kind::Float),
    (
        "render.tonemap",
        Kind::Enum(&["pbr-neutral", "aces", "clamp", "linear"]),
    ),
    (
        "shadows.mode",
        Kind::Enum(&["regions", "paper", "pem", "none", "ao", "lights", "all"]),
    ),
    ("shadows.visibility", Kind::Bool),
    ("shadows.contact", Kind::Bool),
    ("shadows.map_size", Kind::Int),
    ("shadows.format", Kind::Enum(&["rg32f", "rg16f", "r8"])),
    ("shadows.budget_mib", Kind::Int),
    ("shadows.blur", Kind::Bool),
    ("shadows.blur_scale", Kind::Float),
    ("shadows.bleed_reduction", Kind::Float),
];

/// Paths a scene can name: the target folder's files (`m.obj`, `m.gltf`, the sequence
/// `seq/`, `env.hdr`), and paths that must be refused (outside the folder, devices, absurd
/// sequence patterns, nothing).
const PATHS: &[&str] = &[
    "m.obj",
    "m.gltf",
    "seq",
    "seq/f%d.obj",
    "seq/f%04d.obj",
    "seq/f%999999999d.obj",
    "seq/f%d%d.obj",
    "seq/%s.obj",
    "env.hdr",
    "default",
    "",
    ".",
    "..",
    "../m.obj",
    "/dev/zero",
    "/",
    "missing.obj",
    "m.OBJ",
    "m",
];

fn number(rng: &mut Rng) -> Value {
    if rng.below(3) == 0 {
        Value::Integer(int_near(rng, &[0, 1]))
    } else {
        Value::Float(float(rng))
    }
}

/// A value for a key of `kind`: usually of that kind with an edge value, sometimes of
/// another kind.
fn value(rng: &mut Rng, kind: Kind) -> Value {
    if rng.below(8) == 0 {
        return match rng.below(4) {
            0 => Value::String("auto".into()),
            1 => Value::Boolean(true),
            2 => Value::Array(Vec::new()),
            _ => Value::Table(Table::new()),
        };
    }
    let triple = |rng: &mut Rng, n: usize| Value::Array((0..n).map(|_| number(rng)).collect());
    match kind {
        Kind::Float => number(rng),
        Kind::Int => Value::Integer(int_near(rng, &[1, 4, 8, 64, 256, 512, 8192, 16384])),
        Kind::Bool => Value::Boolean(rng.below(2) == 0),
        Kind::Path => Value::String(pick(rng, PATHS).unwrap_or(&"").to_string()),
        Kind::Enum(names) => Value::String(pick(rng, names).unwrap_or(&"").to_string()),
        Kind::ScalarOr3 => {
            if rng.below(2) == 0 {
                number(rng)
            } else {
                let n = *pick(rng, &[3usize, 3, 3, 2, 4, 0]).unwrap_or(&3);
                triple(rng, n)
            }
        }
        Kind::Triple { auto } => {
            if auto && rng.below(3) == 0 {
                Value::String("auto".into())
            } else {
                let n = *pick(rng, &[3usize, 3, 3, 2, 4]).unwrap_or(&3);
                triple(rng, n)
            }
        }
        Kind::Quad => {
            let n = *pick(rng, &[4usize, 4, 3]).unwrap_or(&4);
            triple(rng, n)
        }
        Kind::FloatOrAuto => {
            if rng.below(3) == 0 {
                Value::String("auto".into())
            } else {
                number(rng)
            }
        }
    }
}

/// The table that holds `path`'s last key, created along the way; `mesh` picks (or adds)
/// one entry of the `[[mesh]]` array.
fn table_for<'a>(rng: &mut Rng, root: &'a mut Table, path: &[&str]) -> Option<&'a mut Table> {
    let (first, rest) = path.split_first()?;
    if rest.is_empty() {
        return Some(root);
    }
    let next = if *first == "mesh" {
        let entry = root
            .entry("mesh")
            .or_insert_with(|| Value::Array(Vec::new()));
        let arr = entry.as_array_mut()?;
        if arr.is_empty() || rng.below(8) == 0 {
            let mut t = Table::new();
            t.insert("path".into(), Value::String("m.obj".into()));
            arr.push(Value::Table(t));
        }
        let i = rng.below(arr.len());
        arr[i].as_table_mut()?
    } else {
        let entry = root
            .entry(first.to_string())
            .or_insert_with(|| Value::Table(Table::new()));
        entry.as_table_mut()?
    };
    table_for(rng, next, rest)
}

/// A mutant of the scene file `base` (module docs), or `None` when it does not parse.
pub fn mutate(rng: &mut Rng, base: &[u8], other: &[u8], _tokens: &[Vec<u8>]) -> Option<Vec<u8>> {
    let mut root: Table = std::str::from_utf8(base).ok()?.parse().ok()?;
    let donor: Option<Table> = std::str::from_utf8(other).ok().and_then(|t| t.parse().ok());
    for _ in 0..1 + rng.below(3) {
        match rng.below(10) {
            0..=5 => {
                let (key, kind) = *pick(rng, KEYS)?;
                let path: Vec<&str> = key.split('.').collect();
                let v = value(rng, kind);
                if let (Some(t), Some(last)) = (table_for(rng, &mut root, &path), path.last()) {
                    t.insert(last.to_string(), v);
                }
            }
            6 => {
                let (key, _) = *pick(rng, KEYS)?;
                let path: Vec<&str> = key.split('.').collect();
                if let (Some(t), Some(last)) = (table_for(rng, &mut root, &path), path.last()) {
                    t.remove(*last);
                }
            }
            7 => {
                // Another [[mesh]]: a copy of one, or one more path.
                if let Some(Value::Array(meshes)) = root.get_mut("mesh") {
                    if !meshes.is_empty() && meshes.len() < 16 {
                        let m = meshes[rng.below(meshes.len())].clone();
                        meshes.push(m);
                    }
                }
            }
            8 => {
                let (key, _) = *pick(rng, KEYS)?;
                let table = key.split('.').next().unwrap_or("render");
                if let Some(t) = donor.as_ref().and_then(|d| d.get(table)) {
                    root.insert(table.to_string(), t.clone());
                }
            }
            _ => {
                let names: Vec<String> = root.keys().cloned().collect();
                if let Some(n) = pick(rng, &names) {
                    root.remove(n);
                }
            }
        }
    }
    toml::to_string(&root).ok().map(String::into_bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mutants_parse_and_use_the_schema() {
        let seed = b"[render]\nlights = 4\n[[mesh]]\npath = \"m.obj\"\n";
        let mut rng = Rng::new(11);
        let mut keys = std::collections::HashSet::new();
        for _ in 0..500 {
            let m = mutate(&mut rng, seed, b"", &[]).unwrap();
            let t: Table = std::str::from_utf8(&m).unwrap().parse().unwrap();
            keys.extend(t.keys().cloned());
        }
        for k in [
            "environment",
            "mesh",
            "camera",
            "render",
            "shadows",
            "ground",
        ] {
            assert!(keys.contains(k), "{k} never set: {keys:?}");
        }
    }
}
