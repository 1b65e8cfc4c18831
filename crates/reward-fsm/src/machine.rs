//! [`Machine`]: a loaded, checked reward machine, ready to bind to an environment.

use std::fmt::Write as _;
use std::path::Path;
use std::sync::Arc;

use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::compile::{self, Definition, Locator, RuleKind};
use crate::error::{Error, ErrorKind, Warning};
use crate::reference::ImportOptions;
use crate::spec::{self, MachineSpec, TerminalKind};

/// A reward machine: signals, phases with weighted terms, rules and terminal conditions, checked and
/// compiled. Cheap to clone (the definition is shared). Bind it to an environment's signal names with
/// [`Machine::bind`] to step it.
///
/// Two machines are equal when their definitions are (where they were loaded from does not matter).
#[derive(Debug, Clone)]
pub struct Machine {
    pub(crate) def: Arc<Definition>,
}

impl PartialEq for Machine {
    fn eq(&self, other: &Self) -> bool {
        self.def.spec == other.def.spec
    }
}

impl Machine {
    /// Loads a machine file; errors name the file, line and column. A file whose name ends in `.txt` is
    /// read in the reference's text format with its default [`ImportOptions`] (see
    /// [`Machine::from_reference_str`]); any other is RON. A file that is not UTF-8, or starts with a
    /// byte-order mark, is an [`ErrorKind::Encoding`] error at the first bad byte.
    pub fn from_path(path: impl AsRef<Path>) -> Result<Machine, Error> {
        let path = path.as_ref();
        let origin = path.display().to_string();
        let bytes = read(path, &origin)?;
        Machine::from_source(crate::locate::decode(&bytes, &origin)?, &origin)
    }

    /// Loads a machine file in the reference's text format with the given options (whatever its
    /// extension); errors as [`Machine::from_path`].
    pub fn from_reference_path(path: impl AsRef<Path>, options: &ImportOptions) -> Result<Machine, Error> {
        let path = path.as_ref();
        let origin = path.display().to_string();
        let bytes = read(path, &origin)?;
        Machine::from_reference_str(crate::locate::decode(&bytes, &origin)?, &origin, options)
    }

    /// Loads machine text whose format the origin's extension names: `.txt` the reference's text format
    /// (default [`ImportOptions`]), anything else RON. The one loader behind [`Machine::from_path`], for
    /// text that was read elsewhere (a run's saved configuration).
    pub fn from_source(src: &str, origin: &str) -> Result<Machine, Error> {
        crate::locate::decode(src.as_bytes(), origin)?;
        if is_reference_file(origin) {
            Machine::from_reference_str(src, origin, &ImportOptions::default())
        } else {
            Machine::from_ron_str(src, origin)
        }
    }

    /// Imports a machine in the reference implementation's text format (line 1 the initial state, line 2
    /// the list of terminal states, then `(u1, u2, 'dnf', ConstantRewardFunction(r))` lines), without
    /// evaluating anything; errors name the file, line and column. The mapping onto phases, rules and
    /// terminals, and where [`Semantics::Reference`] and [`Semantics::AsCommented`] differ, are in
    /// FORMAT.md. [`Machine::to_ron`] gives the equivalent RON.
    ///
    /// [`Semantics::Reference`]: crate::Semantics::Reference
    /// [`Semantics::AsCommented`]: crate::Semantics::AsCommented
    pub fn from_reference_str(src: &str, origin: &str, options: &ImportOptions) -> Result<Machine, Error> {
        crate::locate::decode(src.as_bytes(), origin)?;
        let spec = crate::reference::import(src, origin, options)?;
        let def = compile::compile(spec, &Locator::new(origin, None))?;
        Ok(Machine { def: Arc::new(def) })
    }

