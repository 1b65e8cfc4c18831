//! An inferred machine grounded in an environment's signals: each label a boolean expression over them.
//!
//! Episodes are labelled by propositions (`centred`, `held`); an environment provides signals
//! (`red_center`, `ir_front_c`). A [`Grounding`] defines every label once as a boolean expression of
//! reward-fsm's language over declared signals. It labels recorded signal rows ([`Grounding::labeller`],
//! so the episodes given to [`crate::infer`] come from the same definitions), and it rewrites the inferred
//! machine over the signals ([`crate::Inferred::to_grounded_ron`]), so that the machine binds to the
//! environment and steps there as the label machine steps over the labels.

use reward_fsm::{BoundMachine, Machine, SignalType};

use crate::error::Error;
use crate::infer::Inferred;
use crate::machine::RonSpec;

/// Every label defined as a boolean expression over an environment's signals, with the signals the
/// expressions read and their types. Checked when built: each expression compiles in reward-fsm as a
/// boolean over the declared signals.
///
/// ```
/// use reward_fsm::SignalType;
/// use reward_inference::Grounding;
///
/// let grounding = Grounding::new(
///     &[("near", "distance < 0.1"), ("touching", "contact")],
///     &[("distance", SignalType::Number), ("contact", SignalType::Bool)],
/// )?;
/// // The environment's signals in its own order (it may have more).
/// let mut labeller = grounding.labeller(&["contact", "speed", "distance"])?;
/// assert_eq!(labeller.labels(&[0.0, 1.0, 0.05])?, ["near"]);
/// assert_eq!(labeller.labels(&[1.0, 0.0, 0.5])?, ["touching"]);
/// # Ok::<(), reward_inference::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Grounding {
    labels: Vec<(String, String)>,
    signals: Vec<(String, SignalType)>,
}

/// The declaration `"name": Type` of a signal.
fn declaration((name, ty): &(String, SignalType)) -> String {
    // SignalType's variants are written in RON by their names, which Debug prints.
    format!("\"{name}\": {ty:?}")
}

impl Grounding {
    /// Defines each label (`(label, expression)`) over `signals` (`(name, type)`, every signal an
    /// expression reads). The expressions may use every function of reward-fsm's language, stateful ones
    /// (`prev`, `delta`) included.
    ///
    /// # Errors
    ///
    /// [`Error::LabelDefinition`] naming the label: a label defined twice or named as no signal can be,
    /// an expression with a quote or a backslash (it is written inside a RON string), or one that does
    /// not compile as a boolean over the signals (reward-fsm's message, with its column in the
    /// expression); [`Error::SignalDeclaration`] for a signal declared twice or an invalid name.
    pub fn new<A: AsRef<str>, B: AsRef<str>, C: AsRef<str>>(
        labels: &[(A, B)],
        signals: &[(C, SignalType)],
    ) -> Result<Grounding, Error> {
        let labels: Vec<(String, String)> = labels
            .iter()
            .map(|(l, e)| (l.as_ref().to_string(), e.as_ref().to_string()))
            .collect();
        let signals: Vec<(String, SignalType)> = signals
            .iter()
            .map(|(s, t)| (s.as_ref().to_string(), *t))
            .collect();
        for (i, (name, _)) in signals.iter().enumerate() {
            if signals[..i].iter().any(|(other, _)| other == name) {
                return Err(Error::SignalDeclaration {
                    signal: name.clone(),
                    message: "declared twice".to_string(),
                });
            }
            if !crate::sample::is_signal_name(name) {
                return Err(Error::SignalDeclaration {
                    signal: name.clone(),
                    message: "not an identifier (ASCII letters, digits, `_`, not starting with a digit) other than episode_step, steps_in_phase, true and false"
                        .to_string(),
                });
            }
        }
        let grounding = Grounding { labels, signals };
        for (i, (label, expr)) in grounding.labels.iter().enumerate() {
            let invalid = |message: String| Error::LabelDefinition {
                label: label.clone(),
                expr: expr.clone(),
                message,
            };
            if grounding.labels[..i].iter().any(|(other, _)| other == label) {
                return Err(invalid("the label is defined twice".to_string()));
            }
            if !crate::sample::is_signal_name(label) {
                return Err(invalid(
                    "the label is not an identifier (ASCII letters, digits, `_`, not starting with a digit) other than episode_step, steps_in_phase, true and false"
                        .to_string(),
                ));
            }
            if expr.contains(['"', '\\']) {
                return Err(invalid(
                    "an expression cannot contain a quote or a backslash".to_string(),
                ));
            }
            // A guard must be boolean: compiling the expression as one checks its type.
            let probe = format!(
                "Machine(name: \"grounding\", signals: {{{}}}, initial: \"a\", phases: [\
                 Phase(name: \"a\", transitions: [Transition(name: \"t\", to: \"b\", when: \"{expr}\")]), \
                 Phase(name: \"b\")])",
                grounding.signal_declarations()
            );
            Machine::from_ron_str(&probe, "<grounding>").map_err(|e| invalid(e.message().to_string()))?;
        }
        Ok(grounding)
    }

