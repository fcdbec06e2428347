//! Stage 2: grey levels to an ink mask. A light denoise, the polarity (dark ink on light
//! paper or the reverse), the paper's level (one global level, or a local one interpolated
//! between tiles when the paper is shaded), the ink's strength above the paper, Otsu's
//! threshold on it, and specks and pinholes removed.
//!
//! Working on "ink above the local paper" rather than on grey levels makes the adaptive case
//! the global one applied to a flattened image: one threshold rule, two estimates of paper.

use super::Plane;
use crate::cancel::{CancelFlag, Cancelled};

/// Which way round ink and paper are.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Polarity {
    /// Dark lines on light paper (pencil, ink).
    DarkOnLight,
    /// Light lines on a dark ground (chalk, a negative).
    LightOnDark,
}

/// How the paper's level was estimated before thresholding.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Binarization {
    /// One paper level for the whole image, Otsu's threshold on the ink above it.
    Otsu,
    /// The paper level varies (shading, an uneven scan): it is estimated per tile and
    /// interpolated, then Otsu's threshold on the ink above it.
    Adaptive,
}

/// The ink mask and how it was found.
pub(super) struct InkMask {
    /// 1 where there is ink, 0 on paper.
    pub(super) mask: Plane,
    pub(super) polarity: Polarity,
    pub(super) binarization: Binarization,
    /// The threshold on ink strength (grey levels above the paper), 1–255.
    pub(super) threshold: u8,
}

/// Why no ink was found.
#[derive(Debug)]
pub(super) enum NoInk {
    /// No ink could be separated from the paper: why.
    Blank(String),
    /// The work was cancelled.
    Cancelled,
}

impl From<Cancelled> for NoInk {
    fn from(_: Cancelled) -> Self {
        NoInk::Cancelled
    }
}

/// Least difference, in grey levels, between the paper and the strongest ink: below it the
/// image is blank (all white, all black, or a flat grey with sensor noise).
const MIN_CONTRAST: u8 = 24;

/// The paper's level may vary by this fraction of the ink's contrast before it is estimated
/// locally: a shading that strong would otherwise cross Otsu's threshold.
const ADAPTIVE_VARIATION: f64 = 0.15;

/// The loops over pixels check for cancellation once every this many.
const CHECK_EVERY_PX: usize = 1 << 16;

/// Ink components with fewer pixels are specks (noise, dust, JPEG ringing), not strokes.
const MIN_SPECK_PX: usize = 6;

/// Paper components enclosed by ink with fewer pixels are pinholes (pencil grain), filled so
/// that thinning does not turn them into tiny loops.
const MAX_PINHOLE_PX: usize = 6;

/// Finds the ink in `grey`; stops soon after `cancel` is raised.
pub(super) fn binarize(grey: &Plane, cancel: &CancelFlag) -> Result<InkMask, NoInk> {
    let smooth = blur(grey);
    cancel.check()?;
    let grey_levels = histogram(&smooth.data);
    let (lo, median, hi) = (
        percentile(&grey_levels, 0.002),
        percentile(&grey_levels, 0.5),
        percentile(&grey_levels, 0.998),
    );
    let polarity = polarity(lo, median, hi);
    let contrast = match polarity {
        Polarity::DarkOnLight => median - lo,
        Polarity::LightOnDark => hi - median,
    };
    if contrast < MIN_CONTRAST {
        return Err(NoInk::Blank(format!(
            "the image is blank: its grey levels span only {lo}–{hi} (of 0–255)"
        )));
    }
    let paper = Paper::estimate(&smooth, polarity);
    cancel.check()?;
    let binarization = if paper.variation() as f64 > ADAPTIVE_VARIATION * contrast as f64 {
        Binarization::Adaptive
    } else {
        Binarization::Otsu
    };
    let global = Paper::global(median);
    let paper = if binarization == Binarization::Adaptive { &paper } else { &global };
    let mut ink = ink_strength(&smooth, paper, polarity);
    drop(smooth);
    cancel.check()?;
    let threshold = otsu(&histogram(&ink.data)).max(1);
    for v in &mut ink.data {
        *v = u8::from(*v > threshold);
    }
    let mut mask = ink;
    remove_small_components(&mut mask, 1, MIN_SPECK_PX, true, cancel)?;
    remove_small_components(&mut mask, 0, MAX_PINHOLE_PX, false, cancel)?;
    if !mask.data.contains(&1) {
        return Err(NoInk::Blank("no ink is left once specks are removed".into()));
    }
    Ok(InkMask { mask, polarity, binarization, threshold })
}