    /// Loads a machine from RON text; `origin` names it in errors (a file name, or e.g. `<inline>`).
    pub fn from_ron_str(src: &str, origin: &str) -> Result<Machine, Error> {
        spec::restart_text_numbering();
        let parsed: Result<MachineSpec, ron::error::SpannedError> = ron::Options::default().from_str(src);
        let spec = parsed.map_err(|e| {
            let kind = match e.code {
                ron::Error::NoSuchStructField { .. } => ErrorKind::UnknownField,
                ron::Error::MissingStructField { .. } => ErrorKind::MissingField,
                ron::Error::DuplicateStructField { .. } => ErrorKind::DuplicateName,
                _ => ErrorKind::RonSyntax,
            };
            let position = crate::locate::Position {
                line: e.span.start.line,
                column: e.span.start.col,
            };
            Error::new(kind, origin, Some(position), None, e.code.to_string())
        })?;
        let def = compile::compile(spec, &Locator::new(origin, Some(src)))?;
        Ok(Machine { def: Arc::new(def) })
    }

    /// The machine's structure: phases, rules and terminals with their guards' source text, for tools
    /// that reason over the machine (value iteration, product MDPs, drawings).
    pub fn graph(&self) -> Graph<'_> {
        let d = &*self.def;
        Graph {
            initial: d.initial,
            phases: d
                .phases
                .iter()
                .enumerate()
                .map(|(p, phase)| GraphPhase {
                    name: &phase.name,
                    terms: phase.terms.iter().map(|t| (t.name.as_str(), t.weight)).collect(),
                    on_enter: phase.on_enter,
                    has_potential: phase.potential.is_some(),
                    automatic_potential: d.automatic_potentials.as_ref().map(|v| v[p]),
                    rules: &phase.rules,
                    terminals: &phase.terminals,
                })
                .collect(),
            rules: d
                .rules
                .iter()
                .map(|r| GraphRule {
                    name: &r.name,
                    kind: r.kind,
                    from: &r.from,
                    to: r.to,
                    guard: &r.guard_text,
                    dwell: r.dwell,
                    bonus: r.bonus,
                })
                .collect(),
            terminals: d
                .terminals
                .iter()
                .map(|t| GraphTerminal {
                    name: &t.name,
                    kind: t.kind,
                    guard: &t.guard_text,
                    reward: t.reward,
                    phases: &t.phases,
                })
                .collect(),
        }
    }

    /// With `shaping: Automatic(...)`: each phase's potential Phi(u) = -v(u) (indexed like
    /// [`Machine::phase_names`]).
    pub fn automatic_potentials(&self) -> Option<&[f64]> {
        self.def.automatic_potentials.as_deref()
    }

    /// The index of the phase named `name`.
    pub fn phase_index(&self, name: &str) -> Option<usize> {
        self.def.phases.iter().position(|p| p.name == name)
    }

    /// The machine as RON text; loading it again gives an equal machine.
    pub fn to_ron(&self) -> Result<String, Error> {
        let config = ron::ser::PrettyConfig::new().struct_names(true);
        ron::ser::to_string_pretty(&self.def.spec, config)
            .map_err(|e| Error::new(ErrorKind::RonSyntax, &self.def.origin, None, None, e.to_string()))
    }

    /// Warnings found while loading (unreachable phases, shadowed rules), in file order of discovery.
    pub fn warnings(&self) -> &[Warning] {
        &self.def.warnings
    }

    /// The machine's `name` field (may be empty).
    pub fn name(&self) -> &str {
        self.def.spec.name.as_str()
    }

    /// Where the machine was loaded from.
    pub fn origin(&self) -> &str {
        &self.def.origin
    }

    /// The declared signal names, in file order.
    pub fn signal_names(&self) -> impl ExactSizeIterator<Item = &str> {
        self.def.signals.iter().map(|(name, _)| name.as_str())
    }

    /// The phase names, in file order; phase indices elsewhere refer to this order.
    pub fn phase_names(&self) -> impl ExactSizeIterator<Item = &str> {
        self.def.phases.iter().map(|p| p.name.as_str())
    }

    /// The number of phases.
    pub fn num_phases(&self) -> usize {
        self.def.phases.len()
    }

    /// The index of the initial phase.
    pub fn initial_phase(&self) -> usize {
        self.def.initial
    }

    /// The reward components: term names in order of first appearance (a name shared by several phases
    /// is one component). Per-term vectors are indexed in this order.
    pub fn term_names(&self) -> &[String] {
        &self.def.term_names
    }

    /// The rule names: every phase's transitions in file order, then the fallbacks. Per-rule counts are
    /// indexed in this order.
    pub fn rule_names(&self) -> impl ExactSizeIterator<Item = &str> {
        self.def.rules.iter().map(|r| r.name.as_str())
    }

    /// The terminal condition names, in file order.
    pub fn terminal_names(&self) -> impl ExactSizeIterator<Item = &str> {
        self.def.terminals.iter().map(|t| t.name.as_str())
    }

    /// Whether some phase has a potential (potential-based shaping is on).
    pub fn has_shaping(&self) -> bool {
        self.def.shaping
    }

    /// One line: name, counts, shaping and warnings, as `robobo-lab check` prints it.
    pub fn summary(&self) -> String {
        let d = &self.def;
        let transitions = d.rules.iter().filter(|r| r.kind == RuleKind::Transition).count();
        let fallbacks = d.rules.len() - transitions;
        let name = if self.name().is_empty() {
            String::new()
        } else {
            format!(" \"{}\"", self.name())
        };
        let count = |n: usize, what: &str| format!("{n} {what}{}", if n == 1 { "" } else { "s" });
        format!(
            "{}: machine{name} ok: {}, {} (initial \"{}\"), {}, {}, {}, {}, shaping {}, {}",
            d.origin,
            count(d.signals.len(), "signal"),
            count(d.phases.len(), "phase"),
            d.phases[d.initial].name,
            count(d.term_names.len(), "term"),
            count(transitions, "transition"),
            count(fallbacks, "fallback"),
            count(d.terminals.len(), "terminal"),
            if d.shaping { "on" } else { "off" },
            count(d.warnings.len(), "warning"),
        )
    }

    /// The machine as a Graphviz digraph: phases as boxes (the initial one entered by an arrow from a dot,
    /// phases with their own terminal conditions double-bordered), transitions solid, fallbacks dashed,
    /// each edge labelled with its rule name, guard, dwell and bonus.
    pub fn to_dot(&self) -> String {
        let d = &self.def;
        let mut out = String::new();
        let _ = writeln!(out, "digraph \"{}\" {{", escape(self.name()));
        out.push_str("  rankdir=LR;\n  node [shape=box, style=rounded, fontname=\"Helvetica\"];\n");
        out.push_str("  edge [fontname=\"Helvetica\", fontsize=10];\n");
        out.push_str("  start [shape=point, label=\"\"];\n");
        for (p, phase) in d.phases.iter().enumerate() {
            let own: Vec<&str> = phase
                .terminals
                .iter()
                .filter(|&&t| !d.terminals[t].phases.is_empty())
                .map(|&t| d.terminals[t].name.as_str())
                .collect();
            let mut label = phase.name.clone();
            for term in &phase.terms {
                let _ = write!(label, "\n{} {:+}", term.name, term.weight);
            }
            if phase.on_enter != 0.0 {
                let _ = write!(label, "\non enter {:+}", phase.on_enter);
            }
            if phase.potential.is_some() {
                label.push_str("\npotential");
            }
            for name in &own {
                let _ = write!(label, "\nends: {name}");
            }
            let border = if own.is_empty() { "" } else { ", peripheries=2" };
            let _ = writeln!(out, "  p{p} [label=\"{}\"{border}];", escape(&label));
        }
        let _ = writeln!(out, "  start -> p{};", d.initial);
        for rule in &d.rules {
            let mut label = format!("{}\n{}", rule.name, rule.guard_text);
            if rule.dwell > 1 {
                let _ = write!(label, "\ndwell {}", rule.dwell);
            }
            if rule.bonus != 0.0 {
                let _ = write!(label, "\nbonus {:+}", rule.bonus);
            }
            let style = if rule.kind == RuleKind::Fallback {
                ", style=dashed"
            } else {
                ""
            };
            for from in &rule.from {
                let _ = writeln!(
                    out,
                    "  p{from} -> p{} [label=\"{}\"{style}];",
                    rule.to,
                    escape(&label)
                );
            }
        }
        let global: Vec<String> = d
            .terminals
            .iter()
            .filter(|t| t.phases.is_empty())
            .map(|t| {
                let kind = if t.kind == TerminalKind::Terminated {
                    "terminated"
                } else {
                    "truncated"
                };
                format!("{} ({kind})", t.name)
            })
            .collect();
        if !global.is_empty() {
            let _ = writeln!(
                out,
                "  terminals [shape=note, label=\"in every phase:\\n{}\"];",
                escape(&global.join("\n"))
            );
        }
        out.push_str("}\n");
        out
    }
}

