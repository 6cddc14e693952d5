//! The time-warped position error that the AMP paper reports (Peng et al. 2021, Table 3): the
//! mean distance, in metres, between the character's and the reference's joint positions
//! relative to their roots, after dynamic time warping has aligned the two sequences. A
//! policy that imitates the clip's motion but runs a little ahead of or behind its clock is
//! not charged for the lag, as the frame-by-frame pose error charges it.
//!
//! Definition used here: frames are the states after the reset and after each policy step;
//! a frame's joints are every body but the root, relative to the root in the root's own
//! heading frame (so a character that turned off the clip's line is judged on its pose, and
//! its drift is measured apart). The cost of pairing frame i of one sequence with frame j of
//! the other is the mean over joints of the Euclidean distance. The alignment is classic DTW:
//! it starts at both first frames, ends at both last ones, and each step advances one
//! sequence, the other or both; of the alignments with the least total cost, the error is
//! that total divided by the number of pairs on it.

/// A sequence of frames, each the same number of joints.
pub type Frames = [Vec<[f64; 3]>];

/// Mean over joints of the distance between two frames' joints.
fn frame_distance(a: &[[f64; 3]], b: &[[f64; 3]]) -> f64 {
    let sum: f64 = a
        .iter()
        .zip(b)
        .map(|(p, q)| {
            ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
        })
        .sum();
    sum / a.len().max(1) as f64
}

/// The time-warped position error between `character` and `reference` (metres); `None` when
/// either is empty, frames differ in their joint counts, or a position is not finite.
pub fn time_warped_error(character: &Frames, reference: &Frames) -> Option<f64> {
    let (n, m) = (character.len(), reference.len());
    let joints = character.first()?.len();
    let consistent = |frames: &Frames| {
        frames
            .iter()
            .all(|f| f.len() == joints && f.iter().flatten().all(|v| v.is_finite()))
    };
    if m == 0 || joints == 0 || !consistent(character) || !consistent(reference) {
        return None;
    }
    // Two rows of (total cost, pairs on the path) over the reference's frames.
    let mut previous = vec![(f64::INFINITY, 0usize); m];
    let mut current = vec![(f64::INFINITY, 0usize); m];
    for (i, frame) in character.iter().enumerate() {
        for j in 0..m {
            let cost = frame_distance(frame, &reference[j]);
            let best = if i == 0 && j == 0 {
                (0.0, 0)
            } else {
                let mut candidates = [(f64::INFINITY, 0usize); 3];
                if i > 0 {
                    candidates[0] = previous[j];
                }
                if j > 0 {
                    candidates[1] = current[j - 1];
                }
                if i > 0 && j > 0 {
                    candidates[2] = previous[j - 1];
                }
                // Least cost; of equal costs, the shorter path (the diagonal).
                candidates
                    .into_iter()
                    .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)))
                    .expect("three candidates")
            };
            current[j] = (best.0 + cost, best.1 + 1);
        }
        std::mem::swap(&mut previous, &mut current);
    }
    let (total, pairs) = previous[m - 1];
    debug_assert!(pairs >= n.max(m));
    Some(total / pairs as f64)
}

