//! The report end to end on a synthetic grid: summary files, decodable PNGs of the promised size, an
//! HTML page whose every link resolves inside the report directory, and byte-identical output whatever
//! the order in which runs finished.

use std::fs;
use std::path::{Path, PathBuf};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use robobo_report::{
    Metric, OVERVIEW_TITLE_HEIGHT, PlotOptions, ReportErrorKind, ReportOptions, RunSeries,
    SUMMARY_CSV_COLUMNS, Secondary, gif_path, write_report,
};

const TASKS: [(&str, &str, &str); 3] = [
    ("avoid", "distance_without_collision", "m"),
    ("collect", "food_collected", "blocks"),
    ("push_home", "delivered", "0/1"),
];
const REWARDS: [&str; 3] = ["ground_truth", "observation", "state_machine"];

/// The reward function that learns best on each task, as in the paper (RF1, RF2, RF3).
fn best_reward(task: &str) -> &'static str {
    match task {
        "avoid" => "ground_truth",
        "collect" => "observation",
        _ => "state_machine",
    }
}

/// Noisy rising learning curves: the best reward of a task climbs to 3, the others to 1.
fn synthetic_runs(seeds: u64, episodes: usize) -> Vec<RunSeries> {
    let mut runs = Vec::new();
    for (task, metric, unit) in TASKS {
        for reward in REWARDS {
            for seed in 0..seeds {
                let mut rng = ChaCha8Rng::seed_from_u64(seed * 1000 + runs.len() as u64);
                let top = if reward == best_reward(task) { 3.0 } else { 1.0 };
                let per_episode: Vec<f64> = (0..episodes)
                    .map(|e| top * e as f64 / episodes as f64 + rng.random_range(-0.3..0.3))
                    .map(|x: f64| x.max(0.0))
                    .collect();
                runs.push(RunSeries {
                    task: task.into(),
                    reward: reward.into(),
                    seed,
                    metric: Metric::new(metric, unit),
                    per_episode,
                    final_metric: top + rng.random_range(-0.2..0.2),
                    secondary: Secondary {
                        collisions_per_episode: seed as f64,
                        can_deliver: task == "push_home",
                        steps_to_deliver: if task == "push_home" {
                            vec![Some(10 + seed as u32), None]
                        } else {
                            vec![None, None]
                        },
                        task_metric: None,
                    },
                    time: None,
                    max_q: Vec::new(),
                });
            }
        }
    }
    runs
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("robobo-report-{name}-{}", std::process::id()));
    let _ = fs::remove_dir_all(&dir);
    dir
}

/// Every `src="..."` and `href="..."` value of the page.
fn links(html: &str) -> Vec<String> {
    let mut found = Vec::new();
    for attribute in ["src=\"", "href=\""] {
        let mut rest = html;
        while let Some(start) = rest.find(attribute) {
            rest = &rest[start + attribute.len()..];
            let end = rest.find('"').unwrap();
            found.push(rest[..end].to_string());
            rest = &rest[end..];
        }
    }
    found.sort();
    found
}

fn png_size(path: &Path) -> (u32, u32) {
    let image = image::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    (image.width(), image.height())
}

