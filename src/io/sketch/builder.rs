//! The cleanup every format shares: consecutive duplicates removed, strokes that collapse
//! dropped, the limits enforced while points arrive (points per stroke and per sketch) and
//! once the image is known (how far outside it, how long in all).

use glam::DVec2;

use super::{Sketch, SketchError, SketchLimits, SketchReport, Stroke, check_drawn_in};
use crate::io::camera::ImageSize;

/// Collects strokes, removing consecutive duplicates, dropping strokes that collapse, and
/// enforcing the limits as it goes.
pub(super) struct Builder<'l> {
    limits: &'l SketchLimits,
    strokes: Vec<Stroke>,
    /// The input index of each kept stroke, for errors found after building.
    input_index: Vec<usize>,
    current: Vec<DVec2>,
    /// Whether a stroke has begun and not ended.
    open: bool,
    /// Points stored so far (finished strokes and the current one).
    points: usize,
    pub(super) report: SketchReport,
}

impl<'l> Builder<'l> {
    pub(super) fn new(limits: &'l SketchLimits) -> Self {
        let report = SketchReport::default();
        Self {
            limits,
            strokes: Vec::new(),
            input_index: Vec::new(),
            current: Vec::new(),
            open: false,
            points: 0,
            report,
        }
    }

    /// Ends the current stroke, if any, and starts the next.
    pub(super) fn begin_stroke(&mut self) -> Result<(), SketchError> {
        self.end_stroke();
        if self.report.input_strokes >= self.limits.max_strokes {
            return Err(SketchError::TooManyStrokes { limit: self.limits.max_strokes });
        }
        self.report.input_strokes += 1;
        self.open = true;
        Ok(())
    }

    /// The limits being enforced.
    pub(super) fn limits(&self) -> &SketchLimits {
        self.limits
    }

    /// Input index of the stroke being built (the last begun).
    pub(super) fn stroke_index(&self) -> usize {
        self.report.input_strokes.saturating_sub(1)
    }

    pub(super) fn push(&mut self, p: DVec2) -> Result<(), SketchError> {
        if self.current.last() == Some(&p) {
            self.report.duplicate_points += 1;
            return Ok(());
        }
        if self.points >= self.limits.max_points {
            return Err(SketchError::TooManyPoints { limit: self.limits.max_points });
        }
        if self.current.len() >= self.limits.max_stroke_points {
            return Err(SketchError::TooManyStrokePoints {
                stroke: self.stroke_index(),
                limit: self.limits.max_stroke_points,
            });
        }
        self.current.push(p);
        self.points += 1;
        Ok(())
    }

    pub(super) fn end_stroke(&mut self) {
        if !std::mem::replace(&mut self.open, false) {
            return;
        }
        if self.current.len() >= 2 {
            self.strokes.push(Stroke { points_px: std::mem::take(&mut self.current) });
            self.input_index.push(self.stroke_index());
        } else {
            self.points -= self.current.len();
            self.current.clear();
            self.report.dropped_strokes += 1;
        }
    }

    pub(super) fn finish(
        mut self,
        image: Option<ImageSize>,
    ) -> Result<(Sketch, SketchReport), SketchError> {
        self.end_stroke();
        if self.strokes.is_empty() {
            return Err(SketchError::Empty {
                input_strokes: self.report.input_strokes,
                dropped: self.report.dropped_strokes,
            });
        }
        if let Some(image) = image {
            check_drawn_in(&self.strokes, |k| self.input_index[k], image, self.limits)?;
        }
        Ok((Sketch { image, strokes: self.strokes }, self.report))
    }
}
