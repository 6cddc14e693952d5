//! `stride export`: a trained policy as an ONNX file with a contract beside it, and the same
//! files loaded back (`eval --policy`, `render --policy`).
//!
//! `policy.onnx` computes the policy's mean action from the raw observation: the observation
//! normaliser as nodes (`Sub`, `Mul`, `Clip`), then the layers (`MatMul`, `Add`, `Relu`), opset
//! 17, a symbolic batch dimension, input `obs` and output `action` (with `--with-value` a
//! second output `value`). `--with-disc` writes the discriminator beside it to `NAME-disc.onnx`
//! (input `amp_obs`, output `logit`). The graph is built as ONNX's own protobuf messages — tract's
//! prost-generated `onnx.proto` — and encoded by prost. `policy.json` is the contract: what
//! every observation and action number is (names, units, frames; PD gains, torque limits,
//! ranges, what an action is added to), the rates, the clips and configuration the run trained
//! with, and each ONNX file's sha256. [`ExportedPolicy::load`] reads only those files, refuses
//! a file whose hash, observation layout or actuators differ from this stride's, and runs the
//! graph with tract, so an evaluation of it shows that the contract is enough.

use std::path::{Path, PathBuf};

use amp::ExportedNetwork;
use anyhow::Context;
use prost::Message;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use tract_onnx::pb;
use tract_onnx::prelude::*;

use crate::cli::ExportArgs;
use crate::error::bad_input;
use crate::output::write_atomically;

/// The contract's format; a later stride refuses a contract it does not know.
const CONTRACT_VERSION: u32 = 1;
/// The ONNX operator set the graphs use.
const OPSET: i64 = 17;
/// ONNX IR version 8 is the one that goes with opset 17.
const IR_VERSION: i64 = 8;
/// The symbolic batch dimension's name.
const BATCH: &str = "batch";

/// `policy.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Contract {
    pub format: u32,
    pub stride_version: String,
    /// The policy graph.
    pub policy: OnnxFile,
    /// The discriminator graph, with `--with-disc`.
    pub discriminator: Option<OnnxFile>,
    /// The discriminator's reward form (`lsgan` or `log`), as training scored it.
    pub style_reward: amp::StyleReward,
    /// Policy steps per second; each holds its action for `substeps` physics steps.
    pub control_hz: f64,
    pub physics_hz: f64,
    pub substeps: usize,
    pub observation: Vec<sim::env::ObservationEntry>,
    pub action: ActionContract,
    /// The run's motion (a name or a clip file's path) and its clips' names.
    pub motion: String,
    pub clips: Vec<String>,
    pub iterations: u64,
    pub samples: u64,
    /// The run's `config.toml`, whole.
    pub config_toml: String,
}

/// One ONNX file of an export.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OnnxFile {
    /// Its name, beside `policy.json`.
    pub file: String,
    pub sha256: String,
    pub opset: i64,
    pub input: String,
    pub outputs: Vec<String>,
}

/// What the actions are.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActionContract {
    /// `reference` (added to the clip's hinge angles at the end of the step) or `none` (the
    /// PD targets themselves).
    pub offset: sim::ActionOffset,
    pub meaning: String,
    /// `total` (the whole PD torque is limited) or `proportional`.
    pub torque_limit: sim::TorqueLimit,
    pub entries: Vec<ActionEntry>,
}

/// One action number: the PD target of one hinge.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActionEntry {
    pub index: usize,
    /// The actuator (and hinge) name in the MJCF model.
    pub actuator: String,
    /// Its index in MuJoCo's `qpos`.
    pub qpos: usize,
    pub unit: String,
    pub kp: f64,
    pub kd: f64,
    /// N·m; `null` for none.
    pub torque_limit: Option<f64>,
    /// The hinge's range (rad) as the model declares it.
    pub range: [f64; 2],
    /// Whether the simulator holds the hinge within `range` and clamps its targets into it
    /// (`env.joint_limits`); a free hinge's target is any angle.
    #[serde(default = "held_within_range")]
    pub limited: bool,
}

/// Contracts written before `limited` existed held every hinge within its range.
fn held_within_range() -> bool {
    true
}