#[test]
fn a_synthetic_grid_gives_a_complete_report() {
    let dir = scratch("complete");
    fs::create_dir_all(dir.join("gifs")).unwrap();
    // The runner writes one GIF per cell; here only one exists, so only that one may be linked.
    let gif = image::RgbaImage::from_pixel(8, 8, image::Rgba([200, 30, 30, 255]));
    gif.save(dir.join(gif_path("avoid", "ground_truth"))).unwrap();

    let runs = synthetic_runs(4, 40);
    let files = write_report(&dir, &runs, &ReportOptions::default()).unwrap();

    // summary.csv: the header, then one row per cell, the winners as designed and clear.
    let csv = fs::read_to_string(dir.join("summary.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next().unwrap(), SUMMARY_CSV_COLUMNS.join(","));
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 9);
    let col = |name: &str| SUMMARY_CSV_COLUMNS.iter().position(|c| *c == name).unwrap();
    for row in &rows {
        assert_eq!(row.len(), SUMMARY_CSV_COLUMNS.len(), "{row:?}");
        assert_eq!(row[col("n_seeds")], "4", "four seeds: {row:?}");
        let is_best = row[1] == best_reward(row[0]);
        let unit = TASKS.iter().find(|t| t.0 == row[0]).unwrap().2;
        assert_eq!(row[col("metric_unit")], unit, "{row:?}");
        assert_eq!(
            (row[col("winner")], row[col("clear_winner")]),
            if is_best {
                ("true", "true")
            } else {
                ("false", "false")
            },
            "{row:?}"
        );
        let mean: f64 = row[col("mean")].parse().unwrap();
        let (low, high): (f64, f64) = (
            row[col("ci95_low")].parse().unwrap(),
            row[col("ci95_high")].parse().unwrap(),
        );
        assert!(low <= mean && mean <= high, "{row:?}");
        let expected = if is_best { 3.0 } else { 1.0 };
        assert!((mean - expected).abs() < 0.2, "{row:?}");
    }
    for winner in &files.summary.winners {
        assert_eq!(winner.reward, best_reward(&winner.task));
        assert!(winner.is_clear());
    }
    let md = fs::read_to_string(dir.join("summary.md")).unwrap();
    assert_eq!(md.matches("(winner)").count(), 3);
    assert!(
        md.contains("## avoid: distance without collision (`distance_without_collision`, m)"),
        "{md}"
    );
    // The secondary metrics are rendered from the same summary into both summary.md and report.html:
    // collisions per episode = the mean over seeds 0..4 of `seed`, deliveries only where a block is.
    assert!(md.contains("### push_home"), "{md}");
    assert!(md.contains("| ground_truth | 4 | 1.50 | 4/8 | 12 |"), "{md}");
    assert!(md.contains("| ground_truth | 4 | 1.50 |\n"), "{md}");
    let html = fs::read_to_string(dir.join("report.html")).unwrap();
    assert!(
        html.contains("<tr><td>ground_truth</td><td>4</td><td>1.50</td><td>4/8</td><td>12</td></tr>"),
        "{html}"
    );
    assert!(
        md.contains("ground_truth has the highest mean on avoid (mean "),
        "{md}"
    );
    // Every pair of a task's three reward functions is compared; the best is better than both others.
    let comparisons = fs::read_to_string(dir.join("comparisons.csv")).unwrap();
    assert_eq!(comparisons.lines().count(), 1 + 3 * 3, "{comparisons}");
    assert_eq!(files.summary.comparisons.len(), 9);
    for winner in &files.summary.winners {
        assert_eq!(winner.against.len(), 2);
        assert!(
            winner
                .against
                .iter()
                .all(|c| c.probability_of_improvement == 1.0 && c.paired_seeds == 4)
        );
    }
    assert!(md.contains("| X vs Y | P(X > Y) | 95% CI | better | paired seeds | mean X - Y | 95% CI |"));

    // PNGs decode and have the promised size.
    let options = PlotOptions::default();
    assert_eq!(files.plots.per_task.len(), 3);
    for ((task, path), (expected, _, _)) in files.plots.per_task.iter().zip(TASKS) {
        assert_eq!(task, expected);
        assert_eq!(
            path,
            &dir.join("plots").join(format!("learning_curve_{task}.png"))
        );
        assert_eq!(png_size(path), options.curve_size);
    }
    let (w, h) = options.overview_panel_size;
    assert_eq!(
        png_size(&files.plots.overview),
        (3 * w, 3 * h + OVERVIEW_TITLE_HEIGHT)
    );
    // A performance-profile panel per task, side by side.
    assert_eq!(
        png_size(&files.plots.performance_profiles),
        (3 * (w * 3 / 2), h * 3 / 2 + OVERVIEW_TITLE_HEIGHT)
    );

    // The HTML page links only files that exist inside the report directory, and all of them.
    let html = fs::read_to_string(&files.html).unwrap();
    let mut expected = vec![
        "gifs/avoid__ground_truth.gif".to_string(),
        "plots/learning_curve_avoid.png".to_string(),
        "plots/learning_curve_collect.png".to_string(),
        "plots/learning_curve_push_home.png".to_string(),
        "plots/overview.png".to_string(),
        "plots/performance_profiles.png".to_string(),
        "comparisons.csv".to_string(),
        "summary.csv".to_string(),
        "summary.md".to_string(),
    ];
    expected.sort();
    assert_eq!(links(&html), expected);
    for link in links(&html) {
        assert!(dir.join(&link).is_file(), "{link}");
    }
    assert!(
        !html.contains("http:") && !html.contains("https:") && !html.contains("<script"),
        "{html}"
    );
    for task in ["avoid", "collect", "push_home"] {
        assert!(
            html.contains(&format!(
                "{} has the highest mean on {task} (mean ",
                best_reward(task)
            )),
            "{html}"
        );
    }
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_report_does_not_depend_on_the_order_runs_finished_in() {
    let (first, second) = (scratch("order-a"), scratch("order-b"));
    let runs = synthetic_runs(3, 20);
    let mut shuffled = runs.clone();
    shuffled.reverse();
    shuffled.swap(0, 7);
    let options = ReportOptions {
        bootstrap_seed: 5,
        ..ReportOptions::default()
    };
    write_report(&first, &runs, &options).unwrap();
    write_report(&second, &shuffled, &options).unwrap();
    for file in [
        "summary.csv",
        "summary.md",
        "report.html",
        "plots/learning_curve_avoid.png",
        "plots/learning_curve_collect.png",
        "plots/learning_curve_push_home.png",
        "plots/overview.png",
        "plots/performance_profiles.png",
        "comparisons.csv",
    ] {
        assert!(
            fs::read(first.join(file)).unwrap() == fs::read(second.join(file)).unwrap(),
            "{file} differs"
        );
    }
    fs::remove_dir_all(&first).unwrap();
    fs::remove_dir_all(&second).unwrap();
}

#[test]
fn a_partial_grid_marks_missing_cells_and_bad_runs_are_refused_before_writing() {
    let dir = scratch("partial");
    // Only two cells of the grid, of different lengths.
    let runs: Vec<RunSeries> = synthetic_runs(2, 12)
        .into_iter()
        .filter(|r| {
            (r.task == "avoid" && r.reward == "ground_truth")
                || (r.task == "collect" && r.reward == "observation")
        })
        .collect();
    let files = write_report(&dir, &runs, &ReportOptions::default()).unwrap();
    // Rows are tasks (2), columns the reward functions seen (2); the two off-diagonal panels say "not run".
    let (w, h) = PlotOptions::default().overview_panel_size;
    assert_eq!(
        png_size(&files.plots.overview),
        (2 * w, 2 * h + OVERVIEW_TITLE_HEIGHT)
    );
    assert!(
        files
            .summary
            .winners
            .iter()
            .all(|w| !w.is_clear() && w.rivals.is_empty())
    );

    let bad_dir = scratch("refused");
    let mut bad = runs.clone();
    bad[1].final_metric = f64::NAN;
    let err = write_report(&bad_dir, &bad, &ReportOptions::default()).unwrap_err();
    assert!(
        matches!(err.kind(), ReportErrorKind::InvalidRun { field, .. } if field == "final_metric"),
        "{err}"
    );
    assert_eq!(
        err.to_string(),
        "run avoid/ground_truth/seed 1: field `final_metric`: NaN is not a finite number"
    );
    assert!(!bad_dir.exists(), "nothing may be written for bad input");
    fs::remove_dir_all(&dir).unwrap();
}
