//! `neolung reference`: the command-line reference as Markdown, generated from the clap
//! definitions themselves (so `docs/cli-reference.md` cannot drift from the code: a test
//! regenerates it and fails when the committed page differs).

use clap::{Arg, ArgAction, Command};
use std::fmt::Write as _;

/// The whole reference: every visible subcommand, its usage and its options.
pub(crate) fn markdown(cli: &Command) -> String {
    let mut s = String::from(
        "# Command-line reference\n\n\
         Generated from the command line's own definitions by `neolung reference` (regenerate \
         with `cargo run --release -- reference > docs/cli-reference.md`; a test fails when \
         this page is stale). Every command also answers `--help`.\n\n",
    );
    let commands: Vec<&Command> = cli.get_subcommands().filter(|c| !c.is_hide_set()).collect();
    for c in &commands {
        let _ = writeln!(
            s,
            "- [`{}`](#neolung-{}): {}",
            c.get_name(),
            c.get_name(),
            about(c)
        );
    }
    for c in commands {
        command(&mut s, c);
    }
    s
}

fn about(c: &Command) -> String {
    c.get_about().map(|a| a.to_string()).unwrap_or_default()
}

fn command(s: &mut String, c: &Command) {
    let name = c.get_name();
    let _ = writeln!(s, "\n## neolung {name}\n\n{}\n", about(c));
    let _ = writeln!(s, "```text\nneolung {name} [OPTIONS]\n```\n");
    let args: Vec<&Arg> = (c.get_arguments())
        .filter(|a| !a.is_hide_set() && a.get_long().is_some())
        .filter(|a| !matches!(a.get_id().as_str(), "help" | "version"))
        .collect();
    if args.is_empty() {
        return;
    }
    let _ = writeln!(s, "| option | default | meaning |\n| --- | --- | --- |");
    for a in args {
        let _ = writeln!(s, "| {} | {} | {} |", flag(a), default(a), help(a));
    }
}

fn flag(a: &Arg) -> String {
    let long = a.get_long().unwrap_or_default();
    let takes_value = !matches!(
        a.get_action(),
        ArgAction::SetTrue | ArgAction::SetFalse | ArgAction::Count | ArgAction::Help
    );
    let value = match (takes_value, a.get_value_names()) {
        (false, _) => String::new(),
        (true, Some(names)) => {
            let n: Vec<String> = names.iter().map(ToString::to_string).collect();
            format!(" {}", n.join(" "))
        }
        (true, None) => format!(" {}", a.get_id().as_str().to_ascii_uppercase()),
    };
    let repeat = if matches!(a.get_action(), ArgAction::Append) {
        " (repeatable)"
    } else {
        ""
    };
    format!("`--{long}{value}`{repeat}")
}

fn default(a: &Arg) -> String {
    let d: Vec<String> = (a.get_default_values().iter())
        .map(|v| v.to_string_lossy().into_owned())
        .collect();
    if d.is_empty() || matches!(a.get_action(), ArgAction::SetTrue) {
        String::new()
    } else {
        format!("`{}`", d.join(","))
    }
}

fn help(a: &Arg) -> String {
    let text = (a.get_long_help().or(a.get_help()))
        .map(|h| h.to_string())
        .unwrap_or_default();
    text.split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
        .replace('|', "\\|")
}
