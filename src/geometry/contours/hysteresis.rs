//! Visibility hysteresis ([`ContourParams::visibility_hysteresis_intervals`]): a flickering
//! stretch of samples is decided by its longer neighbours.
//!
//! [`ContourParams::visibility_hysteresis_intervals`]: super::ContourParams::visibility_hysteresis_intervals

/// Flips every run of equal visibility shorter than `min_run` samples that lies between two
/// runs of the other kind (around the seam too, for a closed chain), so that a flickering
/// stretch is decided by its longer neighbours. Hidden gaps are filled before visible
/// dashes are removed: of a dash-gap-dash pattern the drawing keeps the line. Flipping runs
/// of one value never shortens another run of that value, so one sweep per value suffices.
/// The ends of an open chain are left as they are (a curve may end in a short hidden run).
pub(super) fn steady_visibility(
    visible: &mut [bool],
    min_run: usize,
    closed: bool,
    may_fill: impl Fn(usize) -> bool,
) {
    let n = visible.len();
    for flipped in [false, true] {
        let runs = runs_of(visible, closed);
        if runs.len() < if closed { 2 } else { 3 } {
            continue;
        }
        for (k, &(start, len, value)) in runs.iter().enumerate() {
            let interior = closed || (k > 0 && k + 1 < runs.len());
            let allowed = value || (0..len).all(|i| may_fill((start + i) % n));
            if interior && value == flipped && len < min_run && allowed {
                for i in 0..len {
                    visible[(start + i) % n] = !value;
                }
            }
        }
    }
}

/// Runs of equal values: (first index, length, value). For a closed sequence a run may wrap
/// past the end, and the first run starts where the value changes.
fn runs_of(values: &[bool], closed: bool) -> Vec<(usize, usize, bool)> {
    let n = values.len();
    let offset = if closed {
        match (0..n).find(|&i| values[i] != values[(i + n - 1) % n]) {
            Some(i) => i,
            None => return vec![(0, n, values[0])],
        }
    } else {
        0
    };
    let mut runs: Vec<(usize, usize, bool)> = Vec::new();
    for j in 0..n {
        let i = (offset + j) % n;
        match runs.last_mut() {
            Some(run) if run.2 == values[i] => run.1 += 1,
            _ => runs.push((i, 1, values[i])),
        }
    }
    runs
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pattern(s: &str) -> Vec<bool> {
        s.chars().map(|c| c == '#').collect()
    }

    fn shown(v: &[bool]) -> String {
        v.iter().map(|&b| if b { '#' } else { '.' }).collect()
    }

    #[test]
    fn flicker_is_decided_by_the_longer_neighbours() {
        let cases = [
            // A short hidden gap in a visible curve is filled; a long one stays.
            ("#####..#####", "############"),
            ("####.....####", "####.....####"),
            // A visible dash in a hidden stretch goes, unless it is long.
            ("....##......", "............"),
            ("...#####....", "...#####...."),
            // Dash-gap-dash: the gaps are filled first, so the line stays.
            ("....#.#.#.#####", "....###########"),
            // The ends of an open chain are left alone.
            ("#.....##", "#.....##"),
        ];
        for (input, expected) in cases {
            let mut v = pattern(input);
            steady_visibility(&mut v, 3, false, |_| true);
            assert_eq!(shown(&v), expected, "{input}");
        }
        // Around a closed loop's seam, and a gap that is not grazing stays hidden.
        let mut v = pattern(".#########.");
        steady_visibility(&mut v, 3, true, |_| true);
        assert_eq!(shown(&v), "###########");
        let mut v = pattern("#####..#####");
        steady_visibility(&mut v, 3, false, |_| false);
        assert_eq!(shown(&v), "#####..#####");
    }
}
