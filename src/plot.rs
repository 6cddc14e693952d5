//! Learning curves as pictures: `curves.png` and `curves.svg` of one or several runs' metrics
//! over samples — episode length, falls, pose error, task and style reward, α, and for a
//! steered run its heading error; a dataset's run adds a line a clip to the panels its
//! metrics split by clip. `train` keeps a run's own up to date at each checkpoint; `stride
//! plot` overlays runs.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::error::bad_input;
use crate::output::{DrawResult, write_png_atomically, write_svg_atomically};
use crate::run_dir::{METRICS_ARCHIVE, METRICS_FILE, Metrics};

/// The curves file a run directory keeps.
pub const CURVES_FILE: &str = "curves.png";

const SIZE: (u32, u32) = (1500, 820);

/// Logs averaged into each plotted point, so per-iteration noise does not hide the trend.
const SMOOTHING: usize = 20;

/// The panels: metrics.csv column and its caption.
const PANELS: [(&str, &str); 6] = [
    ("episode_length", "episode length (steps)"),
    ("falls", "falls per iteration"),
    ("pose_error", "pose error (rad)"),
    ("task_reward", "task reward"),
    ("disc_reward", "style (discriminator) reward"),
    ("alpha", "α (task weight)"),
];

/// The panel a steered run adds (its metrics.csv has the column; others leave it empty).
const STEER_PANEL: (&str, &str) = ("heading_error_deg", "heading error (°, every step)");

/// One run's curves (or one clip's of a dataset's run): its label and, per panel ([`PANELS`],
/// then [`STEER_PANEL`]), (million samples, smoothed value) points.
struct Curves {
    label: String,
    panels: Vec<Vec<(f64, f64)>>,
    steered: bool,
}

/// The first column of each clip's group in a dataset run's `metrics.csv`
/// (`sim::env::ClipStats`): `steps_NAME` names the clip.
const CLIP_STEPS_PREFIX: &str = "steps_";

impl Curves {
    /// The run in `dir`, then each of its clips when its metrics split by clip: `NAME` of
    /// `steps_NAME` reads `episode_length_NAME`, `falls_NAME`, … into the panels of those
    /// names, the others left empty.
    fn read(dir: &Path) -> anyhow::Result<Vec<Curves>> {
        if !dir.join(METRICS_FILE).is_file() && !dir.join(METRICS_ARCHIVE).is_file() {
            return Err(bad_input(format!(
                "{} is not a run directory (it has no {METRICS_FILE} nor an archived \
                 {METRICS_ARCHIVE})",
                dir.display()
            )));
        }
        let metrics = Metrics::read_run(dir)?;
        let samples = metrics.column("samples")?;
        let mut panels = Vec::with_capacity(PANELS.len() + 1);
        for (column, _) in PANELS {
            let values = metrics.column(column)?;
            panels.push(smooth(&samples, &values));
        }
        let heading = metrics.column(STEER_PANEL.0).ok();
        let steered = heading.is_some();
        panels.push(heading.map_or_else(Vec::new, |values| smooth(&samples, &values)));
        let label = dir.file_name().map_or_else(
            || dir.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        );
        let clip_panel = |clip: &str, column: &str| {
            metrics
                .column(&format!("{column}_{clip}"))
                .map_or_else(|_| Vec::new(), |values| smooth(&samples, &values))
        };
        let clips = metrics
            .header()
            .iter()
            .filter_map(|h| h.strip_prefix(CLIP_STEPS_PREFIX))
            .map(|clip| Curves {
                label: format!("{label}: {clip}"),
                panels: PANELS
                    .iter()
                    .chain([&STEER_PANEL])
                    .map(|(column, _)| clip_panel(clip, column))
                    .collect(),
                steered,
            })
            .collect::<Vec<_>>();
        let run = Curves {
            label,
            panels,
            steered,
        };
        Ok(std::iter::once(run).chain(clips).collect())
    }
}

/// Means of [`SMOOTHING`] consecutive logs, at their last sample count (in millions); logs
/// with a non-finite value are left out.
fn smooth(samples: &[f64], values: &[f64]) -> Vec<(f64, f64)> {
    let finite: Vec<(f64, f64)> = samples
        .iter()
        .zip(values)
        .filter(|(s, v)| s.is_finite() && v.is_finite())
        .map(|(&s, &v)| (s / 1e6, v))
        .collect();
    finite
        .chunks(SMOOTHING)
        .map(|chunk| {
            let x = chunk[chunk.len() - 1].0;
            let y = chunk.iter().map(|p| p.1).sum::<f64>() / chunk.len() as f64;
            (x, y)
        })
        .collect()
}

