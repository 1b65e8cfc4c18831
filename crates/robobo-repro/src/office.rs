//! The office world of the reference implementation of reward machines (Toro Icarte et al., JAIR 2022,
//! `envs/grids/office_world.py`), reimplemented from its behaviour, and its composition with reward-fsm's
//! machines into a finite MDP for agent's Q-learner ([`OfficeTask`]), with counterfactual experience.
//!
//! The world: a 12 x 9 grid (x to the right, y up) of twelve 3 x 3 rooms. Moving out of the grid or
//! across a room's wall leaves the agent in place; the doors are between horizontally adjacent rooms in
//! rows y = 1 and 7, between vertically adjacent rooms across y = 5 | 6 in columns x = 1, 4, 7, 10, and
//! across y = 2 | 3 in columns x = 1 and 10. The agent starts at (2, 1). Cells carry the propositions
//! `a` (1, 1), `b` (1, 7), `c` (10, 7), `d` (10, 1), `e` mail (7, 4), `f` coffee (8, 2) and (3, 6),
//! `g` office (4, 4), and `n` a decoration at (4, 1), (7, 1), (4, 7), (7, 7), (1, 4), (10, 4). The
//! labels a step emits are those of the cell it ends in. Actions: 0 up, 1 right, 2 down, 3 left.

use agent::{CounterfactualMdp, Experience, FiniteMdp, MdpStep, TabularModel, policy_iteration};
use reward_fsm::{BoundMachine, Counterfactual, ImportOptions, Machine, Semantics, StepError};

use crate::error::ReproError;

/// The office world's map.
#[derive(Debug, Clone, Copy, Default)]
pub struct OfficeWorld;

/// The number of columns.
pub const WIDTH: usize = 12;
/// The number of rows.
pub const HEIGHT: usize = 9;
/// The number of cells.
pub const CELLS: usize = WIDTH * HEIGHT;
/// The number of actions (up, right, down, left).
pub const ACTIONS: usize = 4;
/// The propositions, in the order of the signals [`OfficeWorld::signals`] writes.
pub const PROPOSITIONS: [&str; 8] = ["a", "b", "c", "d", "e", "f", "g", "n"];
/// The start cell `(x, y)`.
pub const START: (usize, usize) = (2, 1);

/// The labelled cells: `(x, y, proposition)`.
const OBJECTS: [(usize, usize, char); 14] = [
    (1, 1, 'a'),
    (1, 7, 'b'),
    (10, 7, 'c'),
    (10, 1, 'd'),
    (7, 4, 'e'),
    (8, 2, 'f'),
    (3, 6, 'f'),
    (4, 4, 'g'),
    (4, 1, 'n'),
    (7, 1, 'n'),
    (4, 7, 'n'),
    (7, 7, 'n'),
    (1, 4, 'n'),
    (10, 4, 'n'),
];

impl OfficeWorld {
    /// The index of cell `(x, y)`: `x * HEIGHT + y`.
    pub fn cell(x: usize, y: usize) -> usize {
        x * HEIGHT + y
    }

    /// The cell `(x, y)` of an index.
    pub fn coordinates(cell: usize) -> (usize, usize) {
        (cell / HEIGHT, cell % HEIGHT)
    }

    /// The start cell's index.
    pub fn start() -> usize {
        Self::cell(START.0, START.1)
    }

    /// The cell after `action` (0 up, 1 right, 2 down, 3 left) from `cell`; an action outside `0..4`,
    /// a move out of the grid or through a wall stays.
    pub fn next(cell: usize, action: usize) -> usize {
        let (x, y) = Self::coordinates(cell);
        let target = match action {
            0 if y + 1 < HEIGHT => (x, y + 1),
            1 if x + 1 < WIDTH => (x + 1, y),
            2 if y > 0 => (x, y - 1),
            3 if x > 0 => (x - 1, y),
            _ => return cell,
        };
        let (tx, ty) = target;
        let crosses_columns = x / 3 != tx / 3;
        let crosses_rows = y / 3 != ty / 3;
        let door = if crosses_columns {
            y == 1 || y == 7
        } else if crosses_rows {
            // Between the rows of rooms: y = 5 | 6 in four columns, y = 2 | 3 in two.
            let upper = y.max(ty);
            (upper == 6 && [1, 4, 7, 10].contains(&x)) || (upper == 3 && (x == 1 || x == 10))
        } else {
            true
        };
        if door { Self::cell(tx, ty) } else { cell }
    }