    /// The labels' names, in the order given.
    pub fn label_names(&self) -> impl ExactSizeIterator<Item = &str> {
        self.labels.iter().map(|(l, _)| l.as_str())
    }

    /// The expression that defines `label`, if it is defined.
    pub fn expression(&self, label: &str) -> Option<&str> {
        self.labels
            .iter()
            .find(|(l, _)| l == label)
            .map(|(_, e)| e.as_str())
    }

    /// The declared signals and their types, in the order given.
    pub fn signals(&self) -> &[(String, SignalType)] {
        &self.signals
    }

    fn signal_declarations(&self) -> String {
        let declared: Vec<String> = self.signals.iter().map(declaration).collect();
        declared.join(", ")
    }

    /// A labeller for an environment whose signals are `signal_names`, in the order in which
    /// [`Labeller::labels`] receives their values; the environment may provide more signals than the
    /// grounding declares.
    ///
    /// # Errors
    ///
    /// [`Error::SignalDeclaration`] naming a declared signal that `signal_names` lacks, or a name it lists
    /// twice.
    pub fn labeller<S: AsRef<str>>(&self, signal_names: &[S]) -> Result<Labeller, Error> {
        let terms: Vec<String> = self
            .labels
            .iter()
            .map(|(label, expr)| format!("Term(name: \"{label}\", weight: 1.0, expr: \"{expr}\")"))
            .collect();
        let text = format!(
            "Machine(name: \"labeller\", signals: {{{}}}, initial: \"labels\", phases: [\
             Phase(name: \"labels\", terms: [{}])])",
            self.signal_declarations(),
            terms.join(", ")
        );
        if let Some((missing, _)) = self
            .signals
            .iter()
            .find(|(s, _)| !signal_names.iter().any(|n| n.as_ref() == s))
        {
            let provided: Vec<&str> = signal_names.iter().map(AsRef::as_ref).collect();
            return Err(Error::SignalDeclaration {
                signal: missing.clone(),
                message: format!(
                    "the environment does not provide this signal (it provides: {})",
                    provided.join(", ")
                ),
            });
        }
        let machine = Machine::from_ron_str(&text, "<labeller>").map_err(|e| Error::Internal {
            message: format!("the labeller does not load: {e}"),
        })?;
        let bound = machine
            .bind(signal_names, 1.0)
            .map_err(|e| Error::SignalDeclaration {
                signal: e.context().unwrap_or_default().to_string(),
                message: e.message().to_string(),
            })?;
        Ok(Labeller {
            bound,
            names: self.labels.iter().map(|(l, _)| l.clone()).collect(),
        })
    }
}

/// Computes which labels hold on a step from an environment's signal values ([`Grounding::labeller`]).
/// Stateful expressions (`prev`, `delta`) see the steps since the last [`Labeller::reset`].
#[derive(Debug, Clone)]
pub struct Labeller {
    bound: BoundMachine,
    names: Vec<String>,
}

