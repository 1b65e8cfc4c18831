//! `robobo-lab check FILE.ron` and `robobo-lab dot FILE.ron`: a reward machine file, validated or drawn;
//! `robobo-lab import-rm IN.txt`: a machine in the reference's text format as RON; `robobo-lab trace`: a
//! machine stepped through a CSV of recorded signals.

use std::path::Path;

use reward_fsm::{ImportOptions, Machine, RuleKind};
use serde::Serialize;

use robobo_runner::{Error, Result};

use crate::signals_csv::SignalsCsv;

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

/// The RON equivalent of the reference-format machine at `path` (a machine that loads and steps exactly
/// as the imported one).
pub fn import_rm(path: &Path, options: &ImportOptions) -> Result<String, reward_fsm::Error> {
    let machine = Machine::from_reference_path(path, options)?;
    Ok(machine.to_ron()? + "\n")
}

/// How `trace` steps a machine through recorded signals.
#[derive(Debug, Clone, PartialEq)]
pub struct TraceOptions {
    /// A column that starts a new episode on the rows where it is true (non-zero).
    pub reset_on: Option<String>,
    /// The discount used for potential-based shaping.
    pub gamma: f64,
}

/// One line of a trace (the per-term rewards are the `term:NAME` columns, flattened after `reward`).
#[derive(Debug, Serialize)]
struct TraceRow<'a> {
    row: usize,
    episode: usize,
    step: u64,
    phase_before: &'a str,
    phase_after: &'a str,
    reward: f64,
    terms: &'a [f64],
    bonus: f64,
    terminal_reward: f64,
    shaping: f64,
    fired: &'a str,
    fired_kind: &'static str,
    terminated: bool,
    truncated: bool,
}

