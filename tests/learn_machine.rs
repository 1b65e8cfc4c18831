//! `robobo-lab learn-machine` end to end: the real binary learns "a, then b, pays 1" from a CSV, the
//! `.ron` and `.txt` it writes load, `trace` of either over the same CSV gives back the CSV's rewards
//! and ends, and every bad input is refused with its exact message and nothing written.

use std::path::{Path, PathBuf};

use reward_fsm::Machine;

use crate::grid::{lab, succeed};

/// "a, then b, pays 1 and ends the episode", the episodes of reward-inference's crate example
/// (crates/reward-inference/src/lib.rs) as a signals CSV: labels `a` and `b`, a number `x` that is not
/// a label, the reward, `done` on the rows that ended an episode, `new` on the rows that start one.
/// `new` is also set on the first row and on a row after a `done` one, where an episode starts anyway.
const A_THEN_B: &str = "\
a,b,x,reward,done,new
1,0,0.5,0,0,1
0,1,0.25,1,true,0
0,1,0.5,0,0,1
1,0,0,0,0,0
0,1,0,1,1,0
0,0,0,0,0,0
1,0,0,0,0,0
false,false,0,0,0,0
0,1,0,1,1,0
1,0,0,0,0,0
1,0,0,0,0,0
0,1,0,1,1,0
0,1,0,0,0,0
0,1,0,0,0,0
0,0,0,0,0,0
0,0,0,0,0,1
0,1,0,0,0,0
";

/// The episode (1-based, as `trace` numbers them) of each row of [`A_THEN_B`].
const EPISODES: [usize; 17] = [1, 1, 2, 2, 2, 3, 3, 3, 3, 4, 4, 4, 5, 5, 5, 6, 6];

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