/// `stride export`.
pub fn run(args: &ExportArgs) -> anyhow::Result<()> {
    let loaded = crate::eval::load_networks(&args.run)?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| loaded.dir.join("policy.onnx"));
    if out.extension().and_then(|e| e.to_str()) != Some("onnx") {
        return Err(bad_input(format!(
            "--out {}: the policy's file name must end in .onnx (policy.json goes beside it)",
            out.display()
        )));
    }
    let folder = crate::output::folder_of(&out);
    std::fs::create_dir_all(folder)
        .with_context(|| format!("cannot create {}", folder.display()))?;
    let trainer = &loaded.trainer;
    let value = args.with_value.then(|| trainer.exported_value());
    let policy_bytes = policy_graph(&trainer.exported_policy(), value.as_ref()).encode_to_vec();
    let mut outputs = vec!["action".to_owned()];
    if value.is_some() {
        outputs.push("value".to_owned());
    }
    let policy = OnnxFile {
        file: file_name(&out),
        sha256: sha256_hex(&policy_bytes),
        opset: OPSET,
        input: "obs".into(),
        outputs,
    };
    let disc = if args.with_disc {
        let bytes = network_graph(
            "discriminator",
            &[("amp_obs", "logit", &trainer.exported_discriminator())],
        )
        .encode_to_vec();
        let path = out.with_file_name(format!("{}-disc.onnx", file_stem(&out)));
        Some((path, bytes))
    } else {
        None
    };
    let contract = contract(&loaded, policy, disc.as_ref())?;
    let contract_path = out.with_extension("json");
    write_atomically(&out, &policy_bytes)?;
    if let Some((path, bytes)) = &disc {
        write_atomically(path, bytes)?;
    }
    let json = serde_json::to_string_pretty(&contract)?;
    write_atomically(&contract_path, format!("{json}\n").as_bytes())?;
    let mut written = vec![out.display().to_string()];
    written.extend(disc.map(|(p, _)| p.display().to_string()));
    written.push(contract_path.display().to_string());
    eprintln!(
        "stride: exported {} (iteration {}) to {}",
        loaded.checkpoint.display(),
        trainer.iterations_done(),
        written.join(", ")
    );
    Ok(())
}

fn file_name(path: &Path) -> String {
    path.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default()
}

fn file_stem(path: &Path) -> String {
    path.file_stem()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default()
}

pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// The contract of the run `loaded` holds, for the files given.
fn contract(
    loaded: &crate::eval::Loaded,
    policy: OnnxFile,
    disc: Option<&(PathBuf, Vec<u8>)>,
) -> anyhow::Result<Contract> {
    let setup = &loaded.setup;
    let config = &setup.config;
    let env = config.env_config(true);
    let physics_hz = 1.0 / setup.humanoid.timestep();
    let discriminator = disc.map(|(path, bytes)| OnnxFile {
        file: file_name(path),
        sha256: sha256_hex(bytes),
        opset: OPSET,
        input: "amp_obs".into(),
        outputs: vec!["logit".into()],
    });
    let meaning = match config.env.action_offset {
        sim::ActionOffset::Reference => {
            "radians added to the clip's hinge angle at the end of the step (the reference \
             pose's qpos at this index, at the motion time one control step ahead; a \
             spherical joint's hinges hold the x-y-z Euler angles of its rotation, of the two \
             triples the one with the middle angle in [-pi/2, pi/2] unless the other keeps the \
             hinges within their ranges better over a stretch of the clip that begins and ends \
             where the middle angle passes within about 14 degrees of +-90 degrees: a hip \
             flexed past 90 degrees); the sum is the PD target, clamped into the hinge's range \
             where `limited`"
        }
        sim::ActionOffset::None => {
            "the PD target itself, in radians, clamped into the hinge's range where `limited`"
        }
    };
    Ok(Contract {
        format: CONTRACT_VERSION,
        stride_version: env!("CARGO_PKG_VERSION").into(),
        policy,
        discriminator,
        style_reward: config.train.style_reward,
        control_hz: physics_hz / env.substeps as f64,
        physics_hz,
        substeps: env.substeps,
        observation: sim::env::observation_layout(
            &setup.humanoid,
            if env.observe_clip {
                setup.motions.names()
            } else {
                &[]
            },
            env.steer.is_some(),
        ),
        action: ActionContract {
            offset: config.env.action_offset,
            meaning: meaning.into(),
            torque_limit: config.env.torque_limit,
            entries: action_entries(&setup.humanoid),
        },
        motion: config.run.motion.clone(),
        clips: setup.motions.names().to_vec(),
        iterations: loaded.trainer.iterations_done(),
        samples: loaded.trainer.samples_done(),
        config_toml: config.to_toml(),
    })
}

