//! `report.html`: one static page with the summary tables, the plots and the GIFs, opened from disk.

use std::fmt::Write as _;
use std::path::{Component, Path, PathBuf};

use super::error::{ReportError, ReportErrorKind};
use super::plot::{BAND_DESCRIPTION, LearningCurvePlots, PROFILE_DESCRIPTION, Q_SCALE_PLOT_DESCRIPTION};
use super::runs::{metric_heading, metric_label};
use super::summary::{
    BOOTSTRAP_RESAMPLES, Q_SCALE_DESCRIPTION, SUCCESS_RATE, Summary, comparison_cells, q_scale_cells,
    success_rate_cell,
};
use super::time::{TIME_TABLE_NOTE, time_table, time_table_header};
use atomic_files::{create_dir, write as write_atomic};

/// Where the runner puts a cell's GIF, relative to the report directory: `gifs/<task>__<reward>.gif`.
pub fn gif_path(task: &str, reward: &str) -> PathBuf {
    Path::new("gifs").join(format!("{task}__{reward}.gif"))
}

/// Writes `dir/report.html` atomically: the title, per task its summary table, the winner's verdict,
/// its learning-curve PNG and the GIFs of its cells that exist ([`gif_path`]), then the overview PNG.
/// All links are relative and the page loads nothing from elsewhere (inline CSS, no scripts), so the
/// directory can be copied anywhere and opened from disk.
///
/// # Errors
/// [`ReportErrorKind::ImageNotInReport`] if a plot is missing or outside `dir`; [`ReportErrorKind::Io`].
pub fn write_html(
    dir: &Path,
    title: &str,
    summary: &Summary,
    plots: &LearningCurvePlots,
) -> Result<PathBuf, ReportError> {
    create_dir(dir)?;
    let page = render(dir, title, summary, plots)?;
    let path = dir.join("report.html");
    write_atomic(&path, page.as_bytes())?;
    Ok(path)
}