/// Draws the curves of the runs in `dirs` (one line each) to `png` and the `.svg` beside it.
///
/// # Errors
///
/// A folder without a readable metrics.csv (naming it), an output that cannot be written.
pub fn draw(dirs: &[PathBuf], png: &Path) -> anyhow::Result<()> {
    if dirs.is_empty() {
        return Err(bad_input("plot: no run directories given"));
    }
    let mut runs = Vec::with_capacity(dirs.len());
    for dir in dirs {
        runs.extend(Curves::read(dir)?);
    }
    write_png_atomically(png, SIZE, |root| draw_panels(&root, &runs))?;
    write_svg_atomically(&png.with_extension("svg"), SIZE, |root| {
        draw_panels(&root, &runs)
    })
}

/// `stride plot RUN_DIR… [--out FILE.png]`.
pub fn run(dirs: &[PathBuf], out: Option<&Path>) -> anyhow::Result<()> {
    let png = match (out, dirs) {
        (Some(out), _) => {
            if out.extension().and_then(|e| e.to_str()) != Some("png") {
                return Err(bad_input(format!(
                    "--out {}: expected a .png file (the .svg is written beside it)",
                    out.display()
                )));
            }
            out.to_owned()
        }
        (None, [one]) => one.join(CURVES_FILE),
        (None, _) => PathBuf::from(CURVES_FILE),
    };
    draw(dirs, &png)?;
    eprintln!(
        "stride: wrote {} and {}",
        png.display(),
        png.with_extension("svg").display()
    );
    Ok(())
}

fn color(k: usize) -> RGBColor {
    const PALETTE: [RGBColor; 8] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(90, 90, 90),
    ];
    PALETTE[k % PALETTE.len()]
}

/// The y axis of a panel whose points span `lo..hi`: 5 % more either side, or for a flat curve
/// (a fixed α) a band of 10 % of its value (at least ±0.05) around it, whose ticks read as
/// distinct numbers rather than the one value repeated; `0..1` for a panel without points.
fn y_range(lo: f64, hi: f64) -> (f64, f64) {
    if !(lo.is_finite() && hi.is_finite()) {
        (0.0, 1.0)
    } else if hi - lo <= 1e-6 * hi.abs().max(1.0) {
        let pad = (0.1 * hi.abs()).max(0.05);
        (lo - pad, hi + pad)
    } else {
        let span = hi - lo;
        (lo - 0.05 * span, hi + 0.05 * span)
    }
}