fn action_entries(humanoid: &sim::Humanoid) -> Vec<ActionEntry> {
    humanoid
        .actuators()
        .iter()
        .enumerate()
        .map(|(index, a)| ActionEntry {
            index,
            actuator: a.name.clone(),
            qpos: a.qpos,
            unit: "rad".into(),
            kp: a.kp,
            kd: a.kd,
            torque_limit: a.torque_limit.is_finite().then_some(a.torque_limit),
            range: a.range,
            limited: a.limited,
        })
        .collect()
}

/// The policy graph: `obs → action` and, with `value`, `obs → value` beside it.
fn policy_graph(policy: &ExportedNetwork, value: Option<&ExportedNetwork>) -> pb::ModelProto {
    let mut nets = vec![("obs", "action", policy)];
    nets.extend(value.map(|v| ("obs", "value", v)));
    network_graph("policy", &nets)
}

/// A model of one or more networks `(input, output, network)`; networks that share an input
/// name share the graph input.
fn network_graph(name: &str, nets: &[(&str, &str, &ExportedNetwork)]) -> pb::ModelProto {
    let mut graph = pb::GraphProto {
        name: name.into(),
        ..Default::default()
    };
    for (input, output, net) in nets {
        if !graph.input.iter().any(|i| i.name == *input) {
            graph.input.push(value_info(input, net.shift.len()));
        }
        let out_dim = net.layers.last().map_or(0, |l| l.d_out);
        graph.output.push(value_info(output, out_dim));
        add_network(&mut graph, input, output, net);
    }
    pb::ModelProto {
        ir_version: IR_VERSION,
        opset_import: vec![pb::OperatorSetIdProto {
            domain: String::new(),
            version: OPSET,
        }],
        producer_name: "stride".into(),
        producer_version: env!("CARGO_PKG_VERSION").into(),
        graph: Some(graph),
        ..Default::default()
    }
}

/// The nodes and weights of `net` from `input` to `output`, its names prefixed by `output`.
fn add_network(graph: &mut pb::GraphProto, input: &str, output: &str, net: &ExportedNetwork) {
    let p = output;
    let dim = net.shift.len() as i64;
    graph
        .initializer
        .push(float_tensor(&format!("{p}/shift"), &[dim], &net.shift));
    graph
        .initializer
        .push(float_tensor(&format!("{p}/scale"), &[dim], &net.scale));
    graph
        .initializer
        .push(float_tensor(&format!("{p}/clip_min"), &[], &[-net.clip]));
    graph
        .initializer
        .push(float_tensor(&format!("{p}/clip_max"), &[], &[net.clip]));
    let mut node = |op: &str, inputs: &[String], out: String| {
        graph.node.push(pb::NodeProto {
            name: out.clone(),
            op_type: op.into(),
            input: inputs.to_vec(),
            output: vec![out.clone()],
            ..Default::default()
        });
        out
    };
    let centred = node(
        "Sub",
        &[input.into(), format!("{p}/shift")],
        format!("{p}/centred"),
    );
    let scaled = node(
        "Mul",
        &[centred, format!("{p}/scale")],
        format!("{p}/scaled"),
    );
    let mut x = node(
        "Clip",
        &[scaled, format!("{p}/clip_min"), format!("{p}/clip_max")],
        format!("{p}/normalised"),
    );
    let last = net.layers.len() - 1;
    let mut weights = Vec::new();
    for (k, layer) in net.layers.iter().enumerate() {
        let (w, b) = (format!("{p}/layer{k}/weight"), format!("{p}/layer{k}/bias"));
        weights.push(float_tensor(
            &w,
            &[layer.d_in as i64, layer.d_out as i64],
            &layer.weight,
        ));
        weights.push(float_tensor(&b, &[layer.d_out as i64], &layer.bias));
        let product = node("MatMul", &[x, w], format!("{p}/layer{k}/product"));
        if k == last {
            node("Add", &[product, b], output.into());
            break;
        }
        let sum = node("Add", &[product, b], format!("{p}/layer{k}/sum"));
        x = node("Relu", &[sum], format!("{p}/layer{k}/relu"));
    }
    graph.initializer.extend(weights);
}

