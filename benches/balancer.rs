//! The balancer's cost: one per-iteration update, and mixing a batch of rewards next to a plain
//! `a·x + b·y` loop over the same buffers (read the ratio within each `mix/N` group).

use std::hint::black_box;

use balancer::{Balancer, BalancerConfig, IterationRewards, Scheme, mix};
use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};

fn update(c: &mut Criterion) {
    let mut group = c.benchmark_group("update");
    for scheme in [Scheme::Full, Scheme::Basic, Scheme::Fixed] {
        let mut balancer =
            Balancer::new(BalancerConfig::for_motion(scheme, "jog").unwrap()).unwrap();
        let mut k = 0u32;
        group.bench_function(scheme.name(), |b| {
            b.iter(|| {
                // Vary the input so the smoothing branch sees changing style rewards.
                k = k.wrapping_add(1);
                let wobble = (k & 7) as f32 * 0.01;
                let rewards = IterationRewards {
                    task_abs: 0.6 + wobble,
                    style_abs: 0.3,
                    style_mean: 0.3 - wobble,
                    progress: 0.5,
                };
                black_box(balancer.update(black_box(rewards)))
            })
        });
    }
    let mut k = 0u32;
    group.bench_function("baseline: input only", |b| {
        b.iter(|| {
            k = k.wrapping_add(1);
            let wobble = (k & 7) as f32 * 0.01;
            black_box(IterationRewards {
                task_abs: 0.6 + wobble,
                style_abs: 0.3,
                style_mean: 0.3 - wobble,
                progress: 0.5,
            })
        })
    });
    group.finish();
}

/// The baseline: the plainest loop computing the same weighted sum.
fn weighted_sum(a: f32, x: &[f32], b: f32, y: &[f32], out: &mut [f32]) {
    for ((o, &x), &y) in out.iter_mut().zip(x).zip(y) {
        *o = a * x + b * y;
    }
}

fn mixing(c: &mut Criterion) {
    for n in [1 << 10, 1 << 16, 1 << 20] {
        let task: Vec<f32> = (0..n).map(|i| (i % 97) as f32 * 0.01).collect();
        let style: Vec<f32> = (0..n).map(|i| (i % 89) as f32 * 0.02).collect();
        let mut out = vec![0.0f32; n];
        let label = match n {
            1024 => "1K",
            65536 => "64K",
            _ => "1M",
        };
        let mut group = c.benchmark_group(format!("mix/{label}"));
        group.throughput(Throughput::Elements(n as u64));
        let alpha = 0.37f32;
        group.bench_function(BenchmarkId::new("balancer::mix", n), |b| {
            b.iter(|| mix(black_box(alpha), &task, &style, &mut out))
        });
        group.bench_function(BenchmarkId::new("plain a*x+b*y", n), |b| {
            b.iter(|| {
                weighted_sum(
                    black_box(alpha),
                    &task,
                    black_box(1.0 - alpha),
                    &style,
                    &mut out,
                )
            })
        });
        group.finish();
        black_box(&out);
    }
}

criterion_group!(benches, update, mixing);
criterion_main!(benches);
