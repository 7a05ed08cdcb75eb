//! The user guide (`docs/`) and the README hold true: every command of the guide's `sh` blocks
//! runs as written, the command-line reference is the one the code generates, and every
//! relative link resolves.

use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn guide_pages() -> Vec<PathBuf> {
    let mut pages: Vec<PathBuf> = std::fs::read_dir(root().join("docs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "md"))
        .collect();
    pages.sort();
    pages
}

/// The command lines of a page's ```sh blocks that start with `prefix`.
fn commands<'a>(text: &'a str, prefix: &str) -> Vec<&'a str> {
    let mut out = Vec::new();
    for block in text.split("```sh\n").skip(1) {
        let body = block.split("```").next().unwrap_or("");
        out.extend(body.lines().filter_map(|l| l.trim().strip_prefix(prefix)));
    }
    out
}

/// A fresh directory holding what a clone's commands read (`examples/`), outside the repository.
fn workspace() -> tempfile::TempDir {
    fn copy(from: &Path, to: &Path) {
        std::fs::create_dir_all(to).unwrap();
        for entry in std::fs::read_dir(from).unwrap() {
            let path = entry.unwrap().path();
            let target = to.join(path.file_name().unwrap());
            if path.is_dir() {
                copy(&path, &target);
            } else {
                std::fs::copy(&path, &target).unwrap();
            }
        }
    }
    let dir = tempfile::tempdir().unwrap();
    for folder in ["data", "problem", "design", "config", "gsa"] {
        copy(
            &root().join("examples").join(folder),
            &dir.path().join("examples").join(folder),
        );
    }
    dir
}

fn run(program: &Path, args: &str, dir: &Path) {
    let out = Command::new(program)
        .args(args.split_whitespace())
        .current_dir(dir)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "`{} {args}` failed: {stderr}",
        program.display()
    );
    assert!(
        !out.stdout.is_empty(),
        "`{} {args}` printed nothing",
        program.display()
    );
}

#[test]
fn every_command_of_the_guide_runs() {
    // The examples are built beside the test binary (target/<profile>/examples).
    let exe = std::env::current_exe().unwrap();
    let examples = exe
        .parent()
        .and_then(Path::parent)
        .unwrap()
        .join("examples");
    let mut ran = 0;
    for page in guide_pages() {
        if page
            .file_name()
            .is_some_and(|n| n.to_string_lossy().starts_with("performance"))
        {
            continue;
        }
        let text = std::fs::read_to_string(&page).unwrap();
        let dir = workspace();
        for args in commands(&text, "cargo run --release -- ") {
            // `reproduce --quick` is the report test's (tests/integration/cli.rs), minutes long.
            if args.starts_with("reproduce") {
                continue;
            }
            run(Path::new(env!("CARGO_BIN_EXE_neolung")), args, dir.path());
            ran += 1;
        }
        for line in commands(&text, "cargo run --release --example ") {
            let (name, args) = line.split_once(" -- ").unwrap_or((line.trim(), ""));
            run(&examples.join(name.trim()), args, dir.path());
            ran += 1;
        }
    }
    assert!(ran >= 25, "only {ran} commands found in docs/");
}

#[test]
fn every_page_has_a_command_and_its_pitfalls() {
    for page in guide_pages() {
        let name = page.file_name().unwrap().to_string_lossy().to_string();
        if [
            "README.md",
            "cli-reference.md",
            "performance.md",
            "performance-log.md",
        ]
        .contains(&name.as_str())
        {
            continue;
        }
        let text = std::fs::read_to_string(&page).unwrap();
        assert!(text.contains("```sh\n"), "{name} has no command to run");
        if !["python.md", "library.md"].contains(&name.as_str()) {
            assert!(text.contains("## Pitfalls"), "{name} has no pitfalls");
            assert!(
                text.contains("**Output.**"),
                "{name} does not say what it prints"
            );
        }
    }
}

#[test]
fn the_cli_reference_is_the_one_the_code_generates() {
    let out = Command::new(env!("CARGO_BIN_EXE_neolung"))
        .arg("reference")
        .output()
        .unwrap();
    assert!(out.status.success());
    let generated = String::from_utf8(out.stdout).unwrap();
    let committed = std::fs::read_to_string(root().join("docs/cli-reference.md")).unwrap();
    assert!(
        generated == committed,
        "docs/cli-reference.md is stale: regenerate it with \
         `cargo run --release -- reference > docs/cli-reference.md`"
    );
    for command in ["simulate", "fit", "design", "gsa", "merge", "scenarios"] {
        assert!(
            generated.contains(&format!("## neolung {command}\n")),
            "{command}"
        );
    }
    assert!(generated.contains("`--scenario SCENARIO`"), "{generated}");
}

/// The relative link targets of a Markdown text (`[text](target)`), without anchors.
fn links(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    for part in text.split("](").skip(1) {
        let target = part.split(')').next().unwrap_or("");
        let target = target.split('#').next().unwrap_or("").trim();
        if !target.is_empty() && !target.contains("://") && !target.starts_with("mailto:") {
            out.push(target.to_string());
        }
    }
    out
}

#[test]
fn every_relative_link_resolves() {
    let mut files = vec![root().join("README.md"), root().join("CHANGELOG.md")];
    files.extend(guide_pages());
    for file in files {
        let text = std::fs::read_to_string(&file).unwrap();
        let base = file.parent().unwrap();
        for target in links(&text) {
            assert!(
                base.join(&target).exists(),
                "{}: the link {target} leads nowhere",
                file.display()
            );
        }
    }
}

#[test]
fn user_documents_speak_of_the_project_not_its_issues() {
    let mut files = vec![root().join("README.md"), root().join("CHANGELOG.md")];
    files.extend(guide_pages());
    for file in files {
        if file.ends_with("performance-log.md") {
            continue; // the dated log, kept as it was written
        }
        let text = std::fs::read_to_string(&file).unwrap().to_lowercase();
        for word in ["issue #", "session"] {
            assert!(
                !text.contains(word),
                "{} speaks of '{word}'",
                file.display()
            );
        }
    }
}
