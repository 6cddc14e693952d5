//! TensorBoard event files of a run's [`IterationMetrics`]: every metric as a scalar against
//! samples, under a tag grouped by what it measures (`reward/`, `loss/`, `balancer/`, `ppo/`,
//! `disc/`, `episode/`, `eval/`, `time/`; [`tag`]), and the run's configuration as text.
//!
//! The format is TensorFlow's record file: each record is its length (u64, little-endian), the
//! length's masked CRC-32C, the bytes and their masked CRC-32C; each record holds one `Event`
//! protobuf (TensorFlow's `event.proto` and `summary.proto`, the fields TensorBoard reads,
//! declared below with prost). A file starts with a `file_version` event. [`read_events`]
//! reads a file back, checking every CRC, so that tests and a resumed run can trust what they
//! read; [`EventLog::resume`] keeps the events up to the checkpoint's samples and appends
//! from there, so a resumed run's curves never repeat a step.

use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

use prost::Message;

use crate::IterationMetrics;

/// The file-name marker TensorBoard looks for (`events.out.tfevents.<time>.<host>`).
const FILE_PREFIX: &str = "events.out.tfevents.";

/// The `file_version` of every event file TensorBoard writes itself.
const FILE_VERSION: &str = "brain.Event:2";

/// The tag of the run's configuration, shown by TensorBoard's text plugin.
pub const CONFIG_TAG: &str = "config";

/// TensorFlow's `Event`: a time, a step and what happened.
#[derive(Clone, PartialEq, Message)]
pub struct Event {
    #[prost(double, tag = "1")]
    pub wall_time: f64,
    #[prost(int64, tag = "2")]
    pub step: i64,
    #[prost(oneof = "What", tags = "3, 5")]
    pub what: Option<What>,
}

/// The part of `Event.what` stride writes.
#[derive(Clone, PartialEq, prost::Oneof)]
pub enum What {
    #[prost(string, tag = "3")]
    FileVersion(String),
    #[prost(message, tag = "5")]
    Summary(Summary),
}

/// TensorFlow's `Summary`: tagged values.
#[derive(Clone, PartialEq, Message)]
pub struct Summary {
    #[prost(message, repeated, tag = "1")]
    pub value: Vec<SummaryValue>,
}

/// `Summary.Value`: a scalar or a tensor (text) under a tag.
#[derive(Clone, PartialEq, Message)]
pub struct SummaryValue {
    #[prost(string, tag = "1")]
    pub tag: String,
    #[prost(message, optional, tag = "9")]
    pub metadata: Option<SummaryMetadata>,
    #[prost(oneof = "Value", tags = "2, 8")]
    pub value: Option<Value>,
}

/// The part of `Summary.Value.value` stride writes.
#[derive(Clone, PartialEq, prost::Oneof)]
pub enum Value {
    #[prost(float, tag = "2")]
    SimpleValue(f32),
    #[prost(message, tag = "8")]
    Tensor(TensorProto),
}

/// `SummaryMetadata`: which TensorBoard plugin shows a value.
#[derive(Clone, PartialEq, Message)]
pub struct SummaryMetadata {
    #[prost(message, optional, tag = "1")]
    pub plugin_data: Option<PluginData>,
}

/// `SummaryMetadata.PluginData`.
#[derive(Clone, PartialEq, Message)]
pub struct PluginData {
    #[prost(string, tag = "1")]
    pub plugin_name: String,
    #[prost(bytes = "vec", tag = "2")]
    pub content: Vec<u8>,
}

/// The part of TensorFlow's `TensorProto` a string tensor needs.
#[derive(Clone, PartialEq, Message)]
pub struct TensorProto {
    /// `DataType`: 7 is `DT_STRING`.
    #[prost(int32, tag = "1")]
    pub dtype: i32,
    #[prost(message, optional, tag = "2")]
    pub tensor_shape: Option<TensorShape>,
    #[prost(bytes = "vec", repeated, tag = "8")]
    pub string_val: Vec<Vec<u8>>,
}

/// `TensorShapeProto` (no dimensions: a scalar).
#[derive(Clone, PartialEq, Message)]
pub struct TensorShape {
    #[prost(message, repeated, tag = "2")]
    pub dim: Vec<TensorShapeDim>,
}

/// `TensorShapeProto.Dim`.
#[derive(Clone, PartialEq, Message)]
pub struct TensorShapeDim {
    #[prost(int64, tag = "1")]
    pub size: i64,
}