fn render(
    dir: &Path,
    title: &str,
    summary: &Summary,
    plots: &LearningCurvePlots,
) -> Result<String, ReportError> {
    let mut out = String::new();
    let _ = write!(
        out,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>{t}</title>\n\
         <style>\n{STYLE}</style>\n</head>\n<body>\n<h1>{t}</h1>\n",
        t = escape(title)
    );
    let _ = writeln!(
        out,
        "<p>The final task metric of each cell (greedy evaluation after training) over seeds; higher is \
         better. IQM: interquartile mean (Agarwal et al. 2021). 95% CI: percentile bootstrap interval of \
         the mean over seeds ({BOOTSTRAP_RESAMPLES} resamples, bootstrap seed {}). The highest mean is \
         marked; it is the winner when it is better than every other reward function: its probability of \
         improvement over each above 0.5, with the CI's lower end above 0.5 (else: no clear winner). \
         Learning curves, \
         {}. Files: \
         <a href=\"summary.csv\">summary.csv</a>, <a href=\"comparisons.csv\">comparisons.csv</a>, \
         <a href=\"summary.md\">summary.md</a>.</p>",
        summary.bootstrap_seed,
        escape(BAND_DESCRIPTION)
    );
    for winner in &summary.winners {
        let task = winner.task.as_str();
        let Some(metric) = summary.cells_of(task).next().map(|c| &c.metric) else {
            continue;
        };
        let (label, unit) = metric_label(metric);
        let unit = unit.map(|u| format!(", {u}")).unwrap_or_default();
        let _ = writeln!(
            out,
            "<section>\n<h2>{}: {} <code>({}{})</code></h2>",
            escape(task),
            escape(&label),
            escape(&metric.name),
            escape(&unit)
        );
        out.push_str(
            "<table>\n<tr><th>reward</th><th>seeds</th><th>mean</th><th>IQM</th><th>95% CI</th>\
             <th>median</th><th>min</th><th>max</th></tr>\n",
        );
        for c in summary.cells_of(task) {
            let is_winner = c.reward == winner.reward;
            let _ = writeln!(
                out,
                "<tr{}><td>{}{}</td><td>{}</td><td>{:.3}</td><td>{:.3}</td><td>[{:.3}, {:.3}]</td>\
                 <td>{:.3}</td><td>{:.3}</td><td>{:.3}</td></tr>",
                if is_winner { " class=\"winner\"" } else { "" },
                escape(&c.reward),
                if is_winner {
                    format!(" ({})", winner.label())
                } else {
                    String::new()
                },
                c.n_seeds(),
                c.mean,
                c.iqm,
                c.ci.low,
                c.ci.high,
                c.median,
                c.min,
                c.max
            );
        }
        let _ = writeln!(
            out,
            "</table>\n<p class=\"verdict\">{}</p>",
            escape(&winner.verdict())
        );
        comparison_table(&mut out, summary, task);
        secondary_table(&mut out, summary, task);
        if let Some((_, png)) = plots.per_task.iter().find(|(t, _)| t == task) {
            let href = relative_link(dir, png)?;
            let _ = writeln!(
                out,
                "<figure><img src=\"{href}\" alt=\"learning curves of {t}\"><figcaption>Learning curves \
                 on {t}.</figcaption></figure>",
                t = escape(task)
            );
        }
        let gifs: Vec<(String, String)> = summary
            .cells_of(task)
            .map(|c| (c.reward.clone(), gif_path(task, &c.reward)))
            .filter(|(_, gif)| dir.join(gif).is_file())
            .map(|(reward, gif)| (reward, url_path(&gif)))
            .collect();
        if !gifs.is_empty() {
            out.push_str("<div class=\"gifs\">\n");
            for (reward, href) in gifs {
                let _ = writeln!(
                    out,
                    "<figure><img src=\"{href}\" alt=\"final greedy policy of {r} on {t}\"><figcaption>{r}: \
                     final greedy policy</figcaption></figure>",
                    r = escape(&reward),
                    t = escape(task)
                );
            }
            out.push_str("</div>\n");
        }
        out.push_str("</section>\n");
    }
    let href = relative_link(dir, &plots.performance_profiles)?;
    let _ = writeln!(
        out,
        "<section>\n<h2>Performance profiles</h2>\n<figure><img src=\"{href}\" alt=\"performance profiles \
         of every task\"><figcaption>{}.</figcaption></figure>\n</section>",
        escape(PROFILE_DESCRIPTION)
    );
    q_scale_section(&mut out, summary, plots, dir)?;
    time_section(&mut out, summary, dir)?;
    let href = relative_link(dir, &plots.overview)?;
    let _ = writeln!(
        out,
        "<section>\n<h2>Overview</h2>\n<figure><img src=\"{href}\" alt=\"learning curves of every cell\">\
         <figcaption>Rows are tasks, columns reward functions.</figcaption></figure>\n</section>\n\
         </body>\n</html>"
    );
    Ok(out)
}

const STYLE: &str =
    "body { font-family: sans-serif; max-width: 1100px; margin: 2em auto; padding: 0 1em; color: #222; }
