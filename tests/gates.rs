//! The gated tests (docs/architecture.md, "Tests"): `scripts/test` runs the ignored tests with
//! the gates it lists turned on, so every ignored test must be gated, or it would join that
//! run silently.

use crate::support::Gate;
use std::path::Path;

/// The `.rs` files under `dir`, recursively.
fn rust_files(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display())) {
        let path = entry.unwrap().path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// Every `#[ignore]` in tests/ and src/ says what the test needs and names its gate's
/// variable, and the test's first statement checks the gate; every variable `scripts/test`
/// sets is a gate's.
#[test]
fn every_ignored_test_names_its_gate_and_checks_it() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = Vec::new();
    rust_files(&root.join("tests"), &mut files);
    rust_files(&root.join("src"), &mut files);
    let mut gated = 0;
    for file in &files {
        let text = std::fs::read_to_string(file).unwrap();
        let lines: Vec<&str> = text.lines().map(str::trim).collect();
        for (i, line) in lines.iter().enumerate().filter(|(_, l)| l.starts_with("#[ignore")) {
            let at = format!("{}:{}", file.display(), i + 1);
            assert!(
                line.starts_with("#[ignore = \"needs "),
                "{at}: an ignored test says what it needs: {line}"
            );
            let gate = Gate::ALL.into_iter().find(|g| line.contains(g.var()));
            let gate = gate.unwrap_or_else(|| panic!("{at}: the reason names the gate's variable: {line}"));
            let body = lines[i..].iter().position(|l| l.starts_with("fn ") && l.ends_with('{'));
            let first = body.map(|b| lines[i + b + 1]).unwrap_or_default();
            assert!(
                first.contains("gate(") && first.contains(&format!("Gate::{gate:?}")),
                "{at}: the test's first statement is gate(Gate::{gate:?}), found `{first}`"
            );
            gated += 1;
        }
    }
    assert!(gated >= 4, "the gated tests were found ({gated})");
    let script = std::fs::read_to_string(root.join("scripts/test")).unwrap();
    for word in script.split_whitespace().filter(|w| w.starts_with("AREKF_TEST_")) {
        let var = word.split('=').next().unwrap();
        assert!(Gate::ALL.iter().any(|g| g.var() == var), "scripts/test sets {var}, which is no gate");
    }
}