/// Steps the machine at `machine_path` (RON, or the reference's `.txt`) through the rows of
/// `signals_path` (a CSV whose header names the signals, one row per step) and returns the trace as CSV:
/// per step the row, the episode and its step, the phase before and after, the reward, each term's
/// reward (`term:NAME`), the bonus, terminal reward and shaping, the rule or terminal that fired and
/// its kind (`transition`, `fallback`, `terminal`), and whether the step terminated or truncated.
/// An episode starts at the first row, after a row that ended one, and on each row where the
/// `reset_on` column is true.
pub fn trace(machine_path: &Path, signals_path: &Path, options: &TraceOptions) -> Result<Vec<u8>> {
    let machine = Machine::from_path(machine_path).map_err(|cause| Error::Machine {
        context: "trace".into(),
        cause,
    })?;
    let mut signals = SignalsCsv::open(signals_path)?;
    let headers = signals.headers().to_vec();
    let reset_column = match &options.reset_on {
        Some(name) => Some(signals.column("--reset-on", name)?),
        None => None,
    };
    let mut bound = machine
        .bind(&headers, options.gamma)
        .map_err(|cause| Error::Machine {
            context: format!("binding to the columns of {}", signals_path.display()),
            cause,
        })?;
    let phases: Vec<&str> = machine.phase_names().collect();
    let rules: Vec<&str> = machine.rule_names().collect();

    let mut writer = csv::WriterBuilder::new()
        .has_headers(false)
        .from_writer(Vec::new());
    let mut header: Vec<String> = ["row", "episode", "step", "phase_before", "phase_after", "reward"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    header.extend(machine.term_names().iter().map(|n| format!("term:{n}")));
    header.extend(
        [
            "bonus",
            "terminal_reward",
            "shaping",
            "fired",
            "fired_kind",
            "terminated",
            "truncated",
        ]
        .iter()
        .map(|s| s.to_string()),
    );
    let csv_error = |e: csv::Error| Error::Invalid(format!("writing the trace: {e}"));
    writer.write_record(&header).map_err(csv_error)?;

    let mut values = vec![0.0; headers.len()];
    let mut episode = 0;
    let mut row = 0;
    while signals.next_row()? {
        row += 1;
        signals.values(&mut values)?;
        let reset_here = reset_column.is_some_and(|c| values[c] != 0.0);
        if row == 1 || bound.has_ended() || (reset_here && bound.episode_step() > 0) {
            bound.reset();
            episode += 1;
        }
        let step = bound.episode_step() + 1;
        let outcome = bound.step(&values).map_err(|e| signals.error(0, e.to_string()))?;
        let (fired, fired_kind) = match (outcome.termination, outcome.transition) {
            (Some(t), _) => (t.reason, "terminal"),
            (None, Some(t)) => (
                rules[t.rule],
                match t.kind {
                    RuleKind::Transition => "transition",
                    RuleKind::Fallback => "fallback",
                },
            ),
            (None, None) => ("", ""),
        };
        writer
            .serialize(TraceRow {
                row,
                episode,
                step,
                phase_before: phases[outcome.phase],
                phase_after: phases[outcome.next_phase],
                reward: outcome.reward,
                terms: outcome.terms,
                bonus: outcome.bonus,
                terminal_reward: outcome.terminal_reward,
                shaping: outcome.shaping,
                fired,
                fired_kind,
                terminated: outcome.terminated(),
                truncated: outcome.truncated(),
            })
            .map_err(csv_error)?;
    }
    writer
        .into_inner()
        .map_err(|e| Error::Invalid(format!("writing the trace: {}", e.error())))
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

    fn write(dir: &Path, name: &str, text: &str) -> std::path::PathBuf {
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        path
    }

    #[test]
    fn trace_writes_phases_rewards_terms_and_what_fired() {
        let dir = tempfile::tempdir().unwrap();
        let machine = write(
            dir.path(),
            "m.ron",
            r#"Machine(
                signals: { "go": Bool, "x": Number },
                initial: "a",
                phases: [
                    Phase(name: "a", terms: [Term(name: "cost", weight: -0.5, expr: "1")],
                          transitions: [Transition(name: "went", to: "b", when: "go", bonus: 2.0)]),
                    Phase(name: "b", terms: [Term(name: "gain", expr: "x")]),
                ],
                terminals: [Terminal(name: "limit", kind: Truncated, when: "episode_step >= 3")],
            )"#,
        );
        // The machine reads go and x; `note` is extra. Row 3 truncates; row 4 starts a new episode.
        let signals = write(
            dir.path(),
            "s.csv",
            "go,x,note\n0,5,1\ntrue,5,2\n0,0.25,3\n1, 1 ,4\n",
        );
        let options = TraceOptions {
            reset_on: None,
            gamma: 0.9,
        };
        let csv = String::from_utf8(trace(&machine, &signals, &options).unwrap()).unwrap();
        // By hand: a pays cost -0.5 per step; "went" pays 2; b pays gain = x; the limit fires on step 3.
        let expected = "\
row,episode,step,phase_before,phase_after,reward,term:cost,term:gain,bonus,terminal_reward,shaping,fired,fired_kind,terminated,truncated
1,1,1,a,a,-0.5,-0.5,0.0,0.0,0.0,0.0,,,false,false
2,1,2,a,b,1.5,-0.5,0.0,2.0,0.0,0.0,went,transition,false,false
3,1,3,b,b,0.25,0.0,0.25,0.0,0.0,0.0,limit,terminal,false,true
4,2,1,a,b,1.5,-0.5,0.0,2.0,0.0,0.0,went,transition,false,false
";
        assert_eq!(csv, expected);
    }

    #[test]
    fn trace_of_a_reference_machine_with_reset_on() {
        let dir = tempfile::tempdir().unwrap();
        let machine = root().join("crates/reward-fsm/tests/reference/office/t1.txt");
        // f = coffee, g = office, n = decoration; `new` starts an episode.
        let signals = write(
            dir.path(),
            "office.csv",
            "f,g,n,new\n0,0,0,0\n1,0,0,0\n0,0,1,0\n0,0,0,0\n1,0,0,0\n0,0,0,1\n1,0,0,0\n0,1,0,0\n",
        );
        let options = TraceOptions {
            reset_on: Some("new".into()),
            gamma: 0.9,
        };
        let csv = String::from_utf8(trace(&machine, &signals, &options).unwrap()).unwrap();
        // By hand (the reference's semantics): a decoration with the coffee ends the episode paying 1;
        // row 4 starts episode 2 after that end, row 6 episode 3 by the `new` column.
        let expected = "\
row,episode,step,phase_before,phase_after,reward,bonus,terminal_reward,shaping,fired,fired_kind,terminated,truncated
1,1,1,u0,u0,0.0,0.0,0.0,0.0,,,false,false
2,1,2,u0,u1,0.0,0.0,0.0,0.0,u0_to_u1,transition,false,false
3,1,3,u1,u1,1.0,0.0,1.0,0.0,u1_no_match,terminal,true,false
4,2,1,u0,u0,0.0,0.0,0.0,0.0,,,false,false
5,2,2,u0,u1,0.0,0.0,0.0,0.0,u0_to_u1,transition,false,false
6,3,1,u0,u0,0.0,0.0,0.0,0.0,,,false,false
7,3,2,u0,u1,0.0,0.0,0.0,0.0,u0_to_u1,transition,false,false
8,3,3,u1,u1,1.0,0.0,1.0,0.0,u1_to_u2,terminal,true,false
";
        assert_eq!(csv, expected);
        // Errors name the file and the place.
        let bad = write(dir.path(), "bad.csv", "f,g,n,new\n0,0,0,0\n0,x,0,0\n");
        let error = trace(&machine, &bad, &options).unwrap_err().to_string();
        assert_eq!(
            error,
            format!(
                "{}:3:2: column \"g\": \"x\" is not a number (nor true/false)",
                bad.display()
            )
        );
        let options = TraceOptions {
            reset_on: Some("start".into()),
            gamma: 0.9,
        };
        let error = trace(&machine, &signals, &options).unwrap_err().to_string();
        assert!(
            error.ends_with("--reset-on \"start\": no such column (columns: f, g, n, new)"),
            "{error}"
        );
        let missing = write(dir.path(), "missing.csv", "f,g\n0,0\n");
        let options = TraceOptions {
            reset_on: None,
            gamma: 0.9,
        };
        let error = trace(&machine, &missing, &options).unwrap_err().to_string();
        assert!(
            error.contains("signal \"n\": the environment does not provide this signal"),
            "{error}"
        );
    }

    #[test]
    fn import_rm_prints_ron_that_loads_into_the_same_machine() {
        let path = root().join("crates/reward-fsm/tests/reference/office/t3.txt");
        let options = ImportOptions::default();
        let ron = import_rm(&path, &options).unwrap();
        let again = Machine::from_ron_str(&ron, "t3.ron").unwrap();
        assert_eq!(again, Machine::from_path(&path).unwrap());
        assert!(
            ron.contains("Transition(\n                    name: \"u0_to_u2\",\n"),
            "{ron}"
        );
    }
}
