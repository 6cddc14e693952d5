//! Checkpoints: one file holding everything a run needs to go on exactly where it stopped —
//! networks, optimiser state, normalisers, replay buffer, balancer, random generator, counters,
//! current observations and (when the environment supports it) the environment's state.
//!
//! Layout: a 16-byte magic, a format version (u32 LE), named sections (name length u32, name,
//! data length u64, data), and an FNV-1a 64 checksum of everything before it. The networks are
//! burnpack records (burn's own format); the optimisers are their moments
//! ([`crate::adam::Adam::to_bytes`]); the rest is JSON or raw little-endian `f32`. Files are written
//! to a temporary sibling and renamed into place, so a crash never leaves a half-written
//! checkpoint under the real name.

use std::fs;
use std::io::Write;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};

use burn::module::Module;
use burn::store::ModuleRecord;
use burn::tensor::{Bytes, Device};
use serde::{Deserialize, Serialize};

use crate::adam::Adam;
use crate::config::TrainConfig;
use crate::disc::Replay;
use crate::env::{EnvError, ReferenceMotion, VecEnv};
use crate::nets::{Actor, Mlp};
use crate::normalizer::Normalizer;
use crate::rng::TrainRng;
use crate::trainer::{Dims, Learners, Progress, Trainer};

const MAGIC: &[u8; 16] = b"stride-amp-ckpt\n";
/// The format version this build writes and reads. Version 1 stored the optimisers as burn
/// records.
pub const FORMAT_VERSION: u32 = 2;

/// Why a checkpoint could not be written or read. Loading never panics on a bad file.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// Reading or writing the file failed.
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// The file does not start with the checkpoint magic: it is some other file.
    #[error("{}: not a stride amp checkpoint (unknown header)", path.display())]
    NotACheckpoint { path: PathBuf },
    /// The file is a checkpoint of another format version.
    #[error(
        "{}: checkpoint format version {found}, this build reads version {FORMAT_VERSION}: \
         resume it with the stride that wrote it, or start a new run",
        path.display()
    )]
    UnsupportedVersion { path: PathBuf, found: u32 },
    /// The file is truncated or damaged.
    #[error("{}: corrupted checkpoint: {reason}", path.display())]
    Corrupted { path: PathBuf, reason: String },
    /// The checkpoint was made for an environment of other sizes.
    #[error(
        "{}: checkpoint is for an environment with {what} = {checkpoint}, this one has {env}",
        path.display()
    )]
    Mismatch {
        path: PathBuf,
        what: &'static str,
        checkpoint: String,
        env: String,
    },
    /// A section decodes but does not fit (wrong shapes or names).
    #[error("{}: section `{section}` does not fit: {message}", path.display())]
    BadSection {
        path: PathBuf,
        section: &'static str,
        message: String,
    },
    /// Serialising a network or optimiser failed.
    #[error("cannot serialise {what}: {message}")]
    Serialize { what: &'static str, message: String },
    /// The environment could not take or restore its snapshot.
    #[error("{}: environment: {source}", path.display())]
    Env { path: PathBuf, source: EnvError },
}

/// Everything small, as JSON.
#[derive(Serialize, Deserialize)]
struct State {
    config: TrainConfig,
    seed: u64,
    dims: Dims,
    progress: Progress,
    balancer: balancer::Balancer,
    rng: TrainRng,
    obs_norm: Normalizer,
    amp_norm: Normalizer,
    replay_head: usize,
    env_snapshot: bool,
}

/// FNV-1a 64's starting value; [`fnv1a`] continues a hash over the next bytes.
const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;

fn fnv1a(mut hash: u64, bytes: &[u8]) -> u64 {
    for &b in bytes {
        hash ^= u64::from(b);
        hash = hash.wrapping_mul(0x0000_0100_0000_01b3);
    }
    hash
}

fn f32_bytes(xs: &[f32]) -> Vec<u8> {
    xs.iter().flat_map(|x| x.to_le_bytes()).collect()
}

fn bytes_f32(bytes: &[u8]) -> Option<Vec<f32>> {
    bytes.len().is_multiple_of(4).then(|| {
        bytes
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect()
    })
}

