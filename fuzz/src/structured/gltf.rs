//! glTF (`.gltf` with `data:` buffers, and `.glb`): the JSON tree, the accessor tables and the
//! buffers. Edits: a value replaced by an edge value of its kind (an index next to the length
//! of the array it indexes, a count, a float that overflows, a dictionary string), a key
//! removed or added, a subtree copied from elsewhere in the document or from another corpus
//! entry (an animation or a skin grafted into a file without one), an array element
//! duplicated; an accessor's component type, shape, count or offset changed and its buffer
//! view and buffer grown to hold it (the buffers stay consistent, so the change reaches the
//! readers instead of the layout check); a value in a buffer overwritten through an accessor
//! (an inverse bind matrix entry of 10³⁷, a NaN weight, a joint index past the skin); an
//! embedded PNG texture edited by the PNG mutator ([`super::png`]). The
//! buffers are re-encoded (base64 or the GLB's BIN chunk) with their lengths.

use super::{float, int_near, pick, words};
use crate::mutate::Rng;
use serde_json::{Map, Value};

/// The largest buffer a mutation grows to: inputs are at most some kilobytes.
const MAX_BUFFER: usize = 1 << 16;

/// A parsed glTF: the JSON, and the decoded data of each buffer (the GLB's BIN chunk for a
/// buffer without `uri`, a `data:` URI's bytes; `None` for other buffers).
pub struct Doc {
    pub json: Value,
    pub data: Vec<Option<Vec<u8>>>,
    pub glb: bool,
}

/// Parses a `.gltf` or `.glb` into a [`Doc`]; `None` when the JSON (or the GLB container)
/// does not parse.
pub fn parse(bytes: &[u8]) -> Option<Doc> {
    let (json_bytes, bin, glb) = if bytes.starts_with(b"glTF") {
        let u32_at = |i: usize| -> Option<usize> {
            let b = bytes.get(i..i + 4)?;
            Some(u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize)
        };
        let json_len = u32_at(12)?;
        let json = bytes.get(20..20usize.checked_add(json_len)?)?;
        let bin_at = 20 + json_len;
        let bin = u32_at(bin_at).and_then(|n| bytes.get(bin_at + 8..(bin_at + 8).checked_add(n)?));
        (json, bin.map(<[u8]>::to_vec), true)
    } else {
        (bytes, None, false)
    };
    let json: Value = serde_json::from_slice(json_bytes).ok()?;
    let mut bin = bin;
    let data = json
        .get("buffers")
        .and_then(Value::as_array)
        .map(|buffers| {
            buffers
                .iter()
                .map(|b| match b.get("uri").and_then(Value::as_str) {
                    Some(uri) => uri
                        .split_once(";base64,")
                        .filter(|(head, _)| head.starts_with("data:"))
                        .and_then(|(_, tail)| base64::decode(tail).ok()),
                    None => bin.take(),
                })
                .collect()
        })
        .unwrap_or_default();
    Some(Doc { json, data, glb })
}

/// Writes `doc` back: each decoded buffer re-encoded (its `uri` as base64, or the GLB's
/// BIN chunk) with `byteLength` its length.
pub fn write(doc: &Doc) -> Vec<u8> {
    let mut json = doc.json.clone();
    let mut bin: Option<&Vec<u8>> = None;
    if let Some(buffers) = json.get_mut("buffers").and_then(Value::as_array_mut) {
        for (b, data) in buffers.iter_mut().zip(&doc.data) {
            let (Some(obj), Some(data)) = (b.as_object_mut(), data) else {
                continue;
            };
            obj.insert("byteLength".into(), Value::from(data.len()));
            if obj.contains_key("uri") {
                let uri = format!(
                    "data:application/octet-stream;base64,{}",
                    base64::encode(data)
                );
                obj.insert("uri".into(), Value::from(uri));
            } else {
                bin = Some(data);
            }
        }
    }
    let mut text = serde_json::to_vec(&json).unwrap_or_default();
    if !doc.glb {
        return text;
    }
    while !text.len().is_multiple_of(4) {
        text.push(b' ');
    }
    let mut out = Vec::with_capacity(text.len() + 64);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&0u32.to_le_bytes());
    out.extend_from_slice(&(text.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&text);
    if let Some(bin) = bin {
        let mut bin = bin.clone();
        while !bin.len().is_multiple_of(4) {
            bin.push(0);
        }
        out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
        out.extend_from_slice(b"BIN\0");
        out.extend_from_slice(&bin);
    }
    let total = out.len() as u32;
    out[8..12].copy_from_slice(&total.to_le_bytes());
    out
}

