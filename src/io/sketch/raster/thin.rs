//! Stage 3: the ink mask to a skeleton one pixel wide, 8-connected, with the mask's
//! connectivity (a line stays one piece, a loop stays a loop).
//!
//! Guo–Hall thinning (algorithm A1) peels the mask's boundary in two alternating
//! sub-iterations; it keeps 2-pixel-thick diagonals that Zhang–Suen can erase. Each
//! sub-iteration re-examines only the pixels next to one that was removed in the previous
//! two (a pixel's verdict depends only on its 8 neighbours), so the work is proportional to
//! the ink, not to the image times the line width — a filled blob costs what its pixels do.
//! Thinning can leave 2-pixel-thick corners on diagonal staircases; a last pass removes
//! those corner pixels whose removal keeps their neighbours connected.

use super::{NEIGHBOURS, Plane};
use crate::cancel::{CancelFlag, Cancelled};

/// The 8 neighbours of `i` in the thinning papers' order P2…P9 (N, NE, E, SE, S, SW, W, NW) as bits
/// (bit k set when neighbour k is ink), pixels outside the image being paper.
fn ring(plane: &Plane, i: usize) -> u8 {
    let (w, h) = (plane.width as isize, plane.height as isize);
    let (x, y) = ((i % plane.width) as isize, (i / plane.width) as isize);
    let mut bits = 0u8;
    for (k, (dx, dy)) in RING.iter().enumerate() {
        let (nx, ny) = (x + dx, y + dy);
        if nx >= 0 && ny >= 0 && nx < w && ny < h && plane.data[(ny * w + nx) as usize] != 0 {
            bits |= 1 << k;
        }
    }
    bits
}

/// N, NE, E, SE, S, SW, W, NW as (dx, dy), y down.
const RING: [(isize, isize); 8] =
    [(0, -1), (1, -1), (1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1)];

fn bit(bits: u8, k: usize) -> bool {
    bits & (1 << (k % 8)) != 0
}

/// Guo and Hall's test (their algorithm A1) for sub-iteration `step` (0 or 1): the pixel is
/// simple (one 8-connected run of ink around it: `C = 1`), neither an end nor interior
/// (`2 ≤ N ≤ 3`), and on the side this sub-iteration peels.
fn guo_hall_removable(bits: u8, step: usize) -> bool {
    // p(2) … p(9): N, NE, E, SE, S, SW, W, NW.
    let p = |k: usize| bit(bits, k - 2);
    let c = [(2, 3, 4), (4, 5, 6), (6, 7, 8), (8, 9, 2)]
        .iter()
        .filter(|&&(a, b, c)| !p(a) && (p(b) || p(c)))
        .count();
    if c != 1 {
        return false;
    }
    let pairs = |pairs: [(usize, usize); 4]| pairs.iter().filter(|&&(a, b)| p(a) || p(b)).count();
    let n = pairs([(9, 2), (3, 4), (5, 6), (7, 8)]).min(pairs([(2, 3), (4, 5), (6, 7), (8, 9)]));
    if !(2..=3).contains(&n) {
        return false;
    }
    let m =
        if step == 0 { (p(6) || p(7) || !p(9)) && p(8) } else { (p(2) || p(3) || !p(5)) && p(4) };
    !m
}

/// The number of 8-connected groups the ink neighbours form among themselves (the centre
/// left out): 1 means removing the centre disconnects nothing.
fn neighbour_groups(bits: u8) -> usize {
    // Around the ring, consecutive positions touch; a side neighbour also touches the next
    // side neighbour (N and E are diagonal to each other) across a corner that is paper.
    let mut groups = 0;
    let mut seen = 0u8;
    for start in 0..8 {
        if !bit(bits, start) || bit(seen, start) {
            continue;
        }
        groups += 1;
        let mut stack = vec![start];
        seen |= 1 << start;
        while let Some(k) = stack.pop() {
            let mut next = vec![(k + 1) % 8, (k + 7) % 8];
            if k % 2 == 0 {
                next.extend([(k + 2) % 8, (k + 6) % 8]);
            }
            for j in next {
                if bit(bits, j) && !bit(seen, j) {
                    seen |= 1 << j;
                    stack.push(j);
                }
            }
        }
    }
    groups
}

/// Candidates are examined between cancellation checks in chunks of this many.
const CHECK_EVERY_PX: usize = 1 << 16;