/// Writes `sections` as one checkpoint file, atomically. The pieces go to the file as they
/// are, the checksum computed on the way, so no copy of the whole file is made.
fn write_file(path: &Path, sections: &[(&str, Vec<u8>)]) -> Result<(), CheckpointError> {
    let version = FORMAT_VERSION.to_le_bytes();
    let count = (sections.len() as u32).to_le_bytes();
    let lengths: Vec<([u8; 4], [u8; 8])> = sections
        .iter()
        .map(|(name, data)| {
            (
                (name.len() as u32).to_le_bytes(),
                (data.len() as u64).to_le_bytes(),
            )
        })
        .collect();
    let mut pieces: Vec<&[u8]> = vec![MAGIC, &version, &count];
    for ((name, data), (name_len, data_len)) in sections.iter().zip(&lengths) {
        pieces.extend([&name_len[..], name.as_bytes(), &data_len[..], data]);
    }
    let checksum = pieces
        .iter()
        .fold(FNV_OFFSET, |hash, piece| fnv1a(hash, piece))
        .to_le_bytes();
    pieces.push(&checksum);

    let io = |source| CheckpointError::Io {
        path: path.to_owned(),
        source,
    };
    let file_name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "checkpoint".into());
    let tmp = path.with_file_name(format!(".{file_name}.tmp-{}", std::process::id()));
    let result = (|| {
        let mut file = std::io::BufWriter::new(fs::File::create(&tmp)?);
        for piece in &pieces {
            file.write_all(piece)?;
        }
        let file = file.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result.map_err(io)
}

/// Reads a checkpoint file into its named sections, checking header, version and checksum.
fn read_file(path: &Path) -> Result<Vec<(String, Vec<u8>)>, CheckpointError> {
    let bytes = fs::read(path).map_err(|source| CheckpointError::Io {
        path: path.to_owned(),
        source,
    })?;
    let corrupted = |reason: &str| CheckpointError::Corrupted {
        path: path.to_owned(),
        reason: reason.to_owned(),
    };
    if bytes.len() < MAGIC.len() || &bytes[..MAGIC.len()] != MAGIC {
        return Err(CheckpointError::NotACheckpoint {
            path: path.to_owned(),
        });
    }
    let mut cursor = Cursor {
        bytes: &bytes,
        at: MAGIC.len(),
    };
    let version = cursor.u32().ok_or_else(|| corrupted("truncated header"))?;
    if version != FORMAT_VERSION {
        return Err(CheckpointError::UnsupportedVersion {
            path: path.to_owned(),
            found: version,
        });
    }
    if bytes.len() < MAGIC.len() + 16 {
        return Err(corrupted("truncated header"));
    }
    let (body, tail) = bytes.split_at(bytes.len() - 8);
    let stored = u64::from_le_bytes(tail.try_into().map_err(|_| corrupted("no checksum"))?);
    if fnv1a(FNV_OFFSET, body) != stored {
        return Err(corrupted("checksum mismatch (truncated or damaged file)"));
    }
    let mut cursor = Cursor {
        bytes: body,
        at: MAGIC.len() + 4,
    };
    let count = cursor.u32().ok_or_else(|| corrupted("truncated header"))?;
    let mut sections = Vec::new();
    for _ in 0..count {
        let name_len = cursor.u32().ok_or_else(|| corrupted("truncated section"))? as usize;
        let name = cursor
            .take(name_len)
            .and_then(|b| String::from_utf8(b.to_vec()).ok())
            .ok_or_else(|| corrupted("bad section name"))?;
        let len = cursor.u64().ok_or_else(|| corrupted("truncated section"))?;
        let data = usize::try_from(len)
            .ok()
            .and_then(|len| cursor.take(len))
            .ok_or_else(|| corrupted("truncated section"))?;
        sections.push((name, data.to_vec()));
    }
    if cursor.at != body.len() {
        return Err(corrupted("trailing bytes after the last section"));
    }
    Ok(sections)
}

struct Cursor<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Cursor<'a> {
    fn take(&mut self, n: usize) -> Option<&'a [u8]> {
        let end = self.at.checked_add(n)?;
        let slice = self.bytes.get(self.at..end)?;
        self.at = end;
        Some(slice)
    }
    fn u32(&mut self) -> Option<u32> {
        Some(u32::from_le_bytes(self.take(4)?.try_into().ok()?))
    }
    fn u64(&mut self) -> Option<u64> {
        Some(u64::from_le_bytes(self.take(8)?.try_into().ok()?))
    }
}

fn module_bytes<M: Module>(module: &M, what: &'static str) -> Result<Vec<u8>, CheckpointError> {
    module
        .clone()
        .into_record()
        .into_bytes()
        .map(|b| b.to_vec())
        .map_err(|e| CheckpointError::Serialize {
            what,
            message: e.to_string(),
        })
}