fn draw_panels<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, runs: &[Curves]) -> DrawResult<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let steered = runs.iter().any(|r| r.steered);
    let areas = root.split_evenly(if steered { (2, 4) } else { (2, 3) });
    let shown = PANELS.iter().chain(steered.then_some(&STEER_PANEL));
    for (p, (area, (_, caption))) in areas.iter().zip(shown).enumerate() {
        let points = runs.iter().flat_map(|r| r.panels[p].iter());
        let (x_max, lo, hi) = points.fold(
            (1e-3f64, f64::INFINITY, f64::NEG_INFINITY),
            |(x, lo, hi), &(px, py)| (x.max(px), lo.min(py), hi.max(py)),
        );
        let (lo, hi) = y_range(lo, hi);
        let mut chart = ChartBuilder::on(area)
            .caption(caption, ("sans-serif", 20))
            .margin(10)
            .x_label_area_size(34)
            .y_label_area_size(54)
            .build_cartesian_2d(0.0..x_max, lo..hi)?;
        chart.configure_mesh().x_desc("samples (millions)").draw()?;
        for (k, run) in runs.iter().enumerate() {
            let c = color(k);
            chart
                .draw_series(LineSeries::new(run.panels[p].clone(), c.stroke_width(2)))?
                .label(run.label.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2))
                });
        }
        if p == 0 {
            chart
                .configure_series_labels()
                .border_style(BLACK)
                .background_style(WHITE.mix(0.8))
                .draw()?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_flat_curve_gets_a_band_around_it_and_others_five_percent_more() {
        assert_eq!(y_range(1.0, 1.0), (0.9, 1.1));
        assert_eq!(y_range(0.0, 0.0), (-0.05, 0.05));
        let (lo, hi) = y_range(0.2, 0.6);
        assert!(
            (lo - 0.18).abs() < 1e-12 && (hi - 0.62).abs() < 1e-12,
            "{lo} {hi}"
        );
        assert_eq!(y_range(f64::INFINITY, f64::NEG_INFINITY), (0.0, 1.0));
    }

    /// Dark pixels of `text` drawn at a label's size.
    fn ink(text: &str) -> usize {
        let (w, h) = (40u32, 30u32);
        let mut buffer = vec![255u8; (w * h * 3) as usize];
        {
            let root = BitMapBackend::with_buffer(&mut buffer, (w, h)).into_drawing_area();
            root.draw(&Text::new(text, (10, 5), ("sans-serif", 12)))
                .unwrap();
            root.present().unwrap();
        }
        buffer.chunks(3).filter(|px| px[0] < 128).count()
    }

    #[test]
    fn a_letter_reaching_left_of_its_origin_is_drawn_whole() {
        // `j` and `J` start left of where they are placed (a negative left side bearing): the
        // glyph's bitmap is clipped on the left, and font-kit read it from its first column
        // however much was clipped, drawing a label's `jog` as `,og` (third_party/font-kit).
        let (j, i) = (ink("j"), ink("i"));
        assert!(j >= i, "j has {j} dark pixels, i {i}");
        assert!(
            ink("J") >= ink("I"),
            "J {} against I {}",
            ink("J"),
            ink("I")
        );
    }

    #[test]
    fn a_dataset_run_gets_a_line_a_clip_in_the_panels_split_by_clip() {
        let dir = std::env::temp_dir().join(format!("stride-plot-clips-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let columns = "iteration,samples,episode_length,falls,pose_error,task_reward,disc_reward,\
                       alpha,steps_walk,falls_walk,episode_length_walk,pose_error_walk,\
                       steps_my_jog,falls_my_jog,episode_length_my_jog,pose_error_my_jog";
        let rows = "1,32,10,3,0.2,0.5,1.0,0.5,20,1,12,0.1,12,2,9,0.3\n\
                    2,64,11,1,0.2,0.5,1.0,0.5,32,1,11,0.2,0,0,NaN,NaN\n";
        std::fs::write(dir.join(METRICS_FILE), format!("{columns}\n{rows}")).unwrap();
        let curves = Curves::read(&dir).unwrap();
        let labels: Vec<&str> = curves.iter().map(|c| c.label.as_str()).collect();
        let name = dir.file_name().unwrap().to_str().unwrap();
        assert_eq!(
            labels,
            [
                name.to_owned(),
                format!("{name}: walk"),
                format!("{name}: my_jog")
            ]
        );
        let (walk, jog) = (&curves[1], &curves[2]);
        // Episode length, falls and pose error by clip (each log smoothed into one point);
        // the task reward, style reward and α are not split, and a clip's NaN logs are left out.
        assert_eq!(walk.panels[0], [(0.000064, 11.5)]);
        assert_eq!(walk.panels[1], [(0.000064, 1.0)]);
        assert_eq!(jog.panels[0], [(0.000032, 9.0)]);
        assert!(
            walk.panels[3..].iter().all(Vec::is_empty),
            "{:?}",
            walk.panels
        );
        assert!(!walk.steered);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn smoothing_averages_consecutive_logs_and_skips_non_finite_ones() {
        let samples: Vec<f64> = (1..=45).map(|i| f64::from(i) * 1e5).collect();
        let mut values: Vec<f64> = (1..=45).map(f64::from).collect();
        values[3] = f64::NAN;
        let points = smooth(&samples, &values);
        // 44 finite logs: two full groups of 20 and one of 4.
        assert_eq!(points.len(), 3);
        let first: f64 = [1.0, 2.0, 3.0]
            .into_iter()
            .chain((5..=21).map(f64::from))
            .sum::<f64>()
            / 20.0;
        assert!((points[0].1 - first).abs() < 1e-12, "{points:?}");
        assert!((points[0].0 - 2.1).abs() < 1e-12, "{points:?}");
        assert!((points[2].0 - 4.5).abs() < 1e-12, "{points:?}");
    }
}