/// The same distance without warping: frame k against frame k, over the shorter sequence.
pub fn frame_by_frame_error(character: &Frames, reference: &Frames) -> Option<f64> {
    let n = character.len().min(reference.len());
    if n == 0 {
        return None;
    }
    let sum: f64 = (0..n)
        .map(|k| frame_distance(&character[k], &reference[k]))
        .sum();
    Some(sum / n as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A moving two-joint skeleton: frame k of a periodic motion.
    fn frame(k: f64) -> Vec<[f64; 3]> {
        let t = k * 0.2;
        vec![
            [0.3 * t.sin(), 0.1, 0.2 * t.cos()],
            [0.5 * (2.0 * t).cos(), -0.2 + 0.1 * t.sin(), 0.4],
        ]
    }

    fn clip(range: std::ops::Range<usize>) -> Vec<Vec<[f64; 3]>> {
        range.map(|k| frame(k as f64)).collect()
    }

    #[test]
    fn a_clip_against_itself_has_no_error() {
        let a = clip(0..60);
        assert_eq!(time_warped_error(&a, &a), Some(0.0));
        assert_eq!(frame_by_frame_error(&a, &a), Some(0.0));
    }

    #[test]
    fn a_copy_late_by_some_frames_has_no_error_once_warped() {
        // The character holds the first pose for 7 frames and then plays the clip; the
        // reference plays it and holds the last pose: the same motion, 7 frames apart.
        let lag = 7;
        let motion = clip(0..60);
        let mut late = vec![motion[0].clone(); lag];
        late.extend(motion.iter().cloned());
        let mut on_time = motion.clone();
        on_time.extend(std::iter::repeat_n(motion[59].clone(), lag));
        let unwarped = frame_by_frame_error(&late, &on_time).unwrap();
        assert!(unwarped > 0.05, "{unwarped}");
        let warped = time_warped_error(&late, &on_time).unwrap();
        assert!(warped.abs() < 1e-12, "{warped}");
        // And the other way round.
        assert!(time_warped_error(&on_time, &late).unwrap().abs() < 1e-12);
    }

    #[test]
    fn a_known_offset_gives_its_distance() {
        // A still pose with every joint 3 cm off (1.8 cm, −2.4 cm): every pairing costs 3 cm.
        let still: Vec<Vec<[f64; 3]>> = vec![frame(0.0); 20];
        let shifted: Vec<Vec<[f64; 3]>> = still
            .iter()
            .map(|f| {
                f.iter()
                    .map(|p| [p[0] + 0.018, p[1] - 0.024, p[2]])
                    .collect()
            })
            .collect();
        let e = time_warped_error(&shifted, &still).unwrap();
        assert!((e - 0.03).abs() < 1e-12, "{e}");
        // A motion in the ground plane, raised 5 cm: pairing frame i with j costs
        // √(d_ij² + 0.05²) ≥ 0.05, with equality on the diagonal, so the error is 5 cm.
        let flat: Vec<Vec<[f64; 3]>> = clip(0..50)
            .iter()
            .map(|f| f.iter().map(|p| [p[0], p[1], 0.0]).collect())
            .collect();
        let raised: Vec<Vec<[f64; 3]>> = flat
            .iter()
            .map(|f| f.iter().map(|p| [p[0], p[1], 0.05]).collect())
            .collect();
        let e = time_warped_error(&raised, &flat).unwrap();
        assert!((e - 0.05).abs() < 1e-12, "{e}");
        assert!((frame_by_frame_error(&raised, &flat).unwrap() - 0.05).abs() < 1e-12);
    }

    #[test]
    fn the_mean_is_over_the_pairs_of_the_path() {
        // One joint on a line: character at 0, 1; reference at 0, 0, 1. The best alignment
        // pairs (0,0), (0,0), (1,1) — three pairs, no cost.
        let at = |x: f64| vec![[x, 0.0, 0.0]];
        let e = time_warped_error(&[at(0.0), at(1.0)], &[at(0.0), at(0.0), at(1.0)]).unwrap();
        assert_eq!(e, 0.0);
        // Character 0, 2 against reference 0, 1: pairs (0,0), (1,1) cost 1 over 2 pairs.
        let e = time_warped_error(&[at(0.0), at(2.0)], &[at(0.0), at(1.0)]).unwrap();
        assert!((e - 0.5).abs() < 1e-12, "{e}");
    }

    #[test]
    fn empty_or_ragged_or_non_finite_sequences_have_none() {
        let a = clip(0..5);
        assert_eq!(time_warped_error(&[], &a), None);
        assert_eq!(time_warped_error(&a, &[]), None);
        let mut ragged = a.clone();
        ragged[2].pop();
        assert_eq!(time_warped_error(&ragged, &a), None);
        let mut nan = a.clone();
        nan[1][0][2] = f64::NAN;
        assert_eq!(time_warped_error(&a, &nan), None);
    }
}
