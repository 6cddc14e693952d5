//! `stride balance`: replays a CSV of per-iteration rewards through a balancing scheme.

use std::io::{self, Read};

use anyhow::Context;
use balancer::{Balancer, InputError, IterationRewards};

use crate::cli::BalanceArgs;
use crate::error::bad_input;

const REQUIRED: [&str; 3] = ["task_abs", "style_abs", "style_mean"];
const ADDED: [&str; 2] = ["alpha_raw", "alpha"];

/// One parsed row: its line in the file, its fields as written, and the numbers.
struct Row {
    line: u64,
    fields: csv::StringRecord,
    rewards: IterationRewards,
}

pub fn run(args: &BalanceArgs) -> anyhow::Result<()> {
    let config = args.balancer.resolve()?;
    let source = if args.trace.as_os_str() == "-" {
        "<stdin>".to_owned()
    } else {
        args.trace.display().to_string()
    };
    let text = read_input(args)?;
    let (header, rows) = parse_trace(&text, &source)?;

    // Balance every row before printing any, so bad input yields no partial output.
    let mut balancer = Balancer::new(config).map_err(|e| bad_input(e.to_string()))?;
    let mut records = Vec::with_capacity(rows.len());
    for row in rows {
        match balancer.update(row.rewards) {
            Ok(_) => {}
            Err(e @ InputError::NonFinite { .. }) => {
                eprintln!(
                    "stride: {source}:{}: {e}; α stays at {}",
                    row.line,
                    balancer.alpha()
                );
            }
            Err(e) => return Err(bad_input(format!("{source}:{}: {e}", row.line))),
        }
        let mut record = row.fields;
        record.push_field(&balancer.alpha_raw().to_string());
        record.push_field(&balancer.alpha().to_string());
        records.push(record);
    }

    let stdout = io::stdout();
    let mut out = csv::Writer::from_writer(stdout.lock());
    let mut out_header = header;
    out_header.extend(ADDED);
    out.write_record(&out_header)?;
    for record in &records {
        out.write_record(record)?;
    }
    out.flush()?;
    Ok(())
}

fn read_input(args: &BalanceArgs) -> anyhow::Result<String> {
    let mut bytes = Vec::new();
    if args.trace.as_os_str() == "-" {
        io::stdin()
            .read_to_end(&mut bytes)
            .context("reading the trace from standard input")?;
    } else {
        bytes = std::fs::read(&args.trace)
            .map_err(|e| bad_input(format!("cannot read {}: {e}", args.trace.display())))?;
    }
    String::from_utf8(bytes)
        .map_err(|e| bad_input(format!("{}: not UTF-8 text: {e}", args.trace.display())))
}

/// Parses the whole trace; the error names the line and column of the first problem.
fn parse_trace(text: &str, source: &str) -> anyhow::Result<(csv::StringRecord, Vec<Row>)> {
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes());
    let header = reader
        .headers()
        .map_err(|e| bad_input(format!("{source}:1: {}", csv_problem(&e))))?
        .clone();
    if header.iter().all(str::is_empty) {
        return Err(bad_input(format!(
            "{source}: empty; expected a header naming {}",
            REQUIRED.join(",")
        )));
    }
    for (i, name) in header.iter().enumerate() {
        if ADDED.contains(&name) {
            return Err(bad_input(format!(
                "{source}:1: column `{name}` is what `stride balance` adds; remove it from the input"
            )));
        }
        if header.iter().take(i).any(|earlier| earlier == name) {
            return Err(bad_input(format!(
                "{source}:1: column `{name}` appears twice"
            )));
        }
    }
    let column = |name: &str| header.iter().position(|h| h == name);
    let mut required = [0; 3];
    for (slot, name) in required.iter_mut().zip(REQUIRED) {
        *slot = column(name).ok_or_else(|| {
            bad_input(format!(
                "{source}:1: missing column `{name}`; the header needs {} (found: {})",
                REQUIRED.join(","),
                header.iter().collect::<Vec<_>>().join(",")
            ))
        })?;
    }
    let progress_column = column("progress");

    let mut parsed = Vec::new();
    for record in reader.records() {
        let fields = record.map_err(|e| {
            let line = e.position().map_or(0, |p| p.line());
            bad_input(format!("{source}:{line}: {}", csv_problem(&e)))
        })?;
        let line = fields.position().map_or(0, |p| p.line());
        let number = |index: usize| -> anyhow::Result<f32> {
            let text = &fields[index];
            text.parse::<f32>().map_err(|_| {
                bad_input(format!(
                    "{source}:{line}: column `{}`: `{text}` is not a number",
                    &header[index]
                ))
            })
        };
        let progress = progress_column.map(number).transpose()?;
        let rewards = IterationRewards::new(
            number(required[0])?,
            number(required[1])?,
            number(required[2])?,
            progress.unwrap_or(f32::NAN),
        );
        parsed.push(Row {
            line,
            fields,
            rewards,
        });
    }
    if progress_column.is_none() {
        let n = parsed.len() as f32;
        for (k, row) in parsed.iter_mut().enumerate() {
            row.rewards.progress = k as f32 / n;
        }
    }
    Ok((header, parsed))
}

fn csv_problem(err: &csv::Error) -> String {
    match err.kind() {
        csv::ErrorKind::UnequalLengths {
            expected_len, len, ..
        } => format!("{len} fields, but the header has {expected_len}"),
        csv::ErrorKind::Utf8 { .. } => "not UTF-8 text".to_owned(),
        _ => err.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use balancer::{BalancerConfig, Scheme};

    #[test]
    fn fuzz_balance_csv_never_panics_and_names_the_file_and_line() {
        let seeds: [&[u8]; 3] = [
            b"task_abs,style_abs,style_mean,progress\n0.5,0.2,0.1,0\n0.6,0.3,-0.2,0.5\n0.7,0.1,0.1,1\n",
            b"iteration,task_abs,style_abs,style_mean\n1,0.5,1.2,1.2\n2,0.55,1.1,1.0\n3,0.6,nan,0.9\n",
            b"style_mean, task_abs ,style_abs\n0.3,0.4,0.3\n",
        ];
        crate::fuzz::survive("balance-csv", 3, &seeds, &[], |bytes| {
            let text = String::from_utf8_lossy(bytes);
            match parse_trace(&text, "fuzz.csv") {
                Ok((_, rows)) => {
                    // The rows replay as `stride balance` replays them.
                    let config = BalancerConfig::for_motion(Scheme::Full, "walk").unwrap();
                    let mut balancer = Balancer::new(config).unwrap();
                    for row in rows {
                        if balancer.update(row.rewards).is_ok() {
                            assert!((0.4..=0.8).contains(&balancer.alpha()));
                        }
                    }
                }
                Err(e) => assert!(e.to_string().starts_with("fuzz.csv"), "{e}"),
            }
        });
    }
}