impl Labeller {
    /// Starts a new episode (for the labels that read earlier steps).
    pub fn reset(&mut self) {
        self.bound.reset();
    }

    /// The labels that hold on a step with these signal values, in the grounding's order.
    ///
    /// # Errors
    ///
    /// [`Error::Labelling`] when a signal a label reads is not finite, or `values` is shorter than the
    /// environment's signal list.
    pub fn labels(&mut self, values: &[f64]) -> Result<Vec<&str>, Error> {
        let outcome = self.bound.step(values).map_err(|e| Error::Labelling {
            message: e.to_string(),
        })?;
        Ok(self
            .names
            .iter()
            .zip(outcome.terms)
            .filter(|(_, value)| **value != 0.0)
            .map(|(name, _)| name.as_str())
            .collect())
    }
}

impl Inferred {
    /// The machine as reward-fsm's RON over an environment's signals: every label `l` in a guard or term
    /// is written as `(expression of l)`, and the signals declared are the grounding's instead of the
    /// labels. Bound to an environment with those signals, it steps (phases, rewards, terminations) as
    /// [`Inferred::machine`] steps over the labels [`Grounding::labeller`] computes from the same values.
    /// The machine is named `name`, and `header` (text without a trailing newline, each line of it
    /// written as a `//` comment) comes before it.
    ///
    /// # Errors
    ///
    /// [`Error::UndefinedLabel`] when a label of the machine has no definition in `grounding`;
    /// [`Error::Internal`] when the written text does not load (a bug).
    pub fn to_grounded_ron(&self, grounding: &Grounding, name: &str, header: &str) -> Result<String, Error> {
        let table = self.table();
        let literals = table
            .labels
            .iter()
            .map(|label| {
                grounding
                    .expression(label)
                    .map(|e| format!("({e})"))
                    .ok_or_else(|| Error::UndefinedLabel {
                        label: label.clone(),
                        defined: grounding.label_names().map(str::to_string).collect(),
                    })
            })
            .collect::<Result<Vec<String>, Error>>()?;
        if name.contains(['"', '\\']) {
            return Err(Error::InvalidOption {
                message: format!("machine name {name:?} contains a quote or a backslash"),
            });
        }
        let comments: String = header
            .lines()
            .map(|line| {
                if line.is_empty() {
                    "//\n".to_string()
                } else {
                    format!("// {line}\n")
                }
            })
            .collect();
        let text = table.to_ron_with(&RonSpec {
            name,
            header: &comments,
            literals: &literals,
            signals: &grounding.signal_declarations(),
        });
        Machine::from_ron_str(&text, "<grounded>").map_err(|e| Error::Internal {
            message: format!("the grounded machine's RON does not load: {e}"),
        })?;
        Ok(text)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn definitions_are_checked_and_named() {
        let signals = [("x", SignalType::Number), ("b", SignalType::Bool)];
        let err = Grounding::new(&[("big", "x + 1")], &signals).unwrap_err();
        let Error::LabelDefinition { label, expr, message } = &err else {
            panic!("{err:?}")
        };
        assert_eq!((label.as_str(), expr.as_str()), ("big", "x + 1"));
        assert!(message.contains("bool"), "{message}");
        let err = Grounding::new(&[("a", "b"), ("a", "!b")], &signals).unwrap_err();
        assert!(err.to_string().contains("defined twice"), "{err}");
        let err = Grounding::new(&[("a", "y > 1")], &signals).unwrap_err();
        assert!(err.to_string().contains("label \"a\""), "{err}");
        let err =
            Grounding::new(&[("a", "b")], &[("b", SignalType::Bool), ("b", SignalType::Bool)]).unwrap_err();
        assert_eq!(
            err,
            Error::SignalDeclaration {
                signal: "b".into(),
                message: "declared twice".into()
            }
        );
        let grounding = Grounding::new(&[("a", "b")], &signals).unwrap();
        let err = grounding.labeller(&["x"]).unwrap_err();
        assert!(
            matches!(&err, Error::SignalDeclaration { signal, .. } if signal == "b"),
            "{err:?}"
        );
    }
}