/// The bytes of a machine file.
fn read(path: &Path, origin: &str) -> Result<Vec<u8>, Error> {
    std::fs::read(path).map_err(|e| {
        Error::new(
            ErrorKind::Io,
            origin,
            None,
            None,
            format!("cannot read the file: {e}"),
        )
    })
}

/// Whether `origin` names a file in the reference's text format (`.txt`).
pub(crate) fn is_reference_file(origin: &str) -> bool {
    Path::new(origin)
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("txt"))
}

/// A machine's structure, from [`Machine::graph`]. Indices refer to the lists of this graph (which are
/// ordered as [`Machine::phase_names`], [`Machine::rule_names`] and [`Machine::terminal_names`]).
/// Produced by the machine only, like [`GraphPhase`], [`GraphRule`] and [`GraphTerminal`]; all four
/// are `#[non_exhaustive]`: a later version may add fields.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct Graph<'a> {
    /// The initial phase's index.
    pub initial: usize,
    /// The phases.
    pub phases: Vec<GraphPhase<'a>>,
    /// Every rule: transitions and fallbacks.
    pub rules: Vec<GraphRule<'a>>,
    /// Every terminal condition.
    pub terminals: Vec<GraphTerminal<'a>>,
}

/// A phase of a [`Graph`].
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct GraphPhase<'a> {
    /// The phase's name.
    pub name: &'a str,
    /// Its terms' names and weights, in file order.
    pub terms: Vec<(&'a str, f64)>,
    /// The bonus paid on entering it.
    pub on_enter: f64,
    /// Whether it has a potential (its own, the machine's, or an automatic one).
    pub has_potential: bool,
    /// Its automatic potential -v(u), with `shaping: Automatic(...)`.
    pub automatic_potential: Option<f64>,
    /// The rules checked from it, in priority order (fallbacks first), as indices into
    /// [`Graph::rules`].
    pub rules: &'a [usize],
    /// The terminal conditions that apply in it, in the order they are checked, as indices into
    /// [`Graph::terminals`].
    pub terminals: &'a [usize],
}

