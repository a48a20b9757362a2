//! The core crate's layers: no module imports from a module above it (docs/architecture.md).
//!
//! Every `crate::<module>` path in `env/src` (imports and inline paths, tests included) is
//! checked against the layer table below; a path into a higher layer fails the test with the
//! file and the line, so a circle cannot creep back in.

use std::path::{Path, PathBuf};

/// The layers, bottom to top; a module may use its own layer and those below.
const LAYERS: &[(&str, usize)] = &[
    ("error", 0),
    ("consts", 0),
    ("isa", 0),
    ("lanes", 0),
    ("params", 0),
    ("resources", 0),
    ("physics", 1),
    ("paper_models", 2),
    ("scenario", 3),
    ("sim", 4),
    ("task", 5),
    ("envs", 6),
    ("protocol", 7),
    ("policy", 8),
    ("experiments", 9),
    ("evaluate", 9),
    ("fit", 9),
    ("output", 10),
    // The root's re-exports, at the layer of what they name.
    ("Error", 0),
    ("param_table", 0),
    ("param_enum", 0),
    ("isa_dispatch", 0),
    ("Result", 0),
    ("Scenario", 3),
    ("Model", 4),
    ("State", 4),
    ("Action", 4),
    ("StepOutput", 4),
    ("step", 4),
    ("env_rng", 4),
];

fn rank(module: &str) -> Option<usize> {
    LAYERS.iter().find(|(m, _)| *m == module).map(|(_, r)| *r)
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let p = entry.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

#[test]
fn no_core_module_imports_from_a_layer_above_it() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("env/src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let mut violations = Vec::new();
    let mut checked = 0;
    for file in files {
        let rel = file.strip_prefix(&src).unwrap();
        let top = rel.components().next().unwrap().as_os_str().to_string_lossy().trim_end_matches(".rs").to_string();
        if top == "lib" {
            continue;
        }
        let own = rank(&top).unwrap_or_else(|| panic!("{}: module `{top}` is not in the layer table", rel.display()));
        let text = std::fs::read_to_string(&file).unwrap();
        for (no, line) in text.lines().enumerate() {
            let code = line.split("//").next().unwrap_or("");
            for (k, _) in code.match_indices("crate::") {
                let rest = &code[k + "crate::".len()..];
                let name: String = rest.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect();
                let Some(r) = rank(&name) else { panic!("{}:{}: `crate::{name}` is not in the layer table", rel.display(), no + 1) };
                checked += 1;
                if r > own {
                    violations.push(format!("{}:{}: layer `{top}` ({own}) uses `{name}` ({r})", rel.display(), no + 1));
                }
            }
        }
    }
    assert!(checked > 100, "the scan found only {checked} paths: is it reading the sources?");
    assert!(violations.is_empty(), "imports from a layer above:\n{}", violations.join("\n"));
}