fn float_tensor(name: &str, dims: &[i64], values: &[f32]) -> pb::TensorProto {
    pb::TensorProto {
        name: name.into(),
        dims: dims.to_vec(),
        data_type: pb::tensor_proto::DataType::Float as i32,
        raw_data: values.iter().flat_map(|v| v.to_le_bytes()).collect(),
        ..Default::default()
    }
}

/// A `[batch, width]` float input or output.
fn value_info(name: &str, width: usize) -> pb::ValueInfoProto {
    use pb::tensor_shape_proto::{Dimension, dimension::Value};
    let dims = vec![
        Dimension {
            value: Some(Value::DimParam(BATCH.into())),
            ..Default::default()
        },
        Dimension {
            value: Some(Value::DimValue(width as i64)),
            ..Default::default()
        },
    ];
    pb::ValueInfoProto {
        name: name.into(),
        r#type: Some(pb::TypeProto {
            value: Some(pb::type_proto::Value::TensorType(pb::type_proto::Tensor {
                elem_type: pb::tensor_proto::DataType::Float as i32,
                shape: Some(pb::TensorShapeProto { dim: dims }),
            })),
            ..Default::default()
        }),
        ..Default::default()
    }
}

type Plan = Arc<TypedRunnableModel>;

/// An exported policy loaded back from its files alone, checked against this stride.
pub struct ExportedPolicy {
    pub contract: Contract,
    policy: Plan,
    disc: Option<Plan>,
    /// The policy graph's bytes, for [`ExportedPolicy::networks`].
    policy_bytes: Vec<u8>,
    /// Where it was read from, for messages.
    path: PathBuf,
}

impl ExportedPolicy {
    /// `path` (an `.onnx` file with its `.json` contract beside it), checked: the files'
    /// sha256 against the contract, the contract's observation layout and actuators against
    /// this stride's, and the graphs loaded by tract.
    pub fn load(path: &Path) -> anyhow::Result<ExportedPolicy> {
        let contract_path = path.with_extension("json");
        let text = std::fs::read_to_string(&contract_path).map_err(|e| {
            bad_input(format!(
                "cannot read {} (the contract `stride export` writes beside {}): {e}",
                contract_path.display(),
                path.display()
            ))
        })?;
        let read = |path: &Path| {
            std::fs::read(path)
                .map_err(|e| bad_input(format!("cannot read {}: {e}", path.display())))
        };
        let policy = read(path)?;
        let contract = parse_contract(&text, &contract_path)?;
        let disc = match &contract.discriminator {
            Some(file) => Some(read(&path.with_file_name(&file.file))?),
            None => None,
        };
        Self::from_parts(contract, &contract_path, path, &policy, disc.as_deref())
    }

    /// A policy from its bytes (the shipped ones are in the binary); `contract_path` and
    /// `path` name them in messages.
    pub fn from_bytes(
        policy: &[u8],
        contract_text: &str,
        path: &Path,
    ) -> anyhow::Result<ExportedPolicy> {
        let contract_path = path.with_extension("json");
        let contract = parse_contract(contract_text, &contract_path)?;
        Self::from_parts(contract, &contract_path, path, policy, None)
    }

    fn from_parts(
        contract: Contract,
        contract_path: &Path,
        path: &Path,
        policy: &[u8],
        disc: Option<&[u8]>,
    ) -> anyhow::Result<ExportedPolicy> {
        let humanoid = sim::Humanoid::new().map_err(|e| anyhow::anyhow!("{e}"))?;
        check_layout(&contract, &humanoid, contract_path)?;
        let plan = load_graph(path, policy, &contract.policy)?;
        let disc = match (&contract.discriminator, disc) {
            (Some(file), Some(bytes)) => {
                Some(load_graph(&path.with_file_name(&file.file), bytes, file)?)
            }
            _ => None,
        };
        Ok(ExportedPolicy {
            contract,
            policy: plan,
            disc,
            policy_bytes: policy.to_vec(),
            path: path.to_path_buf(),
        })
    }

