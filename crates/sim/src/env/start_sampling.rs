//! Where reference state initialisation starts a training episode in its clip.
//!
//! DeepMimic and AMP draw the start uniformly over the clip ([`StartSampling::Uniform`], the
//! default). A clip can hold a short stretch from which almost every start falls — the
//! backflip's last push before take-off, 6 % of its cycle, where a start gets under half the
//! take-off's angular momentum — and uniform starts visit it as rarely as anywhere else, while
//! its episodes end within half a second and add few samples. With
//! [`StartSampling::FallWeighted`] each environment keeps, for every bin of about
//! [`BIN_SECONDS`] of each clip, decaying counts of the episodes that started there and of
//! those that fell within one cycle of their start (or within the episode limit, if shorter),
//! and draws half of its starts uniformly and half in proportion to each bin's rate of such
//! falls (with a prior of one fall in two episodes, so an unvisited bin is drawn too). Like
//! BeyondMimic's adaptive sampling, which weights bins by where episodes fail, it spends
//! samples where the policy still falls; it weights by where the failing episodes began, the
//! figure that evaluation from random phases counts. Evaluation always starts uniformly.

use crate::clip::Clip;

/// How training episodes' start times are drawn.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum StartSampling {
    /// Uniformly over the clip (DeepMimic, AMP).
    #[default]
    Uniform,
    /// Half uniformly, half toward the stretches of the clip whose starts fall within a cycle.
    FallWeighted,
}

/// The bins' target width in seconds: a clip of duration `d` has `ceil(d / BIN_SECONDS)` bins of
/// equal width.
pub const BIN_SECONDS: f64 = 0.1;
/// The share of starts drawn uniformly, so no stretch of the clip is forgotten.
pub const UNIFORM_SHARE: f64 = 0.5;
/// The counts forget at a rate that keeps about this many episodes per bin.
const EPISODES_REMEMBERED_PER_BIN: f64 = 25.0;

/// One clip's bins.
#[derive(Clone, Debug, PartialEq)]
struct ClipBins {
    /// The clip's duration, seconds.
    duration: f64,
    /// Decaying counts of episodes started in each bin, and of those that fell early.
    episodes: Vec<f64>,
    falls: Vec<f64>,
}

impl ClipBins {
    fn new(duration: f64) -> ClipBins {
        let count = ((duration / BIN_SECONDS).ceil() as usize).max(1);
        ClipBins {
            duration,
            episodes: vec![0.0; count],
            falls: vec![0.0; count],
        }
    }

    /// Each bin's width, seconds (0 for a clip of no duration).
    fn width(&self) -> f64 {
        if self.duration > 0.0 {
            self.duration / self.episodes.len() as f64
        } else {
            0.0
        }
    }

    fn bin_of(&self, time: f64) -> usize {
        let width = self.width();
        if width > 0.0 {
            ((time / width).max(0.0) as usize).min(self.episodes.len() - 1)
        } else {
            0
        }
    }

    /// Each bin's rate of early falls, with a prior of one half.
    fn fall_rate(&self, bin: usize) -> f64 {
        (self.falls[bin] + 0.5) / (self.episodes[bin] + 1.0)
    }
}

/// One environment's fall counts by start, for [`StartSampling::FallWeighted`].
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct StartSampler {
    clips: Vec<ClipBins>,
}