const DT_STRING: i32 = 7;

impl Event {
    /// The scalars of an event, by tag.
    pub fn scalars(&self) -> impl Iterator<Item = (&str, f32)> {
        let values = match &self.what {
            Some(What::Summary(s)) => s.value.as_slice(),
            _ => &[],
        };
        values.iter().filter_map(|v| match v.value {
            Some(Value::SimpleValue(x)) => Some((v.tag.as_str(), x)),
            _ => None,
        })
    }

    /// The text of an event's value under `tag`, if it has one.
    pub fn text(&self, tag: &str) -> Option<String> {
        let Some(What::Summary(s)) = &self.what else {
            return None;
        };
        s.value
            .iter()
            .find(|v| v.tag == tag)
            .and_then(|v| match &v.value {
                Some(Value::Tensor(t)) => t
                    .string_val
                    .first()
                    .map(|b| String::from_utf8_lossy(b).into_owned()),
                _ => None,
            })
    }
}

/// A metric's TensorBoard tag: its `metrics.csv` name under the group it belongs to. The
/// environment's own per-step measures (`pose_error`, …) are under `eval/`.
pub fn tag(column: &str) -> String {
    let group = match column {
        "task_reward" | "disc_reward" | "reward" | "episode_task_return" => "reward",
        "alpha" | "alpha_raw" | "task_ema" | "style_ema" | "balancer_skipped" => "balancer",
        "episode_length" | "episodes" | "falls" => "episode",
        "approx_kl" | "clip_fraction" | "explained_variance" | "actor_grad_norm"
        | "critic_grad_norm" => "ppo",
        "iteration" | "samples_per_s" => "time",
        c if c.ends_with("_loss") || c == "disc_grad_penalty" => "loss",
        c if c.starts_with("disc_") => "disc",
        c if c.starts_with("time_") || c.starts_with("cpu_") => "time",
        _ => "eval",
    };
    format!("{group}/{column}")
}

/// What went wrong writing or reading an event file.
#[derive(Debug, thiserror::Error)]
pub enum EventError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: record at byte {offset}: {what}")]
    Corrupt {
        path: PathBuf,
        offset: usize,
        what: String,
    },
}

/// TensorFlow's masked CRC-32C of a record's length or data.
fn masked_crc(bytes: &[u8]) -> u32 {
    let crc = crc32c::crc32c(bytes);
    crc.rotate_right(15).wrapping_add(0xa282_ead8)
}

/// One event as a framed record.
fn record(event: &Event) -> Vec<u8> {
    let data = event.encode_to_vec();
    let length = (data.len() as u64).to_le_bytes();
    let mut out = Vec::with_capacity(data.len() + 16);
    out.extend_from_slice(&length);
    out.extend_from_slice(&masked_crc(&length).to_le_bytes());
    out.extend_from_slice(&data);
    out.extend_from_slice(&masked_crc(&data).to_le_bytes());
    out
}

/// Every event of a file, in order, with each record's CRCs checked.
pub fn read_events(path: &Path) -> Result<Vec<Event>, EventError> {
    match read_valid_prefix(path)? {
        (events, None) => Ok(events),
        (_, Some(damage)) => Err(damage),
    }
}

/// The events of a file up to its first damaged record, and the damage if there is one.
fn read_valid_prefix(path: &Path) -> Result<(Vec<Event>, Option<EventError>), EventError> {
    let bytes = std::fs::read(path).map_err(|source| EventError::Io {
        path: path.to_owned(),
        source,
    })?;
    let corrupt = |offset: usize, what: &str| EventError::Corrupt {
        path: path.to_owned(),
        offset,
        what: what.to_owned(),
    };
    let mut events = Vec::new();
    let mut at = 0;
    while at < bytes.len() {
        let Some(header) = bytes.get(at..at + 12) else {
            return Ok((events, Some(corrupt(at, "cut short in its header"))));
        };
        let (length, length_crc) = header.split_at(8);
        if masked_crc(length) != u32::from_le_bytes(length_crc.try_into().unwrap()) {
            return Ok((events, Some(corrupt(at, "its length's CRC does not match"))));
        }
        let length = u64::from_le_bytes(length.try_into().unwrap());
        let end = usize::try_from(length)
            .ok()
            .and_then(|n| (at + 12).checked_add(n))
            .filter(|end| end.checked_add(4).is_some_and(|e| e <= bytes.len()));
        let Some(end) = end else {
            return Ok((events, Some(corrupt(at, "cut short in its data"))));
        };
        let data = &bytes[at + 12..end];
        let data_crc = u32::from_le_bytes(bytes[end..end + 4].try_into().unwrap());
        if masked_crc(data) != data_crc {
            return Ok((events, Some(corrupt(at, "its data's CRC does not match"))));
        }
        match Event::decode(data) {
            Ok(event) => events.push(event),
            Err(e) => return Ok((events, Some(corrupt(at, &format!("not an Event: {e}"))))),
        }
        at = end + 4;
    }
    Ok((events, None))
}