/// A rule of a [`Graph`].
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct GraphRule<'a> {
    /// The rule's name.
    pub name: &'a str,
    /// Transition or fallback.
    pub kind: RuleKind,
    /// The phases it leads from (one for a transition).
    pub from: &'a [usize],
    /// The phase it leads to.
    pub to: usize,
    /// The guard's source text.
    pub guard: &'a str,
    /// Consecutive steps the guard must hold.
    pub dwell: u32,
    /// The bonus it pays (the entered phase's `on_enter` comes on top).
    pub bonus: f64,
}

/// A terminal condition of a [`Graph`].
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct GraphTerminal<'a> {
    /// Its name.
    pub name: &'a str,
    /// Terminated or truncated.
    pub kind: TerminalKind,
    /// The condition's source text.
    pub guard: &'a str,
    /// The reward it pays.
    pub reward: f64,
    /// The phases it applies in; empty: every phase.
    pub phases: &'a [usize],
}

/// Escapes a DOT string: quotes and backslashes, newlines as `\n`.
fn escape(text: &str) -> String {
    text.replace('\\', "\\\\")
        .replace('"', "\\\"")
        .replace('\n', "\\n")
}

impl Serialize for Machine {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        self.def.spec.serialize(serializer)
    }
}

impl<'de> Deserialize<'de> for Machine {
    /// Deserializes and checks a machine; errors have no file position (use [`Machine::from_ron_str`]).
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let spec = MachineSpec::deserialize(deserializer)?;
        let def = compile::compile(spec, &Locator::new("<deserialized>", None))
            .map_err(serde::de::Error::custom)?;
        Ok(Machine { def: Arc::new(def) })
    }
}
