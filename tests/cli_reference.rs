//! `docs/cli.md`, the command-line reference, is the `--help` text of every command and subcommand, as
//! clap renders it from the definitions in `src/main.rs` and `src/repro_cli.rs`. This test renders it
//! again and fails when the file is not current; `ROBOBO_LAB_UPDATE_CLI_DOCS=1 cargo test cli_reference`
//! rewrites it (review the diff, then commit).

use std::path::Path;
use std::process::Command;

/// `robobo-lab ARGS... --help`, as text.
fn help(args: &[&str]) -> String {
    let output = Command::new(env!("CARGO_BIN_EXE_robobo-lab"))
        .args(args)
        .arg("--help")
        .output()
        .unwrap();
    assert!(output.status.success(), "robobo-lab {args:?} --help failed");
    String::from_utf8(output.stdout).unwrap()
}

/// The subcommands a help text lists under `Commands:` (without `help`).
fn subcommands(help: &str) -> Vec<String> {
    help.lines()
        .skip_while(|l| !l.starts_with("Commands:"))
        .skip(1)
        .take_while(|l| l.starts_with("  "))
        .filter_map(|l| l.split_whitespace().next())
        .filter(|name| *name != "help")
        .map(str::to_string)
        .collect()
}

/// The whole reference: the top-level help, then each subcommand's (and each of theirs), in order.
fn reference() -> String {
    let mut md = String::from(
        "# Command-line reference\n\n\
         Every command's `--help`, generated from the clap definitions in `src/main.rs` and \
         `src/repro_cli.rs`;\n`cargo test` checks that this file is current \
         (`ROBOBO_LAB_UPDATE_CLI_DOCS=1 cargo test cli_reference` rewrites it).\n",
    );
    let mut pending: Vec<Vec<String>> = vec![Vec::new()];
    while let Some(path) = pending.pop() {
        let args: Vec<&str> = path.iter().map(String::as_str).collect();
        let text = help(&args);
        let title = if path.is_empty() {
            "robobo-lab".to_string()
        } else {
            format!("robobo-lab {}", path.join(" "))
        };
        md.push_str(&format!("\n## `{title}`\n\n```text\n{}```\n", text));
        let children: Vec<Vec<String>> = subcommands(&text)
            .into_iter()
            .map(|name| path.iter().cloned().chain([name]).collect())
            .collect();
        pending.extend(children.into_iter().rev());
    }
    md
}

#[test]
fn cli_reference_is_current() {
    let path = Path::new("docs/cli.md");
    let current = reference();
    if std::env::var_os("ROBOBO_LAB_UPDATE_CLI_DOCS").is_some() {
        std::fs::write(path, &current).unwrap();
        return;
    }
    let written = std::fs::read_to_string(path).unwrap_or_default();
    assert!(
        written == current,
        "docs/cli.md is not the current --help of every command: run \
         `ROBOBO_LAB_UPDATE_CLI_DOCS=1 cargo test cli_reference`, review the diff and commit it"
    );
}
