//! The reward machine's phase tracking for the bundle: its rules, their guards as expression trees and
//! the stateful slots they use, in the form BUNDLE.md gives ("The machine").

use reward_fsm::{Expression, Machine};
use robobo_sim::interface::INTERFACE_SIGNALS;
use serde_json::{Value, json};

/// The counters every expression may read besides the signals.
const COUNTERS: [&str; 2] = ["episode_step", "steps_in_phase"];

/// Why a machine's phase cannot be tracked from the interface: the rule at fault and the reason.
pub(crate) struct Untrackable {
    pub rule: String,
    pub message: String,
}

/// Converts expressions to the bundle's trees, collecting the slots (`prev`, `delta`, `ema`) they use,
/// each distinct one once, inner ones first.
#[derive(Default)]
struct Trees {
    slots: Vec<Value>,
}

impl Trees {
    fn tree(&mut self, e: &Expression) -> Result<Value, String> {
        Ok(match e {
            Expression::Number(x) => json!({ "num": x }),
            Expression::Bool(b) => json!({ "num": if *b { 1.0 } else { 0.0 } }),
            Expression::Name(name) => {
                if !INTERFACE_SIGNALS.contains(&name.as_str()) && !COUNTERS.contains(&name.as_str()) {
                    return Err(format!(
                        "it reads `{name}`, which needs the simulator's state (the runner computes only {})",
                        INTERFACE_SIGNALS.join(", ")
                    ));
                }
                json!({ "signal": name })
            }
            Expression::Unary { op, operand } => {
                let op = if *op == "-" { "neg" } else { "!" };
                json!({ "op": op, "args": [self.tree(operand)?] })
            }
            Expression::Binary { op, left, right } => {
                json!({ "op": op, "args": [self.tree(left)?, self.tree(right)?] })
            }
            Expression::Call { function, args } => self.call(function, args)?,
            other => return Err(format!("the expression {other:?} has no form in the bundle")),
        })
    }

    fn call(&mut self, function: &str, args: &[Expression]) -> Result<Value, String> {
        let trees = |me: &mut Self| args.iter().map(|a| me.tree(a)).collect::<Result<Vec<_>, _>>();
        match (function, args) {
            ("num", [x]) => self.tree(x),
            ("abs", [_]) | ("clamp" | "band" | "if", [_, _, _]) => {
                Ok(json!({ "op": function, "args": trees(self)? }))
            }
            ("min" | "max" | "product", [_, _, ..]) => {
                let op = if function == "product" { "*" } else { function };
                let mut trees = trees(self)?.into_iter();
                let first = trees.next().unwrap_or(Value::Null);
                Ok(trees.fold(first, |acc, t| json!({ "op": op, "args": [acc, t] })))
            }
            ("prev" | "delta", [x]) => {
                let slot = json!({ "kind": function, "arg": self.tree(x)? });
                Ok(self.slot(slot))
            }
            ("ema", [x, alpha]) => {
                let alpha = constant(alpha).ok_or("the factor of `ema` is not a constant")?;
                let slot = json!({ "kind": "ema", "alpha": alpha, "arg": self.tree(x)? });
                Ok(self.slot(slot))
            }
            _ => Err(format!(
                "`{function}` with {} arguments has no form in the bundle",
                args.len()
            )),
        }
    }

    fn slot(&mut self, slot: Value) -> Value {
        let index = match self.slots.iter().position(|s| *s == slot) {
            Some(i) => i,
            None => {
                self.slots.push(slot);
                self.slots.len() - 1
            }
        };
        json!({ "slot": index })
    }
}

/// A constant expression's value (numbers, `-`, `+ - * /`), as reward-fsm folds it.
fn constant(e: &Expression) -> Option<f64> {
    match e {
        Expression::Number(x) => Some(*x),
        Expression::Unary { op: "-", operand } => constant(operand).map(|x| -x),
        Expression::Binary { op, left, right } => {
            let (a, b) = (constant(left)?, constant(right)?);
            match *op {
                "+" => Some(a + b),
                "-" => Some(a - b),
                "*" => Some(a * b),
                "/" if b != 0.0 => Some(a / b),
                _ => None,
            }
        }
        _ => None,
    }
}