/// JSON pointers of every value in `v` (the root included), depth first, at most 4096.
fn pointers(v: &Value) -> Vec<String> {
    fn walk(v: &Value, at: &mut String, out: &mut Vec<String>) {
        if out.len() >= 4096 {
            return;
        }
        out.push(at.clone());
        let len = at.len();
        match v {
            Value::Object(m) => {
                for (k, c) in m {
                    at.push('/');
                    at.push_str(&k.replace('~', "~0").replace('/', "~1"));
                    walk(c, at, out);
                    at.truncate(len);
                }
            }
            Value::Array(a) => {
                for (i, c) in a.iter().enumerate() {
                    at.push_str(&format!("/{i}"));
                    walk(c, at, out);
                    at.truncate(len);
                }
            }
            _ => {}
        }
    }
    let mut out = Vec::new();
    walk(v, &mut String::new(), &mut out);
    out
}

/// The lengths of the top-level arrays (what indices index), for integers near them.
fn lengths(json: &Value) -> Vec<i64> {
    json.as_object()
        .map(|m| {
            m.values()
                .filter_map(Value::as_array)
                .map(|a| a.len() as i64)
                .collect()
        })
        .unwrap_or_default()
}

/// A value of some kind: an edge integer, an edge float (finite: JSON has no NaN), a word.
fn random_value(rng: &mut Rng, near: &[i64], words: &[String]) -> Value {
    match rng.below(6) {
        0 | 1 => Value::from(int_near(rng, near)),
        2 => {
            let f = float(rng);
            Value::from(if f.is_finite() {
                f
            } else {
                1e39f64.copysign(f)
            })
        }
        3 => pick(rng, words).map_or(Value::Null, |w| Value::from(w.trim_matches('"'))),
        4 => Value::Array((0..rng.below(5)).map(|i| Value::from(i as i64)).collect()),
        _ => Value::Object(Map::new()),
    }
}

/// An edit of the leaf at `p` by its kind.
fn replace_leaf(rng: &mut Rng, v: &mut Value, near: &[i64], words: &[String]) {
    let current = v.as_i64();
    *v = match v {
        Value::Number(_) if rng.below(4) != 0 => {
            let mut near = near.to_vec();
            near.extend(current);
            if current.is_some() || rng.below(2) == 0 {
                Value::from(int_near(rng, &near))
            } else {
                let f = float(rng);
                Value::from(if f.is_finite() {
                    f
                } else {
                    1e39f64.copysign(f)
                })
            }
        }
        Value::String(_) if rng.below(4) != 0 => match rng.below(4) {
            0 => Value::from(""),
            _ => pick(rng, words).map_or(Value::Null, |w| Value::from(w.trim_matches('"'))),
        },
        Value::Bool(b) => Value::Bool(!*b),
        _ => random_value(rng, near, words),
    };
}

/// Bytes of one component of `component_type`, and the components of `ty`.
fn layout(component_type: i64, ty: &str) -> Option<(usize, usize)> {
    let size = match component_type {
        5120 | 5121 => 1,
        5122 | 5123 => 2,
        5125 | 5126 => 4,
        _ => return None,
    };
    let comps = match ty {
        "SCALAR" => 1,
        "VEC2" => 2,
        "VEC3" => 3,
        "VEC4" | "MAT2" => 4,
        "MAT3" => 9,
        "MAT4" => 16,
        _ => return None,
    };
    Some((size, comps))
}

