//! The layers of the core crate and of the Python bindings: no module imports from a module
//! above it (docs/architecture.md; the Python package's own import graph is checked by
//! tests/python/test_layers.py).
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

/// The Python bindings' layers (bindings/python/src), bottom to top: errors; the guards and the
/// conversions of info and state; the single env, the baselines and the fit; the vector env; the
/// evaluation over vector envs. `lib.rs` registers them all.
const BINDING_LAYERS: &[(&str, usize)] = &[
    ("errors", 0),
    ("guard", 1),
    ("info", 1),
    ("pickle", 1),
    ("registry", 1),
    ("env", 2),
    ("baselines", 2),
    ("fit", 2),
    ("vector", 3),
    ("evaluate", 4),
];

fn rank_in(table: &[(&str, usize)], module: &str) -> Option<usize> {
    table.iter().find(|(m, _)| *m == module).map(|(_, r)| *r)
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
    check_layers("env/src", LAYERS, 100);
}

#[test]
fn a_group_over_several_lines_is_read_whole() {
    assert_eq!(modules_named("{\n    errors,\n    guard::{run, poll},\n    info,\n};"), ["errors", "guard", "info"]);
    assert_eq!(modules_named("errors::Error"), ["errors"]);
}

#[test]
fn no_binding_module_imports_from_a_layer_above_it() {
    check_layers("bindings/python/src", BINDING_LAYERS, 10);
}

/// The top-level names a path after `crate::` starts with: one (`errors::…`), or each of a
/// group's (`{errors, guard::run}`).
fn modules_named(rest: &str) -> Vec<String> {
    let ident = |s: &str| s.trim_start().chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect::<String>();
    let Some(group) = rest.strip_prefix('{') else { return vec![ident(rest)] };
    let (mut depth, mut names, mut start) = (0, Vec::new(), 0);
    for (i, c) in group.char_indices() {
        match c {
            '{' => depth += 1,
            '}' if depth == 0 => {
                names.push(ident(&group[start..i]));
                break;
            }
            '}' => depth -= 1,
            ',' if depth == 0 => {
                names.push(ident(&group[start..i]));
                start = i + 1;
            }
            _ => {}
        }
    }
    names.into_iter().filter(|n| !n.is_empty()).collect()
}

/// Every `crate::<module>` path under `dir` (below the repository root) against `table`: a path
/// into a higher layer fails with the file and the line; at least `min_paths` paths are seen.
fn check_layers(dir: &str, table: &[(&str, usize)], min_paths: usize) {
    let src = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/..")).join(dir);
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
        let own = rank_in(table, &top).unwrap_or_else(|| panic!("{dir}/{}: module `{top}` is not in the layer table", rel.display()));
        // The file without its comments, whole: a `crate::{…}` group may span lines.
        let code: String =
            std::fs::read_to_string(&file).unwrap().lines().map(|l| l.split("//").next().unwrap_or("")).collect::<Vec<_>>().join("\n");
        for (k, _) in code.match_indices("crate::") {
            let no = code[..k].matches('\n').count() + 1;
            for name in modules_named(&code[k + "crate::".len()..]) {
                let Some(r) = rank_in(table, &name) else {
                    panic!("{dir}/{}:{no}: `crate::{name}` is not in the layer table", rel.display())
                };
                checked += 1;
                if r > own {
                    violations.push(format!("{dir}/{}:{no}: layer `{top}` ({own}) uses `{name}` ({r})", rel.display()));
                }
            }
        }
    }
    assert!(checked > min_paths, "the scan of {dir} found only {checked} paths: is it reading the sources?");
    assert!(violations.is_empty(), "imports from a layer above:\n{}", violations.join("\n"));
}