impl StartSampler {
    /// Empty counts (every start as likely) for clips of these durations.
    pub(crate) fn new<'a>(clips: impl IntoIterator<Item = &'a Clip>) -> StartSampler {
        StartSampler {
            clips: clips
                .into_iter()
                .map(|clip| ClipBins::new(clip.duration()))
                .collect(),
        }
    }

    /// Notes an episode of clip `clip` that started at `start_time` and whether it fell early.
    pub(crate) fn record(&mut self, clip: usize, start_time: f64, fell_early: bool) {
        let bins = &mut self.clips[clip];
        let decay = 1.0 - 1.0 / (EPISODES_REMEMBERED_PER_BIN * bins.episodes.len() as f64);
        bins.episodes.iter_mut().for_each(|n| *n *= decay);
        bins.falls.iter_mut().for_each(|n| *n *= decay);
        let bin = bins.bin_of(start_time);
        bins.episodes[bin] += 1.0;
        if fell_early {
            bins.falls[bin] += 1.0;
        }
    }

    /// The probability of starting in each bin of clip `clip`, in order.
    fn bin_probabilities(&self, clip: usize) -> impl Iterator<Item = f64> + '_ {
        let bins = &self.clips[clip];
        let count = bins.episodes.len();
        let total: f64 = (0..count).map(|b| bins.fall_rate(b)).sum();
        (0..count).map(move |b| {
            UNIFORM_SHARE / count as f64 + (1.0 - UNIFORM_SHARE) * bins.fall_rate(b) / total
        })
    }

    /// [`StartSampler::bin_probabilities`], collected.
    pub(crate) fn probabilities(&self, clip: usize) -> Vec<f64> {
        self.bin_probabilities(clip).collect()
    }

    /// A start time in clip `clip` from two uniform numbers in [0, 1): `pick` chooses the bin
    /// by [`StartSampler::probabilities`], `within` the time in it. Allocation-free: it runs at
    /// every reset of a training episode.
    pub(crate) fn draw(&self, clip: usize, pick: f64, within: f64) -> f64 {
        let bins = &self.clips[clip];
        let last = bins.episodes.len() - 1;
        let mut left = pick;
        let bin = self
            .bin_probabilities(clip)
            .position(|p| {
                let inside = left < p;
                left -= p;
                inside
            })
            .unwrap_or(last);
        ((bin as f64 + within) * bins.width()).min(bins.duration.next_down())
    }

    /// Bytes of [`StartSampler::write`]'s output.
    pub(crate) fn snapshot_bytes(&self) -> usize {
        self.clips.iter().map(|c| 16 * c.episodes.len()).sum()
    }

    /// Appends the counts, clip by clip (episodes, then falls, per bin).
    pub(crate) fn write(&self, out: &mut Vec<u8>) {
        for clip in &self.clips {
            for (n, f) in clip.episodes.iter().zip(&clip.falls) {
                out.extend(n.to_le_bytes());
                out.extend(f.to_le_bytes());
            }
        }
    }

    /// The counts [`StartSampler::write`] wrote for a sampler of these clips.
    pub(crate) fn read(&self, bytes: &[u8]) -> Result<StartSampler, String> {
        if bytes.len() != self.snapshot_bytes() {
            return Err("start counts have the wrong size".into());
        }
        let mut values = bytes
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")));
        let mut read = self.clone();
        for clip in &mut read.clips {
            for (n, f) in clip.episodes.iter_mut().zip(&mut clip.falls) {
                (*n, *f) = (values.next().expect("sized"), values.next().expect("sized"));
                if !(n.is_finite() && f.is_finite() && *f >= 0.0 && *f <= *n + 1e-9) {
                    return Err(format!(
                        "start counts {n} episodes, {f} falls are not counts"
                    ));
                }
            }
        }
        Ok(read)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sampler(duration: f64) -> StartSampler {
        StartSampler {
            clips: vec![ClipBins::new(duration)],
        }
    }

    #[test]
    fn bins_are_about_a_tenth_of_a_second_and_cover_the_clip() {
        let s = sampler(1.75);
        assert_eq!(s.clips[0].episodes.len(), 18);
        assert!((s.clips[0].width() * 18.0 - 1.75).abs() < 1e-12);
        assert_eq!(s.clips[0].bin_of(0.0), 0);
        assert_eq!(s.clips[0].bin_of(1.7499), 17);
        assert_eq!(s.clips[0].bin_of(5.0), 17);
    }

    #[test]
    fn without_counts_every_bin_is_as_likely() {
        let p = sampler(1.0).probabilities(0);
        assert_eq!(p.len(), 10);
        assert!(p.iter().all(|&x| (x - 0.1).abs() < 1e-12), "{p:?}");
    }

    #[test]
    fn a_bin_whose_starts_fall_is_drawn_more_and_the_rest_keep_the_uniform_share() {
        let mut s = sampler(1.0);
        for i in 0..400 {
            let bin = i % 10;
            s.record(0, bin as f64 * 0.1 + 0.05, bin == 3);
        }
        let p = s.probabilities(0);
        assert!((p.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        // Bin 3's rate is near 1, the others' near 0: bin 3 takes most of the weighted half.
        assert!(p[3] > 0.4, "{p:?}");
        for (b, &x) in p.iter().enumerate().filter(|&(b, _)| b != 3) {
            assert!((UNIFORM_SHARE / 10.0..0.07).contains(&x), "bin {b}: {p:?}");
        }
        // Draws follow the probabilities: a pick inside bin 3's share lands in bin 3.
        let before: f64 = p[..3].iter().sum();
        let t = s.draw(0, before + 0.5 * p[3], 0.25);
        assert!((t - 0.325).abs() < 1e-12, "{t}");
        assert!(s.draw(0, 0.999_999, 0.999_999) < 1.0);
    }

    #[test]
    fn old_episodes_are_forgotten() {
        let mut s = sampler(0.1);
        for _ in 0..100 {
            s.record(0, 0.0, true);
        }
        let fell = s.clips[0].fall_rate(0);
        for _ in 0..200 {
            s.record(0, 0.0, false);
        }
        let stood = s.clips[0].fall_rate(0);
        assert!(fell > 0.95 && stood < 0.05, "{fell} then {stood}");
        // The count stays near the remembered number of episodes.
        assert!(s.clips[0].episodes[0] < EPISODES_REMEMBERED_PER_BIN + 1.0);
    }

    #[test]
    fn counts_round_trip_and_bad_ones_are_refused() {
        let mut s = sampler(0.35);
        s.record(0, 0.12, true);
        s.record(0, 0.3, false);
        let mut bytes = Vec::new();
        s.write(&mut bytes);
        assert_eq!(bytes.len(), s.snapshot_bytes());
        assert_eq!(sampler(0.35).read(&bytes).unwrap(), s);
        assert!(sampler(0.5).read(&bytes).is_err());
        let mut bad = bytes.clone();
        bad[8..16].copy_from_slice(&5.0f64.to_le_bytes());
        assert!(sampler(0.35).read(&bad).unwrap_err().contains("not counts"));
    }
}