/// The event files of a folder, in name order (TensorBoard's order).
pub fn event_files(dir: &Path) -> Result<Vec<PathBuf>, EventError> {
    let io = |source| EventError::Io {
        path: dir.to_owned(),
        source,
    };
    if !dir.is_dir() {
        return Ok(Vec::new());
    }
    let mut files = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(io)? {
        let path = entry.map_err(io)?.path();
        let is_events = path
            .file_name()
            .and_then(|n| n.to_str())
            .is_some_and(|n| n.starts_with(FILE_PREFIX));
        if is_events && path.is_file() {
            files.push(path);
        }
    }
    files.sort();
    Ok(files)
}

fn now() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

/// A run's event file, appended to one event per logged iteration and flushed each time, so
/// that TensorBoard shows a run while it trains.
pub struct EventLog {
    path: PathBuf,
    file: File,
}

impl EventLog {
    /// A new event file in `dir` (created if missing), starting with the run's configuration
    /// (`config_toml`, shown as text) at step 0.
    pub fn create(dir: &Path, config_toml: &str) -> Result<EventLog, EventError> {
        let wall_time = now();
        let path = dir.join(format!("{FILE_PREFIX}{}.stride", wall_time as u64));
        let events = [
            Event {
                wall_time,
                step: 0,
                what: Some(What::FileVersion(FILE_VERSION.to_owned())),
            },
            config_event(wall_time, config_toml),
        ];
        Self::write_new(dir, path, &events)
    }

    /// Continues the event files of `dir` after a resume from the checkpoint at `samples`:
    /// their events up to that step (those after it are trained again) go into one file,
    /// rewritten whole through a temporary, which is then appended to. A record damaged or cut
    /// short (by a kill mid-write) ends what is kept of its file. With no event file in `dir`
    /// (a run from before event files, or one that had them turned off), it starts one. When
    /// `config_toml` is not the configuration last recorded, it is recorded again at `samples`.
    pub fn resume(dir: &Path, samples: u64, config_toml: &str) -> Result<EventLog, EventError> {
        let files = event_files(dir)?;
        let Some(first) = files.first() else {
            return Self::create(dir, config_toml);
        };
        let mut kept = Vec::new();
        for file in &files {
            kept.extend(
                read_valid_prefix(file)?
                    .0
                    .into_iter()
                    .filter(|e| e.step <= samples as i64),
            );
        }
        // A resume that changed the run's record (a new budget or learning rates) says so at
        // the step it continues from.
        let recorded = kept.iter().rev().find_map(|e| e.text(CONFIG_TAG));
        if recorded != Some(config_text(config_toml)) {
            let mut event = config_event(now(), config_toml);
            event.step = samples as i64;
            kept.push(event);
        }
        let log = Self::write_new(dir, first.clone(), &kept)?;
        for other in &files[1..] {
            std::fs::remove_file(other).map_err(|source| EventError::Io {
                path: other.clone(),
                source,
            })?;
        }
        Ok(log)
    }

