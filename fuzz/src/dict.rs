//! The dictionary of each format (`fuzz/dict/FORMAT.dict`, AFL's format: one `"token"` per
//! line, optionally `name="token"`, with `\\`, `\"` and `\xNN` escapes; `#` starts a
//! comment). The byte mutator inserts the tokens; the structure-aware mutators take keys,
//! enumeration values and statement names from them.

/// The dictionary file of `target` (compiled in, so that a run needs no files beside the
/// binary).
pub fn source(target: &str) -> &'static str {
    match target {
        "gltf" => include_str!("../dict/gltf.dict"),
        "exr" => include_str!("../dict/exr.dict"),
        "hdr" => include_str!("../dict/hdr.dict"),
        "obj" => include_str!("../dict/obj.dict"),
        "ply" => include_str!("../dict/ply.dict"),
        "scene" => include_str!("../dict/scene.dict"),
        "png-faces" => include_str!("../dict/png.dict"),
        _ => "",
    }
}

/// The tokens of a dictionary text; a malformed line is an error naming it.
pub fn parse(text: &str) -> Result<Vec<Vec<u8>>, String> {
    let mut out = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let quoted = match line.find('"') {
            Some(q) if line.len() >= q + 2 && line.ends_with('"') => &line[q + 1..line.len() - 1],
            _ => return Err(format!("line {}: expected \"token\": {line}", n + 1)),
        };
        let mut token = Vec::new();
        let mut bytes = quoted.bytes();
        while let Some(b) = bytes.next() {
            if b != b'\\' {
                token.push(b);
                continue;
            }
            match bytes.next() {
                Some(b'x') => {
                    let hex: Vec<u8> = bytes.by_ref().take(2).collect();
                    let v = std::str::from_utf8(&hex)
                        .ok()
                        .and_then(|h| u8::from_str_radix(h, 16).ok())
                        .ok_or_else(|| format!("line {}: bad \\x escape", n + 1))?;
                    token.push(v);
                }
                Some(c @ (b'\\' | b'"')) => token.push(c),
                _ => return Err(format!("line {}: bad escape", n + 1)),
            }
        }
        if !token.is_empty() {
            out.push(token);
        }
    }
    Ok(out)
}

/// The parsed dictionary of `target` (empty for targets without one).
pub fn tokens(target: &str) -> Vec<Vec<u8>> {
    // The files are part of the source and checked by a test: a parse error cannot reach a
    // run.
    parse(source(target)).unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_dictionary_parses_and_has_tokens() {
        for t in crate::targets::TARGETS {
            let tokens = parse(source(t)).unwrap_or_else(|e| panic!("{t}.dict: {e}"));
            assert!(tokens.len() >= 10, "{t}: {} tokens", tokens.len());
        }
        assert_eq!(
            parse("a=\"x\\x00\\\\\\\"y\"\n# c\n\"z\"").unwrap(),
            vec![b"x\0\\\"y".to_vec(), b"z".to_vec()]
        );
        assert!(parse("nope").is_err());
    }
}
