//! The user documentation: the README stays a front door, docs/ holds no process narrative,
//! every relative link resolves, and every command output shown is what the binary prints.

use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// README.md and every page of docs/.
fn user_docs() -> Vec<PathBuf> {
    let mut docs = vec![root().join("README.md")];
    let mut pages: Vec<PathBuf> = std::fs::read_dir(root().join("docs"))
        .expect("docs/")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "md"))
        .collect();
    pages.sort();
    docs.extend(pages);
    docs
}

/// The README is read in five minutes: at most 300 lines, and it names the two commands.
#[test]
fn readme_is_a_short_front_door_with_the_two_commands() {
    let readme = std::fs::read_to_string(root().join("README.md")).expect("README.md");
    let lines = readme.lines().count();
    assert!(lines <= 300, "README.md has {lines} lines; details belong in docs/");
    for command in ["scripts/run", "scripts/test"] {
        assert!(readme.contains(&format!("{command} ")), "README.md does not show `{command}`");
    }
}

/// What a user reads describes the tool, not how it was made.
#[test]
fn user_docs_hold_no_process_narrative() {
    let phrases = ["the issue", "design notes", "other engineers", "before the seven"];
    let mut found = Vec::new();
    for doc in user_docs() {
        let text = std::fs::read_to_string(&doc).expect("read doc");
        for (n, line) in text.lines().enumerate() {
            let lower = line.to_lowercase();
            for p in phrases {
                if lower.contains(p) {
                    found.push(format!("{}:{}: {p}", doc.display(), n + 1));
                }
            }
        }
    }
    assert!(found.is_empty(), "process narrative in user docs:\n{}", found.join("\n"));
}

/// Every relative Markdown link in the README and docs/ points at a file that exists.
#[test]
fn every_relative_link_in_the_docs_resolves() {
    let mut broken = Vec::new();
    for doc in user_docs() {
        let text = std::fs::read_to_string(&doc).expect("read doc");
        let dir = doc.parent().expect("parent");
        let mut rest = text.as_str();
        while let Some(i) = rest.find("](") {
            rest = &rest[i + 2..];
            let Some(end) = rest.find(')') else { break };
            let target = rest[..end].split('#').next().unwrap_or("");
            if !target.is_empty() && !target.contains("://") && !target.starts_with("mailto:") {
                let path: &Path = Path::new(target);
                if !dir.join(path).exists() {
                    broken.push(format!("{}: {target}", doc.display()));
                }
            }
        }
    }
    assert!(broken.is_empty(), "links to missing files:\n{}", broken.join("\n"));
}

/// Every command output the README and docs/ show (the `<!-- generated: … -->` blocks) is
/// what the binary prints now, wall-time fields excepted: `scripts/results --check --fast`
/// reruns each command and compares. The blocks marked `slow` (the default suite, about a
/// minute of CPU each) are compared too when `AREKF_BENCH_SLOW_DOCS=1`; `scripts/results
/// --check` compares everything.
#[test]
fn the_outputs_the_docs_show_are_what_the_binary_prints() {
    let mut cmd = std::process::Command::new("python3");
    cmd.arg(root().join("scripts/results"))
        .arg("--check")
        .arg("--bin")
        .arg(env!("CARGO_BIN_EXE_arekf-bench"));
    if std::env::var_os("AREKF_BENCH_SLOW_DOCS").is_none() {
        cmd.arg("--fast");
    }
    let out = cmd.output().expect("run scripts/results");
    assert!(
        out.status.success(),
        "{}{}(scripts/results rewrites them)",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// docs/estimators.md's table is the registry: one row per built-in estimator, in the
/// registry's order, with its name and its one-line summary; docs/plugin-protocol.md's list of
/// the names a plug-in may not take is the registry's names, in order. A new registry row (or
/// a changed summary) fails here until the docs say it.
#[test]
fn estimator_docs_list_exactly_the_registry() {
    let registry = arekf_bench::estimator::Registry::new();
    let want: Vec<(String, String)> =
        registry.entries().iter().map(|e| (e.name().to_string(), e.summary().to_string())).collect();
    let text = std::fs::read_to_string(root().join("docs/estimators.md")).expect("docs/estimators.md");
    let rows: Vec<(String, String)> = text
        .lines()
        .skip_while(|l| !l.starts_with("| name | what |"))
        .skip(2)
        .take_while(|l| l.starts_with('|'))
        .map(|l| {
            let cells: Vec<&str> = l.trim_matches('|').split(" | ").map(str::trim).collect();
            (cells[0].trim_matches('`').to_string(), cells.get(1).copied().unwrap_or_default().to_string())
        })
        .collect();
    assert_eq!(rows, want, "docs/estimators.md's table (name | what) is not the registry's rows");

    let text =
        std::fs::read_to_string(root().join("docs/plugin-protocol.md")).expect("docs/plugin-protocol.md");
    let flat = text.split_whitespace().collect::<Vec<_>>().join(" ");
    let start = flat.find("built-in estimator's (").expect("plugin-protocol.md names the built-ins") + 22;
    let list = &flat[start..start + flat[start..].find(';').expect("the list ends with ;")];
    let names: Vec<&str> = list.split(", ").map(|n| n.trim_matches('`')).collect();
    assert_eq!(names, registry.names().collect::<Vec<_>>(), "docs/plugin-protocol.md's list of built-ins");
}