    /// Writes `events` to `path` through a temporary beside it, then opens it to append.
    fn write_new(dir: &Path, path: PathBuf, events: &[Event]) -> Result<EventLog, EventError> {
        let io = |path: &Path| {
            let path = path.to_owned();
            move |source| EventError::Io { path, source }
        };
        std::fs::create_dir_all(dir).map_err(io(dir))?;
        // Hidden, and named as the run directory's other temporaries (`.NAME.tmp-PID`).
        let file_name = path.file_name().unwrap_or_default().to_string_lossy();
        let temporary = dir.join(format!(".{file_name}.tmp-{}", std::process::id()));
        let bytes: Vec<u8> = events.iter().flat_map(record).collect();
        let written = std::fs::write(&temporary, bytes)
            .and_then(|()| File::open(&temporary)?.sync_all())
            .and_then(|()| std::fs::rename(&temporary, &path));
        if let Err(source) = written {
            let _ = std::fs::remove_file(&temporary);
            return Err(EventError::Io { path, source });
        }
        let file = OpenOptions::new()
            .append(true)
            .open(&path)
            .map_err(io(&path))?;
        Ok(EventLog { path, file })
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Appends one iteration's metrics as scalars at its step (`samples`).
    pub fn append(&mut self, metrics: &IterationMetrics) -> Result<(), EventError> {
        let value = metrics
            .named_values()
            .into_iter()
            .filter(|(name, _)| name != "samples")
            .map(|(name, v)| SummaryValue {
                tag: tag(&name),
                metadata: None,
                value: Some(Value::SimpleValue(v as f32)),
            })
            .collect();
        let event = Event {
            wall_time: now(),
            step: metrics.samples as i64,
            what: Some(What::Summary(Summary { value })),
        };
        self.file
            .write_all(&record(&event))
            .and_then(|()| self.file.flush())
            .map_err(|source| EventError::Io {
                path: self.path.clone(),
                source,
            })
    }
}

fn config_text(config_toml: &str) -> String {
    format!("```toml\n{config_toml}\n```")
}

/// The configuration as a text summary (TensorBoard renders it as Markdown: a code block).
fn config_event(wall_time: f64, config_toml: &str) -> Event {
    let text = config_text(config_toml);
    Event {
        wall_time,
        step: 0,
        what: Some(What::Summary(Summary {
            value: vec![SummaryValue {
                tag: CONFIG_TAG.to_owned(),
                metadata: Some(SummaryMetadata {
                    plugin_data: Some(PluginData {
                        plugin_name: "text".to_owned(),
                        content: Vec::new(),
                    }),
                }),
                value: Some(Value::Tensor(TensorProto {
                    dtype: DT_STRING,
                    tensor_shape: Some(TensorShape { dim: Vec::new() }),
                    string_val: vec![text.into_bytes()],
                })),
            }],
        })),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("amp-tb-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    fn metrics(iteration: u64) -> IterationMetrics {
        IterationMetrics {
            iteration,
            samples: iteration * 1024,
            alpha: 0.5 + iteration as f64 * 0.01,
            disc_loss: 0.25,
            time_total_s: 1.5,
            extra: vec![("pose_error".to_owned(), 0.1)],
            ..IterationMetrics::default()
        }
    }

    #[test]
    fn masked_crc_matches_tensorflow() {
        // CRC-32C's standard check value; the masked values as TensorBoard's own
        // `pywrap_tensorflow.masked_crc32c` computes them.
        assert_eq!(crc32c::crc32c(b"123456789"), 0xe306_9283);
        assert_eq!(masked_crc(b"123456789"), 0xc78a_b0e5);
        assert_eq!(masked_crc(b"abc"), 0x21f1_576e);
    }

    #[test]
    fn events_read_back_as_written() {
        let dir = scratch("roundtrip");
        let mut log = EventLog::create(&dir, "[run]\nseed = 3\n").unwrap();
        for i in 1..=3 {
            log.append(&metrics(i)).unwrap();
        }
        let events = read_events(log.path()).unwrap();
        assert_eq!(events.len(), 5);
        assert_eq!(
            events[0].what,
            Some(What::FileVersion(FILE_VERSION.to_owned()))
        );
        assert!(events[1].text(CONFIG_TAG).unwrap().contains("seed = 3"));
        let third: Vec<(&str, f32)> = events[4].scalars().collect();
        assert_eq!(events[4].step, 3072);
        assert!(third.contains(&("balancer/alpha", 0.53)));
        assert!(third.contains(&("loss/disc_loss", 0.25)));
        assert!(third.contains(&("time/time_total_s", 1.5)));
        assert!(third.contains(&("eval/pose_error", 0.1)));
        assert!(third.contains(&("time/iteration", 3.0)));
        assert!(!third.iter().any(|(t, _)| t.ends_with("/samples")));
        // Every metric has a tag of its own.
        assert_eq!(third.len(), IterationMetrics::COLUMNS.len() - 1 + 1);
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn tags_group_the_columns() {
        for (column, group) in [
            ("reward", "reward"),
            ("episode_task_return", "reward"),
            ("policy_loss", "loss"),
            ("disc_grad_penalty", "loss"),
            ("disc_accuracy", "disc"),
            ("alpha_raw", "balancer"),
            ("cpu_total_s", "time"),
            ("clip_fraction", "ppo"),
            ("falls", "episode"),
            ("root_error", "eval"),
        ] {
            assert_eq!(tag(column), format!("{group}/{column}"));
        }
    }

    #[test]
    fn a_damaged_record_is_named_by_its_offset() {
        let dir = scratch("corrupt");
        let mut log = EventLog::create(&dir, "").unwrap();
        log.append(&metrics(1)).unwrap();
        let path = log.path().to_owned();
        drop(log);
        let mut bytes = std::fs::read(&path).unwrap();
        let whole = bytes.len();
        // The last record's data: flip one bit.
        bytes[whole - 10] ^= 1;
        std::fs::write(&path, &bytes).unwrap();
        let message = read_events(&path).unwrap_err().to_string();
        assert!(message.contains("data's CRC does not match"), "{message}");
        let first_two = record(&read_first(&bytes, 0)).len() + record(&read_first(&bytes, 1)).len();
        assert!(message.contains(&format!("byte {first_two}")), "{message}");
        // Cut short.
        std::fs::write(&path, &bytes[..whole - 3]).unwrap();
        let message = read_events(&path).unwrap_err().to_string();
        assert!(message.contains("cut short"), "{message}");
        std::fs::remove_dir_all(dir).unwrap();
    }

    /// The `n`-th event of a well-formed prefix of `bytes`.
    fn read_first(bytes: &[u8], n: usize) -> Event {
        let mut at = 0;
        for _ in 0..n {
            let length = u64::from_le_bytes(bytes[at..at + 8].try_into().unwrap()) as usize;
            at += 16 + length;
        }
        let length = u64::from_le_bytes(bytes[at..at + 8].try_into().unwrap()) as usize;
        Event::decode(&bytes[at + 12..at + 12 + length]).unwrap()
    }

    #[test]
    fn a_resumed_log_drops_the_steps_after_the_checkpoint() {
        let dir = scratch("resume");
        let mut log = EventLog::create(&dir, "config").unwrap();
        for i in 1..=5 {
            log.append(&metrics(i)).unwrap();
        }
        let first = log.path().to_owned();
        drop(log);
        // A second file, as a run's own from another start would be.
        let second = dir.join(format!("{FILE_PREFIX}9999999999.stride"));
        std::fs::write(&second, record(&Event::from_metrics_step(4096))).unwrap();
        let mut log = EventLog::resume(&dir, 3 * 1024, "config").unwrap();
        assert_eq!(log.path(), first);
        assert!(!second.exists());
        log.append(&metrics(4)).unwrap();
        let steps: Vec<i64> = read_events(&first)
            .unwrap()
            .iter()
            .map(|e| e.step)
            .collect();
        assert_eq!(steps, [0, 0, 1024, 2048, 3072, 4096]);
        assert_eq!(
            read_events(&first)
                .unwrap()
                .iter()
                .filter(|e| e.text(CONFIG_TAG).is_some())
                .count(),
            1
        );
        // A record cut short by a kill mid-write is dropped; the file resumes before it.
        let mut bytes = std::fs::read(&first).unwrap();
        bytes.truncate(bytes.len() - 5);
        std::fs::write(&first, &bytes).unwrap();
        assert!(read_events(&first).is_err());
        let log = EventLog::resume(&dir, 10 * 1024, "config").unwrap();
        let steps: Vec<i64> = read_events(log.path())
            .unwrap()
            .iter()
            .map(|e| e.step)
            .collect();
        assert_eq!(steps, [0, 0, 1024, 2048, 3072]);
        // A changed configuration is recorded again at the step the run resumes from.
        let log = EventLog::resume(&dir, 2048, "changed").unwrap();
        let events = read_events(log.path()).unwrap();
        let texts: Vec<(i64, String)> = events
            .iter()
            .filter_map(|e| Some((e.step, e.text(CONFIG_TAG)?)))
            .collect();
        assert_eq!(texts.len(), 2);
        assert_eq!(texts[1].0, 2048);
        assert!(texts[1].1.contains("changed"));
        // No event files: a new one.
        let empty = scratch("resume-empty");
        let log = EventLog::resume(&empty, 2048, "config").unwrap();
        assert_eq!(read_events(log.path()).unwrap().len(), 2);
        for d in [dir, empty] {
            std::fs::remove_dir_all(d).unwrap();
        }
    }

    impl Event {
        fn from_metrics_step(step: i64) -> Event {
            Event {
                wall_time: 0.0,
                step,
                what: Some(What::Summary(Summary { value: Vec::new() })),
            }
        }
    }
}