table { border-collapse: collapse; margin: 1em 0; }
th, td { border: 1px solid #ccc; padding: 0.3em 0.7em; text-align: right; }
th:first-child, td:first-child { text-align: left; }
tr.winner { background: #e8f4e8; font-weight: bold; }
.verdict { font-style: italic; }
img { max-width: 100%; border: 1px solid #ddd; }
.gifs { display: flex; flex-wrap: wrap; gap: 1em; }
.gifs img { max-width: 320px; }
figcaption { color: #555; font-size: 0.9em; }
";

/// `path` relative to `dir` as a URL path, after checking that the file exists inside `dir`.
fn relative_link(dir: &Path, path: &Path) -> Result<String, ReportError> {
    let not_in_report = |reason| {
        ReportError::from(ReportErrorKind::ImageNotInReport {
            path: path.to_path_buf(),
            dir: dir.to_path_buf(),
            reason,
        })
    };
    let relative = path
        .strip_prefix(dir)
        .map_err(|_| not_in_report("the file lies outside the report directory"))?;
    if relative.components().any(|c| !matches!(c, Component::Normal(_))) {
        return Err(not_in_report("the file lies outside the report directory"));
    }
    if !path.is_file() {
        return Err(not_in_report("the file does not exist"));
    }
    Ok(url_path(relative))
}

/// A relative path as a URL path: `/` separators, and every byte outside the unreserved set
/// percent-encoded.
fn url_path(relative: &Path) -> String {
    let mut out = String::new();
    for (i, part) in relative.components().enumerate() {
        if i > 0 {
            out.push('/');
        }
        for byte in part.as_os_str().to_string_lossy().bytes() {
            if byte.is_ascii_alphanumeric() || matches!(byte, b'-' | b'_' | b'.' | b'~') {
                out.push(char::from(byte));
            } else {
                let _ = write!(out, "%{byte:02X}");
            }
        }
    }
    out
}

/// Escapes text for HTML content and attribute values.
fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

/// The task's secondary metrics (collisions, and deliveries where a block can be delivered), from the
/// same [`Summary`] as `summary.md`'s table.
fn secondary_table(out: &mut String, summary: &Summary, task: &str) {
    let cells: Vec<_> = summary.secondary_of(task).collect();
    let delivers = cells.iter().any(|c| c.delivered.is_some());
    let success = cells.iter().any(|c| c.episodes_to_success_rate.is_some());
    let own = cells
        .iter()
        .find_map(|c| c.task_metric.as_ref().map(|(m, _)| metric_heading(m)));
    out.push_str(
        "<table class=\"secondary\">\n<tr><th>reward</th><th>seeds</th><th>collisions / episode</th>",
    );
    if let Some(heading) = &own {
        let _ = write!(out, "<th>{}</th>", escape(heading));
    }
    if delivers {
        out.push_str("<th>delivered</th><th>steps to deliver (median)</th>");
    }
    if success {
        let _ = write!(
            out,
            "<th>episodes to a {SUCCESS_RATE} success rate (median; runs reaching it)</th>"
        );
    }
    out.push_str("</tr>\n");
    for c in cells {
        let _ = write!(
            out,
            "<tr><td>{}</td><td>{}</td><td>{:.2}</td>",
            escape(&c.reward),
            c.seeds,
            c.collisions_per_episode
        );
        if own.is_some() {
            let value = (c.task_metric.as_ref()).map_or_else(|| "-".to_string(), |(_, v)| format!("{v:.2}"));
            let _ = write!(out, "<td>{value}</td>");
        }
        if delivers {
            let (done, all) = c.delivered.unwrap_or((0, 0));
            let median = c
                .median_steps_to_deliver
                .map_or_else(|| "-".to_string(), |m| format!("{m:.0}"));
            let _ = write!(out, "<td>{done}/{all}</td><td>{median}</td>");
        }
        if success {
            let _ = write!(out, "<td>{}</td>", escape(&success_rate_cell(c)));
        }
        out.push_str("</tr>\n");
    }
    out.push_str(
        "</table>\n<p>Secondary task metrics of the greedy evaluation: collisions (agent steps in \
                   contact with a wall or obstacle) per episode, mean over seeds; lower is better.</p>\n",
    );
}

/// The task's pairwise comparisons (the table of `summary.md`).
fn comparison_table(out: &mut String, summary: &Summary, task: &str) {
    let mut rows = summary.comparisons_of(task).peekable();
    if rows.peek().is_none() {
        return;
    }
    out.push_str(
        "<table class=\"comparisons\">\n<tr><th>X vs Y</th><th>P(X &gt; Y)</th><th>95% CI</th><th>better</th>\
         <th>paired seeds</th><th>mean X - Y</th><th>95% CI</th></tr>\n",
    );
    for c in rows {
        let (better, paired, paired_ci) = comparison_cells(c);
        let _ = writeln!(
            out,
            "<tr><td>{} vs {}</td><td>{:.2}</td><td>[{:.2}, {:.2}]</td><td>{}</td><td>{}</td><td>{}</td>\
             <td>{}</td></tr>",
            escape(&c.reward),
            escape(&c.other),
            c.probability_of_improvement,
            c.poi_ci.low,
            c.poi_ci.high,
            escape(&better),
            c.paired_seeds,
            escape(&paired),
            escape(&paired_ci)
        );
    }
    out.push_str(
        "</table>\n<p>Probability of improvement P(X &gt; Y): the chance that a run of X ends above a run of \
         Y (ties count half), with its stratified bootstrap 95% CI; X is better when both are above 0.5. \
         Paired difference: over the seeds both ran, X's final metric minus Y's.</p>\n",
    );
}

/// The Q-value scale: the table of `summary.md` and the plot; nothing when no run measured it.
fn q_scale_section(
    out: &mut String,
    summary: &Summary,
    plots: &LearningCurvePlots,
    dir: &Path,
) -> Result<(), ReportError> {
    let Some(png) = &plots.q_scale else {
        return Ok(());
    };
    let href = relative_link(dir, png)?;
    let _ = writeln!(
        out,
        "<section>\n<h2>Q-value scale</h2>\n<p>{}.</p>\n<table>\n<tr><th>task</th><th>reward</th><th>seeds</th>\
         <th>max-Q @50</th><th>@100</th><th>@200</th><th>last</th><th>peak</th></tr>",
        escape(Q_SCALE_DESCRIPTION)
    );
    for c in &summary.q_scale {
        let _ = writeln!(
            out,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            escape(&c.task),
            escape(&c.reward),
            c.seeds,
            q_scale_cells(c).join("</td><td>")
        );
    }
    let _ = writeln!(
        out,
        "</table>\n<figure><img src=\"{href}\" alt=\"Q-value scale of every task\"><figcaption>{}.\
         </figcaption></figure>\n</section>",
        escape(Q_SCALE_PLOT_DESCRIPTION)
    );
    Ok(())
}

/// Where the time went (the table of `summary.md`), with a link to `time.csv`; nothing when no run
/// measured its time.
fn time_section(out: &mut String, summary: &Summary, dir: &Path) -> Result<(), ReportError> {
    if summary.time.is_empty() {
        return Ok(());
    }
    let href = relative_link(dir, &dir.join("time.csv"))?;
    out.push_str("<section>\n<h2>Where the time went</h2>\n<table class=\"time\">\n<tr>");
    for name in time_table_header() {
        let _ = write!(out, "<th>{}</th>", escape(&name));
    }
    out.push_str("</tr>\n");
    for row in time_table(&summary.time) {
        out.push_str("<tr>");
        for cell in row {
            let _ = write!(out, "<td>{}</td>", escape(&cell));
        }
        out.push_str("</tr>\n");
    }
    let _ = writeln!(
        out,
        "</table>\n<p>{} (<a href=\"{href}\">time.csv</a>)</p>\n</section>",
        escape(TIME_TABLE_NOTE)
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_and_paths_are_escaped() {
        assert_eq!(
            escape("a<b & \"c\" 'd'>"),
            "a&lt;b &amp; &quot;c&quot; &#39;d&#39;&gt;"
        );
        assert_eq!(
            url_path(Path::new("plots/learning curve#1.png")),
            "plots/learning%20curve%231.png"
        );
        assert_eq!(
            url_path(&gif_path("avoid", "ground_truth")),
            "gifs/avoid__ground_truth.gif"
        );
    }

    #[test]
    fn links_must_point_to_existing_files_inside_the_report() {
        let dir = std::env::temp_dir().join(format!("robobo-html-links-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("plots")).unwrap();
        std::fs::write(dir.join("plots").join("a.png"), b"x").unwrap();
        assert_eq!(
            relative_link(&dir, &dir.join("plots").join("a.png")).unwrap(),
            "plots/a.png"
        );
        let missing = relative_link(&dir, &dir.join("plots").join("b.png")).unwrap_err();
        let expected = format!(
            "{}: cannot be shown in the report in {}: the file does not exist",
            dir.join("plots").join("b.png").display(),
            dir.display()
        );
        assert_eq!(missing.to_string(), expected);
        let outside = relative_link(&dir, Path::new("/etc/passwd")).unwrap_err();
        assert!(
            outside
                .to_string()
                .ends_with("the file lies outside the report directory"),
            "{outside}"
        );
        let sneaky = relative_link(&dir, &dir.join("..").join("x.png")).unwrap_err();
        assert!(
            sneaky
                .to_string()
                .ends_with("the file lies outside the report directory"),
            "{sneaky}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