/// Dark-on-light when the paper (the median: lines cover a small part of a drawing) is
/// nearer the bright end than the dark end, i.e. the ink lies below it.
fn polarity(lo: u8, median: u8, hi: u8) -> Polarity {
    if median - lo >= hi - median { Polarity::DarkOnLight } else { Polarity::LightOnDark }
}

/// A binomial 5-tap blur (σ = 1 px) in both directions: it averages pencil grain, sensor
/// noise and JPEG blocks without merging lines 2 px apart. Edges repeat their pixel.
fn blur(grey: &Plane) -> Plane {
    const TAPS: [u32; 5] = [1, 4, 6, 4, 1];
    let (w, h) = (grey.width, grey.height);
    let pass = |src: &[u8], stride: usize, count: usize, step: usize, lines: usize| {
        let mut out = vec![0u8; src.len()];
        for line in 0..lines {
            let base = line * stride;
            for i in 0..count {
                let mut sum = 0u32;
                for (k, tap) in TAPS.iter().enumerate() {
                    let j = (i + k).saturating_sub(2).min(count - 1);
                    sum += tap * src[base + j * step] as u32;
                }
                out[base + i * step] = ((sum + 8) / 16) as u8;
            }
        }
        out
    };
    let rows = pass(&grey.data, w, w, 1, h);
    // Columns: line `x` starts at offset x and steps by the row length.
    let data = pass(&rows, 1, h, w, w);
    Plane { width: w, height: h, data }
}

fn histogram(values: &[u8]) -> [u64; 256] {
    let mut bins = [0u64; 256];
    for &v in values {
        bins[v as usize] += 1;
    }
    bins
}

/// The grey level below which `fraction` of the pixels lie.
fn percentile(histogram: &[u64; 256], fraction: f64) -> u8 {
    let total: u64 = histogram.iter().sum();
    let target = (fraction * total as f64).ceil().max(1.0) as u64;
    let mut seen = 0;
    for (level, &count) in histogram.iter().enumerate() {
        seen += count;
        if seen >= target {
            return level as u8;
        }
    }
    255
}

/// Otsu's threshold: the level `t` that maximises the between-class variance of
/// `{v ≤ t}` and `{v > t}`. 0 when every value is equal.
pub(super) fn otsu(histogram: &[u64; 256]) -> u8 {
    let total: f64 = histogram.iter().map(|&c| c as f64).sum();
    let sum_all: f64 = histogram.iter().enumerate().map(|(v, &c)| v as f64 * c as f64).sum();
    let (mut weight_lo, mut sum_lo) = (0.0, 0.0);
    let (mut best, mut best_variance) = (0u8, -1.0);
    for (t, &count) in histogram.iter().enumerate().take(255) {
        weight_lo += count as f64;
        sum_lo += t as f64 * count as f64;
        let weight_hi = total - weight_lo;
        if weight_lo == 0.0 || weight_hi == 0.0 {
            continue;
        }
        let mean_lo = sum_lo / weight_lo;
        let mean_hi = (sum_all - sum_lo) / weight_hi;
        let variance = weight_lo * weight_hi * (mean_lo - mean_hi).powi(2);
        if variance > best_variance {
            (best, best_variance) = (t as u8, variance);
        }
    }
    best
}

/// The paper's grey level over the image: one level, or tiles' levels interpolated
/// bilinearly between their centres.
struct Paper {
    /// Tile side, pixels (0 for one global level).
    tile_px: usize,
    columns: usize,
    rows: usize,
    /// Each tile's paper level, row-major.
    levels: Vec<u8>,
}

impl Paper {
    fn global(level: u8) -> Self {
        Paper { tile_px: 0, columns: 1, rows: 1, levels: vec![level] }
    }

    /// Each tile's median (lines cover little of a tile, so the median is paper), the
    /// tiles about 1/24 of the longer side (16 to 256 px), then each level replaced by the
    /// most paper-like of its 3×3 neighbours' median and itself, so a tile that a thick
    /// line crosses does not pull the paper towards the ink.
    fn estimate(grey: &Plane, polarity: Polarity) -> Self {
        let tile_px = (grey.width.max(grey.height) / 24).clamp(16, 256);
        let columns = grey.width.div_ceil(tile_px);
        let rows = grey.height.div_ceil(tile_px);
        let mut levels = Vec::with_capacity(columns * rows);
        for r in 0..rows {
            for c in 0..columns {
                let mut bins = [0u64; 256];
                for y in r * tile_px..((r + 1) * tile_px).min(grey.height) {
                    let row = &grey.data[y * grey.width..(y + 1) * grey.width];
                    for &v in &row[c * tile_px..((c + 1) * tile_px).min(grey.width)] {
                        bins[v as usize] += 1;
                    }
                }
                levels.push(percentile(&bins, 0.5));
            }
        }
        let mut paper = Paper { tile_px, columns, rows, levels };
        paper.towards_paper(polarity);
        paper
    }

