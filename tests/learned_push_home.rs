//! `repro learned-push-home` end to end on a tiny budget: every file written, the numbers coherent, and
//! a second call (the grids resumed) recording and inferring the same.

use std::path::Path;

use robobo_repro::learned_push_home::{LearnedPushHomeArgs, run_study};
use robobo_runner::CodeVersion;

#[test]
fn the_study_writes_its_files_and_repeats_itself() {
    let temp = tempfile::tempdir().unwrap();
    let out = temp.path().join("study");
    let args = LearnedPushHomeArgs {
        out: out.clone(),
        scenarios: Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios"),
        episodes_per_epsilon: 2,
        random_episodes: 4,
        seeds: Some(2),
        episodes: Some(4),
        max_states: 8,
        time_limit: 60.0,
        jobs: 2,
        overwrite: false,
        skip_training: false,
    };
    let code = CodeVersion::of_runner();
    let study = run_study(&args, &code).unwrap();
    // 4 source policies x 3 epsilons x 2, and 4 random episodes.
    assert_eq!(study.recordings.len(), 4 * 3 * 2 + 4);
    let steps: usize = study.episodes.iter().map(|e| e.steps.len()).sum();
    let counted: u64 = study.contingency.steps.iter().flatten().sum();
    assert_eq!(counted as usize, steps);
    assert_eq!(study.contingency.rf3, ["centre", "approach", "carry", "deliver"]);
    assert_eq!(study.contingency.learned.len(), study.inferred.states());
    let machine = reward_fsm::Machine::from_ron_str(&study.grounded, "learned_push_home.ron").unwrap();
    assert!(machine.warnings().is_empty(), "{:?}", machine.warnings());
    let comparison = study.comparison.as_ref().unwrap();
    assert_eq!(comparison.learned.seeds, [0, 1]);
    assert_eq!(comparison.rf3.seeds, [0, 1]);
    assert_eq!(comparison.learned.reward, "learned_push_home_with_phase");
    for name in [
        "learned_push_home.md",
        "learned_push_home.ron",
        "learned_labels.ron",
        "episodes.csv",
        "contingency.csv",
        "finals.csv",
        "tests.csv",
        "finals.png",
        "compare/summary.md",
        "sources/summary.md",
    ] {
        assert!(out.join(name).is_file(), "{name}");
    }
    let finals = std::fs::read_to_string(out.join("finals.csv")).unwrap();
    assert_eq!(finals.lines().count(), 1 + 4, "{finals}");
    let tests = std::fs::read_to_string(out.join("tests.csv")).unwrap();
    assert!(
        tests.starts_with("test,statistic,df1,df2,p_value,significant_99\nwelch_t,"),
        "{tests}"
    );
    let report = std::fs::read_to_string(out.join("learned_push_home.md")).unwrap();
    assert!(report.contains("Welch's t (learned - RF3)"), "{report}");
    // Again: the grids are kept, the episodes and the machine are the same.
    let read = |name: &str| std::fs::read(out.join(name)).unwrap();
    let (episodes, machine_text, finals) = (
        read("episodes.csv"),
        read("learned_push_home.ron"),
        read("finals.csv"),
    );
    let again = run_study(&args, &code).unwrap();
    assert_eq!(again.episodes, study.episodes);
    assert_eq!(
        (
            read("episodes.csv"),
            read("learned_push_home.ron"),
            read("finals.csv")
        ),
        (episodes, machine_text, finals)
    );
}