    /// The policy's network and, when the export has one (`--with-value`), the value
    /// function's, read back from the graph's weights: what `train --init` starts from.
    pub fn networks(&self) -> anyhow::Result<(ExportedNetwork, Option<ExportedNetwork>)> {
        let model = pb::ModelProto::decode(&self.policy_bytes[..])
            .map_err(|e| bad_input(format!("{}: not an ONNX model: {e}", self.path.display())))?;
        let graph = model.graph.unwrap_or_default();
        let outputs = &self.contract.policy.outputs;
        let read = |output: &str| {
            read_network(&graph, output).map_err(|why| {
                bad_input(format!(
                    "{}: the `{output}` network's weights cannot be read back ({why}); only \
                     graphs `stride export` wrote can be trained further",
                    self.path.display()
                ))
            })
        };
        let policy = read("action")?;
        let value = outputs
            .iter()
            .any(|o| o == "value")
            .then(|| read("value"))
            .transpose()?;
        Ok((policy, value))
    }

    /// The mean actions for raw observations (`[rows, obs_dim]`).
    pub fn actions(&self, obs: &[f32], rows: usize) -> amp::PolicyResult {
        run_plan(&self.policy, obs, rows)
    }

    /// The style rewards of raw AMP observations, when the export has a discriminator.
    pub fn style(&self) -> Option<impl Fn(&[f32], usize) -> amp::PolicyResult + '_> {
        let form = self.contract.style_reward;
        self.disc.as_ref().map(move |plan| {
            move |amp_obs: &[f32], rows: usize| {
                let logits = run_plan(plan, amp_obs, rows)?;
                Ok(amp::disc::style_reward(&logits, form))
            }
        })
    }
}

fn parse_contract(text: &str, contract_path: &Path) -> anyhow::Result<Contract> {
    let contract: Contract = serde_json::from_str(text)
        .map_err(|e| bad_input(format!("{}: {e}", contract_path.display())))?;
    if contract.format != CONTRACT_VERSION {
        return Err(bad_input(format!(
            "{}: contract format {}, this stride reads format {CONTRACT_VERSION}",
            contract_path.display(),
            contract.format
        )));
    }
    Ok(contract)
}

/// The contract's observation and actions against this stride's: the first difference named.
fn check_layout(
    contract: &Contract,
    humanoid: &sim::Humanoid,
    contract_path: &Path,
) -> anyhow::Result<()> {
    // A policy that sees its clip lists the clips after the imitation's numbers, and a
    // steered one the command after those.
    let named = |prefix: &str| {
        contract
            .observation
            .iter()
            .any(|e| e.name.starts_with(prefix))
    };
    let clips: &[String] = if named("clip.") { &contract.clips } else { &[] };
    let ours = sim::env::observation_layout(humanoid, clips, named("command."));
    if contract.observation.len() != ours.len() {
        return Err(bad_input(format!(
            "{}: the observation has {} numbers; this stride's has {}",
            contract_path.display(),
            contract.observation.len(),
            ours.len()
        )));
    }
    if let Some((theirs, mine)) = contract.observation.iter().zip(&ours).find(|(a, b)| a != b) {
        return Err(bad_input(format!(
            "{}: observation {} is `{}` ({}, {} frame); this stride's is `{}` ({}, {} frame)",
            contract_path.display(),
            mine.index,
            theirs.name,
            theirs.unit,
            theirs.frame,
            mine.name,
            mine.unit,
            mine.frame
        )));
    }
    let actuators = action_entries(humanoid);
    let names = |entries: &[ActionEntry]| -> Vec<String> {
        entries.iter().map(|e| e.actuator.clone()).collect()
    };
    if names(&contract.action.entries) != names(&actuators) {
        return Err(bad_input(format!(
            "{}: the actions drive {}; this stride's drive {}",
            contract_path.display(),
            names(&contract.action.entries).join(", "),
            names(&actuators).join(", ")
        )));
    }
    Ok(())
}