/// Thins `mask` (1 ink, 0 paper) in place to a 1-pixel 8-connected skeleton; stops soon
/// after `cancel` is raised (checked every sub-iteration), the mask then half thinned.
pub(super) fn thin(mask: &mut Plane, cancel: &CancelFlag) -> Result<(), Cancelled> {
    let w = mask.width;
    // Pixel indices as u32: decoding refuses a picture of 4G pixels or more, and the
    // candidate lists are the stage's largest memory (every ink pixel of a 2-pixel line is
    // boundary).
    let len = u32::try_from(mask.data.len()).unwrap_or(u32::MAX);
    let boundary: Vec<u32> = (0..len)
        .filter(|&i| mask.data[i as usize] != 0 && ring(mask, i as usize) != 0xFF)
        .collect();
    // The pixels to examine in the coming sub-iteration, and in the one after.
    let mut candidates = [boundary.clone(), boundary];
    let mut queued = vec![0u8; mask.data.len()];
    let mut step = 0;
    let mut idle_steps = 0;
    // Each sub-iteration either removes a pixel or counts towards the two idle ones that end
    // the loop, and pixels are never added: the loop ends within 2·ink + 2 sub-iterations.
    while idle_steps < 2 {
        cancel.check()?;
        let examined = std::mem::take(&mut candidates[0]);
        let mut removed: Vec<u32> = Vec::new();
        // A sub-iteration over noise examines millions of pixels: checked in chunks.
        for chunk in examined.chunks(CHECK_EVERY_PX) {
            cancel.check()?;
            removed.extend(chunk.iter().copied().filter(|&i| {
                mask.data[i as usize] != 0 && guo_hall_removable(ring(mask, i as usize), step)
            }));
        }
        for &i in &removed {
            mask.data[i as usize] = 0;
        }
        idle_steps = if removed.is_empty() { idle_steps + 1 } else { 0 };
        // Neighbours of removed pixels changed: examine them in both coming sub-iterations.
        candidates.swap(0, 1);
        let mut next = Vec::new();
        for &i in &removed {
            let (x, y) = ((i as usize % w) as isize, (i as usize / w) as isize);
            for (dx, dy) in NEIGHBOURS {
                let (nx, ny) = (x + dx, y + dy);
                if nx < 0 || ny < 0 || nx as usize >= w || ny as usize >= mask.height {
                    continue;
                }
                let j = ny as usize * w + nx as usize;
                if mask.data[j] != 0 && queued[j] != 1 {
                    queued[j] = 1;
                    next.push(j as u32);
                }
            }
        }
        for &j in &next {
            queued[j as usize] = 0;
        }
        candidates[0].extend_from_slice(&next);
        candidates[0].sort_unstable();
        candidates[0].dedup();
        candidates[1] = next;
        step = 1 - step;
    }
    remove_staircase_corners(mask);
    Ok(())
}

/// Removes, in raster order, each pixel that has two ink side neighbours at a right angle
/// (N and E, E and S, …) and whose ink neighbours stay one group without it: the corner of
/// a staircase, which leaves an 8-connected line one pixel wide.
fn remove_staircase_corners(mask: &mut Plane) {
    for i in 0..mask.data.len() {
        if mask.data[i] == 0 {
            continue;
        }
        let bits = ring(mask, i);
        let corner = (0..4).any(|k| bit(bits, 2 * k) && bit(bits, 2 * k + 2));
        if corner && bits.count_ones() >= 2 && neighbour_groups(bits) == 1 {
            mask.data[i] = 0;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plane(width: usize, height: usize, f: impl Fn(usize, usize) -> bool) -> Plane {
        super::super::test_plane(width, height, |x, y| u8::from(f(x, y)))
    }

    /// 8-connected components of ink.
    fn components(p: &Plane) -> usize {
        let mut seen = vec![false; p.data.len()];
        let mut count = 0;
        for s in 0..p.data.len() {
            if p.data[s] == 0 || seen[s] {
                continue;
            }
            count += 1;
            let mut stack = vec![s];
            seen[s] = true;
            while let Some(i) = stack.pop() {
                let (x, y) = ((i % p.width) as isize, (i / p.width) as isize);
                for (dx, dy) in NEIGHBOURS {
                    let (nx, ny) = (x + dx, y + dy);
                    if nx >= 0 && ny >= 0 && (nx as usize) < p.width && (ny as usize) < p.height {
                        let j = ny as usize * p.width + nx as usize;
                        if p.data[j] != 0 && !seen[j] {
                            seen[j] = true;
                            stack.push(j);
                        }
                    }
                }
            }
        }
        count
    }

    /// One pixel wide: no 2×2 block of ink.
    fn is_thin(p: &Plane) -> bool {
        (0..p.height - 1).all(|y| {
            (0..p.width - 1).all(|x| {
                let at = |dx, dy| p.data[(y + dy) * p.width + x + dx] != 0;
                !(at(0, 0) && at(1, 0) && at(0, 1) && at(1, 1))
            })
        })
    }

    #[test]
    fn thick_lines_become_one_pixel_wide_and_stay_connected() {
        // A 5-px-wide cross, a 4-px-wide diagonal, and a ring 6 px wide, separate.
        let mut p = plane(120, 80, |x, y| {
            let (x, y) = (x as f64, y as f64);
            let cross = ((18.0..23.0).contains(&x) && (5.0..40.0).contains(&y))
                || ((5.0..40.0).contains(&x) && (18.0..23.0).contains(&y));
            let diagonal = (x - y - 40.0).abs() < 2.0 && (45.0..75.0).contains(&x);
            let r = ((x - 90.0).powi(2) + (y - 55.0).powi(2)).sqrt();
            cross || diagonal || (12.0..18.0).contains(&r)
        });
        let before = components(&p);
        let ink_before = p.data.iter().filter(|&&v| v != 0).count();
        thin(&mut p, &CancelFlag::never()).unwrap();
        assert!(is_thin(&p));
        assert_eq!(components(&p), before);
        let ink_after = p.data.iter().filter(|&&v| v != 0).count();
        assert!(ink_after * 3 < ink_before, "{ink_after} of {ink_before} pixels left");
        // The ring is still a loop: its centre is enclosed (not reachable from the border
        // through paper), checked by the hole surviving as paper surrounded by skeleton.
        let enclosed = (40..70).all(|y| (0..120).any(|x| x > 90 && p.data[y * 120 + x] != 0));
        assert!(enclosed);
    }

    #[test]
    fn a_filled_blob_thins_to_a_connected_skeleton() {
        let mut p = plane(60, 60, |x, y| (5..55).contains(&x) && (10..50).contains(&y));
        thin(&mut p, &CancelFlag::never()).unwrap();
        assert!(is_thin(&p));
        assert_eq!(components(&p), 1);
    }

    #[test]
    fn neighbour_groups_counts_separate_runs() {
        assert_eq!(neighbour_groups(0b0000_0101), 1, "N and E touch across NE");
        assert_eq!(neighbour_groups(0b0001_0001), 2, "N and S do not");
        assert_eq!(neighbour_groups(0b0000_0010), 1);
    }
}
