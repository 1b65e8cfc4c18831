//! [`BoundMachine`]: a machine bound to an environment's signal order, with its per-episode state.

use crate::compile::{Definition, RuleKind};
use crate::error::{Error, ErrorKind, StepError};
use crate::expr::{SlotKind, Type};
use crate::machine::Machine;
use crate::spec::TerminalKind;

impl Machine {
    /// Binds the machine to an environment whose signals are named `signal_names` (in the order in which
    /// [`BoundMachine::step`] will receive their values), with the learner's discount `gamma` for shaping.
    /// The environment may provide more signals than the machine reads; one it lacks is an error
    /// ([`ErrorKind::MissingSignal`]), and so is a name listed twice ([`ErrorKind::DuplicateSignal`],
    /// naming the signal and both of its indices in `signal_names`), whether the machine reads it or not.
    pub fn bind<S: AsRef<str>>(&self, signal_names: &[S], gamma: f64) -> Result<BoundMachine, Error> {
        BoundMachine::new(self.clone(), signal_names, gamma)
    }
}

/// What one [`BoundMachine::step`] gave. Produced by the machine only; `#[non_exhaustive]`: a later
/// version may add fields.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct StepOutcome<'a> {
    /// The total reward: `terms` summed, plus `bonus`, `terminal_reward` and `shaping`.
    pub reward: f64,
    /// Each reward component's contribution this step (`weight * value`), indexed like
    /// [`Machine::term_names`]; components the phase does not have are 0.
    pub terms: &'a [f64],
    /// The fired rule's bonus plus the entered phase's `on_enter` (0 when no rule fired).
    pub bonus: f64,
    /// The terminal condition's reward (0 when none fired).
    pub terminal_reward: f64,
    /// The potential-based shaping `gamma * Phi(next) - Phi(current)` (0 without potentials).
    pub shaping: f64,
    /// The phase the step started in (whose terms were paid).
    pub phase: usize,
    /// The phase after the step.
    pub next_phase: usize,
    /// The rule that fired, if any.
    pub transition: Option<TransitionTaken<'a>>,
    /// The terminal condition that fired, if any.
    pub termination: Option<Termination<'a>>,
}

impl StepOutcome<'_> {
    /// Whether a `Terminated` condition fired (the task's own end).
    pub fn terminated(&self) -> bool {
        self.termination
            .is_some_and(|t| t.kind == TerminalKind::Terminated)
    }

    /// Whether a `Truncated` condition fired (a time limit).
    pub fn truncated(&self) -> bool {
        self.termination
            .is_some_and(|t| t.kind == TerminalKind::Truncated)
    }
}

/// A rule that fired. Produced by the machine only; `#[non_exhaustive]`: a later version may add fields.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub struct TransitionTaken<'a> {
    /// The rule's index in [`Machine::rule_names`].
    pub rule: usize,
    /// The rule's name.
    pub name: &'a str,
    /// Fallback or transition.
    pub kind: RuleKind,
    /// The phase left.
    pub from: usize,
    /// The phase entered.
    pub to: usize,
}

/// A terminal condition that fired. Produced by the machine only; `#[non_exhaustive]`: a later version
/// may add fields.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub struct Termination<'a> {
    /// Terminated (the task's end) or truncated (a time limit).
    pub kind: TerminalKind,
    /// The terminal condition's name: why the episode ended.
    pub reason: &'a str,
    /// Its index in [`Machine::terminal_names`].
    pub terminal: usize,
}