    /// The proposition of `cell`, if it has one.
    pub fn label(cell: usize) -> Option<char> {
        let (x, y) = Self::coordinates(cell);
        OBJECTS
            .iter()
            .find(|&&(ox, oy, _)| (ox, oy) == (x, y))
            .map(|&(_, _, p)| p)
    }

    /// The signal values of `cell` in [`PROPOSITIONS`] order: 1 for its proposition, 0 elsewhere.
    pub fn signals(cell: usize) -> [f64; 8] {
        let mut values = [0.0; 8];
        if let Some(p) = Self::label(cell) {
            for (v, name) in values.iter_mut().zip(PROPOSITIONS) {
                *v = f64::from(u8::from(name.starts_with(p)));
            }
        }
        values
    }
}

/// The reference's office machines (`t1` coffee to the office, `t2` mail to the office, `t3` both to the
/// office, `t4` a, b, c, d in order), the copies kept as reward-fsm's test data.
pub const OFFICE_MACHINES: [(&str, &str); 4] = [
    (
        "t1",
        include_str!("../../../crates/reward-fsm/tests/reference/office/t1.txt"),
    ),
    (
        "t2",
        include_str!("../../../crates/reward-fsm/tests/reference/office/t2.txt"),
    ),
    (
        "t3",
        include_str!("../../../crates/reward-fsm/tests/reference/office/t3.txt"),
    ),
    (
        "t4",
        include_str!("../../../crates/reward-fsm/tests/reference/office/t4.txt"),
    ),
];

/// Imports an office machine by name (`t1` ... `t4`) with the reference's semantics, with automatic
/// shaping of discount `shaping` when given.
pub fn office_machine(name: &str, shaping: Option<f64>) -> Result<Machine, ReproError> {
    let (_, text) = OFFICE_MACHINES
        .iter()
        .find(|(n, _)| *n == name)
        .ok_or_else(|| ReproError::Options(format!("no office machine {name:?} (t1, t2, t3, t4)")))?;
    let options = ImportOptions::default()
        .with_semantics(Semantics::Reference)
        .with_automatic_shaping(shaping);
    Ok(Machine::from_reference_str(
        text,
        &format!("office/{name}.txt"),
        &options,
    )?)
}

/// The office world under one or several machines, as a finite MDP: the state is the cell and the
/// active machine's phase, numbered `cell * num_phases + offset(machine) + phase` where the phases of all
/// machines are numbered one after the other (the reference's one-hot over every machine's states). Each
/// episode takes the next machine in turn (the reference's `RewardMachineEnv.reset`); the reward is the
/// machine's (shaped when the machine has automatic shaping). With counterfactuals on, every step also
/// evaluates the step from every phase of every machine ([`CounterfactualMdp`]).
///
/// With a hidden machine ([`OfficeTask::with_hidden`]) the environment's own rewards and ends come from
/// it rather than from the agent's machines (the agent's machine is then a hypothesis, as in JIRP): each
/// episode's labels, hidden rewards and ends are recorded ([`OfficeTask::trace`]) and checked against
/// what the agent's machine said ([`OfficeTask::explained`]).
#[derive(Debug, Clone)]
pub struct OfficeTask {
    machines: Vec<BoundMachine>,
    offsets: Vec<usize>,
    num_phases: usize,
    counterfactual: bool,
    active: usize,
    episodes: u64,
    cell: usize,
    buffers: Vec<Vec<Counterfactual>>,
    experiences: Vec<Experience>,
    unshaped_return: f64,
    hidden: Option<Hidden>,
}

/// The environment's own machine behind an [`OfficeTask`] whose agent learns on another.
#[derive(Debug, Clone)]
struct Hidden {
    machine: BoundMachine,
    /// Whether the agent is paid (and its episodes ended) by the hidden machine; else by its own.
    pays_agent: bool,
    trace: Vec<TraceStep>,
    explained: bool,
}

/// One step of an [`OfficeTask`] episode as the hidden machine saw it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraceStep {
    /// The proposition of the cell the step ended in, if any.
    pub label: Option<char>,
    /// The hidden machine's reward.
    pub reward: f64,
    /// Whether the hidden machine ended the episode.
    pub terminated: bool,
}

