//! The balancer's cost: one per-iteration update, and mixing a batch of rewards next to a plain
//! `a·x + b·y` loop over the same buffers (read the ratio within each `mix/N` group); then
//! mixing `[steps, envs]` ndarray blocks, contiguous and strided, through `mix_arrays` next to
//! the same sum written with ndarray's operators and with its `Zip` (the `arrays/…` groups).

use std::hint::black_box;

use balancer::{Balancer, BalancerConfig, IterationRewards, Scheme, mix, mix_arrays};
use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use ndarray::{Array2, ArrayView2, ArrayViewMut2, Zip, s};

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
                let rewards = IterationRewards::new(0.6 + wobble, 0.3, 0.3 - wobble, 0.5);
                black_box(balancer.update(black_box(rewards)))
            })
        });
    }
    let mut k = 0u32;
    group.bench_function("baseline: input only", |b| {
        b.iter(|| {
            k = k.wrapping_add(1);
            let wobble = (k & 7) as f32 * 0.01;
            black_box(IterationRewards::new(0.6 + wobble, 0.3, 0.3 - wobble, 0.5))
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

/// The block as a trainer lays it out: `[steps, envs]`, 1M rewards.
const STEPS: usize = 1024;
const ENVS: usize = 1024;

fn arrays(c: &mut Criterion) {
    let block = |scale: f32, cols: usize| {
        Array2::from_shape_fn((STEPS, cols), |(i, j)| ((i * 7 + j) % 97) as f32 * scale)
    };
    // Contiguous blocks, and the same shape cut from blocks twice as wide (every other
    // environment: a strided view whose rows are not contiguous).
    let (task, style) = (block(0.01, ENVS), block(0.02, ENVS));
    let (wide_task, wide_style) = (block(0.01, 2 * ENVS), block(0.02, 2 * ENVS));
    let mut out = Array2::<f32>::zeros((STEPS, ENVS));
    let alpha = 0.37f32;
    let cases: [(&str, ArrayView2<f32>, ArrayView2<f32>); 2] = [
        ("contiguous", task.view(), style.view()),
        (
            "strided",
            wide_task.slice(s![.., ..;2]),
            wide_style.slice(s![.., ..;2]),
        ),
    ];
    for (layout, t, st) in cases {
        let mut group = c.benchmark_group(format!("arrays/{layout}"));
        group.throughput(Throughput::Elements((STEPS * ENVS) as u64));
        group.bench_function("balancer::mix_arrays", |b| {
            b.iter(|| mix_arrays(black_box(alpha), t, st, out.view_mut()))
        });
        group.bench_function("ndarray operators: out.assign(a*x + b*y)", |b| {
            b.iter(|| out.assign(&(&t * black_box(alpha) + &st * black_box(1.0 - alpha))))
        });
        group.bench_function("ndarray Zip: a*x + b*y", |b| {
            b.iter(|| {
                zip_sum(
                    black_box(alpha),
                    t,
                    black_box(1.0 - alpha),
                    st,
                    out.view_mut(),
                )
            })
        });
        group.finish();
    }
    black_box(&out);
}

/// The same weighted sum through ndarray's own element-wise loop.
fn zip_sum(a: f32, x: ArrayView2<f32>, b: f32, y: ArrayView2<f32>, out: ArrayViewMut2<f32>) {
    Zip::from(out)
        .and(x)
        .and(y)
        .for_each(|o, &x, &y| *o = a * x + b * y);
}

criterion_group!(benches, update, mixing, arrays);
criterion_main!(benches);