/// Where accessor `a`'s elements lie: `(buffer, first byte, stride, element bytes, count,
/// component bytes, component type)`.
fn accessor_span(doc: &Doc, a: usize) -> Option<(usize, usize, usize, usize, usize, usize, i64)> {
    let acc = doc.json.get("accessors")?.get(a)?;
    let ct = acc.get("componentType")?.as_i64()?;
    let (size, comps) = layout(ct, acc.get("type")?.as_str()?)?;
    let count = acc.get("count")?.as_u64()? as usize;
    let view_index = acc.get("bufferView")?.as_u64()? as usize;
    let view = doc.json.get("bufferViews")?.get(view_index)?;
    let buffer = view.get("buffer")?.as_u64()? as usize;
    let start = (view.get("byteOffset").and_then(Value::as_u64).unwrap_or(0) as usize)
        .saturating_add(acc.get("byteOffset").and_then(Value::as_u64).unwrap_or(0) as usize);
    let elem = size * comps;
    let stride = view
        .get("byteStride")
        .and_then(Value::as_u64)
        .map_or(elem, |s| s as usize);
    Some((buffer, start, stride, elem, count, size, ct))
}

/// Grows accessor `a`'s buffer view and buffer so that its elements fit (the data stays
/// consistent with the tables); does nothing when that would pass [`MAX_BUFFER`].
fn fit_accessor(doc: &mut Doc, a: usize) {
    let Some((buffer, start, stride, elem, count, _, _)) = accessor_span(doc, a) else {
        return;
    };
    let Some(end) = count
        .checked_sub(1)
        .and_then(|c| c.checked_mul(stride))
        .and_then(|x| x.checked_add(start.checked_add(elem)?))
    else {
        return;
    };
    if end > MAX_BUFFER {
        return;
    }
    let view_index = doc.json["accessors"][a]["bufferView"].as_u64().unwrap_or(0) as usize;
    if let Some(view) = doc.json["bufferViews"]
        .get_mut(view_index)
        .and_then(Value::as_object_mut)
    {
        let view_start = view.get("byteOffset").and_then(Value::as_u64).unwrap_or(0) as usize;
        let len = view.get("byteLength").and_then(Value::as_u64).unwrap_or(0) as usize;
        if view_start.saturating_add(len) < end {
            view.insert("byteLength".into(), Value::from(end - view_start));
        }
    }
    if let Some(Some(data)) = doc.data.get_mut(buffer) {
        if data.len() < end {
            data.resize(end, 0);
        }
    }
}

/// Changes one field of accessor `a`, then (usually) grows its view and buffer to fit.
fn mutate_accessor(rng: &mut Rng, doc: &mut Doc, words: &[String]) {
    let n = doc
        .json
        .get("accessors")
        .and_then(Value::as_array)
        .map_or(0, Vec::len);
    if n == 0 {
        return;
    }
    let a = rng.below(n);
    let views = doc
        .json
        .get("bufferViews")
        .and_then(Value::as_array)
        .map_or(0, Vec::len) as i64;
    let near = lengths(&doc.json);
    let Some(acc) = doc.json["accessors"][a].as_object_mut() else {
        return;
    };
    match rng.below(7) {
        0 | 1 => {
            let ct = *pick(rng, &[5120i64, 5121, 5122, 5123, 5125, 5126, 5124, 0]).unwrap_or(&5126);
            acc.insert("componentType".into(), Value::from(ct));
        }
        2 => {
            let ty = *pick(
                rng,
                &["SCALAR", "VEC2", "VEC3", "VEC4", "MAT2", "MAT3", "MAT4"],
            )
            .unwrap_or(&"SCALAR");
            acc.insert("type".into(), Value::from(ty));
        }
        3 => {
            let c = acc.get("count").and_then(Value::as_i64).unwrap_or(1);
            acc.insert("count".into(), Value::from(int_near(rng, &[c, 1, 0])));
        }
        4 => {
            let o = acc.get("byteOffset").and_then(Value::as_i64).unwrap_or(0);
            acc.insert("byteOffset".into(), Value::from(int_near(rng, &[o, 4, 12])));
        }
        5 => {
            if rng.below(2) == 0 {
                acc.insert("normalized".into(), Value::Bool(rng.below(2) == 0));
            } else {
                acc.insert("bufferView".into(), Value::from(int_near(rng, &[views])));
            }
        }
        _ => {
            let mut near = near;
            near.push(views);
            let key =
                pick(rng, words).map_or("sparse".to_string(), |w| w.trim_matches('"').to_string());
            acc.insert(key, random_value(rng, &near, words));
        }
    }
    if rng.below(4) != 0 {
        fit_accessor(doc, a);
    }
}