/// One graph of an export (`bytes`, from `path`): checked against the contract's sha256, then
/// loaded.
fn load_graph(path: &Path, bytes: &[u8], file: &OnnxFile) -> anyhow::Result<Plan> {
    let hash = sha256_hex(bytes);
    if hash != file.sha256 {
        return Err(bad_input(format!(
            "{}: its sha256 is {hash}, but its contract says {}; the file is not the one \
             exported with that contract",
            path.display(),
            file.sha256
        )));
    }
    let plan = tract_onnx::onnx()
        .model_for_read(&mut &bytes[..])
        .and_then(|m| m.into_optimized())
        .and_then(|m| m.into_runnable())
        .map_err(|e| {
            bad_input(format!(
                "{}: not an ONNX graph tract can run: {e}",
                path.display()
            ))
        })?;
    Ok(plan)
}

/// The network `add_network` wrote for `output`, from the graph's initializers.
fn read_network(graph: &pb::GraphProto, output: &str) -> Result<ExportedNetwork, String> {
    let tensor = |name: String| -> Result<(Vec<i64>, Vec<f32>), String> {
        let t = graph
            .initializer
            .iter()
            .find(|t| t.name == name)
            .ok_or_else(|| format!("no initializer `{name}`"))?;
        if t.data_type != pb::tensor_proto::DataType::Float as i32 {
            return Err(format!("`{name}` is not float"));
        }
        let values: Vec<f32> = if t.raw_data.is_empty() {
            t.float_data.clone()
        } else if t.raw_data.len() % 4 == 0 {
            t.raw_data
                .chunks_exact(4)
                .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                .collect()
        } else {
            return Err(format!("`{name}` holds {} bytes", t.raw_data.len()));
        };
        let expected: i64 = t.dims.iter().product();
        if t.dims.iter().any(|&d| d < 0) || expected != values.len() as i64 {
            return Err(format!(
                "`{name}` is {:?} but holds {} numbers",
                t.dims,
                values.len()
            ));
        }
        Ok((t.dims.clone(), values))
    };
    let p = output;
    let (_, shift) = tensor(format!("{p}/shift"))?;
    let (_, scale) = tensor(format!("{p}/scale"))?;
    let (_, clip) = tensor(format!("{p}/clip_max"))?;
    let clip = *clip.first().ok_or("an empty clip")?;
    let mut layers = Vec::new();
    while graph
        .initializer
        .iter()
        .any(|t| t.name == format!("{p}/layer{}/weight", layers.len()))
    {
        let k = layers.len();
        let (dims, weight) = tensor(format!("{p}/layer{k}/weight"))?;
        let (_, bias) = tensor(format!("{p}/layer{k}/bias"))?;
        let [d_in, d_out] = dims[..] else {
            return Err(format!("`{p}/layer{k}/weight` is not a matrix"));
        };
        if bias.len() as i64 != d_out {
            return Err(format!("`{p}/layer{k}/bias` does not fit its weight"));
        }
        layers.push(amp::nets::DenseLayer {
            weight,
            bias,
            d_in: d_in as usize,
            d_out: d_out as usize,
        });
    }
    if layers.is_empty() {
        return Err(format!("no `{p}/layer0/weight`"));
    }
    Ok(ExportedNetwork {
        shift,
        scale,
        clip,
        layers,
    })
}