/// The names of the files in `dir`, sorted.
fn files(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

/// Runs `learn-machine` on `csv` with `args`, into `out`.
fn learn(csv: &Path, out: &Path, args: &[&str]) -> std::process::Output {
    lab()
        .arg("learn-machine")
        .arg(csv)
        .args(args)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

/// One column of a CSV text, by name.
fn column(csv: &str, name: &str) -> Vec<String> {
    let mut reader = csv::Reader::from_reader(csv.as_bytes());
    let index = reader
        .headers()
        .unwrap()
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name}"));
    reader
        .records()
        .map(|r| r.unwrap()[index].trim().to_string())
        .collect()
}

fn numbers(cells: &[String]) -> Vec<f64> {
    cells.iter().map(|c| c.parse().unwrap()).collect()
}

#[test]
fn learns_a_then_b_and_trace_gives_back_the_rewards_and_ends() {
    let dir = tempfile::tempdir().unwrap();
    let csv = write(dir.path(), "signals.csv", A_THEN_B);
    let given_rewards = numbers(&column(A_THEN_B, "reward"));
    let given_ends: Vec<bool> = column(A_THEN_B, "done")
        .iter()
        .map(|c| c == "1" || c == "true")
        .collect();
    for name in ["learned.ron", "learned.txt"] {
        let out = dir.path().join(name);
        let output = succeed(
            lab()
                .arg("learn-machine")
                .arg(&csv)
                .args([
                    "--reward",
                    "reward",
                    "--terminated",
                    "done",
                    "--reset-on",
                    "new",
                    "--out",
                ])
                .arg(&out),
        );
        // `x` holds 0.5 and 0.25, so it is no label; `done` and `new` are the flags.
        let line = String::from_utf8(output.stdout).unwrap();
        let expected = format!(
            "{}: 2 states from 6 episodes (17 steps; labels a, b), inferred in ",
            out.display()
        );
        assert!(
            line.starts_with(&expected) && line.ends_with(" s\n") && line.lines().count() == 1,
            "{line}"
        );
        let machine = Machine::from_path(&out).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(machine.num_phases(), 2);
        assert_eq!(machine.signal_names().collect::<Vec<_>>(), ["a", "b"]);
        if name.ends_with(".txt") {
            // The crate example's text for the same episodes.
            assert_eq!(
                std::fs::read_to_string(&out).unwrap(),
                "0 # initial state\n[2] # terminal state\n\
                 (0,1,'a&!b',ConstantRewardFunction(0.0))\n\
                 (0,0,'!a|a&b',ConstantRewardFunction(0.0))\n\
                 (1,2,'!a&b',ConstantRewardFunction(1.0))\n\
                 (1,1,'!a&!b|a',ConstantRewardFunction(0.0))\n"
            );
        }

        // Traced over the same CSV with the same episode starts: every row's reward and end comes back.
        let traced = succeed(lab().arg("trace").arg(&out).arg(&csv).args(["--reset-on", "new"]));
        let traced = String::from_utf8(traced.stdout).unwrap();
        assert_eq!(numbers(&column(&traced, "reward")), given_rewards, "{traced}");
        let ends: Vec<bool> = column(&traced, "terminated")
            .iter()
            .map(|c| c == "true")
            .collect();
        assert_eq!(ends, given_ends, "{traced}");
        let episodes: Vec<usize> = column(&traced, "episode")
            .iter()
            .map(|c| c.parse().unwrap())
            .collect();
        assert_eq!(episodes, EPISODES, "{traced}");
        assert!(column(&traced, "truncated").iter().all(|c| c == "false"));
    }
    assert_eq!(files(dir.path()), ["learned.ron", "learned.txt", "signals.csv"]);
}

#[test]
fn labels_given_and_a_reward_with_a_cost_per_step() {
    // Every step costs 0.1 but the one that delivers pays 1. With the labels named, `x` is not read at
    // all (its cells are not numbers); the labels are in the order given, not the file's.
    let dir = tempfile::tempdir().unwrap();
    let text = "\
x,reward,b,a,done
not a number,-0.1,0,1,0
,1,1,0,1
1,-0.1,1,0,0
1,-0.1,0,1,0
1,-0.1,0,0,0
1,1,1,0,1
";
    let csv = write(dir.path(), "cost.csv", text);
    let out = dir.path().join("cost.ron");
    let output = learn(
        &csv,
        &out,
        &["--reward", "reward", "--terminated", "done", "--labels", "a,b"],
    );
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let line = String::from_utf8(output.stdout).unwrap();
    assert!(
        line.starts_with(&format!(
            "{}: 2 states from 2 episodes (6 steps; labels a, b), inferred in ",
            out.display()
        )),
        "{line}"
    );
    let machine = Machine::from_path(&out).unwrap();
    assert_eq!(machine.signal_names().collect::<Vec<_>>(), ["a", "b"]);
    // Over an episode it was not given (a twice): a, then b pays 1 and ends; anything else costs 0.1.
    let mut bound = machine.bind(&["a", "b"], 0.99).unwrap();
    let mut got = Vec::new();
    for signals in [[1.0, 0.0], [1.0, 0.0], [0.0, 0.0], [0.0, 1.0]] {
        let step = bound.step(&signals).unwrap();
        got.push((step.reward, step.terminated()));
    }
    assert_eq!(got, [(-0.1, false), (-0.1, false), (-0.1, false), (1.0, true)]);
}

/// Runs `learn-machine` expecting a failure: returns standard error, after checking that the exit is
/// non-zero, nothing was printed, and the directory holds only what it held before (`out` untouched).
fn refused(dir: &Path, csv: &Path, out: &Path, args: &[&str]) -> String {
    let before = files(dir);
    let old = std::fs::read(out).ok();
    let output = learn(csv, out, args);
    assert!(!output.status.success(), "{args:?} succeeded");
    assert!(output.stdout.is_empty());
    assert_eq!(files(dir), before, "{args:?} wrote a file");
    assert_eq!(std::fs::read(out).ok(), old, "{args:?} changed {}", out.display());
    String::from_utf8(output.stderr).unwrap()
}

#[test]
fn bad_input_is_refused_with_its_exact_message_and_nothing_written() {
    let dir = tempfile::tempdir().unwrap();
    let csv = write(dir.path(), "signals.csv", A_THEN_B);
    let out = dir.path().join("learned.ron");
    let path = csv.display();
    let columns = "columns: a, b, x, reward, done, new";
    let flags = ["--reward", "reward", "--terminated", "done", "--reset-on", "new"];
    let with = |extra: &[&'static str]| -> Vec<&str> {
        flags.iter().copied().chain(extra.iter().copied()).collect()
    };

    // Unknown columns, named with the columns that exist.
    let cases: [(&[&str], String); 4] = [
        (
            &["--reward", "pay"],
            format!("{path}: --reward \"pay\": no such column ({columns})"),
        ),
        (
            &["--reward", "reward", "--terminated", "end"],
            format!("{path}: --terminated \"end\": no such column ({columns})"),
        ),
        (
            &["--reward", "reward", "--reset-on", "start"],
            format!("{path}: --reset-on \"start\": no such column ({columns})"),
        ),
        (
            &["--reward", "reward", "--labels", "a,c"],
            format!("{path}: --labels \"c\": no such column ({columns})"),
        ),
    ];
    for (args, message) in cases {
        assert_eq!(
            refused(dir.path(), &csv, &out, args),
            format!("error: {message}\n")
        );
    }

    // A label column that is not boolean, at its line and column; an existing output stays as it was.
    std::fs::write(&out, "old").unwrap();
    assert_eq!(
        refused(dir.path(), &csv, &out, &with(&["--labels", "a,x"])),
        format!("error: {path}:2:3: --labels column \"x\": \"0.5\" is not a boolean (0/1 or true/false)\n")
    );
    std::fs::remove_file(&out).unwrap();

    // A reward that is not a number, at its line and column.
    let bad = write(dir.path(), "bad.csv", "a,b,reward\n1,0,0\n0,1,one\n");
    assert_eq!(
        refused(dir.path(), &bad, &out, &["--reward", "reward"]),
        format!(
            "error: {}:3:3: column \"reward\": \"one\" is not a number (nor true/false)\n",
            bad.display()
        )
    );

    // The same labels paying differently: the library's message, and the lines of the two steps.
    let contradict = write(
        dir.path(),
        "contradict.csv",
        "a,reward,done\n1,0,0\n0,0,1\n1,0,0\n0,1,1\n",
    );
    assert_eq!(
        refused(
            dir.path(),
            &contradict,
            &out,
            &["--reward", "reward", "--terminated", "done"]
        ),
        format!(
            "error: {}: episodes 0 and 1 see the same labels from the start to step 1 but disagree there: \
             reward 0 in episode 0, 1 in episode 1 (episode 0's step 1 is line 3, episode 1's line 5)\n",
            contradict.display()
        )
    );

    // The limits: a state bound below the two states needed, a time limit that has run out at once.
    assert_eq!(
        refused(dir.path(), &csv, &out, &with(&["--max-states", "1"])),
        format!(
            "error: {path}: no machine of at most 1 state explains the episodes (1 state is unsatisfiable); \
             raise the state bound\n"
        )
    );
    assert_eq!(
        refused(dir.path(), &csv, &out, &with(&["--time-limit", "0"])),
        format!(
            "error: {path}: the time limit of 0 s ran out while trying 2 states (no machine of 1 state explains \
             the episodes)\n"
        )
    );
    // Options out of range, refused by the argument parser (exit code 2).
    for (args, message) in [
        (
            ["--tolerance=-1"],
            "invalid value '-1' for '--tolerance <X>': the tolerance must be a finite number >= 0",
        ),
        (
            ["--tolerance=NaN"],
            "invalid value 'NaN' for '--tolerance <X>': the tolerance must be a finite number >= 0",
        ),
        (
            ["--max-states=0"],
            "invalid value '0' for '--max-states <N>': a machine has at least 1 state",
        ),
        (
            ["--time-limit=-1"],
            "invalid value '-1' for '--time-limit <SECONDS>': the seconds must be a finite number >= 0",
        ),
        (
            ["--time-limit=soon"],
            "invalid value 'soon' for '--time-limit <SECONDS>': \"soon\" is not a number",
        ),
    ] {
        assert_eq!(
            refused(dir.path(), &csv, &out, &with(&args)),
            format!("error: {message}\n\nFor more information, try '--help'.\n")
        );
    }

    // No label column; an output file of another kind; labels the reference's format cannot name.
    let unlabelled = write(dir.path(), "unlabelled.csv", "x,reward\n0.5,0\n2,1\n");
    assert_eq!(
        refused(dir.path(), &unlabelled, &out, &["--reward", "reward"]),
        format!(
            "error: {}: no label columns: no column other than --reward, --terminated and --reset-on holds only \
             0/1 or true/false (columns: x, reward); name the label columns with --labels\n",
            unlabelled.display()
        )
    );
    let json = dir.path().join("learned.json");
    assert_eq!(
        refused(dir.path(), &csv, &json, &with(&[])),
        format!(
            "error: --out {}: the file name must end in .ron (reward-fsm's format) or .txt (the reference's \
             text format)\n",
            json.display()
        )
    );
    let long = write(
        dir.path(),
        "long.csv",
        "coffee,office,reward,done\n1,0,0,0\n0,1,1,1\n0,1,0,0\n",
    );
    let txt = dir.path().join("learned.txt");
    assert_eq!(
        refused(
            dir.path(),
            &long,
            &txt,
            &["--reward", "reward", "--terminated", "done"]
        ),
        format!(
            "error: --out {}: the machine cannot be written in the reference's text format: label \"coffee\" is \
             not a single letter (the reference's propositions are single letters)\n",
            txt.display()
        )
    );
}

#[test]
fn help_describes_every_flag() {
    let output = succeed(lab().args(["learn-machine", "--help"]));
    let help = String::from_utf8(output.stdout).unwrap();
    for flag in [
        "--reward <COLUMN>",
        "--terminated <COLUMN>",
        "--reset-on <COLUMN>",
        "--labels <A,B,...>",
        "--out <FILE>",
        "--max-states <N>",
        "--time-limit <SECONDS>",
        "--tolerance <X>",
    ] {
        assert!(help.contains(flag), "{flag} missing from:\n{help}");
    }
    assert!(
        help.contains("[default: 10]") && help.contains("[default: 0.000000001]"),
        "{help}"
    );
}