/// Overwrites one component of one element of an accessor with an edge value of its type.
fn mutate_data(rng: &mut Rng, doc: &mut Doc) {
    let n = doc
        .json
        .get("accessors")
        .and_then(Value::as_array)
        .map_or(0, Vec::len);
    if n == 0 {
        return;
    }
    let a = rng.below(n);
    let Some((buffer, start, stride, elem, count, size, ct)) = accessor_span(doc, a) else {
        return;
    };
    if count == 0 {
        return;
    }
    let e = rng.below(count);
    let c = rng.below(elem / size);
    let Some(at) = e
        .checked_mul(stride)
        .and_then(|x| x.checked_add(start))
        .and_then(|x| x.checked_add(c * size))
    else {
        return;
    };
    let Some(Some(data)) = doc.data.get_mut(buffer) else {
        return;
    };
    let Some(slot) = data.get_mut(at..at.saturating_add(size)) else {
        return;
    };
    match ct {
        5126 => slot.copy_from_slice(&(float(rng) as f32).to_le_bytes()),
        _ => {
            let v = int_near(rng, &[count as i64]) as u64;
            slot.copy_from_slice(&v.to_le_bytes()[..size]);
        }
    }
}

/// Mutates an embedded texture: a PNG image's `data:` URI decoded, edited by the PNG
/// mutator ([`super::png`]: its header, its chunks or a fresh file of an edge shape) and
/// encoded again.
fn mutate_image(rng: &mut Rng, doc: &mut Doc) {
    let Some(images) = doc.json.get_mut("images").and_then(Value::as_array_mut) else {
        return;
    };
    let n = images.len();
    if n == 0 {
        return;
    }
    let Some(uri) = images[rng.below(n)].get_mut("uri").filter(|u| {
        u.as_str()
            .is_some_and(|u| u.starts_with("data:image/png;base64,"))
    }) else {
        return;
    };
    let png = uri
        .as_str()
        .and_then(|u| u.split_once(";base64,"))
        .and_then(|(_, tail)| base64::decode(tail).ok())
        .unwrap_or_default();
    let tokens = crate::dict::tokens("png-faces");
    if let Some(m) = super::png::mutate(rng, &png, &tokens) {
        *uri = Value::from(format!("data:image/png;base64,{}", base64::encode(m)));
    }
}