impl OfficeTask {
    /// Binds `machines` (each reads some of [`PROPOSITIONS`]) with discount `gamma` for their shaping.
    pub fn new(machines: &[Machine], gamma: f64, counterfactual: bool) -> Result<OfficeTask, ReproError> {
        if machines.is_empty() {
            return Err(ReproError::Options(
                "the office world needs at least one machine".into(),
            ));
        }
        let mut bound = Vec::with_capacity(machines.len());
        let mut offsets = Vec::with_capacity(machines.len());
        let mut num_phases = 0;
        for machine in machines {
            let b = machine.bind(&PROPOSITIONS, gamma)?;
            offsets.push(num_phases);
            num_phases += b.num_phases();
            bound.push(b);
        }
        let buffers = bound
            .iter()
            .map(|b| vec![Counterfactual::default(); b.num_phases()])
            .collect();
        Ok(OfficeTask {
            machines: bound,
            offsets,
            num_phases,
            counterfactual,
            active: 0,
            episodes: 0,
            cell: OfficeWorld::start(),
            buffers,
            experiences: Vec::with_capacity(num_phases),
            unshaped_return: 0.0,
            hidden: None,
        })
    }

    /// The same task with the environment's rewards and ends coming from `hidden` (unshaped). With
    /// `pays_agent` the agent is paid by it too and the agent's machines only give the state's phase
    /// (Q-learning that ignores the machine's reward: with a one-phase machine, learning without a
    /// machine); without, the agent is paid by its own machine and an episode ends when either machine
    /// ends it.
    ///
    /// # Errors
    /// [`ReproError::Options`] for `pays_agent` on a task with counterfactuals (those are paid by the
    /// agent's machines); a machine that does not bind to [`PROPOSITIONS`].
    pub fn with_hidden(mut self, hidden: &Machine, pays_agent: bool) -> Result<OfficeTask, ReproError> {
        if pays_agent && self.counterfactual {
            return Err(ReproError::Options(
                "an office task paid by its hidden machine cannot learn from counterfactuals".into(),
            ));
        }
        self.hidden = Some(Hidden {
            machine: hidden.bind(&PROPOSITIONS, 0.9)?,
            pays_agent,
            trace: Vec::with_capacity(1024),
            explained: true,
        });
        Ok(self)
    }

    /// The current episode's steps as the hidden machine saw them (empty without one).
    pub fn trace(&self) -> &[TraceStep] {
        self.hidden.as_ref().map_or(&[], |h| &h.trace)
    }

    /// Whether the agent's machine paid every step of the current episode as the hidden machine did
    /// (within 1e-9) and ended it where the hidden one did (true without a hidden machine).
    pub fn explained(&self) -> bool {
        self.hidden.as_ref().is_none_or(|h| h.explained)
    }

    /// The phases of all machines together.
    pub fn num_phases(&self) -> usize {
        self.num_phases
    }

    /// The machine of the current episode (index into the machines given).
    pub fn active(&self) -> usize {
        self.active
    }

    /// The current episode's return without shaping (what the reference's `Monitor` logs).
    pub fn unshaped_return(&self) -> f64 {
        self.unshaped_return
    }

    fn state(&self, cell: usize, machine: usize, phase: usize) -> usize {
        cell * self.num_phases + self.offsets[machine] + phase
    }
}

impl FiniteMdp for OfficeTask {
    type Error = StepError;

    fn num_states(&self) -> usize {
        CELLS * self.num_phases
    }

    fn num_actions(&self) -> usize {
        ACTIONS
    }

    fn reset(&mut self, _seed: u64) -> Result<usize, StepError> {
        // The world is deterministic; the seed has nothing to choose.
        self.active = (self.episodes % self.machines.len() as u64) as usize;
        self.episodes += 1;
        self.cell = OfficeWorld::start();
        self.unshaped_return = 0.0;
        for machine in &mut self.machines {
            machine.reset();
        }
        if let Some(hidden) = &mut self.hidden {
            hidden.machine.reset();
            hidden.trace.clear();
            hidden.explained = true;
        }
        let phase = self.machines[self.active].phase();
        Ok(self.state(self.cell, self.active, phase))
    }

