//! `train`'s progress on stderr. On a terminal, one bar per stage (indicatif) with its
//! iterations, ETA and current loss. Otherwise (logs, CI) plain lines, few enough to read:
//! each stage's first and last, and between them at most one per [`LINE_EVERY_FRACTION`] of
//! the stage and per [`LINE_EVERY`]. `--quiet` prints nothing.

use std::io::{IsTerminal, Write};
use std::time::{Duration, Instant};

use indicatif::{MultiProgress, ProgressBar, ProgressStyle};

use crate::learning::train::Progress;

/// A plain line between a stage's first and last needs this share of the stage's iterations
/// since the previous line…
pub const LINE_EVERY_FRACTION: f64 = 0.1;
/// …and this much time since it.
pub const LINE_EVERY: Duration = Duration::from_secs(5);

/// Where `train` reports its progress, chosen once for the run.
pub enum TrainProgress {
    /// `--quiet`.
    Quiet,
    /// stderr is a terminal: every stage's bar so far, one under the other (a bar that
    /// was dropped would vanish from the screen).
    Bars(MultiProgress, Vec<StageBar>),
    /// stderr is a file or a pipe.
    Lines(Lines<std::io::Stderr>),
}

impl TrainProgress {
    /// Bars when stderr is a terminal, plain lines otherwise, nothing when `quiet`.
    pub fn new(quiet: bool) -> Self {
        if quiet {
            TrainProgress::Quiet
        } else if std::io::stderr().is_terminal() {
            TrainProgress::Bars(MultiProgress::new(), Vec::new())
        } else {
            TrainProgress::Lines(Lines::new(std::io::stderr()))
        }
    }

    /// Reports one iteration (the training callback's argument).
    pub fn update(&mut self, p: &Progress) {
        match self {
            TrainProgress::Quiet => {}
            TrainProgress::Bars(multi, bars) => {
                if bars.last().is_none_or(|b| b.stage != p.stage) {
                    bars.push(StageBar::new(multi, p));
                }
                if let Some(bar) = bars.last() {
                    bar.update(p);
                }
            }
            TrainProgress::Lines(lines) => lines.update(p, Instant::now()),
        }
    }
}

/// What a skipped stage says.
const SKIPPED: &str = "skipped: its rotated views already agree with the model";

/// One stage's progress bar; it stays on screen when the stage ends.
pub struct StageBar {
    stage: String,
    bar: ProgressBar,
}

impl StageBar {
    fn new(bars: &MultiProgress, p: &Progress) -> Self {
        let style = ProgressStyle::with_template(
            "train: {prefix:<22} [{bar:30}] {pos}/{len} ETA {eta} {msg}",
        )
        .map(|s| s.progress_chars("=> "))
        .unwrap_or_else(|_| ProgressStyle::default_bar());
        let bar = bars
            .add(ProgressBar::new(p.iterations as u64))
            .with_style(style)
            .with_prefix(p.stage.to_string());
        Self { stage: p.stage.to_string(), bar }
    }

    fn update(&self, p: &Progress) {
        if p.is_skip() {
            self.bar.finish_with_message(SKIPPED);
            return;
        }
        self.bar.set_position(p.iteration as u64);
        self.bar.set_message(format!("loss {:.6}", p.loss.total));
        if p.iteration >= p.iterations {
            self.bar.finish();
        }
    }
}

impl Drop for StageBar {
    /// A stage that ends early (an error) leaves its bar as it stood.
    fn drop(&mut self) {
        if !self.bar.is_finished() {
            self.bar.abandon();
        }
    }
}

/// Plain progress lines for a stderr that is not a terminal.
pub struct Lines<W> {
    out: W,
    stage: Option<StageLines>,
}

/// The stage being reported and its last line.
struct StageLines {
    name: String,
    started: Instant,
    last_line: Instant,
    last_iteration: usize,
}

impl<W: Write> Lines<W> {
    /// Lines written to `out`.
    pub fn new(out: W) -> Self {
        Self { out, stage: None }
    }