/// A trainer's state taken by [`Trainer::checkpoint`], to be written to a file.
///
/// Taking it is quick (copies in memory); writing it is the slow part (a default run's holds
/// its replay buffer, 84 MB once full, and `cargo bench --bench training` times both), so a
/// caller can write it on another thread while training goes on.
pub struct Checkpoint {
    sections: Vec<(&'static str, Vec<u8>)>,
}

impl Checkpoint {
    /// Writes the checkpoint to `path`, atomically (a temporary sibling, flushed to disk, then
    /// renamed into place).
    ///
    /// # Errors
    ///
    /// The file cannot be written.
    pub fn write(&self, path: impl AsRef<Path>) -> Result<(), CheckpointError> {
        write_file(path.as_ref(), &self.sections)
    }
}

impl<E: VecEnv + ReferenceMotion + Send> Trainer<E> {
    /// Writes a checkpoint to `path` (atomically: a temporary sibling, then a rename):
    /// [`Trainer::checkpoint`], then [`Checkpoint::write`].
    ///
    /// # Errors
    ///
    /// The file cannot be written, or a network or optimiser cannot be serialised.
    pub fn save_checkpoint(&self, path: impl AsRef<Path>) -> Result<(), CheckpointError> {
        self.checkpoint()?.write(path)
    }

    /// Everything a resumed run needs, in memory.
    ///
    /// # Errors
    ///
    /// A network or optimiser cannot be serialised.
    pub fn checkpoint(&self) -> Result<Checkpoint, CheckpointError> {
        let l = &self.learners;
        let snapshot = self.env.snapshot();
        let (replay_data, replay_head) = l.replay.parts();
        let state = State {
            config: self.config.clone(),
            seed: self.seed,
            dims: self.dims.clone(),
            progress: self.progress.clone(),
            balancer: l.balancer,
            rng: self.rng.clone(),
            obs_norm: l.obs_norm.clone(),
            amp_norm: l.amp_norm.clone(),
            replay_head,
            env_snapshot: snapshot.is_some(),
        };
        let state_json = serde_json::to_vec(&state).map_err(|e| CheckpointError::Serialize {
            what: "trainer state",
            message: e.to_string(),
        })?;
        let mut sections: Vec<(&'static str, Vec<u8>)> = vec![
            ("state", state_json),
            ("obs", f32_bytes(&self.obs)),
            ("replay", f32_bytes(replay_data)),
            ("actor", module_bytes(&l.actor, "the policy")?),
            ("critic", module_bytes(&l.critic, "the value function")?),
            ("disc", module_bytes(&l.disc, "the discriminator")?),
            ("actor_optim", l.actor_optim.to_bytes()),
            ("critic_optim", l.critic_optim.to_bytes()),
            ("disc_optim", l.disc_optim.to_bytes()),
        ];
        if let Some(snapshot) = snapshot {
            sections.push(("env", snapshot));
        }
        Ok(Checkpoint { sections })
    }

    /// Rebuilds a trainer from a checkpoint written by [`Trainer::save_checkpoint`], around
    /// `env`, which must have the sizes the checkpoint was made with. When the checkpoint holds
    /// an environment snapshot, `env` is restored from it and the run continues exactly;
    /// otherwise `env` is reset and the resumed run starts fresh episodes.
    ///
    /// # Errors
    ///
    /// A missing, foreign, corrupted or other-version file, an environment of other sizes, or a
    /// snapshot the environment refuses. Nothing panics on a bad file.
    pub fn load_checkpoint(path: impl AsRef<Path>, mut env: E) -> Result<Self, CheckpointError> {
        let path = path.as_ref();
        let sections = read_file(path)?;
        let find = |name: &'static str| -> Result<&[u8], CheckpointError> {
            sections
                .iter()
                .find(|(n, _)| n == name)
                .map(|(_, d)| d.as_slice())
                .ok_or_else(|| CheckpointError::Corrupted {
                    path: path.to_owned(),
                    reason: format!("section `{name}` is missing"),
                })
        };
        let bad = |section: &'static str, message: String| CheckpointError::BadSection {
            path: path.to_owned(),
            section,
            message,
        };

        let state: State =
            serde_json::from_slice(find("state")?).map_err(|e| bad("state", e.to_string()))?;
        state
            .config
            .validate()
            .map_err(|e| bad("state", format!("configuration: {e}")))?;

        // The environment must be the one the checkpoint was made for.
        let env_dims = Dims::of(&env);
        let d = &state.dims;
        for (what, ours, theirs) in [
            ("num_envs", d.num_envs, env_dims.num_envs),
            ("obs_dim", d.obs_dim, env_dims.obs_dim),
            ("action_dim", d.action_dim, env_dims.action_dim),
            ("amp_obs_dim", d.amp_obs_dim, env_dims.amp_obs_dim),
        ] {
            if ours != theirs {
                return Err(CheckpointError::Mismatch {
                    path: path.to_owned(),
                    what,
                    checkpoint: ours.to_string(),
                    env: theirs.to_string(),
                });
            }
        }
        let n = d.num_envs;
        if state.obs_norm.dim() != d.obs_dim || state.amp_norm.dim() != d.amp_obs_dim {
            return Err(bad(
                "state",
                "normaliser sizes differ from the environment".into(),
            ));
        }
        if state.progress.episode_len.len() != n || state.progress.episode_return.len() != n {
            return Err(bad(
                "state",
                "episode counters do not match num_envs".into(),
            ));
        }