fn run_plan(plan: &Plan, input: &[f32], rows: usize) -> amp::PolicyResult {
    let inference = |e: TractError| amp::TrainError::Inference(e.to_string());
    let width = input.len() / rows.max(1);
    let tensor = Tensor::from_shape(&[rows, width], input).map_err(inference)?;
    let outputs = plan.run(tvec!(tensor.into())).map_err(inference)?;
    let first = outputs
        .first()
        .ok_or_else(|| amp::TrainError::Inference("the graph has no output".into()))?;
    let view = first.to_plain_array_view::<f32>().map_err(inference)?;
    Ok(view.iter().copied().collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::RunConfig;
    use crate::train::Setup;
    use amp::VecEnv;

    /// `configs/quick.toml` on jog, one thread.
    fn quick_jog_config() -> RunConfig {
        let mut config = RunConfig::from_toml(
            &std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/quick.toml"))
                .unwrap(),
            "quick.toml",
        )
        .unwrap();
        config.run.motion = "jog".into();
        config.run.threads = 1;
        config
    }

    /// A run's policy of a few iterations (normalisers that have seen real states), the
    /// observations of its own rollouts, and the same policy through ONNX and tract.
    #[test]
    fn tract_runs_the_exported_policy_as_stride_does() {
        let mut config = quick_jog_config();
        // The default networks' widths: the products whose sums tract orders its own way.
        let defaults = RunConfig::default();
        config.train.actor_hidden = defaults.train.actor_hidden;
        config.train.critic_hidden = defaults.train.critic_hidden;
        let motion = crate::motion::resolve_motions("jog").unwrap();
        let setup = Setup::new(config, motion.name.clone(), motion.set, true).unwrap();
        let mut trainer = setup.new_trainer().unwrap();
        for _ in 0..3 {
            trainer.iteration().unwrap();
        }
        // 1,024 observations of the policy's own episodes.
        let mut env = setup.task_of(true, 32).unwrap();
        let dims = amp::Dims::of(&env);
        let mut obs = vec![0.0; 32 * dims.obs_dim];
        env.reset(&mut obs).unwrap();
        let mut buffers = amp::StepBuffers::new(&env);
        let mut observed = Vec::new();
        for _ in 0..32 {
            observed.extend_from_slice(&obs);
            let actions = trainer.mean_actions(&obs);
            env.step(&actions, &mut buffers).unwrap();
            obs.copy_from_slice(&buffers.obs);
        }
        let rows = observed.len() / dims.obs_dim;
        assert_eq!(rows, 1024);
        let bytes = policy_graph(&trainer.exported_policy(), Some(&trainer.exported_value()))
            .encode_to_vec();
        let plan = tract_onnx::onnx()
            .model_for_read(&mut bytes.as_slice())
            .unwrap()
            .into_optimized()
            .unwrap()
            .into_runnable()
            .unwrap();
        let expected = trainer.mean_actions(&observed);
        let values = trainer.values(&observed);
        for batch in [1, 256, 1024] {
            for start in (0..rows).step_by(batch) {
                let input = &observed[start * dims.obs_dim..(start + batch) * dims.obs_dim];
                let tensor = Tensor::from_shape(&[batch, dims.obs_dim], input).unwrap();
                let out = plan.run(tvec!(tensor.into())).unwrap();
                let actions: Vec<f32> = out[0]
                    .to_plain_array_view::<f32>()
                    .unwrap()
                    .iter()
                    .copied()
                    .collect();
                let value: Vec<f32> = out[1]
                    .to_plain_array_view::<f32>()
                    .unwrap()
                    .iter()
                    .copied()
                    .collect();
                let want = &expected[start * dims.action_dim..(start + batch) * dims.action_dim];
                assert_close(&actions, want, "action");
                assert_close(&value, &values[start..start + batch], "value");
                if batch == 1 && start > 4 {
                    break;
                }
            }
        }
    }

    /// The networks read back from an export's graph are the ones written, and a trainer
    /// started from them (`train --init FILE.onnx`) acts and values as the exported run does —
    /// also a steered one, whose command inputs start with zero weights.
    #[test]
    fn an_exported_policy_reads_back_into_a_trainer() {
        let config = quick_jog_config();
        let motion = crate::motion::resolve_motions("jog").unwrap();
        let setup = Setup::new(
            config.clone(),
            motion.name.clone(),
            motion.set.clone(),
            true,
        )
        .unwrap();
        let mut trainer = setup.new_trainer().unwrap();
        for _ in 0..2 {
            trainer.iteration().unwrap();
        }
        let (policy, value) = (trainer.exported_policy(), trainer.exported_value());
        let graph = policy_graph(&policy, Some(&value)).graph.unwrap();
        assert_eq!(read_network(&graph, "action").unwrap(), policy);
        assert_eq!(read_network(&graph, "value").unwrap(), value);
        let missing = read_network(&graph, "logit").unwrap_err();
        assert!(
            missing.contains("no initializer `logit/shift`"),
            "{missing}"
        );

        let mut env = setup.task_of(true, 32).unwrap();
        let obs_dim = amp::Dims::of(&env).obs_dim;
        let mut obs = vec![0.0; 32 * obs_dim];
        env.reset(&mut obs).unwrap();
        let mut steered_config = config;
        steered_config.steer.enabled = true;
        for (steered, cfg) in [(false, setup.config.clone()), (true, steered_config)] {
            let fresh = Setup::new(cfg, motion.name.clone(), motion.set.clone(), true).unwrap();
            let mut started = fresh.new_trainer().unwrap();
            started
                .warm_start_exported(&policy, Some(&value), trainer.samples_done())
                .unwrap();
            let wide = started.exported_policy().shift.len();
            assert_eq!(wide > obs_dim, steered);
            // A command in the extra inputs changes nothing until training moves its weights.
            let rows: Vec<f32> = obs
                .chunks(obs_dim)
                .flat_map(|row| {
                    let mut row = row.to_vec();
                    row.resize(wide, 0.7);
                    row
                })
                .collect();
            assert_close(
                &started.mean_actions(&rows),
                &trainer.mean_actions(&obs),
                "action",
            );
            assert_close(&started.values(&rows), &trainer.values(&obs), "value");
        }
        // Another network size is refused, naming the network.
        let mut wrong = policy.clone();
        wrong.layers.pop();
        let mut started = setup.new_trainer().unwrap();
        let e = started
            .warm_start_exported(&wrong, None, 1)
            .unwrap_err()
            .to_string();
        assert!(e.contains("policy network"), "{e}");
    }

    /// Within 1e-5 relative to the larger of the number and the output's largest magnitude.
    fn assert_close(got: &[f32], want: &[f32], what: &str) {
        assert_eq!(got.len(), want.len());
        let scale = want.iter().fold(0.0f32, |m, v| m.max(v.abs())).max(1e-6);
        for (i, (g, w)) in got.iter().zip(want).enumerate() {
            assert!(
                (g - w).abs() <= 1e-5 * w.abs().max(scale),
                "{what} {i}: tract {g}, stride {w}"
            );
        }
    }

    #[test]
    fn a_contract_that_differs_from_this_stride_is_named() {
        let humanoid = sim::Humanoid::new().unwrap();
        let mut contract = Contract {
            format: CONTRACT_VERSION,
            stride_version: "0".into(),
            policy: OnnxFile {
                file: "policy.onnx".into(),
                sha256: String::new(),
                opset: OPSET,
                input: "obs".into(),
                outputs: vec!["action".into()],
            },
            discriminator: None,
            style_reward: amp::StyleReward::Lsgan,
            control_hz: 30.0,
            physics_hz: 120.0,
            substeps: 4,
            observation: sim::env::observation_layout(&humanoid, &[], false),
            action: ActionContract {
                offset: sim::ActionOffset::Reference,
                meaning: String::new(),
                torque_limit: sim::TorqueLimit::Total,
                entries: action_entries(&humanoid),
            },
            motion: "jog".into(),
            clips: vec!["jog".into()],
            iterations: 1,
            samples: 1,
            config_toml: String::new(),
        };
        let path = Path::new("policy.json");
        check_layout(&contract, &humanoid, path).unwrap();
        contract.observation[227].name = "phase.cos".into();
        let message = check_layout(&contract, &humanoid, path)
            .unwrap_err()
            .to_string();
        assert!(
            message.contains("observation 227 is `phase.cos`"),
            "{message}"
        );
        contract.observation.pop();
        let message = check_layout(&contract, &humanoid, path)
            .unwrap_err()
            .to_string();
        assert!(message.contains("has 228 numbers"), "{message}");

        // A dataset's policy that sees its clip, steered: the clips its contract lists, then
        // the command; clips named otherwise than the contract's list are a difference.
        contract.clips = vec!["walk".into(), "jog".into()];
        contract.observation = sim::env::observation_layout(&humanoid, &contract.clips, true);
        check_layout(&contract, &humanoid, path).unwrap();
        contract.clips = vec!["walk".into(), "run".into()];
        let message = check_layout(&contract, &humanoid, path)
            .unwrap_err()
            .to_string();
        assert!(
            message.contains("observation 230 is `clip.jog`") && message.contains("`clip.run`"),
            "{message}"
        );
    }
}