/// A mutant of the glTF `base` (module docs), or `None` when it does not parse.
pub fn mutate(rng: &mut Rng, base: &[u8], other: &[u8], tokens: &[Vec<u8>]) -> Option<Vec<u8>> {
    let mut doc = parse(base)?;
    let words = words(tokens);
    let donor = parse(other).map(|d| d.json);
    for _ in 0..1 + rng.below(4) {
        let near = lengths(&doc.json);
        let all = pointers(&doc.json);
        match rng.below(13) {
            0..=2 => {
                if let Some(v) = pick(rng, &all)
                    .cloned()
                    .and_then(|p| doc.json.pointer_mut(&p))
                {
                    replace_leaf(rng, v, &near, &words);
                }
            }
            3 => {
                // Remove a key or an element.
                if let Some(p) = pick(rng, &all).filter(|p| !p.is_empty()).cloned() {
                    let (parent, last) = p.rsplit_once('/').unwrap_or(("", &p));
                    let key = last.replace("~1", "/").replace("~0", "~");
                    match doc.json.pointer_mut(parent) {
                        Some(Value::Object(m)) => {
                            m.remove(&key);
                        }
                        Some(Value::Array(a)) => {
                            if let Ok(i) = key.parse::<usize>() {
                                if i < a.len() {
                                    a.remove(i);
                                }
                            }
                        }
                        _ => {}
                    }
                }
            }
            4 => {
                // Add a dictionary key with some value to an object.
                let objects: Vec<&String> = all
                    .iter()
                    .filter(|p| doc.json.pointer(p).is_some_and(Value::is_object))
                    .collect();
                if let Some(p) = pick(rng, &objects).map(|p| (*p).clone()) {
                    let key = pick(rng, &words)
                        .map_or(String::new(), |w| w.trim_matches('"').to_string());
                    let value = random_value(rng, &near, &words);
                    if let Some(Value::Object(m)) = doc.json.pointer_mut(&p) {
                        m.insert(key, value);
                    }
                }
            }
            5 | 6 => {
                // Copy a subtree over another, from this document or another entry; or
                // append an element of another entry's top-level array (a graft).
                let source = match &donor {
                    Some(d) if rng.below(2) == 0 => d,
                    _ => &doc.json,
                };
                let from = pointers(source);
                let Some(value) = pick(rng, &from).and_then(|p| source.pointer(p)).cloned() else {
                    continue;
                };
                if rng.below(2) == 0 {
                    if let Some(p) = pick(rng, &all).cloned() {
                        if let Some(v) = doc.json.pointer_mut(&p) {
                            *v = value;
                        }
                    }
                } else if let (Some(d), Some(root)) = (&donor, doc.json.as_object_mut()) {
                    let keys: Vec<&String> = d
                        .as_object()
                        .map(|m| {
                            m.iter()
                                .filter(|(_, v)| v.is_array())
                                .map(|(k, _)| k)
                                .collect()
                        })
                        .unwrap_or_default();
                    if let Some(k) = pick(rng, &keys) {
                        let items = d[k.as_str()].as_array().cloned().unwrap_or_default();
                        if let Some(item) = pick(rng, &items).cloned() {
                            let arr = root
                                .entry(k.to_string())
                                .or_insert_with(|| Value::Array(Vec::new()));
                            if let Some(a) = arr.as_array_mut() {
                                a.push(item);
                            }
                        }
                    }
                }
            }
            7 => {
                // Duplicate an array element.
                let arrays: Vec<&String> = all
                    .iter()
                    .filter(|p| {
                        doc.json
                            .pointer(p)
                            .and_then(Value::as_array)
                            .is_some_and(|a| !a.is_empty())
                    })
                    .collect();
                if let Some(p) = pick(rng, &arrays).map(|p| (*p).clone()) {
                    if let Some(Value::Array(a)) = doc.json.pointer_mut(&p) {
                        let i = rng.below(a.len());
                        let item = a[i].clone();
                        a.push(item);
                    }
                }
            }
            8 | 9 => mutate_accessor(rng, &mut doc, &words),
            10 | 11 => mutate_data(rng, &mut doc),
            _ => mutate_image(rng, &mut doc),
        }
    }
    Some(write(&doc))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeds_round_trip_and_mutants_mostly_parse() {
        for seed in [crate::seeds::skinned_gltf(), crate::seeds::textured_gltf()] {
            let doc = parse(seed.as_bytes()).unwrap();
            let again = parse(&write(&doc)).unwrap();
            assert_eq!(doc.json["accessors"], again.json["accessors"]);
            assert_eq!(doc.data, again.data);
            let mut rng = Rng::new(3);
            let tokens = crate::dict::tokens("gltf");
            let parsed = (0..500)
                .filter(|_| {
                    let m = mutate(&mut rng, seed.as_bytes(), b"", &tokens).unwrap();
                    gltf::Gltf::from_slice_without_validation(&m).is_ok()
                })
                .count();
            assert!(parsed > 250, "{parsed} of 500 parse");
        }
    }
}