/// What a step would have given had it started in a given phase (see
/// [`BoundMachine::evaluate_from_every_phase`]). Plain data for a caller's buffer; the same outcome with
/// names and each term's reward is [`BoundMachine::counterfactual`].
///
/// `#[non_exhaustive]`: a later version may add fields, so it is built with [`Counterfactual::new`] (or
/// [`Default`], for a buffer) rather than a struct expression; every field stays public to read and set.
/// To compare outcomes, compare the fields that matter to you (`reward`, `next_phase`, `termination`),
/// since `==` compares every field, including those added later.
///
/// ```
/// use reward_fsm::{Counterfactual, TerminalKind};
///
/// let expected = Counterfactual::new(1.0, 2, Some(TerminalKind::Terminated));
/// assert_eq!((expected.rule, expected.terminal, expected.bonus), (None, None, 0.0));
/// let buffer = vec![Counterfactual::default(); 4]; // for `evaluate_from_every_phase`
/// # assert_eq!(buffer[0], Counterfactual::new(0.0, 0, None));
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[non_exhaustive]
pub struct Counterfactual {
    /// The total reward, as [`StepOutcome::reward`].
    pub reward: f64,
    /// The phase after the step.
    pub next_phase: usize,
    /// The kind of terminal condition that would have fired, if any.
    pub termination: Option<TerminalKind>,
    /// The rule that would have fired, as an index into [`Machine::rule_names`].
    pub rule: Option<usize>,
    /// The terminal condition that would have fired, as an index into [`Machine::terminal_names`].
    pub terminal: Option<usize>,
    /// The fired rule's bonus plus the entered phase's `on_enter` (0 when no rule fires).
    pub bonus: f64,
    /// The terminal condition's reward (0 when none fires).
    pub terminal_reward: f64,
    /// The shaping `gamma * Phi(next) - Phi(current)` (0 without potentials).
    pub shaping: f64,
}

/// A counterfactual outcome with names and each term's reward: what the step given to the last
/// [`BoundMachine::evaluate_from_every_phase`] would have given from one phase. Produced by the machine
/// only; `#[non_exhaustive]`: a later version may add fields.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct CounterfactualOutcome<'a> {
    /// The total reward: `terms` summed, plus `bonus`, `terminal_reward` and `shaping`.
    pub reward: f64,
    /// Each reward component's contribution, indexed like [`Machine::term_names`].
    pub terms: &'a [f64],
    /// The fired rule's bonus plus the entered phase's `on_enter`.
    pub bonus: f64,
    /// The terminal condition's reward.
    pub terminal_reward: f64,
    /// The shaping.
    pub shaping: f64,
    /// The phase it starts from.
    pub phase: usize,
    /// The phase after the step.
    pub next_phase: usize,
    /// The rule that would fire, if any.
    pub transition: Option<TransitionTaken<'a>>,
    /// The terminal condition that would fire, if any.
    pub termination: Option<Termination<'a>>,
}

impl Counterfactual {
    /// An outcome with this total reward, next phase and kind of termination, in which no rule and no
    /// terminal condition is named and the parts (`bonus`, `terminal_reward`, `shaping`) are 0. Set the
    /// other public fields afterwards where they matter.
    pub fn new(reward: f64, next_phase: usize, termination: Option<TerminalKind>) -> Self {
        Counterfactual {
            reward,
            next_phase,
            termination,
            rule: None,
            terminal: None,
            bonus: 0.0,
            terminal_reward: 0.0,
            shaping: 0.0,
        }
    }
}

impl CounterfactualOutcome<'_> {
    /// Whether a `Terminated` condition would fire.
    pub fn terminated(&self) -> bool {
        self.termination
            .is_some_and(|t| t.kind == TerminalKind::Terminated)
    }

    /// Whether a `Truncated` condition would fire.
    pub fn truncated(&self) -> bool {
        self.termination
            .is_some_and(|t| t.kind == TerminalKind::Truncated)
    }
}

/// Per-episode statistics, reset by [`BoundMachine::reset`]. Produced by the machine (or
/// [`Default`]); `#[non_exhaustive]`: a later version may add fields.
#[derive(Debug, Clone, PartialEq, Default)]
#[non_exhaustive]
pub struct EpisodeStats {
    /// Steps taken.
    pub steps: u64,
    /// The undiscounted sum of rewards (everything included).
    pub reward: f64,
    /// Each reward component's sum, indexed like [`Machine::term_names`].
    pub term_sums: Vec<f64>,
    /// Steps started in each phase, indexed like [`Machine::phase_names`].
    pub phase_steps: Vec<u64>,
    /// How often each rule fired, indexed like [`Machine::rule_names`].
    pub rule_counts: Vec<u64>,
    /// Rules fired in all.
    pub transitions: u64,
    /// The sum of bonuses (rule bonuses and on-enter bonuses).
    pub bonus: f64,
    /// The terminal reward received (0 if the episode has not ended through the machine).
    pub terminal_reward: f64,
    /// The sum of the shaping rewards.
    pub shaping: f64,
    /// The kind and index of the terminal condition that ended the episode, if any.
    pub termination: Option<(TerminalKind, usize)>,
}