    /// Reports iteration `p` at time `now`: a line when a stage begins, when it ends, and in
    /// between when both a tenth of the stage and 5 s have passed since the last line.
    pub fn update(&mut self, p: &Progress, now: Instant) {
        let stage = match &mut self.stage {
            Some(stage) if stage.name == p.stage => stage,
            _ if p.is_skip() => {
                let _ = writeln!(self.out, "train: {}: {SKIPPED}", p.stage);
                self.stage = None;
                return;
            }
            stage => {
                // Write errors are ignored: progress must not stop training.
                let _ = writeln!(self.out, "train: {}: {} iterations", p.stage, p.iterations);
                stage.insert(StageLines {
                    name: p.stage.to_string(),
                    started: now,
                    last_line: now,
                    last_iteration: 0,
                })
            }
        };
        let loss = &p.loss;
        let terms = format!(
            "loss {:.6} (data {:.4}, shape {:.2e}, slope {:.2e}, smoothness {:.2e}, depth {:.2e})",
            loss.total, loss.data, loss.shape, loss.slope, loss.smoothness, loss.depth
        );
        let (stage_name, it, n) = (p.stage, p.iteration, p.iterations);
        if it >= n {
            let seconds = (now - stage.started).as_secs_f64();
            let _ = writeln!(self.out, "train: {stage_name} {it}/{n} {terms}, {seconds:.1} s");
        } else if it.saturating_sub(stage.last_iteration) as f64 >= LINE_EVERY_FRACTION * n as f64
            && now - stage.last_line >= LINE_EVERY
        {
            let _ = writeln!(self.out, "train: {stage_name} {it}/{n} {terms}");
            (stage.last_line, stage.last_iteration) = (now, it);
        }
    }

    /// What was written.
    #[cfg(test)]
    fn into_inner(self) -> W {
        self.out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learning::train::LossTerms;

    /// The lines of one stage of `iterations`, one iteration every `step`.
    fn lines(stages: &[(&str, usize)], step: Duration) -> Vec<String> {
        let mut lines = Lines::new(Vec::new());
        let mut now = Instant::now();
        for &(stage, iterations) in stages {
            if iterations == 0 {
                // How the pipeline reports a skipped round.
                let loss = LossTerms::default();
                lines.update(&Progress { stage, iteration: 0, iterations, loss }, now);
            }
            for iteration in 1..=iterations {
                now += step;
                let loss = LossTerms { total: 1.0 / iteration as f64, ..LossTerms::default() };
                lines.update(&Progress { stage, iteration, iterations, loss }, now);
            }
        }
        let text = String::from_utf8(lines.into_inner()).unwrap_or_default();
        text.lines().map(str::to_string).collect()
    }

    #[test]
    fn a_fast_stage_prints_its_start_and_end_only() {
        let out =
            lines(&[("initial", 600), ("augmentation.rounds[0]", 200)], Duration::from_millis(5));
        assert_eq!(out.len(), 4, "{out:#?}");
        assert_eq!(out[0], "train: initial: 600 iterations");
        assert!(out[1].starts_with("train: initial 600/600 loss 0.001667 (data "), "{}", out[1]);
        assert!(out[1].ends_with(", 3.0 s"), "599 × 5 ms after the first line: {}", out[1]);
        assert_eq!(out[2], "train: augmentation.rounds[0]: 200 iterations");
        assert!(
            out[3].starts_with("train: augmentation.rounds[0] 200/200 loss 0.005000"),
            "{}",
            out[3]
        );
    }

    #[test]
    fn a_skipped_round_says_so_in_one_line() {
        let stages = [("initial", 3), ("augmentation.rounds[0]", 0), ("augmentation.rounds[1]", 2)];
        let out = lines(&stages, Duration::from_millis(5));
        assert_eq!(out.len(), 5, "{out:#?}");
        assert_eq!(
            out[2],
            "train: augmentation.rounds[0]: skipped: its rotated views already agree with the model"
        );
        assert_eq!(out[3], "train: augmentation.rounds[1]: 2 iterations");
    }

    #[test]
    fn a_slow_stage_prints_at_most_one_line_per_tenth() {
        // 1 s per iteration: 5 s pass every 5 iterations, a tenth of the stage every 10.
        let out = lines(&[("initial", 100)], Duration::from_secs(1));
        assert_eq!(out.len(), 11, "start, 10, 20, …, 90, end: {out:#?}");
        for (k, line) in out[1..10].iter().enumerate() {
            let expected = format!("train: initial {}/100 loss ", 10 * (k + 1));
            assert!(line.starts_with(&expected), "{line}");
        }
    }

    #[test]
    fn a_long_stage_of_quick_iterations_prints_at_most_one_line_per_5_s() {
        // 10 ms per iteration: a tenth (100 iterations) takes 1 s; 5 s after the first line
        // (at iteration 1) is iteration 501.
        let out = lines(&[("initial", 1000)], Duration::from_millis(10));
        assert_eq!(out.len(), 3, "{out:#?}");
        assert!(out[1].starts_with("train: initial 501/1000 loss "), "{}", out[1]);
    }
}
