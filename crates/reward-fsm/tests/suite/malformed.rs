//! Every file in `tests/malformed/` must fail to load with exactly the text of its `.expected` sibling.
//! The origin given to the loader is `malformed/<file>`, so the expected texts do not depend on the
//! directory the tests run from.

use std::fs;
use std::path::Path;

use reward_fsm::Machine;

#[test]
fn every_malformed_file_gives_its_exact_error() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/malformed");
    let mut files: Vec<_> = fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "ron"))
        .collect();
    files.sort();
    assert!(files.len() >= 25, "the corpus has only {} files", files.len());
    let failures = expected_files::mismatches(&files, |file| {
        let name = file.file_name().unwrap().to_string_lossy().to_string();
        let src = fs::read_to_string(file).unwrap();
        let actual = match Machine::from_ron_str(&src, &format!("malformed/{name}")) {
            Ok(_) => "<loaded without error>".to_string(),
            Err(error) => error.to_string(),
        };
        (name.to_string(), actual)
    });
    assert!(
        failures.is_empty(),
        "{} of {} files differ:\n{}",
        failures.len(),
        files.len(),
        failures.join("\n")
    );
}

#[test]
fn errors_have_kinds_and_places() {
    use reward_fsm::ErrorKind;
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/malformed");
    let cases = [
        ("ron_syntax_missing_comma", ErrorKind::RonSyntax, 5, 5),
        ("unknown_field_term", ErrorKind::UnknownField, 8, 37),
        ("missing_field_expr", ErrorKind::MissingField, 11, 48),
        ("duplicate_field", ErrorKind::DuplicateName, 11, 26),
        ("unknown_phase_transition", ErrorKind::UnknownPhase, 9, 54),
        ("duplicate_phase", ErrorKind::DuplicateName, 11, 21),
        ("no_initial_phase", ErrorKind::NoInitialPhase, 2, 1),
        ("unknown_signal_term", ErrorKind::UnknownSignal, 11, 62),
        ("type_number_as_guard", ErrorKind::TypeMismatch, 9, 66),
        ("syntax_raw_string", ErrorKind::ExpressionSyntax, 13, 83),
        ("non_finite_weight", ErrorKind::NonFiniteConstant, 8, 32),
        ("division_by_zero", ErrorKind::DivisionByZero, 11, 62),
        ("unknown_function", ErrorKind::UnknownFunction, 11, 57),
        ("dwell_zero", ErrorKind::InvalidValue, 9, 44),
    ];
    for (name, kind, line, column) in cases {
        let src = fs::read_to_string(dir.join(format!("{name}.ron"))).unwrap();
        let error = Machine::from_ron_str(&src, name).unwrap_err();
        assert_eq!(
            (error.kind(), error.line(), error.column()),
            (kind, Some(line), Some(column)),
            "{name}: {error}"
        );
        assert_eq!(error.origin(), name);
    }
}