/// The manifest's `machine` object for `machine`: every rule's guard as a tree over the interface's
/// signals.
///
/// # Errors
/// A rule whose guard reads a signal the interface cannot give, naming the rule and the signal.
pub(crate) fn tracking(machine: &Machine) -> Result<Value, Untrackable> {
    let graph = machine.graph();
    let mut trees = Trees::default();
    let mut rules = Vec::with_capacity(graph.rules.len());
    let mut signals: Vec<String> = Vec::new();
    for rule in &graph.rules {
        let untrackable = |message: String| Untrackable {
            rule: rule.name.to_string(),
            message,
        };
        let guard = Expression::parse(rule.guard).map_err(|e| untrackable(e.to_string()))?;
        let tree = trees.tree(&guard).map_err(untrackable)?;
        for name in guard.names() {
            if !COUNTERS.contains(&name) && !signals.iter().any(|s| s == name) {
                signals.push(name.to_string());
            }
        }
        rules.push(json!({
            "name": rule.name, "to": rule.to, "dwell": rule.dwell, "guard": rule.guard, "tree": tree,
        }));
    }
    let phase_rules: Vec<&[usize]> = graph.phases.iter().map(|p| p.rules).collect();
    Ok(json!({
        "name": machine.name(),
        "phases": machine.phase_names().collect::<Vec<_>>(),
        "initial": graph.initial,
        "signals": signals,
        "rules": rules,
        "phase_rules": phase_rules,
        "slots": trees.slots,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn machine(phases: &str) -> Machine {
        let text = format!(
            r#"Machine(signals: {{"red_center": Number, "red_bottom": Bool, "block_distance": Number}},
                initial: "a", phases: [{phases}])"#
        );
        Machine::from_ron_str(&text, "test.ron").unwrap()
    }

    #[test]
    fn guards_become_trees_with_their_slots_once_each() {
        let m = machine(
            r#"Phase(name: "a", transitions: [Transition(name: "go", to: "b",
                   when: "delta(red_center) > 2 && max(red_center, 1, 2) < prev(delta(red_center))", dwell: 2)]),
               Phase(name: "b", transitions: [Transition(name: "back", to: "a", when: "!red_bottom")])"#,
        );
        let t = tracking(&m).unwrap_or_else(|u| panic!("{}: {}", u.rule, u.message));
        assert_eq!(t["phases"], json!(["a", "b"]));
        assert_eq!(t["signals"], json!(["red_center", "red_bottom"]));
        assert_eq!(t["phase_rules"], json!([[0], [1]]));
        // delta(red_center) appears twice but is one slot; prev(delta(...)) uses it as its argument.
        assert_eq!(
            t["slots"],
            json!([
                {"kind": "delta", "arg": {"signal": "red_center"}},
                {"kind": "prev", "arg": {"slot": 0}},
            ])
        );
        let go = &t["rules"][0];
        assert_eq!(go["dwell"], 2);
        assert_eq!(go["to"], 1);
        assert_eq!(
            go["tree"]["args"][1]["args"][0],
            json!({"op": "max", "args": [{"op": "max", "args": [{"signal": "red_center"}, {"num": 1.0}]}, {"num": 2.0}]})
        );
        assert_eq!(
            t["rules"][1]["tree"],
            json!({"op": "!", "args": [{"signal": "red_bottom"}]})
        );
    }

    #[test]
    fn a_guard_on_the_simulators_state_is_refused_by_rule_and_signal() {
        let m = machine(
            r#"Phase(name: "a", transitions: [Transition(name: "near", to: "b", when: "block_distance < 0.1")]),
               Phase(name: "b")"#,
        );
        let Err(u) = tracking(&m) else { panic!("tracked") };
        assert_eq!(u.rule, "near");
        assert!(
            u.message
                .starts_with("it reads `block_distance`, which needs the simulator's state"),
            "{}",
            u.message
        );
    }
}
