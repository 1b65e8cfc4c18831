//! Every preset in `tests/located/` must be refused by the loaders `robobo-lab grid --preset FILE` uses
//! (`Preset::load`, then `grid::validate`) with exactly the text of its `.expected` sibling: a value error
//! placed at the value, in whichever file (preset, task, machine, agent) it is. Paths are relative to the
//! package root (where cargo runs the tests), so the expected texts do not depend on the checkout's place.

use std::fs;
use std::path::Path;

use robobo_compose::Scenarios;
use robobo_runner::{Preset, validate};

#[test]
fn every_located_case_gives_its_exact_error() {
    let dir = Path::new("tests/located");
    let mut files: Vec<_> = fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "ron"))
        .collect();
    files.sort();
    assert!(files.len() >= 11, "the corpus has only {} cases", files.len());
    let scenarios = Scenarios::new("scenarios");
    let failures = expected_files::mismatches(&files, |file| {
        let actual = match Preset::load(file).and_then(|preset| validate(preset, &scenarios)) {
            Ok(_) => "<validated without error>".to_string(),
            Err(error) => error.to_string(),
        };
        let name = file.display();
        (name.to_string(), actual)
    });
    assert!(
        failures.is_empty(),
        "{} of {} cases differ:\n{}",
        failures.len(),
        files.len(),
        failures.join("\n")
    );
}