    fn towards_paper(&mut self, polarity: Polarity) {
        let (c, r) = (self.columns as isize, self.rows as isize);
        let old = self.levels.clone();
        for y in 0..r {
            for x in 0..c {
                let mut around: Vec<u8> = (-1..=1)
                    .flat_map(|dy| (-1..=1).map(move |dx| (x + dx, y + dy)))
                    .filter(|&(i, j)| i >= 0 && j >= 0 && i < c && j < r)
                    .map(|(i, j)| old[(j * c + i) as usize])
                    .collect();
                around.sort_unstable();
                let median = around[around.len() / 2];
                let own = old[(y * c + x) as usize];
                self.levels[(y * c + x) as usize] = match polarity {
                    Polarity::DarkOnLight => own.max(median),
                    Polarity::LightOnDark => own.min(median),
                };
            }
        }
    }

    /// Largest minus smallest tile level.
    fn variation(&self) -> u8 {
        let (lo, hi) = self.levels.iter().fold((255, 0), |(lo, hi), &v| (v.min(lo), v.max(hi)));
        hi.saturating_sub(lo)
    }

    /// The level at pixel (x, y), bilinear between tile centres (constant past the outer
    /// centres).
    fn at(&self, x: usize, y: usize) -> f32 {
        if self.tile_px == 0 {
            return self.levels[0] as f32;
        }
        let coordinate = |p: usize, n: usize| {
            let t = ((p as f32 + 0.5) / self.tile_px as f32 - 0.5).clamp(0.0, (n - 1) as f32);
            let i = (t as usize).min(n.saturating_sub(2));
            (i, t - i as f32)
        };
        let (i, fx) = coordinate(x, self.columns);
        let (j, fy) = coordinate(y, self.rows);
        let level = |i: usize, j: usize| {
            self.levels[j.min(self.rows - 1) * self.columns + i.min(self.columns - 1)] as f32
        };
        let top = level(i, j) * (1.0 - fx) + level(i + 1, j) * fx;
        let bottom = level(i, j + 1) * (1.0 - fx) + level(i + 1, j + 1) * fx;
        top * (1.0 - fy) + bottom * fy
    }
}

/// How far each pixel is from the paper towards the ink, 0 (paper or beyond) to 255.
fn ink_strength(grey: &Plane, paper: &Paper, polarity: Polarity) -> Plane {
    let mut data = Vec::with_capacity(grey.data.len());
    for y in 0..grey.height {
        for x in 0..grey.width {
            let g = grey.data[y * grey.width + x] as f32;
            let p = paper.at(x, y);
            let strength = match polarity {
                Polarity::DarkOnLight => p - g,
                Polarity::LightOnDark => g - p,
            };
            data.push(strength.round().clamp(0.0, 255.0) as u8);
        }
    }
    Plane { width: grey.width, height: grey.height, data }
}