    fn step(&mut self, action: usize) -> Result<MdpStep, StepError> {
        let from = self.cell;
        self.cell = OfficeWorld::next(from, action);
        let signals = OfficeWorld::signals(self.cell);
        if self.counterfactual {
            self.experiences.clear();
            for (m, (machine, buffer)) in self.machines.iter_mut().zip(&mut self.buffers).enumerate() {
                machine.evaluate_from_every_phase(&signals, buffer)?;
                let offset = self.offsets[m];
                for (u, c) in buffer.iter().enumerate() {
                    self.experiences.push(Experience {
                        state: from * self.num_phases + offset + u,
                        reward: c.reward,
                        next_state: self.cell * self.num_phases + offset + c.next_phase,
                        done: c.termination.is_some(),
                    });
                }
            }
        }
        let outcome = self.machines[self.active].step(&signals)?;
        let (mut reward, shaping, next_phase) = (outcome.reward, outcome.shaping, outcome.next_phase);
        let mut done = outcome.termination.is_some();
        match &mut self.hidden {
            None => self.unshaped_return += reward - shaping,
            Some(hidden) => {
                let truth = hidden.machine.step(&signals)?;
                let (true_reward, ended) = (truth.reward, truth.termination.is_some());
                let same = (true_reward - reward).abs() <= 1e-9 * 1f64.max(true_reward.abs());
                hidden.explained &= same && ended == done;
                hidden.trace.push(TraceStep {
                    label: OfficeWorld::label(self.cell),
                    reward: true_reward,
                    terminated: ended,
                });
                self.unshaped_return += true_reward;
                if hidden.pays_agent {
                    reward = true_reward;
                    done = ended;
                } else {
                    done |= ended;
                }
            }
        }
        Ok(MdpStep {
            state: self.state(self.cell, self.active, next_phase),
            reward,
            done,
            cost: 1.0,
        })
    }
}

impl CounterfactualMdp for OfficeTask {
    fn counterfactuals(&self) -> &[Experience] {
        &self.experiences
    }
}

/// The optimal policy of one machine on the office world and its average reward per step under
/// epsilon-greedy exploration (the normaliser of the reference's `export_results.py`).
#[derive(Debug, Clone, PartialEq)]
pub struct Optimal {
    /// `v*` of the start state.
    pub start_value: f64,
    /// The greedy policy's episode length from the start (steps to the end, no exploration).
    pub greedy_steps: u64,
    /// The expected `reward / length` of an episode under epsilon-greedy exploration around the optimal
    /// policy, with the time limit, computed exactly.
    pub arps: f64,
    /// The standard deviation of one episode's `reward / length` (the Monte Carlo error of an estimate
    /// from `k` episodes is `arps_sd / sqrt(k)`).
    pub arps_sd: f64,
}

