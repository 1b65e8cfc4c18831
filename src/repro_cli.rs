//! The `robobo-lab repro ...` arguments and their dispatch to the studies of `robobo-repro`.

use std::path::PathBuf;

use robobo_repro::{ReproError, Seed000Options, run_seed000};
use robobo_runner::CodeVersion;

/// `robobo-lab repro STUDY`: regenerate a source paper's tables and plots.
#[derive(Debug, clap::Args)]
pub struct ReproArgs {
    /// Which study.
    #[command(subcommand)]
    pub study: ReproStudy,
}

/// The studies.
#[derive(Debug, clap::Subcommand)]
pub enum ReproStudy {
    /// Seed 000: competing rewards combined in one state or split over two, learned by tabular policy
    /// iteration under a fixed practice budget; tables, tests and plots into `--out`.
    Seed000 {
        /// Trials per reward design.
        #[arg(long, default_value_t = 12)]
        trials: usize,
        /// The output directory.
        #[arg(long, default_value = "runs/seed000")]
        out: PathBuf,
        /// Practice budget per trial, in seconds of robot time (the seed's 3 minutes).
        #[arg(long, default_value_t = 180.0)]
        budget: f64,
        /// Seconds of robot time one evaluation of the combined reward costs (the split phases' cost
        /// 0.2 s); set it to 0.2 to remove the cost difference and keep only the reward's shape.
        #[arg(long, default_value_t = 0.4)]
        combined_reward_seconds: f64,
        /// The study's seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Where `tasks/grasp.ron` and `rewards/grasp/*.ron` are.
        #[arg(long, default_value = "scenarios")]
        scenarios: PathBuf,
    },
    /// Seed 001: touching the block with any part or with the front only, a DQN per seed, with and
    /// without the stagnation penalty; episodes to 90% / 80% accuracy, table and plot into `--out`.
    Seed001(robobo_repro::seed001::Seed001Args),
    /// Seed 002: the training-curve, loss and per-seed tables of REPRODUCTION.md from grids' outputs
    /// (`--from runs/paper`, plus side runs); nothing is trained.
    Seed002(robobo_repro::seed002::Seed002Args),
    /// The reference implementation of reward machines' office world: tabular Q-learning, with
    /// automatic shaping, with counterfactual experience (CRM) and both, on task t3 and on four tasks,
    /// 60 seeds; curves normalised by the optimal policy's, beside the published ones, into `--out`.
    RewardMachines(robobo_repro::reward_machines::RewardMachinesArgs),
    /// JIRP on the office world: the reward machine inferred from counterexample episodes while the
    /// policy learns on it (CRM), against CRM on the true machine and Q-learning without a machine;
    /// episodes to the optimal policy, whether the learned machine is the true one, curves, into `--out`.
    Jirp(robobo_repro::jirp::JirpArgs),
    /// Robustness in the pseudo-reality protocol: the `robustness/nominal` and `robustness/randomized`
    /// grids (deployable policies, without and with domain randomization) trained or resumed into `--out`,
    /// then every policy evaluated on robots perturbed one way at a time (IR gain, noise, a dead sensor,
    /// unequal motors, latency, another IR model); tables, plot and page into `--out`.
    Robustness(robobo_repro::robustness::RobustnessArgs),
    /// Push home's reward machine learned from episodes labelled by RF3's guards (centred, held, goal
    /// seen, delivered) and paid by a sparse milestone teacher: the episodes, the inferred machine and
    /// its states against RF3's phases, then DQNs trained with it against RF3 (both with the phase
    /// observed), compared by Welch's t and the F test at 99%, into `--out`.
    LearnedPushHome(robobo_repro::learned_push_home::LearnedPushHomeArgs),
}

/// Runs the study `args` names, recording `code` as the code that ran it, and prints where its files are.
pub fn run_cli(args: &ReproArgs, code: &CodeVersion) -> Result<(), ReproError> {
    match &args.study {
        ReproStudy::Seed001(a) => robobo_repro::seed001::run_cli(a, code)?,
        ReproStudy::RewardMachines(a) => robobo_repro::reward_machines::run_cli(a)?,
        ReproStudy::Jirp(a) => robobo_repro::jirp::run_cli(a)?,
        ReproStudy::Robustness(a) => robobo_repro::robustness::run_cli(a, code)?,
        ReproStudy::LearnedPushHome(a) => robobo_repro::learned_push_home::run_cli(a, code)?,
        ReproStudy::Seed002(a) => {
            for path in robobo_repro::seed002::run_cli(a)? {
                println!("wrote {}", path.display());
            }
        }
        ReproStudy::Seed000 {
            trials,
            out,
            budget,
            combined_reward_seconds,
            seed,
            scenarios,
        } => {
            let mut designs = Seed000Options::default().designs;
            if let Some(combined) = designs.iter_mut().find(|d| d.name == "combined") {
                combined.reward_seconds = *combined_reward_seconds;
            }
            let options = Seed000Options {
                designs,
                trials: *trials,
                budget_seconds: *budget,
                out: out.clone(),
                seed: *seed,
                scenarios: scenarios.clone(),
                ..Seed000Options::default()
            };
            let report = run_seed000(&options)?;
            for d in &report.designs {
                println!(
                    "{:<24} mean {:.3} s  variance {:.4}  intact {}/{}  practice attempts {:.1}",
                    d.design, d.mean, d.variance, d.successes, d.trials, d.mean_attempts
                );
            }
            for c in &report.comparisons {
                println!(
                    "{} vs {}: t {:.3} (p {:.4}), F {:.3} (p {:.4})",
                    c.a, c.b, c.t.statistic, c.t.p_value, c.f.statistic, c.f.p_value
                );
            }
            println!("report: {}", out.join("seed000.md").display());
        }
    }
    Ok(())
}