/// Flips the components of pixels equal to `value` that have fewer than `min_px` pixels
/// (8-connected when `eight`, else 4-connected). Components touching the border are kept
/// when `value` is 0 (paper reaching the edge is not a pinhole). Stops soon after `cancel`
/// is raised (checked once a row).
fn remove_small_components(
    plane: &mut Plane,
    value: u8,
    min_px: usize,
    eight: bool,
    cancel: &CancelFlag,
) -> Result<(), Cancelled> {
    let (w, h) = (plane.width, plane.height);
    let mut seen = vec![false; plane.data.len()];
    let mut component = Vec::new();
    let mut stack = Vec::new();
    for start in 0..plane.data.len() {
        if start.is_multiple_of(w) {
            cancel.check()?;
        }
        if seen[start] || plane.data[start] != value {
            continue;
        }
        component.clear();
        stack.push(start);
        seen[start] = true;
        let mut touches_border = false;
        // Each pixel is pushed once (marked when pushed): the walk ends. Noise makes one
        // component of millions of pixels: checked within it too.
        let mut walked = 0usize;
        while let Some(i) = stack.pop() {
            walked += 1;
            if walked.is_multiple_of(CHECK_EVERY_PX) {
                cancel.check()?;
            }
            if component.len() < min_px {
                component.push(i);
            }
            let (x, y) = ((i % w) as isize, (i / w) as isize);
            touches_border |= x == 0 || y == 0 || x as usize == w - 1 || y as usize == h - 1;
            for (dx, dy) in super::NEIGHBOURS {
                if !eight && dx != 0 && dy != 0 {
                    continue;
                }
                let (nx, ny) = (x + dx, y + dy);
                if nx < 0 || ny < 0 || nx as usize >= w || ny as usize >= h {
                    continue;
                }
                let j = ny as usize * w + nx as usize;
                if !seen[j] && plane.data[j] == value {
                    seen[j] = true;
                    stack.push(j);
                }
            }
        }
        let keep = component.len() >= min_px || (value == 0 && touches_border);
        if !keep {
            for &i in &component {
                plane.data[i] = 1 - value;
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plane(width: usize, height: usize, f: impl Fn(usize, usize) -> u8) -> Plane {
        super::super::test_plane(width, height, f)
    }

    #[test]
    fn otsu_splits_a_bimodal_histogram_between_its_modes() {
        let mut bins = [0u64; 256];
        bins[20..=40].fill(1000);
        bins[180..=200].fill(100);
        let t = otsu(&bins);
        assert!((40..180).contains(&t), "threshold {t}");
        assert_eq!(otsu(&[0; 256]), 0);
    }

    #[test]
    fn polarity_follows_the_paper() {
        assert_eq!(polarity(10, 240, 250), Polarity::DarkOnLight);
        assert_eq!(polarity(5, 15, 230), Polarity::LightOnDark);
    }

    #[test]
    fn finds_dark_lines_on_light_paper_and_light_lines_on_dark() {
        let line = |x: usize, y: usize| (10..13).contains(&y) && (5..45).contains(&x);
        for (paper, ink, polarity) in
            [(240, 20, Polarity::DarkOnLight), (15, 230, Polarity::LightOnDark)]
        {
            let grey = plane(50, 30, |x, y| if line(x, y) { ink } else { paper });
            let found = binarize(&grey, &CancelFlag::never()).unwrap();
            assert_eq!(found.polarity, polarity);
            assert_eq!(found.binarization, Binarization::Otsu);
            assert_eq!(found.mask.data[11 * 50 + 20], 1);
            assert_eq!(found.mask.data[25 * 50 + 20], 0);
        }
    }

    #[test]
    fn shaded_paper_is_estimated_locally() {
        // Paper from 250 at the left to 120 at the right, a faint line (60 below the paper)
        // along the whole width: one threshold cannot separate it from the dark paper.
        let grey = plane(512, 256, |x, y| {
            let paper = 250.0 - 130.0 * x as f64 / 511.0;
            let ink = if (100..103).contains(&y) { 60.0 } else { 0.0 };
            (paper - ink) as u8
        });
        let found = binarize(&grey, &CancelFlag::never()).unwrap();
        assert_eq!(found.binarization, Binarization::Adaptive);
        let inked: usize = found.mask.data.iter().map(|&v| v as usize).sum();
        // The line's three rows over the width, give or take the blur; no paper.
        assert!((2 * 512..5 * 512).contains(&inked), "{inked} ink pixels");
        assert!((0..512).all(|x| found.mask.data[101 * 512 + x] == 1));
    }

    #[test]
    fn blank_images_have_no_ink() {
        for level in [0, 128, 255] {
            assert!(binarize(&plane(40, 40, |_, _| level), &CancelFlag::never()).is_err());
        }
    }

    #[test]
    fn specks_and_pinholes_are_removed() {
        let mut p = plane(20, 20, |x, y| {
            let speck = (2..4).contains(&x) && (2..4).contains(&y);
            let bar = (5..15).contains(&x) && (8..13).contains(&y) && !(x == 9 && y == 10);
            u8::from(speck || bar)
        });
        remove_small_components(&mut p, 1, MIN_SPECK_PX, true, &CancelFlag::never()).unwrap();
        remove_small_components(&mut p, 0, MAX_PINHOLE_PX, false, &CancelFlag::never()).unwrap();
        assert_eq!(p.data[2 * 20 + 2], 0, "the 4-pixel speck is gone");
        assert_eq!(p.data[10 * 20 + 9], 1, "the pinhole is filled");
        assert_eq!(p.data[0], 0, "paper at the border stays paper");
    }
}
