//! `robobo-lab check FILE.ron` and `robobo-lab dot FILE.ron`: a reward machine file, validated or drawn.

use std::path::Path;

use reward_fsm::Machine;

/// What `check` prints: the warnings (one line each, `file:line:column: context: warning: ...`) and the
/// one-line summary. A machine that does not load is an error in the same `file:line:column` form.
#[derive(Debug, Clone, PartialEq)]
pub struct CheckReport {
    /// One line per warning.
    pub warnings: Vec<String>,
    /// The summary line.
    pub summary: String,
}

/// Loads and validates the machine at `path`.
pub fn check(path: &Path) -> Result<CheckReport, reward_fsm::Error> {
    let machine = Machine::from_path(path)?;
    Ok(CheckReport {
        warnings: machine.warnings().iter().map(ToString::to_string).collect(),
        summary: machine.summary(),
    })
}

/// The Graphviz DOT of the machine at `path`.
pub fn dot(path: &Path) -> Result<String, reward_fsm::Error> {
    Ok(Machine::from_path(path)?.to_dot())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn root() -> &'static Path {
        Path::new(env!("CARGO_MANIFEST_DIR"))
    }

    #[test]
    fn check_prints_the_summary_and_dot_draws_the_machine() {
        let path = root().join("crates/reward-fsm/tests/machines/seed002.ron");
        let report = check(&path).unwrap();
        assert_eq!(
            report.summary,
            format!(
                "{}: machine \"seed002_four_phases\" ok: 12 signals, 4 phases (initial \"centre\"), 8 terms, \
                 3 transitions, 2 fallbacks, 2 terminals, shaping on, 0 warnings",
                path.display()
            )
        );
        assert!(report.warnings.is_empty());
        let dot = dot(&path).unwrap();
        assert!(dot.starts_with("digraph \"seed002_four_phases\" {"), "{dot}");
        assert_eq!(dot.matches("style=dashed").count(), 3, "{dot}"); // object_lost from 2 phases, goal_lost
    }

    #[test]
    fn every_shipped_reward_machine_checks_without_warnings() {
        let mut paths: Vec<_> = std::fs::read_dir(root().join("scenarios/rewards"))
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "ron"))
            .collect();
        paths.sort();
        assert!(!paths.is_empty());
        for path in paths {
            let report = check(&path).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(report.warnings, Vec::<String>::new(), "{}", path.display());
        }
    }

    #[test]
    fn errors_name_the_file_line_and_column() {
        let path = root().join("crates/reward-fsm/tests/malformed/unknown_phase_transition.ron");
        let error = check(&path).unwrap_err();
        assert_eq!(
            error.to_string(),
            format!(
                "{}:9:54: phase \"a\", transition \"go\": unknown phase \"bb\" (phases: \"a\", \"b\")",
                path.display()
            )
        );
        let error = check(Path::new("no/such/machine.ron")).unwrap_err();
        assert!(
            error
                .to_string()
                .starts_with("no/such/machine.ron: cannot read the file: "),
            "{error}"
        );
    }
}