/// A [`Machine`] bound to an environment's signal names, with the state of the current episode.
/// `Clone + Send`; stepping never allocates.
#[derive(Debug, Clone)]
pub struct BoundMachine {
    machine: Machine,
    gamma: f64,
    /// For machine signal i, its index in the environment's signal slice.
    signal_index: Box<[usize]>,
    /// Whether machine signal i is a boolean (read as value != 0).
    signal_is_bool: Box<[bool]>,
    env_len: usize,
    /// The register file: signals, episode_step, steps_in_phase, slot values.
    regs: Vec<f64>,
    /// The registers of the previous step (for counterfactual potentials).
    prev_regs: Vec<f64>,
    has_prev_regs: bool,
    /// Per slot: the argument's previous value, and the running average (ema slots).
    slot_prev: Vec<f64>,
    slot_ema: Vec<f64>,
    pending_prev: Vec<f64>,
    pending_ema: Vec<f64>,
    slots_primed: bool,
    phase: usize,
    steps_in_phase: u64,
    episode_step: u64,
    dwell: Vec<u32>,
    /// Phi of the current state.
    potential: f64,
    ended: Option<usize>,
    terms: Vec<f64>,
    /// The last counterfactual evaluation: one outcome per phase, and per phase each term's reward
    /// (`phases x terms`, row-major).
    counterfactuals: Vec<Counterfactual>,
    counterfactual_terms: Vec<f64>,
    stats: EpisodeStats,
}

impl BoundMachine {
    pub(crate) fn new<S: AsRef<str>>(machine: Machine, names: &[S], gamma: f64) -> Result<Self, Error> {
        let def = &*machine.def;
        if !(0.0..=1.0).contains(&gamma) {
            return Err(Error::new(
                ErrorKind::InvalidGamma,
                &def.origin,
                None,
                Some("bind".into()),
                format!("gamma must be in [0, 1], found {gamma}"),
            ));
        }
        for (second, name) in names.iter().enumerate() {
            let name = name.as_ref();
            if let Some(first) = names[..second].iter().position(|n| n.as_ref() == name) {
                return Err(Error::new(
                    ErrorKind::DuplicateSignal,
                    &def.origin,
                    None,
                    Some(format!("signal \"{name}\"")),
                    format!(
                        "the environment lists this signal twice, at indices {first} and {second} of the \
                         names given to bind (each name must appear once)"
                    ),
                ));
            }
        }
        let mut signal_index = Vec::with_capacity(def.signals.len());
        for (declared, (name, _)) in def.signals.iter().enumerate() {
            match names.iter().position(|n| n.as_ref() == name) {
                Some(i) => signal_index.push(i),
                None => {
                    let known: Vec<&str> = names.iter().map(AsRef::as_ref).collect();
                    return Err(Error::new(
                        ErrorKind::MissingSignal,
                        &def.origin,
                        def.signal_positions.get(declared).copied().flatten(),
                        Some(format!("signal \"{name}\"")),
                        format!(
                            "the environment does not provide this signal (it provides: {})",
                            if known.is_empty() {
                                "nothing".to_string()
                            } else {
                                known.join(", ")
                            }
                        ),
                    ));
                }
            }
        }
        let registers = def.register_count();
        let slots = def.slots.len();
        let mut bound = BoundMachine {
            gamma,
            signal_index: signal_index.into_boxed_slice(),
            signal_is_bool: def.signals.iter().map(|(_, t)| *t == Type::Bool).collect(),
            env_len: names.len(),
            regs: vec![0.0; registers],
            prev_regs: vec![0.0; registers],
            has_prev_regs: false,
            slot_prev: vec![0.0; slots],
            slot_ema: vec![0.0; slots],
            pending_prev: vec![0.0; slots],
            pending_ema: vec![0.0; slots],
            slots_primed: false,
            phase: def.initial,
            steps_in_phase: 0,
            episode_step: 0,
            dwell: vec![0; def.rules.len()],
            potential: 0.0,
            ended: None,
            terms: vec![0.0; def.term_names.len()],
            counterfactuals: (0..def.phases.len())
                .map(|p| Counterfactual::new(0.0, p, None))
                .collect(),
            counterfactual_terms: vec![0.0; def.phases.len() * def.term_names.len()],
            stats: EpisodeStats::default(),
            machine: machine.clone(),
        };
        let constants =
            bound.machine.def.const_base..bound.machine.def.const_base + bound.machine.def.constants.len();
        bound.regs[constants.clone()].copy_from_slice(&bound.machine.def.constants);
        bound.prev_regs[constants].copy_from_slice(&bound.machine.def.constants);
        bound.reset();
        Ok(bound)
    }