        let obs = bytes_f32(find("obs")?)
            .filter(|o| o.len() == n * d.obs_dim)
            .ok_or_else(|| bad("obs", format!("expected {} values", n * d.obs_dim)))?;
        let replay_data =
            bytes_f32(find("replay")?).ok_or_else(|| bad("replay", "not f32".into()))?;
        let replay = Replay::from_parts(
            d.amp_obs_dim,
            state.config.replay_capacity,
            replay_data,
            state.replay_head,
        )
        .ok_or_else(|| bad("replay", "rows do not fit the buffer".into()))?;

        // Networks: build the architecture the config describes (values are overwritten), then
        // load the records.
        let device = Device::flex().autodiff();
        let mut scratch = crate::rng::seeded(0);
        let c = &state.config;
        let actor = Actor::new(d.obs_dim, d.action_dim, c, &mut scratch, &device);
        let critic = Mlp::new(d.obs_dim, &c.critic_hidden, 1, 0.0, &mut scratch, &device);
        let disc = Mlp::new(d.amp_obs_dim, &c.disc_hidden, 1, 0.0, &mut scratch, &device);
        let actor = load_module(actor, find("actor")?).map_err(|m| bad("actor", m))?;
        let critic = load_module(critic, find("critic")?).map_err(|m| bad("critic", m))?;
        let disc = load_module(disc, find("disc")?).map_err(|m| bad("disc", m))?;
        let eps = c.adam_epsilon;
        let actor_optim = Adam::from_bytes(eps, find("actor_optim")?, &actor)
            .map_err(|m| bad("actor_optim", m))?;
        let critic_optim = Adam::from_bytes(eps, find("critic_optim")?, &critic)
            .map_err(|m| bad("critic_optim", m))?;
        let disc_optim =
            Adam::from_bytes(eps, find("disc_optim")?, &disc).map_err(|m| bad("disc_optim", m))?;

        // The environment: restored when the checkpoint has its state, else reset.
        let obs = if state.env_snapshot {
            env.restore(find("env")?)
                .map_err(|source| CheckpointError::Env {
                    path: path.to_owned(),
                    source,
                })?;
            obs
        } else {
            let mut fresh = vec![0.0; n * d.obs_dim];
            env.reset(&mut fresh)
                .map_err(|source| CheckpointError::Env {
                    path: path.to_owned(),
                    source,
                })?;
            fresh
        };
        let restored_progress = if state.env_snapshot {
            Some(state.progress.clone())
        } else {
            None
        };

        let learners = Learners {
            actor,
            critic,
            disc,
            actor_optim,
            critic_optim,
            disc_optim,
            obs_norm: state.obs_norm,
            amp_norm: state.amp_norm,
            replay,
            balancer: state.balancer,
        };
        // The extra metrics are what the environment reports now (a steered run saved before
        // it reported its heading error resumes reporting it): names, not state.
        let dims = Dims {
            extra_metrics: env_dims.extra_metrics,
            ..state.dims
        };
        let mut trainer = Trainer::assemble(
            state.config,
            env,
            dims,
            device,
            learners,
            state.rng,
            state.seed,
            obs,
        );
        trainer.progress = match restored_progress {
            Some(p) => p,
            // Fresh episodes: keep the counters, zero the episode bookkeeping.
            None => Progress {
                episode_len: vec![0; n],
                episode_return: vec![0.0; n],
                ..state.progress
            },
        };
        Ok(trainer)
    }
}

/// Applies a burnpack record to `module`, refusing missing, extra or mis-shaped tensors.
fn load_module<M: Module>(module: M, bytes: &[u8]) -> Result<M, String> {
    // burn's loaders return errors for bad records; the guard only keeps a panic deep inside a
    // dependency from escaping as one.
    catch_unwind(AssertUnwindSafe(|| {
        let record = ModuleRecord::from_bytes(Bytes::from_bytes_vec(bytes.to_vec()))
            .map_err(|e| e.to_string())?;
        module.try_load_record(record).map_err(|e| e.to_string())
    }))
    .unwrap_or_else(|_| Err("the record could not be decoded".into()))
}
