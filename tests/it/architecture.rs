//! The library's layering (docs/architecture.md): every `crate::` path in a module's code
//! points to a module of a lower layer, so the module graph has no cycle. Doc comments and
//! unit-test modules may point anywhere. A new top-level module must be given its layer here,
//! and the same row added to docs/architecture.md.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The layer of each top-level module of `src/` (the binary's `cli` is above them all).
const LAYERS: &[(&str, u8)] = &[
    ("geometry", 0),
    ("stats", 0),
    ("cancel", 0),
    ("fsutil", 0),
    ("ln1p", 0),
    ("world", 1),
    ("trajectory", 1),
    ("radio", 2),
    ("beamforming", 3),
    ("radiomap", 3),
    ("rate_model", 3),
    ("fit", 4),
    ("plan", 5),
    ("qos", 6),
    ("sim", 6),
    ("record", 7),
    ("pipeline", 8),
    ("experiments", 9),
    ("internals", 10),
];

/// Largest source file, in lines, before it should be split by concern.
const MAX_FILE_LINES: usize = 650;

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).expect("read src/") {
        let path = entry.expect("dir entry").path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// The code of a file without comments and without its unit-test module.
fn code_of(text: &str) -> String {
    let text = match text.find("#[cfg(test)]") {
        Some(i) => &text[..i],
        None => text,
    };
    text.lines()
        .map(|l| match l.find("//") {
            Some(i) => &l[..i],
            None => l,
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// The top-level modules a piece of code names through `crate::`, including those inside a
/// `use crate::{a::x, b}` group.
fn named_modules(code: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = code;
    while let Some(i) = rest.find("crate::") {
        rest = &rest[i + "crate::".len()..];
        if let Some(group) = rest.strip_prefix('{') {
            let end = matching_brace(group);
            for item in split_top_level(&group[..end]) {
                out.push(first_ident(item.trim()));
            }
            rest = &group[end..];
        } else {
            out.push(first_ident(rest));
        }
    }
    out.retain(|m| !m.is_empty());
    out
}

fn matching_brace(s: &str) -> usize {
    let mut depth = 0usize;
    for (i, c) in s.char_indices() {
        match c {
            '{' => depth += 1,
            '}' if depth == 0 => return i,
            '}' => depth -= 1,
            _ => {}
        }
    }
    s.len()
}

fn split_top_level(s: &str) -> Vec<&str> {
    let (mut out, mut depth, mut start) = (Vec::new(), 0usize, 0usize);
    for (i, c) in s.char_indices() {
        match c {
            '{' => depth += 1,
            '}' => depth = depth.saturating_sub(1),
            ',' if depth == 0 => {
                out.push(&s[start..i]);
                start = i + 1;
            }
            _ => {}
        }
    }
    out.push(&s[start..]);
    out
}

fn first_ident(s: &str) -> String {
    s.chars()
        .take_while(|c| c.is_alphanumeric() || *c == '_')
        .collect()
}

fn top_module(src: &Path, file: &Path) -> String {
    let rel = file.strip_prefix(src).expect("under src/");
    let first = rel.components().next().expect("a component");
    first
        .as_os_str()
        .to_string_lossy()
        .trim_end_matches(".rs")
        .to_string()
}

#[test]
fn every_import_runs_down_a_layer() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let layer: BTreeMap<&str, u8> = LAYERS.iter().copied().collect();
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let mut problems = Vec::new();
    for file in &files {
        let module = top_module(&src, file);
        if matches!(module.as_str(), "lib" | "main" | "cli") {
            continue;
        }
        let Some(&own) = layer.get(module.as_str()) else {
            problems.push(format!(
                "src/{module}: a top-level module without a layer (add it to LAYERS)"
            ));
            continue;
        };
        let text = std::fs::read_to_string(file).expect("read a source file");
        for used in named_modules(&code_of(&text)) {
            if used == module || !layer.contains_key(used.as_str()) {
                continue;
            }
            if layer[used.as_str()] >= own {
                problems.push(format!(
                    "{}: `{module}` (layer {own}) uses `crate::{used}` (layer {})",
                    file.display(),
                    layer[used.as_str()]
                ));
            }
        }
    }
    assert!(
        problems.is_empty(),
        "imports that climb:\n{}",
        problems.join("\n")
    );
}

#[test]
fn no_source_file_holds_several_jobs() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let long: Vec<String> = files
        .iter()
        .filter_map(|f| {
            let n = std::fs::read_to_string(f).expect("read").lines().count();
            (n > MAX_FILE_LINES).then(|| format!("{} ({n} lines)", f.display()))
        })
        .collect();
    assert!(
        long.is_empty(),
        "files over {MAX_FILE_LINES} lines (split them by concern):\n{}",
        long.join("\n")
    );
}

#[test]
fn the_import_scanner_sees_groups_and_paths() {
    let code = "use crate::{plan::{Plan, accel}, radio::X, stats};\nlet a = crate::world::W;";
    assert_eq!(
        named_modules(code),
        vec!["plan", "radio", "stats", "world"],
        "every top-level module named, in order"
    );
    assert_eq!(code_of("let a = 1; // crate::plan\n"), "let a = 1; ");
}