    /// The machine this is bound from.
    pub fn machine(&self) -> &Machine {
        &self.machine
    }

    /// The discount factor used for shaping.
    pub fn gamma(&self) -> f64 {
        self.gamma
    }

    /// The number of phases (the length of the one-hot).
    pub fn num_phases(&self) -> usize {
        self.machine.def.phases.len()
    }

    /// The current phase's index.
    pub fn phase(&self) -> usize {
        self.phase
    }

    /// The current phase's name.
    pub fn phase_name(&self) -> &str {
        &self.machine.def.phases[self.phase].name
    }

    /// Steps taken this episode.
    pub fn episode_step(&self) -> u64 {
        self.episode_step
    }

    /// This episode's statistics so far.
    pub fn episode_stats(&self) -> &EpisodeStats {
        &self.stats
    }

    /// Whether a terminal condition has ended the episode (step fails until reset).
    pub fn has_ended(&self) -> bool {
        self.ended.is_some()
    }

    /// Writes the current phase as a one-hot (1 at the phase, 0 elsewhere) into `out`, which must have
    /// [`BoundMachine::num_phases`] entries. Any float type: `f64` as the rewards, or `f32` as a network's
    /// observation vector.
    pub fn phase_one_hot<F: From<u8> + Copy>(&self, out: &mut [F]) -> Result<(), StepError> {
        if out.len() != self.num_phases() {
            return Err(StepError::PhaseSliceLength {
                expected: self.num_phases(),
                found: out.len(),
            });
        }
        out.fill(F::from(0));
        out[self.phase] = F::from(1);
        Ok(())
    }

    /// Moves the episode to `phase` (to start an episode in a given phase, or to move one), as if a rule
    /// had just entered it but paying nothing: `steps_in_phase` and the dwell counters restart, and with
    /// shaping Phi(current) becomes the new phase's potential on the last signals seen (the previous
    /// step's, or those given to [`Self::reset_with`]; 0 after a plain [`Self::reset`]). Fails after a
    /// terminal condition has ended the episode (reset first) and for an index that is not a phase.
    pub fn set_phase(&mut self, phase: usize) -> Result<(), StepError> {
        if let Some(t) = self.ended {
            return Err(StepError::EpisodeOver {
                terminal: self.terminal_label(t),
            });
        }
        let def = &*self.machine.def;
        if phase >= def.phases.len() {
            return Err(StepError::NoSuchPhase {
                phase,
                phases: def.phases.len(),
            });
        }
        self.phase = phase;
        self.steps_in_phase = 0;
        self.dwell.fill(0);
        self.potential = match (
            &def.phases[phase].potential,
            self.has_prev_regs,
            &def.automatic_potentials,
        ) {
            (_, _, Some(v)) => v[phase],
            (Some(potential), true, None) => potential.eval(&mut self.prev_regs),
            _ => 0.0,
        };
        Ok(())
    }