/// Computes [`Optimal`] for `machine` (unshaped) exactly on the product MDP of world x phases: the model
/// (deterministic, so one recorded transition per state and action is exact) solved by agent's policy
/// iteration; greedy actions chosen as the reference's `value_iteration` does (the highest-index action
/// among those of maximal value); then the distribution over product states propagated step by step for
/// `max_steps` steps under epsilon-greedy, adding `P(the episode ends at step t) * reward / t`.
///
/// Exact only for machines that pay on the step that ends the episode and nowhere else (every office
/// machine); another machine is refused.
pub fn optimal_arps(
    machine: &Machine,
    gamma: f64,
    epsilon: f64,
    max_steps: u64,
) -> Result<Optimal, ReproError> {
    let mut bound = machine.bind(&PROPOSITIONS, gamma)?;
    bound.reset();
    let phases = bound.num_phases();
    // What a step entering a cell gives from every phase depends only on the cell's label.
    let mut outcomes = Vec::with_capacity(CELLS);
    for cell in 0..CELLS {
        let mut out = vec![Counterfactual::default(); phases];
        bound.evaluate_from_every_phase(&OfficeWorld::signals(cell), &mut out)?;
        outcomes.push(out);
    }
    let n = CELLS * phases;
    let transition = |s: usize, a: usize| -> (Option<usize>, f64) {
        let (cell, u) = (s / phases, s % phases);
        let next = OfficeWorld::next(cell, a);
        let c = &outcomes[next][u];
        let end = c.termination.is_some();
        ((!end).then_some(next * phases + c.next_phase), c.reward)
    };
    let mut model = TabularModel::new(n, ACTIONS)?;
    for s in 0..n {
        for a in 0..ACTIONS {
            let (next, reward) = transition(s, a);
            if next.is_some() && reward != 0.0 {
                return Err(ReproError::Options(format!(
                    "machine {}: a step that does not end the episode pays {reward}; the exact \
                     average reward per step is computed only for machines that pay at the end",
                    machine.name()
                )));
            }
            model.record(s, a, reward, next)?;
        }
    }
    let policy = policy_iteration(&model, gamma, 1000)?;
    let q = |s: usize, a: usize| {
        let (next, reward) = transition(s, a);
        reward + next.map_or(0.0, |n| gamma * policy.values[n])
    };
    let greedy: Vec<usize> = (0..n)
        .map(|s| {
            let best = (0..ACTIONS).map(|a| q(s, a)).fold(f64::NEG_INFINITY, f64::max);
            (0..ACTIONS)
                .rev()
                .find(|&a| q(s, a) >= best - 1e-12 * (1.0 + best.abs()))
                .unwrap_or(0)
        })
        .collect();
    let start = OfficeWorld::start() * phases + machine.initial_phase();
    let mut greedy_steps = 0;
    let mut s = start;
    while greedy_steps < max_steps {
        greedy_steps += 1;
        match transition(s, greedy[s]).0 {
            Some(next) => s = next,
            None => break,
        }
    }
    let mut mass = vec![0.0; n];
    let mut next_mass = vec![0.0; n];
    mass[start] = 1.0;
    let (mut arps, mut second_moment) = (0.0, 0.0);
    for t in 1..=max_steps {
        next_mass.fill(0.0);
        for s in 0..n {
            let m = mass[s];
            if m == 0.0 {
                continue;
            }
            for a in 0..ACTIONS {
                let p = epsilon / ACTIONS as f64 + if a == greedy[s] { 1.0 - epsilon } else { 0.0 };
                match transition(s, a) {
                    (Some(next), _) => next_mass[next] += m * p,
                    (None, reward) => {
                        let per_step = reward / t as f64;
                        arps += m * p * per_step;
                        second_moment += m * p * per_step * per_step;
                    }
                }
            }
        }
        std::mem::swap(&mut mass, &mut next_mass);
    }
    Ok(Optimal {
        start_value: policy.values[start],
        greedy_steps,
        arps,
        arps_sd: (second_moment - arps * arps).max(0.0).sqrt(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn walls_doors_and_labels_are_the_reference_map() {
        let at = OfficeWorld::cell;
        // Inside a room every move works; the grid's edge stops.
        assert_eq!(OfficeWorld::next(at(1, 1), 0), at(1, 2));
        assert_eq!(OfficeWorld::next(at(0, 0), 3), at(0, 0));
        assert_eq!(OfficeWorld::next(at(0, 0), 2), at(0, 0));
        assert_eq!(OfficeWorld::next(at(11, 8), 0), at(11, 8));
        // Horizontal doors in rows 1 and 7 only.
        assert_eq!(OfficeWorld::next(at(2, 1), 1), at(3, 1));
        assert_eq!(OfficeWorld::next(at(3, 7), 3), at(2, 7));
        assert_eq!(OfficeWorld::next(at(2, 4), 1), at(2, 4));
        assert_eq!(OfficeWorld::next(at(8, 0), 1), at(8, 0));
        // Vertical doors: 5 | 6 in columns 1, 4, 7, 10; 2 | 3 in columns 1 and 10.
        assert_eq!(OfficeWorld::next(at(4, 5), 0), at(4, 6));
        assert_eq!(OfficeWorld::next(at(7, 6), 2), at(7, 5));
        assert_eq!(OfficeWorld::next(at(5, 5), 0), at(5, 5));
        assert_eq!(OfficeWorld::next(at(1, 2), 0), at(1, 3));
        assert_eq!(OfficeWorld::next(at(10, 3), 2), at(10, 2));
        assert_eq!(OfficeWorld::next(at(4, 2), 0), at(4, 2));
        // The cells that are open both ways: every door counted once per direction.
        let mut open = 0;
        for cell in 0..CELLS {
            for a in 0..ACTIONS {
                let next = OfficeWorld::next(cell, a);
                if next != cell {
                    open += 1;
                    // Doors and room moves are symmetric.
                    assert_eq!(OfficeWorld::next(next, (a + 2) % 4), cell);
                }
            }
        }
        // 12 rooms x 12 adjacent pairs x 2 directions, plus 2 directions through each of the 12 doors
        // (6 horizontal, 4 across y = 5 | 6, 2 across y = 2 | 3).
        assert_eq!(open, 12 * 12 * 2 + 2 * (6 + 4 + 2));
        assert_eq!(OfficeWorld::label(at(7, 4)), Some('e'));
        assert_eq!(OfficeWorld::label(at(3, 6)), Some('f'));
        assert_eq!(OfficeWorld::label(at(2, 1)), None);
        assert_eq!(
            OfficeWorld::signals(at(4, 4)),
            [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0]
        );
        assert_eq!(
            OfficeWorld::signals(at(10, 4)),
            [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]
        );
    }
}