    /// The outcome from `phase` of the step given to the last [`Self::evaluate_from_every_phase`], with
    /// each term's reward, the rule and the terminal condition by name. Before any evaluation every
    /// outcome is all zeros, staying in its phase.
    pub fn counterfactual(&self, phase: usize) -> Result<CounterfactualOutcome<'_>, StepError> {
        let def = &*self.machine.def;
        let Some(c) = self.counterfactuals.get(phase) else {
            return Err(StepError::NoSuchPhase {
                phase,
                phases: def.phases.len(),
            });
        };
        let n = def.term_names.len();
        let terms = &self.counterfactual_terms[phase * n..(phase + 1) * n];
        Ok(CounterfactualOutcome {
            reward: c.reward,
            terms,
            bonus: c.bonus,
            terminal_reward: c.terminal_reward,
            shaping: c.shaping,
            phase,
            next_phase: c.next_phase,
            transition: c.rule.map(|r| {
                let rule = &def.rules[r];
                TransitionTaken {
                    rule: r,
                    name: &rule.name,
                    kind: rule.kind,
                    from: phase,
                    to: c.next_phase,
                }
            }),
            termination: c.terminal.map(|t| {
                let terminal = &def.terminals[t];
                Termination {
                    kind: terminal.kind,
                    reason: &terminal.name,
                    terminal: t,
                }
            }),
        })
    }

    /// Starts a new episode in the initial phase. The stateful helpers start fresh: on the first step
    /// `prev(e)` is `e` and `delta(e)` is 0; Phi of the starting state is taken as 0 (with automatic
    /// shaping it is the initial phase's potential, a constant).
    pub fn reset(&mut self) {
        let def = &*self.machine.def;
        self.phase = def.initial;
        self.steps_in_phase = 0;
        self.episode_step = 0;
        self.dwell.fill(0);
        // Automatic potentials are constants: Phi of the initial phase needs no signals.
        self.potential = def.automatic_potentials.as_ref().map_or(0.0, |v| v[def.initial]);
        self.ended = None;
        self.slots_primed = false;
        self.has_prev_regs = false;
        // Reuse the vectors: a reset never allocates either.
        let stats = &mut self.stats;
        stats.term_sums.clear();
        stats.term_sums.resize(def.term_names.len(), 0.0);
        stats.phase_steps.clear();
        stats.phase_steps.resize(def.phases.len(), 0);
        stats.rule_counts.clear();
        stats.rule_counts.resize(def.rules.len(), 0);
        stats.steps = 0;
        stats.reward = 0.0;
        stats.transitions = 0;
        stats.bonus = 0.0;
        stats.terminal_reward = 0.0;
        stats.shaping = 0.0;
        stats.termination = None;
    }

    /// Starts a new episode, given the signals of the environment's reset state: `prev` and `delta` on
    /// the first step compare with these, and Phi of the starting state is the initial phase's potential
    /// on them (so that the shaped return telescopes exactly).
    pub fn reset_with(&mut self, values: &[f64]) -> Result<(), StepError> {
        self.reset();
        self.load_signals(values)?;
        let (episode_step, steps_in_phase) = (
            self.machine.def.episode_step_register(),
            self.machine.def.steps_in_phase_register(),
        );
        self.regs[episode_step] = 0.0;
        self.regs[steps_in_phase] = 0.0;
        self.prime_slots();
        self.commit_slots();
        let def = &*self.machine.def;
        if let Some(potential) = &def.phases[self.phase].potential {
            self.potential = potential.eval(&mut self.regs);
        }
        let inputs = def.const_base;
        self.prev_regs[..inputs].copy_from_slice(&self.regs[..inputs]);
        self.has_prev_regs = true;
        Ok(())
    }

    /// Copies the signals the machine reads into the registers, rejecting non-finite ones.
    fn load_signals(&mut self, values: &[f64]) -> Result<(), StepError> {
        if values.len() != self.env_len {
            return Err(StepError::SignalCount {
                expected: self.env_len,
                found: values.len(),
            });
        }
        // Branch-free over the signals; the failing one is looked for only on failure.
        let mut all_finite = true;
        let inputs = self.signal_index.iter().zip(self.signal_is_bool.iter());
        for (reg, (&index, &is_bool)) in self.regs.iter_mut().zip(inputs) {
            let value = values[index];
            all_finite &= value.is_finite();
            *reg = if is_bool {
                f64::from(u8::from(value != 0.0))
            } else {
                value
            };
        }
        if all_finite {
            return Ok(());
        }
        for (i, &index) in self.signal_index.iter().enumerate() {
            let value = values[index];
            if !value.is_finite() {
                return Err(StepError::NonFiniteSignal {
                    name: self.machine.def.signals[i].0.clone(),
                    value,
                });
            }
        }
        Ok(())
    }

    /// Slot values when there is no previous step: prev(e) = e, delta(e) = 0, ema(e) = e.
    fn prime_slots(&mut self) {
        let def = &*self.machine.def;
        let base = def.slot_base();
        for (i, slot) in def.slots.iter().enumerate() {
            let arg = slot.arg.eval(&mut self.regs);
            self.pending_prev[i] = arg;
            self.pending_ema[i] = arg;
            self.regs[base + i] = match slot.kind {
                SlotKind::Delta => 0.0,
                SlotKind::Prev | SlotKind::Ema(_) => arg,
            };
        }
    }

    /// Slot values for this step, kept pending until [`Self::commit_slots`].
    fn compute_slots(&mut self) {
        if !self.slots_primed {
            self.prime_slots();
            return;
        }
        let def = &*self.machine.def;
        let base = def.slot_base();
        for (i, slot) in def.slots.iter().enumerate() {
            let arg = slot.arg.eval(&mut self.regs);
            self.pending_prev[i] = arg;
            self.regs[base + i] = match slot.kind {
                SlotKind::Prev => self.slot_prev[i],
                SlotKind::Delta => arg - self.slot_prev[i],
                SlotKind::Ema(alpha) => {
                    let average = self.slot_ema[i] + alpha * (arg - self.slot_ema[i]);
                    self.pending_ema[i] = average;
                    average
                }
            };
        }
    }

    /// Makes the pending slot state current. A swap, not a copy: every step rewrites all of
    /// `pending_prev` and every ema entry of `pending_ema` (the other entries are never read).
    fn commit_slots(&mut self) {
        std::mem::swap(&mut self.slot_prev, &mut self.pending_prev);
        std::mem::swap(&mut self.slot_ema, &mut self.pending_ema);
        self.slots_primed = true;
    }

    /// Fills the registers for a step from the current phase.
    fn load_step(&mut self, values: &[f64]) -> Result<(), StepError> {
        self.load_signals(values)?;
        let def = &*self.machine.def;
        self.regs[def.episode_step_register()] = (self.episode_step + 1) as f64;
        self.regs[def.steps_in_phase_register()] = (self.steps_in_phase + 1) as f64;
        self.compute_slots();
        Ok(())
    }

    /// Advances the machine by one environment step. `values` are the environment's signals, in the
    /// order of the names given to bind. See the crate documentation for the order of evaluation.
    ///
    /// Errors: a wrong slice length or a non-finite signal leave the machine unchanged; a non-finite
    /// reward (an overflow) ends the episode; stepping an ended episode fails until [`Self::reset`].
    pub fn step(&mut self, values: &[f64]) -> Result<StepOutcome<'_>, StepError> {
        self.step_ending(values, false)
    }

    /// As [`Self::step`], for an environment that says whether this step ends the episode by the task's
    /// own end (`terminated`, Gymnasium's flag; never a time limit): then the state after the step is
    /// terminal and its potential is 0 (Ng, Harada & Russell 1999: Phi(terminal) = 0, without which the
    /// shaping would pay `gamma Phi(s_T)` for ending and change the optimal policy), as it is when one of
    /// the machine's own `Terminated` conditions holds. A truncated episode keeps Phi of its last state
    /// (the learner bootstraps there). The machine does not end itself: the caller resets it.
    pub fn step_ending(
        &mut self,
        values: &[f64],
        environment_terminated: bool,
    ) -> Result<StepOutcome<'_>, StepError> {
        if let Some(t) = self.ended {
            return Err(StepError::EpisodeOver {
                terminal: self.terminal_label(t),
            });
        }
        self.load_step(values)?;
        let def: &Definition = &self.machine.def;
        let start = self.phase;
        let phase = &def.phases[start];

        // One block computes every term, terminal condition and rule guard of the phase.
        let block = &phase.block;
        crate::expr::run(&block.code, &mut self.regs);
        let (term_results, rest) = block.results.split_at(phase.terms.len());
        let (terminal_results, rule_results) = rest.split_at(phase.terminals.len());

        self.terms.fill(0.0);
        let mut term_total = 0.0;
        for (term, &result) in phase.terms.iter().zip(term_results) {
            let contribution = term.weight * self.regs[result as usize];
            self.terms[term.component] += contribution;
            term_total += contribution;
        }

        let mut terminal = None;
        for (&t, &result) in phase.terminals.iter().zip(terminal_results) {
            if self.regs[result as usize] != 0.0 {
                terminal = Some(t);
                break;
            }
        }

        let mut fired = None;
        if terminal.is_none() {
            for (&r, &result) in phase.rules.iter().zip(rule_results) {
                let holds = self.regs[result as usize] != 0.0;
                let count = if holds { self.dwell[r] + 1 } else { 0 };
                self.dwell[r] = count;
                if count >= def.rules[r].dwell {
                    fired = Some(r);
                    break;
                }
            }
        }
        let next = fired.map_or(start, |r| def.rules[r].to);
        let bonus = fired.map_or(0.0, |r| def.rules[r].bonus + def.phases[next].on_enter);
        let terminal_reward = terminal.map_or(0.0, |t| def.terminals[t].reward);
        let terminated = terminal.is_some_and(|t| def.terminals[t].kind == TerminalKind::Terminated);

        let mut shaping = 0.0;
        if def.shaping {
            let next_potential = match (&def.phases[next].potential, terminated || environment_terminated) {
                (Some(potential), false) => potential.eval(&mut self.regs),
                _ => 0.0,
            };
            shaping = self.gamma * next_potential - self.potential;
            self.potential = next_potential;
        }
        let reward = term_total + bonus + terminal_reward + shaping;
        if !reward.is_finite() {
            self.ended = Some(usize::MAX);
            let parts = (term_total, bonus, terminal_reward, shaping, reward);
            return Err(non_finite_part(def, start, &self.regs, parts));
        }

        std::mem::swap(&mut self.slot_prev, &mut self.pending_prev);
        std::mem::swap(&mut self.slot_ema, &mut self.pending_ema);
        self.slots_primed = true;
        if def.shaping {
            // This step's registers become the previous ones (a swap: the next step rewrites every input
            // register, and both files hold the constants).
            std::mem::swap(&mut self.regs, &mut self.prev_regs);
            self.has_prev_regs = true;
        }
        self.episode_step += 1;
        self.steps_in_phase += 1;
        let stats = &mut self.stats;
        stats.steps += 1;
        stats.reward += reward;
        for (sum, term) in stats.term_sums.iter_mut().zip(&self.terms) {
            *sum += term;
        }
        stats.phase_steps[start] += 1;
        stats.bonus += bonus;
        stats.terminal_reward += terminal_reward;
        stats.shaping += shaping;
        if let Some(r) = fired {
            stats.rule_counts[r] += 1;
            stats.transitions += 1;
            self.dwell.fill(0);
            self.phase = next;
            self.steps_in_phase = 0;
        }
        if let Some(t) = terminal {
            stats.termination = Some((def.terminals[t].kind, t));
            self.ended = Some(t);
        }
        Ok(StepOutcome {
            reward,
            terms: &self.terms,
            bonus,
            terminal_reward,
            shaping,
            phase: start,
            next_phase: next,
            transition: fired.map(|r| {
                let rule = &def.rules[r];
                TransitionTaken {
                    rule: r,
                    name: &rule.name,
                    kind: rule.kind,
                    from: start,
                    to: next,
                }
            }),
            termination: terminal.map(|t| {
                let terminal = &def.terminals[t];
                Termination {
                    kind: terminal.kind,
                    reason: &terminal.name,
                    terminal: t,
                }
            }),
        })
    }

    fn terminal_label(&self, t: usize) -> String {
        match self.machine.def.terminals.get(t) {
            Some(terminal) => terminal.name.clone(),
            None => "non-finite reward".to_string(),
        }
    }

    /// For counterfactual experience (CRM): what this step would give from every phase, written to `out`
    /// (one entry per phase). Call it *before* [`Self::step`] with the same values; it does not change
    /// the machine. The current phase gives exactly what `step` will give; any other phase is evaluated as
    /// if just entered: `steps_in_phase` = 1 and no dwell accumulated (a rule with dwell > 1 does not fire),
    /// with its potential on the previous step's signals as Phi(current) (0 before any step after a plain
    /// `reset`). The stateful helpers do not depend on the phase and are shared.
    ///
    /// Errors as [`Self::step`]: after a terminal condition has ended the episode it fails with
    /// [`StepError::EpisodeOver`] until [`Self::reset`]; a wrong slice length leaves the machine unchanged.
    pub fn evaluate_from_every_phase(
        &mut self,
        values: &[f64],
        out: &mut [Counterfactual],
    ) -> Result<(), StepError> {
        self.evaluate_from_every_phase_ending(values, false, out)
    }

    /// As [`Self::evaluate_from_every_phase`], for a step that the environment says ends the episode
    /// (`terminated`): from every phase the state after it is terminal, with potential 0, as in
    /// [`Self::step_ending`].
    pub fn evaluate_from_every_phase_ending(
        &mut self,
        values: &[f64],
        environment_terminated: bool,
        out: &mut [Counterfactual],
    ) -> Result<(), StepError> {
        if let Some(t) = self.ended {
            return Err(StepError::EpisodeOver {
                terminal: self.terminal_label(t),
            });
        }
        if out.len() != self.num_phases() {
            return Err(StepError::PhaseSliceLength {
                expected: self.num_phases(),
                found: out.len(),
            });
        }
        self.load_step(values)?;
        let def: &Definition = &self.machine.def;
        let sip = def.steps_in_phase_register();
        let actual_sip = self.regs[sip];
        let n_terms = def.term_names.len();
        self.counterfactual_terms.fill(0.0);
        for (u, slot) in out.iter_mut().enumerate() {
            let current = u == self.phase;
            let phase = &def.phases[u];
            let phi_now = match (
                &phase.potential,
                current,
                self.has_prev_regs,
                &def.automatic_potentials,
            ) {
                (_, true, _, _) => self.potential,
                (_, false, _, Some(v)) => v[u],
                (Some(potential), false, true, None) => potential.eval(&mut self.prev_regs),
                _ => 0.0,
            };
            self.regs[sip] = if current { actual_sip } else { 1.0 };
            let block = &phase.block;
            crate::expr::run(&block.code, &mut self.regs);
            let (term_results, rest) = block.results.split_at(phase.terms.len());
            let (terminal_results, rule_results) = rest.split_at(phase.terminals.len());
            let row = &mut self.counterfactual_terms[u * n_terms..(u + 1) * n_terms];
            let mut term_total = 0.0;
            for (term, &result) in phase.terms.iter().zip(term_results) {
                let contribution = term.weight * self.regs[result as usize];
                row[term.component] += contribution;
                term_total += contribution;
            }
            let terminal = phase
                .terminals
                .iter()
                .zip(terminal_results)
                .find(|(_, result)| self.regs[**result as usize] != 0.0)
                .map(|(&t, _)| t);
            let mut next = u;
            let mut rule_fired = None;
            let mut bonus = 0.0;
            let mut terminal_reward = 0.0;
            if let Some(t) = terminal {
                terminal_reward = def.terminals[t].reward;
            } else {
                for (&r, &result) in phase.rules.iter().zip(rule_results) {
                    let rule = &def.rules[r];
                    if self.regs[result as usize] != 0.0 {
                        let accumulated = if current { self.dwell[r] } else { 0 };
                        if accumulated + 1 >= rule.dwell {
                            next = rule.to;
                            bonus = rule.bonus + def.phases[next].on_enter;
                            rule_fired = Some(r);
                            break;
                        }
                    }
                }
            }
            let kind = terminal.map(|t| def.terminals[t].kind);
            let mut shaping = 0.0;
            if def.shaping {
                let phi_next = match (&def.phases[next].potential, kind) {
                    _ if environment_terminated => 0.0,
                    (Some(potential), None | Some(TerminalKind::Truncated)) => potential.eval(&mut self.regs),
                    _ => 0.0,
                };
                shaping = self.gamma * phi_next - phi_now;
            }
            *slot = Counterfactual {
                reward: term_total + bonus + terminal_reward + shaping,
                next_phase: next,
                termination: kind,
                rule: rule_fired,
                terminal,
                bonus,
                terminal_reward,
                shaping,
            };
        }
        self.counterfactuals.copy_from_slice(out);
        self.regs[sip] = actual_sip;
        Ok(())
    }
}

/// Which part of a step's reward is not finite (the error path of [`BoundMachine::step`]).
fn non_finite_part(
    def: &Definition,
    phase: usize,
    regs: &[f64],
    (terms, bonus, terminal, shaping, reward): (f64, f64, f64, f64, f64),
) -> StepError {
    let phase = &def.phases[phase];
    if !terms.is_finite() {
        // The registers still hold this step's term values.
        for (term, &result) in phase.terms.iter().zip(&phase.block.results) {
            let value = term.weight * regs[result as usize];
            if !value.is_finite() {
                return StepError::NonFiniteReward {
                    part: format!("term \"{}\" in phase \"{}\"", term.name, phase.name),
                    value,
                };
            }
        }
        return StepError::NonFiniteReward {
            part: format!("the terms of phase \"{}\"", phase.name),
            value: terms,
        };
    }
    let (part, value) = if !shaping.is_finite() {
        ("the shaping (a potential)", shaping)
    } else if !bonus.is_finite() {
        ("the bonus", bonus)
    } else if !terminal.is_finite() {
        ("the terminal reward", terminal)
    } else {
        ("the step", reward)
    };
    StepError::NonFiniteReward {
        part: part.to_string(),
        value,
    }
}
